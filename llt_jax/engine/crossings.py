"""Every range crossing of a pair on one epoch: closed form for two straight UAVs, the
engine's certified advance in every-crossing mode otherwise.

An *epoch* is a time span on which both UAVs of a pair fly one motion each (an arc, a
straight, an ellipse). The pair is in range where g(t) = |D(t)| - r < 0
(D = p_i - p_j). The in-range pieces of an epoch [0, T] (times relative to its start)
come from:

* **two straight UAVs**: |D0 + W t|^2 < r^2, a quadratic with roots in cancellation-free
  form (:func:`~llt_jax.engine.bounds.quadratic_interval`): at most one piece, exact to
  rounding;
* **an arc or an ellipse**: the one certified advance of :mod:`llt_jax.engine.step` in
  every-crossing mode (:func:`~llt_jax.engine.step.advance_every`), on the one UAV
  table of :mod:`llt_jax.engine.pair` (ellipse rows included): the march never skips
  an excursion across the range deeper than tol/2.

**Guarantee** (arcs, ellipses). Every reported crossing is a crossing to 1e-10 s
relative; between two reported crossings, no excursion across the range deeper than
tol/2 is missed. In float32 the positions' own rounding adds about |v| t 2^-24 m; on an
ellipse the series' position error (:func:`llt_jax.ellipse.position_tol`) adds to tol.

**Batching.** :func:`pool_crossings` is one ``while_loop`` over a pool of lanes: a lane
marches one epoch, writes each crossing it finds to an output buffer and goes on; at
the epoch's end it takes the next epoch of the queue (refill), so short and long epochs
do not wait for each other; epochs that one certified step from their start already
covers (in range or out of it throughout) never enter the queue. :func:`curved_pieces`
runs it on fixed-size padded chunks (one compile serves every call) and turns crossings
into in-range pieces. An epoch that
uses ``max_steps`` evaluations is reported as :data:`~llt_jax.status.Status.MAX_STEPS`,
never truncated silently.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import chunks, padded, run_positions
from ..status import Status
from .bounds import lower_bound, quadratic_interval, step_bound
from .options import DEFAULT_MAX_STEPS   # evaluations per epoch before it fails
from .pair import initial_state, pair_from_columns
from .prefix import compact, ranks, refill
from ..numerics import tree_select
from .step import advance_every, initial_lane

__all__ = ["straight_pieces", "host_straight_pieces", "pool_crossings", "curved_pieces",
           "CurvedPieces", "DEFAULT_MAX_STEPS", "CHUNK", "LANES"]

CHUNK = 4096                 # epochs per kernel call, padded: one compile serves every call
LANES = 256                  # lane pool size


def straight_pieces(D0, W, r, length, *, xp=jnp):
    """The in-range piece of two straight UAVs on [0, length]: {h : |D0 + W h| < r}.

    Args:
      D0: relative positions at the epoch starts, m, as x, y, z components: a (3, E)
        array or three (E,) arrays. W: relative velocities, m/s, the same way.
        r: (E,) ranges, m. length: (E,) s, > 0.
      xp: the array module: ``jax.numpy`` (traceable) or ``numpy`` (host arrays: the
        same closed form without a JAX dispatch or padding).

    Linked means d < r (:func:`~llt_jax.numerics.in_range`): a pair held at exactly
    d = r (W = 0) has no piece, nor has one that touches r from outside (a tangency: the
    piece would be one instant).

    Returns:
      (a, b, has, at_start, at_end): (E,) piece [a, b] relative to the epoch start;
      ``has`` is False where d < r nowhere on the epoch; ``at_start``: d < r at the
      epoch's start (then a = 0 exactly); ``at_end``: the piece reaches the epoch's end
      (then b = length exactly; d(length) may equal r, where the next epoch is not in
      range at its start).
    """
    return _pieces(*_coefficients(D0, W, r), length, xp)


def _coefficients(D0, W, r):
    """(c2, c1, c0) of |D0 + W h|^2 - r^2 = c2 h^2 + 2 c1 h + c0."""
    c2 = W[0] * W[0] + W[1] * W[1] + W[2] * W[2]
    c1 = D0[0] * W[0] + D0[1] * W[1] + D0[2] * W[2]
    c0 = D0[0] * D0[0] + D0[1] * D0[1] + D0[2] * D0[2] - r * r
    return c2, c1, c0


def _pieces(c2, c1, c0, length, xp):
    """:func:`straight_pieces` from the quadratic's coefficients."""
    h_in, h_out = quadratic_interval(c2, c1, c0, xp)
    at_start, at_end = c0 < 0, h_out >= length
    a = xp.where(at_start, 0.0, xp.maximum(h_in, 0.0))
    b = xp.where(at_end, length, h_out)
    # W = 0: the distance is constant, in range only where it is already below r
    return a, b, (a < b) & ((c2 > 0) | at_start), at_start, at_end


def _settled(c, tol):
    """(inside, outside): epochs whose first certified step, taken from the epoch
    start against the range with a margin of tol/2 on the far side, already covers the
    whole epoch: in range throughout (d < r - tol/2) or out of it (d > r + tol/2). The
    march would find no crossing on them; they skip the lanes (a third to a half of the
    epochs of a smooth-turn plan)."""
    s = initial_state(c)
    d2 = s.dx * s.dx + s.dy * s.dy + s.dz * s.dz
    lo, hi = c.r - 0.5 * tol, c.r + 0.5 * tol
    inside = (d2 < lo * lo) & (step_bound(s, c, lo) >= c.horizon)
    outside = (d2 > hi * hi) & (lower_bound(s, c, hi) >= c.horizon)
    return inside, outside


def host_straight_pieces(D0, W, r, length):
    """:func:`straight_pieces` in NumPy, only for the epochs that have a piece: (rows,
    a, b, at_start, at_end), each (P,) at those rows, the same floats bit for bit.

    Most epochs of a prefilter have none, and are told apart from the quadratic's
    coefficients alone: out of range at the start (c0 >= 0), a piece needs the distance
    to fall (c1 < 0) and the roots to be real (disc >= 0); the others skip the roots.

    Args: as :func:`straight_pieces`, NumPy arrays (r a scalar or (E,), length (E,)).
    """
    c2, c1, c0 = _coefficients(D0, W, r)
    live = np.flatnonzero((c0 < 0) | ((c1 < 0) & (c1 * c1 - c2 * c0 >= 0)))
    a, b, has, at_start, at_end = _pieces(np.take(c2, live), np.take(c1, live),
                                          np.take(c0, live), np.take(length, live), np)
    has = np.flatnonzero(has)
    return (np.take(live, has), np.take(a, has), np.take(b, has), np.take(at_start, has),
            np.take(at_end, has))


def _take_columns(table, q):
    """Columns ``q`` of an (F, E) table (clamped), one gather."""
    return jnp.take(table, jnp.minimum(q, table.shape[1] - 1), axis=1)


@functools.partial(jax.jit, static_argnames=("max_steps", "lanes", "capacity"))
def pool_crossings(ti, tj, length, count, tol, *, max_steps: int, lanes: int, capacity: int):
    """Every range crossing of the first ``count`` epochs, by a lane pool with refill.

    A lane marches one epoch; at each crossing it writes (epoch, time) to the output and
    goes on; at the epoch's end (or its step limit) it takes the next epoch of the queue.
    Epochs are short (at most one prefilter window), so the pool does not shrink: the
    tail costs at most the slowest epoch's evaluations times the pool size.

    Args:
      ti, tj: (F, E) UAV tables (:func:`~llt_jax.engine.pair.uav_table`) of both UAVs
        at each epoch's start (time 0); r_ij = min of their range rows.
      length: (E,) s, > 0. count: epochs to solve (the rest is padding).
      tol: m. max_steps: evaluations per epoch. lanes: pool size. capacity: output slots.

    Returns:
      (epoch (capacity,), time (capacity,), n, inside (E,), evaluations (E,), status (E,)):
      the first ``n`` output slots are crossings in the order found (time order within an
      epoch); slots past ``capacity`` are lost (the caller checks n <= capacity);
      ``inside``: in range at the epoch start; status MAX_STEPS where the step limit
      stopped the epoch.
    """
    e = length.shape[0]
    dtype = ti.dtype
    count = jnp.minimum(jnp.asarray(count, jnp.int32), e)
    tol = jnp.asarray(tol, dtype)
    # the queue holds the epochs that need a march, in order; settled ones keep 0
    # evaluations and their side at the start
    real = jnp.arange(e) < count
    settled_in, settled_out = _settled(pair_from_columns(ti, tj, length), tol)
    settled_in = settled_in & real
    queue, count, _ = compact(real & ~settled_in & ~settled_out, e)

    def columns(q):
        return _take_columns(ti, q), _take_columns(tj, q), length[jnp.minimum(q, e - 1)]

    def body(c):
        q, cols, lane, out_e, out_t, n_out, first_in, evals, status, ptr = c
        active = q < e
        lane, found, at_end, root = advance_every(lane, pair_from_columns(*cols), tol)
        emit = active & found
        rank, n_emit = ranks(emit)
        out_e = out_e.at[jnp.where(emit, n_out + rank, capacity)].set(q, mode="drop")
        out_t = out_t.at[jnp.where(emit, n_out + rank, capacity)].set(root, mode="drop")
        n_out = n_out + n_emit
        done = found & (lane.t_lo >= cols[2])        # a crossing at the epoch's very end
        stop = active & ~at_end & ~done & (lane.steps >= max_steps)
        release = active & (at_end | done | stop)
        evals = evals.at[jnp.where(release, q, e)].set(lane.steps, mode="drop")
        status = status.at[jnp.where(stop, q, e)].set(jnp.int8(Status.MAX_STEPS), mode="drop")
        q = jnp.where(release, e, q)
        take, entry, ptr = refill(q >= e, ptr, count)   # released and idle lanes
        q = jnp.where(take, queue[jnp.minimum(entry, e - 1)], q)
        new_cols = columns(q)
        fresh = initial_lane(pair_from_columns(*new_cols), every=True)
        cols = tree_select(take, new_cols, cols)
        lane = tree_select(take, fresh, lane)
        first_in = first_in.at[jnp.where(take, q, e)].set(fresh.inside, mode="drop")
        return q, cols, lane, out_e, out_t, n_out, first_in, evals, status, ptr

    pool = min(lanes, e)
    first = jnp.arange(pool, dtype=jnp.int32)
    q = jnp.where(first < count, queue[first], e)
    cols = columns(q)
    lane = initial_lane(pair_from_columns(*cols), every=True)
    first_in = settled_in.at[jnp.where(q < e, q, e)].set(lane.inside, mode="drop")
    carry = (q, cols, lane, jnp.zeros(capacity, jnp.int32), jnp.zeros(capacity, dtype),
             jnp.zeros((), jnp.int32), first_in, jnp.zeros(e, jnp.int32), jnp.zeros(e, jnp.int8),
             jnp.minimum(jnp.int32(pool), count))
    carry = jax.lax.while_loop(lambda c: jnp.any(c[0] < e) | (c[9] < count), body, carry)
    _, _, _, out_e, out_t, n_out, first_in, evals, status, _ = carry
    return out_e, out_t, n_out, first_in, evals, status


class CurvedPieces(NamedTuple):
    """In-range pieces of epochs with an arc or an ellipse (NumPy).

    Attributes:
      epoch: (P,) epoch index of each piece; sorted by (epoch, time).
      a, b: (P,) s, relative to the epoch start.
      at_start, at_end: (P,) bool, the piece begins at the epoch's start (in range
        there) / ends at its end (still in range).
      status: (E,) int8 :class:`~llt_jax.status.Status` per epoch (MAX_STEPS: its pieces
        are incomplete; the caller must not use them).
      evaluations: (E,) distance evaluations per epoch.
    """

    epoch: np.ndarray
    a: np.ndarray
    b: np.ndarray
    at_start: np.ndarray
    at_end: np.ndarray
    status: np.ndarray
    evaluations: np.ndarray


def curved_pieces(ti, tj, length, *, tol, max_steps: int = DEFAULT_MAX_STEPS,
                  lanes: int = LANES) -> CurvedPieces:
    """Every in-range piece of E epochs (:func:`pool_crossings` in padded chunks of
    :data:`CHUNK`).

    Args:
      ti, tj: (F, E) UAV tables of both UAVs at each epoch's start (NumPy or JAX; their
        range rows give r_ij = min(r_i, r_j)).
      length: (E,) epoch lengths, s, > 0.
      tol: m. max_steps: evaluations per epoch before it fails. lanes: pool size.

    Returns:
      :class:`CurvedPieces`.
    """
    ti, tj = np.asarray(ti), np.asarray(tj)
    e = int(ti.shape[1])
    dtype = ti.dtype
    length = np.asarray(length, dtype)
    size = CHUNK
    out_e, out_t = [], []
    inside = np.zeros(e, bool)
    evals = np.zeros(e, np.int64)
    status = np.zeros(e, np.int8)
    for lo, hi in chunks(e, size):
        sl = slice(lo, hi)
        cols = lambda t: padded(t[:, sl].T, size, t[:, lo]).T   # noqa: E731
        args = (cols(ti), cols(tj), padded(length[sl], size, length[lo]), hi - lo, tol)
        capacity = 2 * size
        while True:
            res = pool_crossings(*args, max_steps=max_steps, lanes=min(lanes, size),
                                 capacity=capacity)
            n = int(res[2])
            if n <= capacity:
                break
            capacity = 1 << n.bit_length()   # rare: more crossings than slots, run again
        out_e.append(np.asarray(res[0])[:n] + lo)
        out_t.append(np.asarray(res[1])[:n])
        inside[sl] = np.asarray(res[3])[:hi - lo]
        evals[sl] = np.asarray(res[4])[:hi - lo]
        status[sl] = np.asarray(res[5])[:hi - lo]
    ce = np.concatenate(out_e) if out_e else np.zeros(0, np.int64)
    ct = np.concatenate(out_t) if out_t else np.zeros(0, dtype)
    order = np.argsort(ce, kind="stable")        # time order within an epoch is kept
    ce, ct = ce[order], ct[order]
    per = np.bincount(ce, minlength=e)
    rank = run_positions(per)
    entering = (rank % 2 == 0) != inside[ce]     # the side before crossing k alternates
    final_inside = inside != (per % 2 == 1)
    idx = np.arange(e)
    starts_e = np.concatenate([idx[inside], ce[entering]])
    starts_t = np.concatenate([np.zeros(int(inside.sum()), dtype), ct[entering]])
    first = np.r_[np.ones(int(inside.sum()), bool), np.zeros(int(entering.sum()), bool)]
    ends_e = np.concatenate([ce[~entering], idx[final_inside]])
    ends_t = np.concatenate([ct[~entering], length[final_inside]])
    last = np.r_[np.zeros(int((~entering).sum()), bool), np.ones(int(final_inside.sum()), bool)]
    # at one time an epoch's start comes before an entry there, an exit before its end
    so = np.lexsort((~first, starts_t, starts_e))
    eo = np.lexsort((last, ends_t, ends_e))
    return CurvedPieces(starts_e[so], starts_t[so], ends_t[eo], first[so], last[eo], status,
                     evals)
