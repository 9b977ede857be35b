"""Ground truth along plans: the certified first break across trajectory changes.

For a pair (i, j) the merged change times of both UAVs cut [t0, t_end] into
intervals on which both fly one motion each (arc, straight or ellipse). On each interval the
core engine (:func:`llt_jax.lifetime_pairs`) is run from the two states at the
interval's start, with the interval's length as the pair's horizon:

    t_break = tau + LLT(state_i(tau), state_j(tau); horizon = next change - tau)

for the first interval start tau whose solve is finite. Pairs still linked at
the end of an interval go on to the next one; broken ones drop out. The loop runs
over *intervals* (all
pairs advance together, each through its own k-th interval), never over pairs
or UAVs; alive pairs are packed into fixed-size chunks so one compiled kernel
serves every call.

**Guarantee.** Each interval's solve certifies d < r + tol on everything it
skips and returns a range crossing, so the concatenation does too: the result
is a crossing, and no excursion beyond the range deeper than ``tol`` on
[t0, t_break] is missed, across segment boundaries included.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .batching import bucket, chunked_map, chunks, padded
from .engine.options import DEFAULT_MAX_STEPS, DEFAULT_TOL, uav_ranges
from .lifetimes import lifetime_pairs, linked_pairs
from .plans import (Plan, check_in_span, check_plan, plan_state, plan_terms, segment_index,
                    segment_states)
from .status import Status, check_status
from .ellipse import swarm_terms
from .swarm import Swarm, with_axes

__all__ = ["plan_lifetimes", "break_times", "solve_states", "first_segments", "DEFAULT_CAPACITY"]

DEFAULT_CAPACITY = 1 << 14   # pairs per solver call: one compiled kernel for every size


# --------------------------------------------------------------------------- kernels

@functools.partial(jax.jit, static_argnames=("tol", "terms"))
def _solve_chunk(si: Swarm, sj: Swarm, ri, rj, horizon, valid, tol, terms=None):
    """LLT and :class:`~llt_jax.Status` of C pairs of single states (row q of si with row q
    of sj), horizon per pair. Invalid rows are paired with themselves (+inf, never solved).
    Nothing can be raised under ``jit``: callers check the status with :func:`_raise_failed`."""
    c = ri.shape[0]
    both = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), si, sj)
    q = jnp.arange(c)
    pairs = jnp.stack([q, jnp.where(valid, q + c, q)], -1)
    ranges = jnp.concatenate([ri, rj])
    h = jnp.where(valid & (horizon > 0), horizon, 1.0)
    return lifetime_pairs(both, pairs, ranges, h, tol=tol, capacity=c, return_status=True,
                          on_failure="ignore", ellipse_terms=terms)


def _raise_failed(status, what: str) -> None:
    """SolveError when a solved pair failed: its NaN must not read as "no break here".
    Counted on the host (a device bincount would compile once per chunk length)."""
    counts = np.bincount(np.asarray(status, np.int64).reshape(-1), minlength=len(Status))
    check_status(counts, "raise", what, max_steps=DEFAULT_MAX_STEPS)


def _chunk_states(plan: Plan, pi, pj, ki, kj, t, terms=None):
    """States of both UAVs of each pair at t (segments ki, kj) and each UAV's next change."""
    start = np.asarray(plan.start)
    s = start.shape[1]

    def side(p, k):
        state = segment_states(plan, p, k, t, terms)
        return state, np.where(k + 1 < s, start[p, np.minimum(k + 1, s - 1)], np.inf)

    (si, ni), (sj, nj) = side(pi, ki), side(pj, kj)
    return si, sj, ni, nj


@jax.jit
def first_segments(start, pi, pj, t):
    return (segment_index(start[pi], t[:, None])[:, 0],
            segment_index(start[pj], t[:, None])[:, 0])


def _call_size(count: int, capacity: int) -> int:
    """Pairs per compiled call: ``capacity``, or the bucketed count for fewer pairs, so
    small problems are not padded to the full capacity and sizes stay few."""
    return min(capacity, bucket(count))


def solve_states(si: Swarm, sj: Swarm, ri, rj, horizon, *, tol=DEFAULT_TOL,
                 capacity: int = DEFAULT_CAPACITY) -> np.ndarray:
    """Lifetimes of P pairs of states (row q of ``si`` with row q of ``sj``), chunked.

    Args:
      si, sj: swarms of P rows each.
      ri, rj: (P,) ranges, m (r = min(ri, rj)).
      horizon: (P,) s, > 0.
      tol: m, as in :func:`llt_jax.lifetime_pairs`.
      capacity: pairs per compiled call (a static size; the last call is padded).

    Returns:
      (P,) NumPy lifetimes, s: 0 if not linked, +inf if unbroken within the horizon.

    Raises:
      SolveError: a pair's solve failed (its NaN is never passed on as a lifetime).
    """
    p = int(np.shape(ri)[0])
    capacity = _call_size(p, capacity)
    out = np.empty(p, np.asarray(si.position).dtype)
    if (si.ellipse is None) != (sj.ellipse is None):   # rows of one swarm
        si, sj = with_axes(si), with_axes(sj)
    terms = None if si.ellipse is None else max(swarm_terms(si), swarm_terms(sj))
    for a, b in chunks(p, capacity):
        n = b - a
        take = (lambda x: padded(np.asarray(x)[a:b], capacity, np.asarray(x)[a]))
        ci, cj = (jax.tree_util.tree_map(take, s) for s in (si, sj))
        valid = np.arange(capacity) < n
        llt, status = _solve_chunk(ci, cj, take(ri), take(rj), take(horizon), valid,
                                   float(tol), terms)
        _raise_failed(status[:n], "solve_states")
        out[a:b] = np.asarray(llt)[:n]
    return out


def break_times(plan: Plan, ranges, pi, pj, t0, t_end, *, tol=DEFAULT_TOL,
                capacity: int = DEFAULT_CAPACITY, return_intervals: bool = False):
    """Absolute first-break times of pairs along a plan (the interval walk of the module doc).

    Args:
      plan: the plan.
      ranges: (N,) per-UAV ranges, m.
      pi, pj: (P,) UAV indices.
      t0: (P,) s, when each pair's watch starts.
      t_end: (P,) s, when it stops (> t0).
      tol, capacity: as in :func:`solve_states`.
      return_intervals: also return the (P,) number of intervals solved per pair.

    Returns:
      (P,) NumPy times, s: t0 where the pair is not linked at t0, +inf where it
      does not break before t_end, else the first crossing.

    Raises:
      SolveError: an interval's solve failed (read as "no break here", it would move the
        pair on to a later, wrong break).
    """
    dtype = np.asarray(plan.start).dtype
    ranges = np.asarray(ranges, dtype)
    pi, pj = np.asarray(pi, np.int32), np.asarray(pj, np.int32)
    t0 = np.asarray(t0, dtype)
    t_end = np.asarray(t_end, dtype)
    p = pi.shape[0]
    capacity = _call_size(p, capacity)
    terms = plan_terms(plan)
    out = np.full(p, np.inf, dtype)
    intervals = np.zeros(p, np.int64)
    ki, kj = (np.array(k, np.int32) for k in chunked_map(
        lambda a, b, t: first_segments(plan.start, a, b, t), p, pi, pj, t0, size=capacity))
    alive = np.arange(p)
    t = t0.copy()
    while alive.size:
        m = alive.size
        llt = np.empty(m, dtype)
        nb = np.empty(m, dtype)
        step_i = np.empty(m, bool)
        step_j = np.empty(m, bool)
        for a, b in chunks(m, capacity):
            n = b - a
            sel = alive[a:b]
            si, sj, ni, nj = _chunk_states(
                plan, padded(pi[sel], capacity, 0), padded(pj[sel], capacity, 0),
                padded(ki[sel], capacity, 0), padded(kj[sel], capacity, 0),
                padded(t[sel], capacity, 0), terms)
            ni, nj = np.asarray(ni)[:n], np.asarray(nj)[:n]
            bound = np.minimum(np.minimum(ni, nj), t_end[sel])
            horizon = bound - t[sel]
            valid = np.arange(capacity) < n
            res, status = _solve_chunk(si, sj, padded(ranges[pi[sel]], capacity, 1),
                                       padded(ranges[pj[sel]], capacity, 1),
                                       padded(horizon, capacity, 1), valid, float(tol),
                                       terms)
            _raise_failed(status[:n], "plan_lifetimes")
            res = np.asarray(res)[:n]
            # a zero-length interval (two changes at one instant) only checks d < r
            llt[a:b] = np.where(horizon > 0, res, np.where(res == 0, 0.0, np.inf))
            nb[a:b], step_i[a:b], step_j[a:b] = bound, ni == bound, nj == bound
        intervals[alive] += 1
        broken = np.isfinite(llt)
        out[alive[broken]] = t[alive][broken] + llt[broken]
        go = ~broken & (nb < t_end[alive])
        ki[alive] += step_i & go
        kj[alive] += step_j & go
        t[alive] = nb
        alive = alive[go]
    return (out, intervals) if return_intervals else out


# --------------------------------------------------------------------------- public API

def _check_times(name, value, shape, dtype):
    a = np.asarray(value, dtype)
    if a.ndim and a.shape != shape:
        raise ValueError(f"{name}: expected a scalar or shape {shape}, got {a.shape}")
    bad = np.flatnonzero(~np.isfinite(np.broadcast_to(a, shape)))
    if bad.size:
        raise ValueError(f"{name}: expected finite times, got {np.broadcast_to(a, shape)[bad[0]]}"
                         + (f" (entry {bad[0]})" if a.ndim else ""))
    return np.broadcast_to(a, shape).copy()


def plan_lifetimes(plan: Plan, comm_range, t0=0.0, horizon=None, *, pairs=None,
                   tol=DEFAULT_TOL, capacity: int = DEFAULT_CAPACITY,
                   return_intervals: bool = False):
    """True link lifetimes from t0 along the piecewise trajectories of a plan.

    LLT_ij(t0) = inf{t >= 0 : |p_i(t0 + t) - p_j(t0 + t)| >= r_ij} with the
    positions of :func:`llt_jax.plan_positions` (every trajectory change
    included), certified as in :func:`llt_jax.lifetime_pairs`.

    Args:
      plan: the :class:`Plan`.
      comm_range: m, a scalar or one per UAV (r_ij = min(r_i, r_j)).
      t0: s, the time lifetimes are measured from: a scalar, or one per pair
        with ``pairs``.
      horizon: s, > 0, scalar or per pair, with t0 + horizon <= the plan's end;
        default: up to the plan's end. Lifetimes beyond it are +inf.
      pairs: optional (P, 2) UAV indices; default every pair (dense matrix).
      tol: m; no excursion beyond the range deeper than this is skipped.
      capacity: pairs per compiled solver call (tuning, not semantics).
      return_intervals: also return how many constant-motion intervals were
        solved per pair (same shape as the result).

    Returns:
      (N, N) symmetric matrix (diagonal +inf) or, with ``pairs``, (P,) lifetimes,
      s: 0 where the pair is not linked at t0, +inf where it does not break
      within the horizon. NumPy arrays of the plan's dtype.

    Raises:
      ValueError: a bad plan (:func:`~llt_jax.plans.check_plan`), ranges, times, horizon or
        pairs, naming the argument; t0 or t0 + horizon outside the plan's span
        (:func:`~llt_jax.plans.plan_span`: nothing is extrapolated).
    """
    check_plan(plan)
    n = plan.start.shape[0]
    dtype = np.asarray(plan.start).dtype
    ranges = np.asarray(uav_ranges(comm_range, n, dtype))
    end = float(plan.end)
    if pairs is None:
        t = float(_check_times("t0", t0, (), dtype))
        check_in_span("t0", t, plan)
        # candidates from the strip sweep on the states at t0 (no N^2 pass); pairs out
        # of range at t0 are 0 in the matrix either way
        linked = linked_pairs(plan_state(plan, t), ranges)
        pi, pj = linked[:, 0], linked[:, 1]
        t0_p = np.full(pi.shape, t, dtype)
        h = None if horizon is None else _check_times("horizon", horizon, (), dtype)
        h_p = None if h is None else np.full(pi.shape, h, dtype)
    else:
        pairs = np.asarray(pairs)
        if pairs.ndim != 2 or pairs.shape[1] != 2 or not np.issubdtype(pairs.dtype, np.integer):
            raise ValueError(f"pairs: expected a (P, 2) integer array, got shape {pairs.shape} "
                             f"dtype {pairs.dtype}")
        if pairs.size and (pairs.min() < 0 or pairs.max() >= n):
            raise ValueError(f"pairs: indices must lie in [0, {n}), got [{pairs.min()}, "
                             f"{pairs.max()}]")
        pi, pj = pairs[:, 0], pairs[:, 1]
        t0_p = _check_times("t0", t0, pi.shape, dtype)
        h_p = None if horizon is None else _check_times("horizon", horizon, pi.shape, dtype)
    check_in_span("t0", t0_p, plan)
    if h_p is None:
        h_p = end - t0_p
        bad = np.flatnonzero(h_p <= 0)
        if bad.size:
            raise ValueError(f"t0: {t0_p[bad[0]]} s is not before the plan's end {end} s; "
                             "expected t0 < end")
    else:
        bad = np.flatnonzero(~(h_p > 0))
        if bad.size:
            raise ValueError(f"horizon: expected numbers > 0, got {h_p[bad[0]]}")
        # a horizon of end - t0 may come back a few ulps long from the caller's rounding
        over = np.flatnonzero(t0_p + h_p > end + 4 * np.finfo(dtype).eps * max(abs(end), 1.0))
        if over.size:
            k = over[0]
            raise ValueError(f"horizon: t0 + horizon = {float(t0_p[k] + h_p[k])!r} s"
                             f"{f' (entry {k})' if np.ndim(horizon) else ''} reaches past the "
                             f"plan's end {end!r} s; a plan is not extrapolated, expected "
                             f"horizon <= {float(end - t0_p[k])!r} (or leave it None)")
        h_p = np.minimum(h_p, end - t0_p)
    same = pi == pj
    run = np.flatnonzero(~same)
    llt = np.full(pi.shape, np.inf, dtype)
    counts = np.zeros(pi.shape, np.int64)
    if run.size:
        t_break, k = break_times(plan, ranges, pi[run], pj[run], t0_p[run],
                                 t0_p[run] + h_p[run], tol=tol, capacity=capacity,
                                 return_intervals=True)
        llt[run] = t_break - t0_p[run]
        counts[run] = k
    if pairs is not None:
        return (llt, counts) if return_intervals else llt
    m = np.zeros((n, n), dtype)
    m[pi, pj] = m[pj, pi] = llt
    np.fill_diagonal(m, np.inf)
    if not return_intervals:
        return m
    c = np.zeros((n, n), np.int64)
    c[pi, pj] = c[pj, pi] = counts
    return m, c
