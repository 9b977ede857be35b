"""The solve entry points behind the lifetime front ends: a static pair list through the
lane queue (:func:`pairs_solve`, also run per device by :mod:`llt_jax.sharding`), and
every linked pair of a swarm from its cell grid (:func:`links_solve`, :func:`owned_links`
for the pairs a process of a spatial split owns, :mod:`llt_jax.distributed`;
:func:`pairs_in_range` for the linked pairs alone).

Semantics, guarantee and status are those of :mod:`llt_jax.lifetimes`, whose public
front ends call these.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import bucket
from ..limits import require_concrete
from ..motion import kinematics
from ..numerics import in_range
from ..status import Status, check_status, status_counts
from ..swarm import Swarm, check_swarm
from .adjoint import queue_lifetimes
from .candidates import expand, grid, grid_budget
from .options import DEFAULT_LANES, DEFAULT_MAX_STEPS, DEFAULT_TOL, check_options, range_arg
from .prefix import compact
from .table import ellipse_terms_of, neutral, solver_table, uav_ok

__all__ = ["pairs_solve", "pairs_kernel", "count_pairs", "queue_size", "links_solve",
           "owned_links", "pairs_in_range"]


def queue_size(count_fn, fallback: int, capacity):
    """Static buffer length: ``capacity`` when given, else the bucketed count when it can
    be read (also under grad and jvp, whose primals are concrete), else ``fallback``."""
    if capacity is not None:
        return capacity
    try:
        return min(fallback, bucket(max(1, int(count_fn()))))
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerIntegerConversionError,
            TypeError):
        return fallback


# --------------------------------------------------------------------------- pair lists

def _options_ok(horizon, tol):
    return jnp.isfinite(horizon) & (horizon > 0) & jnp.isfinite(tol) & (tol > 0)


def _linked(position, ranges, pi, pj):
    d = position[pi] - position[pj]
    return (pi != pj) & in_range(jnp.sum(d * d, -1), jnp.minimum(ranges[pi], ranges[pj]))


def pairs_solve(swarm, ranges, pi, pj, horizon, tol, size, lanes, max_steps, terms=None,
                rows=None):
    """Lifetimes, status and evaluation counts of the pairs (pi, pj) with a queue of
    ``size`` linked pairs (traceable; the body of :func:`llt_jax.lifetime_pairs`, also run
    per device by :mod:`llt_jax.sharding`). ``terms``, ``rows``: the ellipses' Fourier
    terms (static) and rows (:func:`~llt_jax.engine.table.ellipse_terms_of`)."""
    horizon = jnp.broadcast_to(horizon, pi.shape)
    ok = uav_ok(swarm, ranges)
    swarm, ranges = neutral(swarm, ranges, ok)
    ok = ok[pi] & ok[pj] & _options_ok(horizon, tol)
    linked = _linked(swarm.position, ranges, pi, pj) & ok
    order, count, ranks = compact(linked, size)
    llt, status, evals = queue_lifetimes(solver_table(swarm, ranges, terms, rows), pi[order],
                                         pj[order], count, horizon[order], tol, lanes,
                                         max_steps)
    slot = jnp.where(jnp.arange(size, dtype=jnp.int32) < count, order, pi.shape[0])
    out = jnp.zeros(pi.shape, llt.dtype).at[slot].set(llt, mode="drop")
    st = jnp.zeros(pi.shape, jnp.int8).at[slot].set(status, mode="drop")
    overflow = linked & (ranks >= size)
    out = jnp.where(pi == pj, jnp.inf, out)
    out = jnp.where(overflow | ~ok, jnp.nan, out)
    st = jnp.where(overflow, jnp.int8(Status.OVERFLOW), st)
    st = jnp.where(~ok, jnp.int8(Status.BAD_INPUT), st)
    return out, st, jnp.zeros(pi.shape, jnp.int32).at[slot].set(evals, mode="drop")


#: :func:`pairs_solve` jitted, the sizes and the ellipse terms static.
pairs_kernel = jax.jit(pairs_solve, static_argnames=("size", "lanes", "max_steps", "terms"))


@jax.jit
def count_pairs(position, ranges, pi, pj):
    """Number of the pairs (pi, pj) linked at t0 (i != j, within min(r_i, r_j))."""
    return jnp.sum(_linked(position, ranges, pi, pj))


# --------------------------------------------------------------------------- cell grid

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
    ok_uav = uav_ok(swarm, ranges) & valid
    swarm, ranges = neutral(swarm, ranges, ok_uav)
    kin = kinematics(swarm)
    ok = ok_uav & _options_ok(horizon, tol)
    g = grid(kin.position, _sweep_width(ranges, ok), ok, grid_budget(n_pad))
    own = None if own is None else jnp.pad(own, (0, n_pad - n))[g.order]
    return g, solver_table(swarm, ranges, terms, rows)[:, g.order], ok_uav, valid, horizon, \
        tol, own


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


@functools.partial(jax.jit, static_argnames=("size", "lanes", "max_steps", "dense", "extras"))
def _links_kernel(g, table, ok_uav, valid, horizon, tol, own, size, lanes, max_steps, dense,
                  extras=(True, True)):
    """Every linked pair's lifetime: the dense (n, n) matrix, status and evaluations when
    ``dense`` is an int n (status / evaluations None unless ``extras`` = (status,
    evaluations) asks for them: each is a pass over n^2 entries), else (None) the pair
    buffers (i, j, count, lifetime, status, evaluations) in original indices. Also the
    status counts (including candidates that did not fit ``size``)."""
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
    # the background in one elementwise pass (rows and columns of bad UAVs NaN /
    # BAD_INPUT, else the diagonal +inf, the rest 0 = not linked, or unknown = NaN when
    # candidates overflowed),
    # then both triangles of the solved pairs in one scatter per array: a solved pair
    # never involves a bad UAV (the grid leaves them out) nor the diagonal
    rows = jnp.concatenate([jnp.where(solved, qi, n), jnp.where(solved, qj, n)])
    cols = jnp.concatenate([qj, qi])
    diag = jnp.eye(n, dtype=bool)
    bad = bad_uav[:n, None] | bad_uav[None, :n] | ~_options_ok(horizon, tol)

    def background(value, on_diag, on_bad):
        return jnp.where(bad, on_bad, jnp.where(diag, on_diag, value))

    fill = jnp.where(overflow, jnp.nan, 0.0).astype(llt.dtype)
    m = background(fill, jnp.inf, jnp.nan).at[rows, cols].set(jnp.tile(llt, 2), mode="drop")
    s = e = None
    if extras[0]:
        st = jnp.where(overflow, jnp.int8(Status.OVERFLOW), jnp.int8(Status.OK))
        s = background(st, jnp.int8(Status.OK), jnp.int8(Status.BAD_INPUT)).at[rows, cols].set(
            jnp.tile(status, 2), mode="drop")
    if extras[1]:
        e = jnp.zeros((n, n), jnp.int32).at[rows, cols].set(jnp.tile(evals, 2), mode="drop")
    return (m, s, e), counts


def links_solve(swarm, comm_range, horizon, tol, capacity, lanes, max_steps, dense, own=None,
                terms=None, extras=(True, True)):
    """Shared front of the dense and the COO forms: validation, bucketing, the solve.
    ``extras``: the dense form's (status, evaluations) matrices wanted. Returns (the
    :func:`_links_kernel` output, the status counts, the candidate buffer size)."""
    swarm = check_swarm(swarm)
    terms, rows = ellipse_terms_of(swarm, terms, tol)
    n = swarm.position.shape[0]
    r = range_arg(comm_range, n, swarm.position.dtype)
    n_pad = bucket(n)
    g, table, ok_uav, valid, horizon, tol, own = _grid_kernel(swarm, r, horizon, tol, n_pad,
                                                              own, terms, rows)
    size = queue_size(lambda: g.count, max(1, n_pad * (n_pad - 1) // 2), capacity)
    out, counts = _links_kernel(g, table, ok_uav, valid, horizon, tol, own, size, lanes,
                                max_steps, n if dense else None, extras)
    return out, counts, size


def owned_links(swarm: Swarm, comm_range, horizon, own, *, tol=DEFAULT_TOL,
                lanes: int = DEFAULT_LANES, max_steps: int = DEFAULT_MAX_STEPS,
                on_failure: str = "raise", return_status: bool = False,
                return_evaluations: bool = False, what: str = "owned_links",
                ellipse_terms: int | None = None):
    """:func:`llt_jax.lifetime_links` restricted to the linked pairs with at least one UAV in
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
    (qi, qj, count, llt, status, evals), counts, size = links_solve(
        swarm, comm_range, horizon, tol, None, lanes, max_steps, False, own, ellipse_terms)
    check_status(counts, on_failure, what, max_steps=max_steps, capacity=size)
    k = int(count)
    pairs = jnp.stack([jnp.minimum(qi[:k], qj[:k]), jnp.maximum(qi[:k], qj[:k])], -1)
    return (pairs, llt[:k]) + ((status[:k],) if return_status else ()) + \
        ((evals[:k],) if return_evaluations else ())


def pairs_in_range(swarm: Swarm, comm_range) -> np.ndarray:
    """(K, 2) int64 NumPy pairs i < j within range at t0 of a checked, concrete swarm of
    N >= 1 UAVs, found by the cell grid (no N^2 pass); the body of
    :func:`llt_jax.linked_pairs`."""
    n = swarm.position.shape[0]
    r = range_arg(comm_range, n, swarm.position.dtype)
    g, table = _grid_kernel(swarm._replace(ellipse=None), r, 1.0, 1.0, bucket(n))[:2]
    a, b, ok = (np.asarray(x) for x in _linked_kernel(g, table, bucket(max(1, int(g.count)))))
    order = np.asarray(g.order)
    i, j = order[a[ok]], order[b[ok]]
    return np.stack([np.minimum(i, j), np.maximum(i, j)], -1).astype(np.int64)
