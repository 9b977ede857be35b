"""Link lifetimes: the certified first range crossing of every linked pair.

LLT_ij = inf{t >= 0 : |p_i(t) - p_j(t)| >= r_ij}, r_ij = min(r_i, r_j): 0 when the pair
is not linked now, +inf when it does not break within the horizon (and on the
diagonal). The engine behind these front ends is :mod:`llt_jax.engine`: candidate
pairs from a cell grid, certified steps and a safeguarded refine per pair, a lane
queue that batches them, and an implicit-function JVP.

**Guarantee.** A returned finite t* is a range crossing (Newton converged to 1e-10
relative in time, or |d(t*) - r| within a few ulps of r, or t* inside a bracket a few
ulps wide) and d(t) < r + tol for every t in [0, t*]: no excursion beyond the range
deeper than ``tol`` (1 cm by default) is skipped, however short. +inf means d < r + tol
on [0, horizon] and d(horizon) < r. In float32 the bound also carries the rounding of
the positions themselves, about |v| t 2^-24 m (e.g. 0.1 mm at 30 m/s after 60 s),
which in time is that distance over the separation rate d'(t*).

**Status.** Every pair ends OK (crossing, +inf or 0) or failed (step limit, buffer too
small, bad input under ``jit``); a failed pair's lifetime is NaN, never a plausible
number, and has zero gradient. Eager calls raise :class:`~llt_jax.status.SolveError`
(``on_failure="warn"`` warns instead, ``"ignore"`` does neither); under ``jax.jit``
pass ``return_status=True`` to get the per-pair :class:`~llt_jax.status.Status`.

**Checked inputs.** Shapes always (static); values (finite, speeds >= 0, ranges,
horizon and tol finite > 0) whenever they are concrete, with a ValueError naming the
field and UAV. Under ``jit`` the same conditions are checked in the graph and a pair
that fails them comes back NaN with Status.BAD_INPUT.

Outputs are JAX arrays in the swarm's float dtype (float64 when x64 is on), except
:func:`linked_pairs` (NumPy, host-sized).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .batching import bucket, padded
from .engine.adjoint import queue_lifetimes
from .engine.candidates import expand, grid, grid_budget
from .engine.pair import uav_table
from .engine.prefix import compact
from .engine.queue import DEFAULT_LANES, DEFAULT_MAX_STEPS
from .ellipse import check_terms, orbit_rows, swarm_terms
from .limits import check_magnitude, require_concrete
from .motion import kinematics
from .numerics import in_range
from .status import ON_FAILURE, Status, check_status, concrete, status_counts
from .swarm import EllipseAxes, Swarm, check_swarm

__all__ = ["lifetime_matrix", "lifetime_links", "lifetime_pairs", "pair_lifetime",
           "linked_pairs", "owned_links", "uav_ranges", "check_pairs", "check_options",
           "pairs_solve", "ellipse_terms_of",
           "DEFAULT_TOL", "DEFAULT_HORIZON", "DEFAULT_LANES", "DEFAULT_MAX_STEPS"]

DEFAULT_TOL = 0.01        # m: deepest excursion beyond the range that may be skipped
DEFAULT_HORIZON = 3600.0  # s


# --------------------------------------------------------------------------- checks

def uav_ranges(comm_range, n, dtype):
    """One range per UAV, m, from a scalar or an (N,) array; ValueError if not finite > 0
    or above :func:`~llt_jax.limits.max_magnitude` of ``dtype`` (checked when concrete)."""
    r = _range_arg(comm_range, n, dtype)
    return jnp.full((n,), r) if r.ndim == 0 else r


def _range_arg(comm_range, n, dtype):
    """:func:`uav_ranges`' checks, the scalar left a scalar (broadcast inside the jitted
    kernels, so that an eager call runs no extra compiled program)."""
    r = jnp.asarray(comm_range, dtype)
    if r.shape not in ((), (n,)):
        raise ValueError(f"comm_range: expected a scalar or one range per UAV ({n},), "
                         f"got shape {r.shape}")
    c = concrete(r)
    if c is not None:
        check_magnitude("comm_range", c, dtype)
        c = np.broadcast_to(c, (n,))
        bad = np.flatnonzero(~(np.isfinite(c) & (c > 0)))
        if bad.size:
            raise ValueError(f"comm_range: UAV {bad[0]}: expected a finite range > 0 m, "
                             f"got {float(c[bad[0]])}")
    return r


def _positive_int(name, value, allow_none=False):
    if value is None and allow_none:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < 1:
        raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
    return int(value)


def check_options(horizon, tol, *, lanes=DEFAULT_LANES, max_steps=DEFAULT_MAX_STEPS,
                  capacity=None, on_failure="raise", horizon_shape=None):
    """Check the options every lifetime front end shares; ValueError names the argument.

    ``horizon`` must be a scalar, or have ``horizon_shape`` when one is given; values are
    checked (finite > 0, at most :func:`~llt_jax.limits.max_magnitude`) when concrete.
    """
    for name, v in (("horizon", horizon), ("tol", tol)):
        shape = np.shape(v)
        allowed = [()] + ([tuple(horizon_shape)] if name == "horizon" and horizon_shape
                          is not None else [])
        if shape not in allowed:
            want = "a scalar" + (f" or shape {tuple(horizon_shape)} (one per pair)"
                                 if len(allowed) > 1 else "")
            extra = (" (per-pair horizons: lifetime_pairs)" if name == "horizon"
                     and len(allowed) == 1 else "")
            raise ValueError(f"{name}: expected {want}, got shape {shape}{extra}")
        c = concrete(v)
        if c is not None:
            a = np.asarray(c, dtype=float).reshape(-1)
            bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)))
            if bad.size:
                where = f" (entry {bad[0]})" if np.ndim(c) else ""
                raise ValueError(f"{name}: expected finite numbers > 0, got "
                                 f"{float(a[bad[0]])}{where}")
            check_magnitude(name, c, jnp.result_type(float), unit="s" if name == "horizon"
                            else "m", row="entry")
    _positive_int("lanes", lanes)
    _positive_int("max_steps", max_steps)
    _positive_int("capacity", capacity, allow_none=True)
    if on_failure not in ON_FAILURE:
        raise ValueError(f"on_failure: expected one of {ON_FAILURE}, got {on_failure!r}")


def check_pairs(pairs, n: int):
    """``pairs`` as a (P, 2) integer array of UAV indices in [0, n); ValueError otherwise."""
    pairs = jnp.asarray(pairs)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or not jnp.issubdtype(pairs.dtype, jnp.integer):
        raise ValueError(f"pairs: expected a (P, 2) integer array, got shape {pairs.shape} "
                         f"dtype {pairs.dtype}")
    c = concrete(pairs)
    if c is not None and c.size and (int(c.min()) < 0 or int(c.max()) >= n):
        raise ValueError(f"pairs: indices must lie in [0, {n}), got [{int(c.min())}, "
                         f"{int(c.max())}]")
    return pairs


def _queue_size(count_fn, fallback: int, capacity):
    """Static buffer length: ``capacity`` when given, else the bucketed count when it can
    be read (also under grad and jvp, whose primals are concrete), else ``fallback``."""
    if capacity is not None:
        return capacity
    try:
        return min(fallback, bucket(max(1, int(count_fn()))))
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerIntegerConversionError,
            TypeError):
        return fallback


# --------------------------------------------------------------------------- kernels

def _uav_ok(swarm: Swarm, ranges):
    """(N,) in-graph input check: finite fields, speed >= 0, finite range > 0, and on an
    ellipse 0 < b <= a and a non-zero curvature (its sign is the direction)."""
    finite = jnp.all(jnp.isfinite(swarm.position), -1)
    for f in swarm[1:5]:
        finite = finite & jnp.isfinite(f)
    ok = finite & (swarm.speed >= 0) & jnp.isfinite(ranges) & (ranges > 0)
    if swarm.ellipse is None:
        return ok
    a, b, psi = swarm.ellipse
    on = a > 0
    axes = (jnp.isfinite(a) & jnp.isfinite(b) & jnp.isfinite(psi) & (a >= 0)
            & (~on | ((b > 0) & (b <= a) & (swarm.curvature != 0))))
    return ok & axes


def _neutral(swarm: Swarm, ranges, ok):
    """The swarm and ranges with the rows that fail :func:`_uav_ok` replaced by a still,
    straight UAV at the origin with range 1 m (finite, no ellipse): the first ``where`` of
    the double-``where`` guard. Their pairs are masked out anyway (NaN, BAD_INPUT), but
    the solver's table is built from every row, and a NaN or a negative semi-minor axis
    there has NaN partial derivatives that would turn the zero cotangents of those pairs
    into NaN gradients under ``jit``; behind the ``where`` they get exactly 0."""
    def clean(a):
        return jnp.where(ok.reshape((-1,) + (1,) * (a.ndim - 1)), a, jnp.zeros((), a.dtype))
    return jax.tree_util.tree_map(clean, swarm), jnp.where(ok, ranges, 1.0)


def _table(swarm: Swarm, ranges, terms, rows=None):
    """The solver's (F, N) UAV table, with the ellipse rows when the swarm has ellipses
    (their series computed for ``rows`` alone when given)."""
    orbits = None if swarm.ellipse is None else orbit_rows(swarm, terms, rows)
    return uav_table(kinematics(swarm), ranges, orbits)


def ellipse_terms_of(swarm: Swarm, terms, tol=None):
    """(K, rows) for the swarm's ellipses, (None, None) without: K static, ``terms`` when
    given (an int >= 1, checked against the proven series error when the axes are
    concrete), else chosen from the axes (:func:`llt_jax.ellipse.swarm_terms`) for the
    solver tolerance ``tol``; ``rows`` the indices of the UAVs on ellipses padded to a
    bucket size when the axes are concrete (so only their series are computed), else
    None."""
    if swarm.ellipse is None:
        return None, None
    if terms is None:
        terms = swarm_terms(swarm, tol)
    else:
        terms = _positive_int("ellipse_terms", terms)
        check_terms(swarm, terms, tol)
    a = concrete(swarm.ellipse.semi_major)
    if a is None:
        return terms, None
    rows = np.flatnonzero(np.asarray(a) > 0)
    n = np.shape(a)[0]
    if rows.size == 0:
        return terms, np.zeros(1, np.int32)
    if bucket(rows.size) >= n:   # no saving: every row's series
        return terms, None
    return terms, padded(rows.astype(np.int32), bucket(rows.size), rows[0])


def _options_ok(horizon, tol):
    return jnp.isfinite(horizon) & (horizon > 0) & jnp.isfinite(tol) & (tol > 0)


def _linked(position, ranges, pi, pj):
    d = position[pi] - position[pj]
    return (pi != pj) & in_range(jnp.sum(d * d, -1), jnp.minimum(ranges[pi], ranges[pj]))


def pairs_solve(swarm, ranges, pi, pj, horizon, tol, size, lanes, max_steps, terms=None,
                rows=None):
    """Lifetimes, status and evaluation counts of the pairs (pi, pj) with a queue of
    ``size`` linked pairs (traceable; the body of :func:`lifetime_pairs`, also run per
    device by :mod:`llt_jax.sharding`). ``terms``, ``rows``: the ellipses' Fourier terms
    (static) and rows (:func:`ellipse_terms_of`)."""
    horizon = jnp.broadcast_to(horizon, pi.shape)
    ok = _uav_ok(swarm, ranges)
    swarm, ranges = _neutral(swarm, ranges, ok)
    ok = ok[pi] & ok[pj] & _options_ok(horizon, tol)
    linked = _linked(swarm.position, ranges, pi, pj) & ok
    order, count, ranks = compact(linked, size)
    llt, status, evals = queue_lifetimes(_table(swarm, ranges, terms, rows), pi[order], pj[order],
                                         count, horizon[order], tol, lanes, max_steps)
    slot = jnp.where(jnp.arange(size, dtype=jnp.int32) < count, order, pi.shape[0])
    out = jnp.zeros(pi.shape, llt.dtype).at[slot].set(llt, mode="drop")
    st = jnp.zeros(pi.shape, jnp.int8).at[slot].set(status, mode="drop")
    overflow = linked & (ranks >= size)
    out = jnp.where(pi == pj, jnp.inf, out)
    out = jnp.where(overflow | ~ok, jnp.nan, out)
    st = jnp.where(overflow, jnp.int8(Status.OVERFLOW), st)
    st = jnp.where(~ok, jnp.int8(Status.BAD_INPUT), st)
    return out, st, jnp.zeros(pi.shape, jnp.int32).at[slot].set(evals, mode="drop")


_pairs_kernel = jax.jit(pairs_solve, static_argnames=("size", "lanes", "max_steps", "terms"))


@jax.jit
def _count_pairs(position, ranges, pi, pj):
    return jnp.sum(_linked(position, ranges, pi, pj))


def _sweep_width(ranges, valid):
    # slack for float32 rounding of large coordinates in the cell tests (8 cm at 800 m)
    return jnp.max(jnp.where(valid, ranges, 0.0)) * (1.0 + 1e-4)


def _padded(swarm, ranges, n_pad):
    """Swarm and (N,) ranges padded to n_pad rows (copies of row 0, finite) and the valid
    mask (traceable)."""
    n = swarm.position.shape[0]
    pad = n_pad - n
    padded = jax.tree_util.tree_map(
        lambda f: jnp.concatenate([f, jnp.broadcast_to(f[:1], (pad,) + f.shape[1:])])
        if n else jnp.zeros((pad,) + f.shape[1:], f.dtype), swarm)
    return padded, jnp.pad(ranges, (0, pad), constant_values=1.0), jnp.arange(n_pad) < n


@functools.partial(jax.jit, static_argnames=("n_pad", "terms"))
def _grid_kernel(swarm, comm_range, horizon, tol, n_pad, own=None, terms=None, rows=None):
    """The swarm padded to ``n_pad`` rows, the cell grid of its valid UAVs and their
    table in sorted order (the first of two calls: its candidate count sizes the second's
    buffers). Returns (grid, table, ok_uav, valid, horizon, tol, own in sorted order or
    None)."""
    dtype = swarm.position.dtype
    n = swarm.position.shape[0]
    swarm, ranges, valid = _padded(swarm, jnp.broadcast_to(comm_range, (n,)), n_pad)
    horizon, tol = jnp.asarray(horizon, dtype), jnp.asarray(tol, dtype)
    ok_uav = _uav_ok(swarm, ranges) & valid
    swarm, ranges = _neutral(swarm, ranges, ok_uav)
    kin = kinematics(swarm)
    ok = ok_uav & _options_ok(horizon, tol)
    g = grid(kin.position, _sweep_width(ranges, ok), ok, grid_budget(n_pad))
    own = None if own is None else jnp.pad(own, (0, n_pad - n))[g.order]
    return g, _table(swarm, ranges, terms, rows)[:, g.order], ok_uav, valid, horizon, tol, own


def _candidate_links(g, table, size, own=None):
    """Candidates (sorted positions a, b), the mask of the linked ones (with at least one
    UAV in ``own`` when given), and the count."""
    a, b, n_cand = expand(g, size)
    # one gather per row, fused into the test (a gathered (4, size) block would be stored)
    x, y, z, r = (table[k] for k in range(4))
    dx, dy, dz = x[a] - x[b], y[a] - y[b], z[a] - z[b]
    linked = in_range(dx * dx + dy * dy + dz * dz, jnp.minimum(r[a], r[b]))
    if own is not None:
        linked = linked & (own[a] | own[b])
    return a, b, linked & (jnp.arange(size, dtype=jnp.int32) < n_cand), n_cand


@functools.partial(jax.jit, static_argnames=("size",))
def _linked_kernel(g, table, size):
    return _candidate_links(g, table, size)[:3]


@functools.partial(jax.jit, static_argnames=("size", "lanes", "max_steps", "dense"))
def _links_kernel(g, table, ok_uav, valid, horizon, tol, own, size, lanes, max_steps, dense):
    """Every linked pair's lifetime: the dense (n, n) matrix and status when ``dense`` is
    an int n, else (None) the pair buffers (i, j, count, lifetime, status, evaluations)
    in original indices. Also the status counts (including candidates that did not fit
    ``size``)."""
    a, b, linked, n_cand = _candidate_links(g, table, size, own)
    order, count, _ = compact(linked, size)
    qa, qb = a[order], b[order]
    # solve each pair as (lower, higher) original index, however the UAVs are sorted, so
    # that any split of the swarm (llt_jax.distributed) does the same arithmetic
    swap = g.order[qa] > g.order[qb]
    qa, qb = jnp.where(swap, qb, qa), jnp.where(swap, qa, qb)
    llt, status, evals = queue_lifetimes(table, qa, qb, count, horizon, tol, lanes, max_steps)
    qi, qj = g.order[qa], g.order[qb]
    solved = jnp.arange(size, dtype=jnp.int32) < count
    counts = status_counts(jnp.where(solved, status, Status.OK))
    overflow = n_cand > size
    counts = counts.at[Status.OVERFLOW].add(jnp.where(overflow, n_cand - size, 0))
    bad_uav = valid & ~ok_uav
    counts = counts.at[Status.BAD_INPUT].add(jnp.sum(bad_uav))
    if dense is None:
        return (qi, qj, count, llt, status, evals), counts
    n = dense
    # both triangles in one scatter per array; unsolved pairs are 0 (not linked), or
    # unknown (NaN) when candidates overflowed
    rows = jnp.concatenate([jnp.where(solved, qi, n), jnp.where(solved, qj, n)])
    cols = jnp.concatenate([qj, qi])
    fill = jnp.where(overflow, jnp.nan, 0.0).astype(llt.dtype)
    m = jnp.full((n, n), fill).at[rows, cols].set(jnp.tile(llt, 2), mode="drop")
    s = jnp.where(overflow, jnp.int8(Status.OVERFLOW), jnp.int8(Status.OK))
    s = jnp.full((n, n), s).at[rows, cols].set(jnp.tile(status, 2), mode="drop")
    e = jnp.zeros((n, n), jnp.int32).at[rows, cols].set(jnp.tile(evals, 2), mode="drop")
    diag = jnp.eye(n, dtype=bool)
    m, s = jnp.where(diag, jnp.inf, m), jnp.where(diag, jnp.int8(Status.OK), s)
    bad = bad_uav[:n, None] | bad_uav[None, :n] | ~_options_ok(horizon, tol)
    m = jnp.where(bad, jnp.nan, m)
    s = jnp.where(bad, jnp.int8(Status.BAD_INPUT), s)
    return (m, s, e), counts


def _links(swarm, comm_range, horizon, tol, capacity, lanes, max_steps, dense, own=None,
           terms=None):
    """Shared front of the dense and the COO forms: validation, bucketing, the solve."""
    swarm = check_swarm(swarm)
    terms, rows = ellipse_terms_of(swarm, terms, tol)
    n = swarm.position.shape[0]
    r = _range_arg(comm_range, n, swarm.position.dtype)
    n_pad = bucket(n)
    g, table, ok_uav, valid, horizon, tol, own = _grid_kernel(swarm, r, horizon, tol, n_pad,
                                                              own, terms, rows)
    size = _queue_size(lambda: g.count, max(1, n_pad * (n_pad - 1) // 2), capacity)
    out, counts = _links_kernel(g, table, ok_uav, valid, horizon, tol, own, size, lanes,
                                max_steps, n if dense else None)
    return out, counts, size


def _results(values, status, evals, return_status, return_evaluations):
    out = (values,) + ((status,) if return_status else ()) + \
        ((evals,) if return_evaluations else ())
    return out if len(out) > 1 else values


# --------------------------------------------------------------------------- public API

def lifetime_matrix(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *, tol=DEFAULT_TOL,
                    capacity: int | None = None, lanes: int = DEFAULT_LANES,
                    max_steps: int = DEFAULT_MAX_STEPS, on_failure: str = "raise",
                    return_status: bool = False, return_evaluations: bool = False,
                    ellipse_terms: int | None = None):
    """Link lifetime of every pair of UAVs, in one jitted call.

    Args:
      swarm: the swarm at time t0 (positions m, heading rad, speeds m/s,
        curvature 1/m, climb rate m/s; UAVs on ellipses when it carries
        :class:`~llt_jax.swarm.EllipseAxes`).
      comm_range: transmission range, m: a scalar or one per UAV
        (r_ij = min(r_i, r_j)).
      horizon: s, a scalar; lifetimes beyond it are +inf.
      tol: m; no excursion beyond the range deeper than ``tol`` is skipped.
      capacity: static bound on the candidate pairs of the cell grid (a superset
        of the linked pairs, about 2x). By default they are counted first (one cheap
        call) and bucketed; under ``jax.jit`` or ``vmap`` they cannot be counted and
        the bound is N(N-1)/2 (correct, slower). Pairs that do not fit are NaN with
        Status.OVERFLOW.
      lanes: size of the solver's lane pool (tuning, not semantics: results do not
        depend on it).
      max_steps: distance evaluations per pair (slow pass) before the pair is
        declared failed (Status.MAX_STEPS, NaN).
      on_failure: "raise" (default), "warn" or "ignore" when a pair fails (eager
        calls; under ``jit`` use ``return_status``).
      return_status: also return the (N, N) int8 :class:`~llt_jax.status.Status`.
      return_evaluations: also return the (N, N) int32 count of distance evaluations
        per pair (not differentiable).
      ellipse_terms: Fourier terms K of the ellipses' inverse arc length (static).
        Default: the fewest whose proven position error is <= min(1e-8 m, tol / 8)
        (:func:`llt_jax.swarm_terms`), read off the axes; a K given is checked against
        that bound (ValueError); under ``jit`` the axes are traced, K must be given and
        its accuracy is the caller's.

    Returns:
      (N, N) array, s: LLT_ij = inf{t >= 0 : |p_i(t) - p_j(t)| >= r_ij}; 0 where the
      pair is not linked now, +inf where it does not break within the horizon and on
      the diagonal, NaN where the solve failed. Symmetric. Differentiable (custom
      JVP, :mod:`llt_jax.engine.adjoint`). With the flags: (matrix, status,
      evaluations) in that order, each only if asked.

    Raises:
      ValueError: bad input, naming the argument, field and UAV.
      SolveError: some pairs failed (eager, ``on_failure="raise"``).
    """
    check_options(horizon, tol, lanes=lanes, max_steps=max_steps, capacity=capacity,
                  on_failure=on_failure)
    (m, s, e), counts, size = _links(swarm, comm_range, horizon, tol, capacity, lanes,
                                     max_steps, True, terms=ellipse_terms)
    check_status(counts, on_failure, "lifetime_matrix", max_steps=max_steps, capacity=size)
    return _results(m, s, e, return_status, return_evaluations)


def lifetime_links(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *, tol=DEFAULT_TOL,
                   lanes: int = DEFAULT_LANES, max_steps: int = DEFAULT_MAX_STEPS,
                   on_failure: str = "raise", return_status: bool = False,
                   return_evaluations: bool = False, ellipse_terms: int | None = None):
    """Linked pairs and their lifetimes as a pair list (COO): no N x N array anywhere.

    For swarms too big for a dense matrix. Candidates come from a cell grid
    (:mod:`llt_jax.engine.candidates`), O(N log N + pairs). Not jittable (the output
    length is the number of links); under ``jit`` use :func:`lifetime_pairs`.
    Arguments as in :func:`lifetime_matrix`.

    Returns:
      (pairs (K, 2) int, i < j in each row, rows in no particular order; lifetimes
      (K,) s) for the K pairs linked at t0, then status / evaluations (K,) if asked.
    """
    return owned_links(swarm, comm_range, horizon, None, tol=tol, lanes=lanes,
                       max_steps=max_steps, on_failure=on_failure, return_status=return_status,
                       return_evaluations=return_evaluations, what="lifetime_links",
                       ellipse_terms=ellipse_terms)


def owned_links(swarm: Swarm, comm_range, horizon, own, *, tol=DEFAULT_TOL,
                lanes: int = DEFAULT_LANES, max_steps: int = DEFAULT_MAX_STEPS,
                on_failure: str = "raise", return_status: bool = False,
                return_evaluations: bool = False, what: str = "owned_links",
                ellipse_terms: int | None = None):
    """:func:`lifetime_links` restricted to the linked pairs with at least one UAV in
    ``own`` ((N,) bool, or None for all): the pairs a process of a spatial split solves
    (:mod:`llt_jax.distributed`); pairs of two other UAVs are never solved."""
    require_concrete(what, "its output size depends on the data", "lifetime_pairs with a "
                     "static pair list (or lifetime_matrix)", swarm, comm_range, horizon, tol,
                     own)
    check_options(horizon, tol, lanes=lanes, max_steps=max_steps, on_failure=on_failure)
    if own is not None:
        own = jnp.asarray(own)
        n = np.shape(swarm.position)[0]
        if own.shape != (n,) or own.dtype != jnp.bool_:
            raise ValueError(f"own: expected ({n},) bool, got shape {own.shape} dtype "
                             f"{own.dtype}")
    (qi, qj, count, llt, status, evals), counts, size = _links(
        swarm, comm_range, horizon, tol, None, lanes, max_steps, False, own, ellipse_terms)
    check_status(counts, on_failure, what, max_steps=max_steps, capacity=size)
    k = int(count)
    pairs = jnp.stack([jnp.minimum(qi[:k], qj[:k]), jnp.maximum(qi[:k], qj[:k])], -1)
    return (pairs, llt[:k]) + ((status[:k],) if return_status else ()) + \
        ((evals[:k],) if return_evaluations else ())


def linked_pairs(swarm: Swarm, comm_range) -> np.ndarray:
    """(K, 2) int64 NumPy pairs i < j within range at t0, found by the cell grid (no
    N^2 pass). Host function (the output length is data dependent); not jittable."""
    require_concrete("linked_pairs", "its output size depends on the data",
                     "lifetime_pairs with a static pair list (0 where not linked)", swarm,
                     comm_range)
    swarm = check_swarm(swarm)
    n = swarm.position.shape[0]
    if n == 0:
        return np.zeros((0, 2), np.int64)
    r = _range_arg(comm_range, n, swarm.position.dtype)
    g, table = _grid_kernel(swarm._replace(ellipse=None), r, 1.0, 1.0, bucket(n))[:2]
    a, b, ok = (np.asarray(x) for x in _linked_kernel(g, table, bucket(max(1, int(g.count)))))
    order = np.asarray(g.order)
    i, j = order[a[ok]], order[b[ok]]
    return np.stack([np.minimum(i, j), np.maximum(i, j)], -1).astype(np.int64)


def lifetime_pairs(swarm: Swarm, pairs, comm_range, horizon=DEFAULT_HORIZON, *,
                   tol=DEFAULT_TOL, capacity: int | None = None, lanes: int = DEFAULT_LANES,
                   max_steps: int = DEFAULT_MAX_STEPS, on_failure: str = "raise",
                   return_status: bool = False, return_evaluations: bool = False,
                   ellipse_terms: int | None = None):
    """Link lifetimes of a list of pairs (COO), for swarms too big for a dense matrix.

    Args:
      swarm, comm_range, tol, lanes, max_steps, on_failure, ellipse_terms: as in
        :func:`lifetime_matrix`.
      pairs: (P, 2) integer UAV indices; a pair (i, i) gives +inf.
      horizon: s, a scalar or one per pair.
      capacity: static bound on the linked pairs among ``pairs`` (default: counted,
        else P); linked pairs beyond it are NaN with Status.OVERFLOW.
      return_status, return_evaluations: also return (P,) status / evaluation counts.

    Returns:
      (P,) lifetimes, s (then status and evaluations if asked). Jittable.
    """
    swarm = check_swarm(swarm)
    terms, rows = ellipse_terms_of(swarm, ellipse_terms, tol)
    n = swarm.position.shape[0]
    pairs = check_pairs(pairs, n)
    check_options(horizon, tol, lanes=lanes, max_steps=max_steps, capacity=capacity,
                  on_failure=on_failure, horizon_shape=(pairs.shape[0],))
    dtype = swarm.position.dtype
    ranges = uav_ranges(comm_range, n, dtype)
    p = pairs.shape[0]
    if p == 0:
        return _results(jnp.zeros((0,), dtype), jnp.zeros((0,), jnp.int8),
                        jnp.zeros((0,), jnp.int32), return_status, return_evaluations)
    pi, pj = pairs[:, 0], pairs[:, 1]
    size = _queue_size(lambda: _count_pairs(swarm.position, ranges, pi, pj), p, capacity)
    llt, status, evals = _pairs_kernel(swarm, ranges, pi, pj, jnp.asarray(horizon, dtype),
                                       jnp.asarray(tol, dtype), size, lanes, max_steps, terms,
                                       rows)
    check_status(status_counts(status), on_failure, "lifetime_pairs", max_steps=max_steps,
                 capacity=size)
    return _results(llt, status, evals, return_status, return_evaluations)


def pair_lifetime(a: Swarm, b: Swarm, comm_range, horizon=DEFAULT_HORIZON, *,
                  tol=DEFAULT_TOL, max_steps: int = DEFAULT_MAX_STEPS,
                  on_failure: str = "raise", return_status: bool = False,
                  ellipse_terms: int | None = None):
    """Lifetime of the link between two single UAVs (fields without the UAV axis).

    Works under ``jax.vmap``, ``jax.jit`` and both differentiation modes.

    Returns:
      Scalar LLT, s (0 if not linked, +inf if unbroken within the horizon, NaN if the
      solve failed), and the scalar status if asked.
    """
    if (a.ellipse is None) != (b.ellipse is None):   # one on an ellipse: 0 axes for the other
        zero = EllipseAxes(0.0, 0.0, 0.0)
        a, b = (u if u.ellipse is not None else u._replace(ellipse=zero) for u in (a, b))
    both = jax.tree_util.tree_map(lambda x, y: jnp.stack([jnp.asarray(x), jnp.asarray(y)]),
                                  a, b)
    out = lifetime_pairs(both, np.array([[0, 1]]), comm_range, horizon, tol=tol, capacity=1,
                         lanes=1, max_steps=max_steps, on_failure=on_failure,
                         return_status=return_status, ellipse_terms=ellipse_terms)
    return (out[0][0], out[1][0]) if return_status else out[0]
