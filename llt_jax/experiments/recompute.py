"""The report's trajectory-change experiment: LLT predicted, recomputed, and true.

A simulated run is a :class:`~llt_jax.mobility.Plan`. UAVs exchange Hello
messages every ``hello_interval`` seconds (ticks k * dt); a link is
*established* at the first tick at which the pair is within range and not
already linked, and *terminates* at its true first break along the plans
(:func:`llt_jax.plan_lifetimes`, continuous and certified, not on the tick
grid). After a break the pair may be re-established at a later tick.

At establishment each link's LLT is *predicted* from the two current states
(constant-curvature extrapolation, :func:`llt_jax.lifetime_pairs`) and
*recomputed* from the current states at every trajectory change of either UAV
before the break. The error of a prediction made at time t is
(t + LLT_predicted) - t_break: it is exactly 0 when no change is left before
the break (the last interval of the ground truth is that very solve), and
grows with the number of changes still to come (the report's Fig. 3).

**Link detection** is windowed: within a window of W ticks with centre time
t_c, a pair can be in range only if d(t_c) < r + (v_i + v_j) W dt / 2 (speeds
bound how fast distances change), so the distances of the few candidate pairs
are evaluated at W ticks instead of all N^2 pairs at every tick.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..batching import chunked_map
from ..engine.options import DEFAULT_HORIZON, DEFAULT_TOL, positive_int, uav_ranges
from ..ground_truth import DEFAULT_CAPACITY, break_times, first_segments, solve_states
from ..engine.windows import sphere_pairs
from ..limits import check_number
from ..numerics import in_range
from ..plans import Plan, plan_terms, positions_at, states_at
from ..swarm import Swarm

__all__ = ["Links", "Predictions", "plan_links", "recompute_lifetimes",
           "recomputation_table", "format_recomputation_table"]


class Links(NamedTuple):
    """Every link of a run (NumPy arrays, one row per link, sorted by establishment time).

    Attributes:
      pairs: (L, 2) UAV indices, i < j.
      established: (L,) s, the Hello tick at which the link came up.
      terminated: (L,) s, its true first break along the plan (+inf: still up
        at the plan's end).
    """

    pairs: np.ndarray
    established: np.ndarray
    terminated: np.ndarray


class Predictions(NamedTuple):
    """Every LLT prediction of a run (one row per prediction; links that break in the run).

    Attributes:
      link: (M,) row of :class:`Links` the prediction belongs to.
      order: (M,) 0 at establishment, k after the k-th change of either UAV.
      changes: (M,) trajectory changes of either UAV between establishment
        and break (the link's total).
      remaining: (M,) changes still to come before the break (changes - order).
      time: (M,) s, when the prediction was made.
      predicted: (M,) s, predicted termination time t + LLT (+inf: no break
        within the prediction horizon).
      error: (M,) s, predicted - true termination.
    """

    link: np.ndarray
    order: np.ndarray
    changes: np.ndarray
    remaining: np.ndarray
    time: np.ndarray
    predicted: np.ndarray
    error: np.ndarray


# --------------------------------------------------------------------------- link detection

def _window(plan: Plan, ticks, mid, terms=None):
    """Positions at the window's ticks, (T, N, 3), and at its middle, (N, 3)."""
    return (positions_at(plan, ticks, ellipse_terms=terms),
            positions_at(plan, mid[None], ellipse_terms=terms)[0])


def _max_speeds(plan: Plan) -> np.ndarray:
    seg = plan.segments
    v = np.hypot(np.asarray(seg.speed), np.asarray(seg.climb_rate))
    return np.max(np.where(np.isfinite(np.asarray(plan.start)), v, 0.0), axis=1)


def _pair_states(plan: Plan, uav, t, capacity: int) -> Swarm:
    """States of UAVs ``uav`` at times ``t`` (NumPy rows), in fixed-size compiled chunks."""
    return chunked_map(lambda u, tt: states_at(plan, u, tt), uav.shape[0], uav, t,
                       size=capacity)


def _in_range(plan: Plan, ranges, pi, pj, t, capacity) -> np.ndarray:
    si, sj = _pair_states(plan, pi, t, capacity), _pair_states(plan, pj, t, capacity)
    d = si.position - sj.position
    return in_range(np.sum(d * d, -1), np.minimum(ranges[pi], ranges[pj]))


def plan_links(plan: Plan, comm_range, hello_interval: float = 1.0, *, t_end=None,
               window: int = 16, tol=DEFAULT_TOL, capacity: int = DEFAULT_CAPACITY) -> Links:
    """Every link of a run: established on Hello ticks, terminated at the true first break.

    Args:
      plan: the run.
      comm_range: m, scalar or per UAV.
      hello_interval: s, > 0: Hello ticks at 0, dt, 2 dt, ... < t_end.
      t_end: s, end of the run (default the plan's end); breaks later are +inf.
      window: ticks per candidate window (tuning, not semantics).
      tol, capacity: as in :func:`llt_jax.plan_lifetimes`.

    Returns:
      :class:`Links`: a link is established at tick t_k when d(t_k) < r and the
      pair is not linked (out of range at t_{k-1}, or its previous link broke
      after t_{k-1}); links in range at t = 0 are established at 0.
    """
    n = plan.start.shape[0]
    dtype = np.asarray(plan.start).dtype
    ranges = np.asarray(uav_ranges(comm_range, n, dtype))
    end = check_number("t_end", plan.end if t_end is None else t_end, low=0, low_open=True,
                       unit="s")
    dt = check_number("hello_interval", hello_interval, low=0, low_open=True, unit="s")
    window = positive_int("window", window)
    ticks = int(math.ceil(end / dt))
    if (ticks - 1) * dt >= end:
        ticks -= 1
    terms = plan_terms(plan)
    half = 0.5 * window * dt
    reach = _max_speeds(plan).astype(np.float64) * half * (1 + 1e-6)
    ranges64 = ranges.astype(np.float64)
    slack = 1e-6 * (1.0 + float(np.max(ranges64)))
    ev_i, ev_j, ev_k = [], [], []
    for k0 in range(0, ticks, window):
        k = np.arange(k0 - 1, k0 + window)
        times = (k * dt).astype(dtype)
        mid = np.asarray(0.5 * (times[0] + times[-1]), dtype)
        pos, c = _window(plan, jnp.asarray(times), jnp.asarray(mid), terms)
        # candidates: every UAV stays within vmax * half of its middle position
        _, ci, cj = sphere_pairs(np.asarray(c, np.float64)[None], reach[None], ranges64, slack)
        if not ci.size:
            continue
        pos = np.asarray(pos)
        d = pos[:, ci] - pos[:, cj]
        inside = in_range(np.sum(d * d, -1), np.minimum(ranges[ci], ranges[cj]))   # (W + 1, C)
        inside[k >= ticks] = False
        if k0 == 0:
            inside[0] = False                                # no tick before t = 0
        rise_t, rise_c = np.nonzero(inside[1:] & ~inside[:-1])
        ev_i.append(ci[rise_c])
        ev_j.append(cj[rise_c])
        ev_k.append(k[1:][rise_t])
    pi = np.concatenate(ev_i) if ev_i else np.zeros(0, np.int64)
    pj = np.concatenate(ev_j) if ev_j else np.zeros(0, np.int64)
    tk = np.concatenate(ev_k) if ev_k else np.zeros(0, np.int64)

    all_i, all_j, all_k, all_b = [], [], [], []
    while pi.size:
        t0 = (tk * dt).astype(dtype)
        tb = break_times(plan, ranges, pi, pj, t0, np.full(pi.shape, end, dtype), tol=tol,
                         capacity=capacity)
        all_i.append(pi), all_j.append(pj), all_k.append(tk), all_b.append(tb)
        # a break between two ticks that both see the pair in range: re-established
        # at the first tick after the break
        done = np.isfinite(tb)
        nk = np.floor(tb[done] / dt).astype(np.int64) + 1
        ok = nk < ticks
        qi, qj, nk = pi[done][ok], pj[done][ok], nk[ok]
        again = _in_range(plan, ranges, qi, qj, (nk * dt).astype(dtype), capacity)
        pi, pj, tk = qi[again], qj[again], nk[again]
    if not all_i:
        return Links(np.zeros((0, 2), np.int64), np.zeros(0, dtype), np.zeros(0, dtype))
    pi, pj = np.concatenate(all_i), np.concatenate(all_j)
    tk, tb = np.concatenate(all_k), np.concatenate(all_b)
    order = np.lexsort((pj, pi, tk))
    return Links(np.stack([pi[order], pj[order]], -1).astype(np.int64),
                 (tk[order] * dt).astype(dtype), tb[order])


# --------------------------------------------------------------------------- recomputation

def _change_times(plan: Plan, uav, t_from, t_to, capacity):
    """Start times of the segments of ``uav`` beginning in (t_from, t_to], per row, flat.

    Returns (row index (K,), times (K,))."""
    m = uav.shape[0]
    k_from, k_to = chunked_map(lambda u, a, b: (first_segments(plan.start, u, u, a)[0],
                                                first_segments(plan.start, u, u, b)[0]),
                               m, uav, t_from, t_to, size=capacity)
    count = np.maximum(k_to - k_from, 0)
    row = np.repeat(np.arange(m), count)
    first = np.cumsum(count) - count
    seg = np.repeat(k_from + 1, count) + (np.arange(row.size) - np.repeat(first, count))
    start = np.asarray(plan.start)
    return row, start[uav[row], seg]


def recompute_lifetimes(plan: Plan, links: Links, comm_range,
                        horizon: float = DEFAULT_HORIZON, *, tol=DEFAULT_TOL,
                        capacity: int = DEFAULT_CAPACITY) -> Predictions:
    """The LLT of every link predicted at establishment and recomputed at each change.

    Args:
      plan: the run.
      links: its links (:func:`plan_links`); those still up at the end are skipped.
      comm_range: m, scalar or per UAV.
      horizon: s, how far each prediction looks ahead.
      tol, capacity: as in :func:`llt_jax.plan_lifetimes`.

    Returns:
      :class:`Predictions`, sorted by link then time. A prediction at time t
      uses the states at t (:func:`llt_jax.plan_state`; a change at t counts as
      made) and constant-curvature motion from then on:
      predicted = t + LLT(state_i(t), state_j(t)).
    """
    n = plan.start.shape[0]
    dtype = np.asarray(plan.start).dtype
    ranges = np.asarray(uav_ranges(comm_range, n, dtype))
    horizon = check_number("horizon", horizon, low=0, low_open=True, unit="s")
    done = np.flatnonzero(np.isfinite(links.terminated))
    pi, pj = links.pairs[done, 0], links.pairs[done, 1]
    te, tb = links.established[done], links.terminated[done]
    rows, times = [np.arange(done.size)], [te]
    for uav in (pi, pj):
        r, t = _change_times(plan, uav, te, tb, capacity)
        rows.append(r), times.append(t)
    row, t = np.concatenate(rows), np.concatenate(times).astype(dtype)
    order = np.lexsort((t, row))
    row, t = row[order], t[order]
    keep = np.ones(row.size, bool)
    keep[1:] = (row[1:] != row[:-1]) | (t[1:] != t[:-1])     # simultaneous changes: one
    row, t = row[keep], t[keep]
    first = np.searchsorted(row, np.arange(done.size))
    rank = np.arange(row.size) - first[row]
    changes = np.bincount(row, minlength=done.size) - 1
    si = _pair_states(plan, pi[row], t, capacity)
    sj = _pair_states(plan, pj[row], t, capacity)
    llt = solve_states(si, sj, ranges[pi[row]], ranges[pj[row]],
                       np.full(row.size, horizon, dtype), tol=tol, capacity=capacity)
    predicted = t + llt
    return Predictions(done[row], rank, changes[row], changes[row] - rank, t, predicted,
                       predicted - tb[row])


# --------------------------------------------------------------------------- the table

def _stats(err):
    a = np.abs(err)
    if not a.size:
        return dict(count=0, median=math.nan, p90=math.nan, within_1s=math.nan,
                    unbroken=math.nan)
    return dict(count=int(a.size), median=float(np.quantile(a, 0.5, method="higher")),
                p90=float(np.quantile(a, 0.9, method="higher")),
                within_1s=float(np.mean(a <= 1.0)), unbroken=float(np.mean(np.isinf(a))))


def recomputation_table(predictions: Predictions, max_changes: int = 5) -> dict:
    """Error statistics of the experiment, grouped as in the report's Fig. 3 argument.

    Args:
      predictions: from :func:`recompute_lifetimes`.
      max_changes: the last group pools links with at least this many changes.

    Returns:
      A JSON-ready dict:
      ``by_changes``: one row per number n of changes before the break (the last
      row ">= max_changes"): ``links``, ``first`` (statistics of |error| of the
      prediction at establishment: count, median, p90, within_1s, unbroken =
      share predicted never to break) and ``after`` (median |error| of the
      prediction after change k, k = 0..n);
      ``by_remaining``: statistics of |error| of all predictions (first and
      recomputed) by the number of changes still to come before the break.
      Errors are seconds.
    """
    p = predictions
    cap = lambda x: np.minimum(x, max_changes)   # noqa: E731
    by_changes = []
    for n in range(max_changes + 1):
        mine = cap(p.changes) == n
        first = mine & (p.order == 0)
        after = [float(np.quantile(np.abs(p.error[mine & (p.order == k)]), 0.5,
                                   method="higher"))
                 if np.any(mine & (p.order == k)) else math.nan for k in range(n + 1)]
        by_changes.append(dict(changes=n if n < max_changes else f">={n}",
                               links=int(first.sum()), first=_stats(p.error[first]),
                               after=after))
    by_remaining = [dict(remaining=m if m < max_changes else f">={m}",
                         **_stats(p.error[cap(p.remaining) == m]))
                    for m in range(max_changes + 1)]
    return dict(by_changes=by_changes, by_remaining=by_remaining,
                links=int(np.sum(p.order == 0)), predictions=int(p.order.size))


def _fmt(x, width=8, pct=False):
    if isinstance(x, float) and math.isnan(x):
        return f"{'-':>{width}}"
    if isinstance(x, float) and math.isinf(x):
        return f"{'inf':>{width}}"
    if pct:
        return f"{100 * x:>{width - 1}.1f}%"
    if isinstance(x, float):
        return f"{x:>{width}.3g}" if x else f"{'0':>{width}}"
    return f"{x:>{width}}"


def format_recomputation_table(table: dict) -> str:
    """The two tables of :func:`recomputation_table` as plain text."""
    rows = table["by_changes"]
    k_max = len(rows) - 1
    after = "".join(f"{'k=' + str(k):>8}" for k in range(k_max + 1))
    lines = ["LLT error |predicted - true termination| (s), by trajectory changes of either "
             "UAV before the break",
             f"{'':17}{'first prediction (at establishment)':<40}median after change k",
             f"{'changes':>8}{'links':>9}{'median':>9}{'p90':>9}{'<=1 s':>9}{'no break':>9}"
             f"    {after}"]
    for r in rows:
        f = r["first"]
        lines.append(f"{r['changes']:>8}{r['links']:>9} {_fmt(f['median'])} {_fmt(f['p90'])} "
                     f"{_fmt(f['within_1s'], pct=True)} {_fmt(f['unbroken'], pct=True)}    "
                     + "".join(_fmt(x) for x in r["after"]))
    lines += ["", "every prediction (first or recomputed), by changes still to come before "
              "the break",
              f"{'remaining':>9}{'count':>10}{'median':>9}{'p90':>9}{'<=1 s':>9}{'no break':>9}"]
    for r in table["by_remaining"]:
        lines.append(f"{r['remaining']:>9}{r['count']:>10} {_fmt(r['median'])} "
                     f"{_fmt(r['p90'])} {_fmt(r['within_1s'], pct=True)} "
                     f"{_fmt(r['unbroken'], pct=True)}")
    lines.append("(no break: predicted not to break within the prediction horizon)")
    return "\n".join(lines)
