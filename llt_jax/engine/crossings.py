"""Every range crossing of a pair on one epoch: closed form for two straight UAVs,
certified in both directions when one of them turns.

An *epoch* is a time span on which both UAVs of a pair fly one constant-curvature motion
each. The pair is in range where g(t) = |D(t)| - r < 0 (D = p_i - p_j). The in-range
pieces of an epoch [0, T] (times relative to its start) come from:

* **two straight UAVs**: |D0 + W t|^2 < r^2, a quadratic with roots in cancellation-free
  form (:func:`~llt_jax.engine.bounds.quadratic_interval`): at most one piece, exact to
  rounding;
* **an arc**: a march that never skips an excursion deeper than tol/2. Inside range the
  step is the engine's certified step (an upper bound U(h) >= |D(t+h)| kept below
  L = r + tol/2, :func:`~llt_jax.engine.bounds.certified_step`); outside, its mirror
  (:func:`lower_step`): with A >= |a_i - a_j| the relative acceleration bound,
  d'' = (|W|^2 - d'^2 + D.a) / d >= -A, so d(t+h) >= d + d' h - A h^2/2, and
  d(t+h) >= d - (|v_i| + |v_j|) h; the step keeps both above r - tol/2. The first
  evaluation on the other side of r closes a bracket, refined by safeguarded Newton /
  bisection until it is a few 1e-10 s wide (the last Newton step is pushed across the
  root so the bracket closes from both sides), and the march resumes at the bracket's
  far end: what is skipped is the refined bracket itself.

**Guarantee** (arcs). Every reported crossing is a crossing to 1e-10 s relative; between
two reported crossings, no excursion across the range deeper than tol/2 is missed. In
float32 the positions' own rounding adds about |v| t 2^-24 m.

**Batching.** :func:`pool_crossings` is one ``while_loop`` over a pool of lanes (vmapped
steps): a lane marches one epoch, writes each crossing it finds to an output buffer and
goes on; at the epoch's end it takes the next epoch of the queue (refill), so short and
long epochs do not wait for each other. :func:`arc_pieces` runs it on fixed-size padded
chunks (one compile serves every call) and turns crossings into in-range pieces. An epoch
that uses ``max_steps`` evaluations is reported as
:data:`~llt_jax.status.Status.MAX_STEPS`, never truncated silently.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import chunks, padded
from ..motion import Kinematics
from ..numerics import in_range, safe_div
from ..status import Status
from .bounds import certified_step, quadratic_interval
from .step import NEWTON_RTOL, relative_state

__all__ = ["lower_step", "straight_pieces", "pool_crossings", "arc_pieces", "ArcPieces",
           "DEFAULT_MAX_STEPS", "CHUNK", "LANES"]

DEFAULT_MAX_STEPS = 1 << 16  # evaluations per epoch before it is declared failed
CHUNK = 4096                 # epochs per kernel call, padded: one compile serves every call
LANES = 256                  # lane pool size


def _accel_bound(W, ki: Kinematics, kj: Kinematics):
    """A >= |a_i - a_j|: V_i^2 |k_i| + V_j^2 |k_j|, or |omega| |W_xy| when both turn at one
    rate omega (the relative velocity then rotates rigidly), m/s^2."""
    wi, wj = ki.curvature * ki.speed, kj.curvature * kj.speed
    w_xy = jnp.sqrt(W[0] ** 2 + W[1] ** 2)
    return jnp.where(wi == wj, jnp.abs(wi) * w_xy,
                     ki.speed ** 2 * jnp.abs(ki.curvature) + kj.speed ** 2 * jnp.abs(kj.curvature))


def lower_step(D, vi, vj, ki: Kinematics, kj: Kinematics, L):
    """Largest h such that a rigorous lower bound keeps |D| > L on [t, t + h] (from d > L).

    Args:
      D: (3,) relative position at t, m. vi, vj: (3,) velocities at t, m/s.
      ki, kj: the two UAVs' motion constants.
      L: m, the level no step may cross from above (r - tol/2).

    Returns:
      h >= 0, s: the larger of the second-order step (d + d' h - A h^2/2 >= L, d' the
      rate D.W/d) and the first-order step (d - (|v_i| + |v_j|) h >= L); +inf when
      neither bound ever reaches L.
    """
    W = vi - vj
    d = jnp.sqrt(D @ D)
    rate = safe_div(D @ W, d, 0.0)
    # A h^2 - 2 d' h - 2 (d - L) <= 0 on [0, h2]
    h2 = quadratic_interval(_accel_bound(W, ki, kj), -rate, -2.0 * (d - L))[1]
    h1 = safe_div(d - L, jnp.linalg.norm(vi) + jnp.linalg.norm(vj), jnp.inf)
    return jnp.where(d > L, jnp.maximum(jnp.maximum(h1, h2), 0.0), 0.0)


@jax.jit
def straight_pieces(D0, W, r, length):
    """The in-range piece of two straight UAVs on [0, length]: {h : |D0 + W h| < r}.

    Args:
      D0: (E, 3) relative positions at the epoch starts, m. W: (E, 3) relative
        velocities, m/s. r: (E,) ranges, m. length: (E,) s, > 0.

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
    c2, c0 = jnp.sum(W * W, -1), jnp.sum(D0 * D0, -1) - r * r
    h_in, h_out = quadratic_interval(c2, jnp.sum(D0 * W, -1), c0)
    at_start, at_end = c0 < 0, h_out >= length
    a = jnp.where(at_start, 0.0, jnp.maximum(h_in, 0.0))
    b = jnp.where(at_end, length, h_out)
    # W = 0: the distance is constant, in range only where it is already below r
    return a, b, (a < b) & ((c2 > 0) | at_start), at_start, at_end


class _Lane(NamedTuple):
    """One epoch's march. D, vi, vj are at t_last; D_hi, vi_hi, vj_hi at t_hi."""

    t_lo: jnp.ndarray      # on the lane's current side here; certified up to here
    t_hi: jnp.ndarray      # on the other side (inf until bracketed)
    t_last: jnp.ndarray    # the latest evaluated time
    D: jnp.ndarray
    vi: jnp.ndarray
    vj: jnp.ndarray
    D_hi: jnp.ndarray
    vi_hi: jnp.ndarray
    vj_hi: jnp.ndarray
    width: jnp.ndarray     # bracket width before the latest refine step (inf before)
    bracketed: jnp.ndarray
    inside: jnp.ndarray    # the side at t_lo: d < r
    steps: jnp.ndarray     # evaluations spent on this epoch


def _time_tol(t, dtype):
    return jnp.maximum(NEWTON_RTOL, 4 * jnp.finfo(dtype).eps) * jnp.maximum(jnp.abs(t), 1.0)


def _initial(ki: Kinematics, kj: Kinematics, r) -> _Lane:
    """The lane at the epoch start (time 0): the state is the input, no evaluation."""
    dtype = ki.position.dtype
    vi = jnp.concatenate([ki.speed * ki.direction, ki.climb_rate[None]])
    vj = jnp.concatenate([kj.speed * kj.direction, kj.climb_rate[None]])
    D = ki.position - kj.position
    zero, inf = jnp.zeros((), dtype), jnp.full((), jnp.inf, dtype)
    return _Lane(zero, inf, zero, D, vi, vj, D, vi, vj, inf, jnp.zeros((), bool),
                 in_range(D @ D, r), jnp.zeros((), jnp.int32))


def _advance(lane: _Lane, ki: Kinematics, kj: Kinematics, r, length, tol):
    """One distance evaluation: a certified march step toward the other side of r, or a
    refine step inside the bracket. Returns (lane, found, at_end, root); after a found
    crossing the lane already stands past it, on the other side."""
    dtype = lane.D.dtype
    inf = jnp.full((), jnp.inf, dtype)
    d_last = jnp.sqrt(lane.D @ lane.D)
    h = jnp.where(lane.inside,
                  certified_step(lane.D, lane.vi, lane.vj, ki, kj, r + 0.5 * tol),
                  lower_step(lane.D, lane.vi, lane.vj, ki, kj, r - 0.5 * tol))
    t_march = jnp.minimum(lane.t_lo + h, length)
    rate = safe_div(lane.D @ (lane.vi - lane.vj), d_last, 0.0)
    correction = safe_div(r - d_last, rate, inf)
    t_newton = lane.t_last + correction
    width = lane.t_hi - lane.t_lo
    newton = (t_newton > lane.t_lo) & (t_newton < lane.t_hi) & (width <= 0.5 * lane.width)
    # a converged Newton step is pushed past the root, so that the next evaluation
    # closes the bracket from the other side as well
    eps_t = _time_tol(t_newton, dtype)
    toward = jnp.where(lane.t_last == lane.t_lo, 1.0, -1.0)
    t_newton = jnp.where(newton & (jnp.abs(correction) <= eps_t),
                         jnp.clip(t_newton + toward * eps_t, lane.t_lo, lane.t_hi), t_newton)
    t_refine = jnp.where(newton, t_newton, 0.5 * (lane.t_lo + lane.t_hi))
    t_new = jnp.where(lane.bracketed, t_refine, t_march)

    D, vi, vj = relative_state(ki, kj, t_new)
    crossed = in_range(D @ D, r) != lane.inside
    at_end = ~lane.bracketed & ~crossed & (t_new >= length)
    t_lo = jnp.where(crossed, lane.t_lo, t_new)
    t_hi = jnp.where(crossed, t_new, lane.t_hi)
    keep_hi = lambda new, old: jnp.where(crossed, new, old)   # noqa: E731
    bracketed = lane.bracketed | crossed
    found = bracketed & (t_hi - t_lo <= 4 * _time_tol(t_hi, dtype))
    d = jnp.sqrt(D @ D)
    polish = safe_div(r - d, safe_div(D @ (vi - vj), d, 0.0), 0.0)
    root = jnp.clip(t_new + jnp.where(jnp.isfinite(polish), polish, 0.0), t_lo, t_hi)
    D_hi, vi_hi, vj_hi = keep_hi(D, lane.D_hi), keep_hi(vi, lane.vi_hi), keep_hi(vj, lane.vj_hi)
    # past a found crossing the march goes on from t_hi, on the other side
    new = _Lane(jnp.where(found, t_hi, t_lo), jnp.where(found, inf, t_hi),
                jnp.where(found, t_hi, t_new),
                jnp.where(found, D_hi, D), jnp.where(found, vi_hi, vi),
                jnp.where(found, vj_hi, vj), D_hi, vi_hi, vj_hi,
                jnp.where(lane.bracketed & ~found, width, inf), bracketed & ~found,
                lane.inside != found, lane.steps + 1)
    return new, found, at_end, root


def _take(tree, idx):
    return jax.tree_util.tree_map(lambda a: a[idx], tree)


def _select(mask, new, old):
    return jax.tree_util.tree_map(
        lambda a, b: jnp.where(mask.reshape((-1,) + (1,) * (b.ndim - 1)), a, b), new, old)


@functools.partial(jax.jit, static_argnames=("max_steps", "lanes", "capacity"))
def pool_crossings(ki: Kinematics, kj: Kinematics, r, length, count, tol, *,
                   max_steps: int, lanes: int, capacity: int):
    """Every range crossing of the first ``count`` epochs, by a lane pool with refill.

    A lane marches one epoch; at each crossing it writes (epoch, time) to the output and
    goes on; at the epoch's end (or its step limit) it takes the next epoch of the queue.
    Epochs are short (at most one prefilter window), so the pool does not shrink: the
    tail costs at most the slowest epoch's evaluations times the pool size.

    Args:
      ki, kj: (E,)-leaved kinematics of both UAVs at each epoch's start (time 0).
      r: (E,) m. length: (E,) s, > 0. count: epochs to solve (the rest is padding).
      tol: m. max_steps: evaluations per epoch. lanes: pool size. capacity: output slots.

    Returns:
      (epoch (capacity,), time (capacity,), n, inside (E,), evaluations (E,), status (E,)):
      the first ``n`` output slots are crossings in the order found (time order within an
      epoch); slots past ``capacity`` are lost (the caller checks n <= capacity);
      ``inside``: in range at the epoch start; status MAX_STEPS where the step limit
      stopped the epoch.
    """
    e = r.shape[0]
    dtype = ki.position.dtype
    count = jnp.minimum(jnp.asarray(count, jnp.int32), e)
    tol = jnp.asarray(tol, dtype)
    pair = lambda q: (_take(ki, jnp.minimum(q, e - 1)), _take(kj, jnp.minimum(q, e - 1)),  # noqa: E731
                      r[jnp.minimum(q, e - 1)], length[jnp.minimum(q, e - 1)])
    init = jax.vmap(lambda k1, k2, rr, _: _initial(k1, k2, rr))
    step = jax.vmap(lambda lane, k1, k2, rr, ll: _advance(lane, k1, k2, rr, ll, tol))

    def lanes_step(c):
        q, pk, lane, out_e, out_t, n_out, first_in, evals, status, ptr = c
        active = q < e
        lane, found, at_end, root = step(lane, *pk)
        emit = active & found
        slot = jnp.where(emit, n_out + jnp.cumsum(emit, dtype=jnp.int32) - 1, capacity)
        out_e = out_e.at[slot].set(q, mode="drop")
        out_t = out_t.at[slot].set(root, mode="drop")
        n_out = n_out + jnp.sum(emit, dtype=jnp.int32)
        stop = active & ~at_end & (lane.steps >= max_steps) & ~(found & (lane.t_lo >= pk[3]))
        end = active & (at_end | (found & (lane.t_lo >= pk[3])))
        release = end | stop
        rel = jnp.where(release, q, e)
        evals = evals.at[rel].set(lane.steps, mode="drop")
        status = status.at[jnp.where(stop, q, e)].set(jnp.int8(Status.MAX_STEPS), mode="drop")
        q = jnp.where(release, e, q)
        # released lanes take the next epochs of the queue
        cand = ptr + jnp.cumsum(release, dtype=jnp.int32) - 1
        take = release & (cand < count)
        q = jnp.where(take, jnp.minimum(cand, e - 1), q)
        new_pk = pair(q)
        fresh = init(*new_pk)
        pk = _select(take, new_pk, pk)
        lane = _select(take, fresh, lane)
        first_in = first_in.at[jnp.where(take, q, e)].set(fresh.inside, mode="drop")
        ptr = jnp.minimum(ptr + jnp.sum(release, dtype=jnp.int32), count)
        return q, pk, lane, out_e, out_t, n_out, first_in, evals, status, ptr

    first = jnp.arange(min(lanes, e), dtype=jnp.int32)
    q = jnp.where(first < count, first, e)
    pk = pair(q)
    lane = init(*pk)
    first_in = jnp.zeros(e, bool).at[jnp.where(q < e, q, e)].set(lane.inside, mode="drop")
    carry = (q, pk, lane, jnp.zeros(capacity, jnp.int32), jnp.zeros(capacity, dtype),
             jnp.zeros((), jnp.int32), first_in, jnp.zeros(e, jnp.int32), jnp.zeros(e, jnp.int8),
             jnp.minimum(jnp.int32(first.shape[0]), count))
    carry = jax.lax.while_loop(lambda c: jnp.any(c[0] < e) | (c[9] < count), lanes_step, carry)
    _, _, _, out_e, out_t, n_out, first_in, evals, status, _ = carry
    return out_e, out_t, n_out, first_in, evals, status


class ArcPieces(NamedTuple):
    """In-range pieces of arc epochs (NumPy).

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


def arc_pieces(ki: Kinematics, kj: Kinematics, r, length, *, tol,
               max_steps: int = DEFAULT_MAX_STEPS, lanes: int = LANES) -> ArcPieces:
    """Every in-range piece of E epochs (:func:`pool_crossings` in padded chunks of
    :data:`CHUNK`).

    Args:
      ki, kj: (E,)-leaved kinematics of both UAVs at each epoch's start.
      r: (E,) ranges, m. length: (E,) epoch lengths, s, > 0.
      tol: m. max_steps: evaluations per epoch before it fails. lanes: pool size.

    Returns:
      :class:`ArcPieces`.
    """
    e = int(np.shape(r)[0])
    dtype = np.asarray(ki.position).dtype
    r, length = np.asarray(r, dtype), np.asarray(length, dtype)
    ki = Kinematics(*[np.asarray(f) for f in ki])
    kj = Kinematics(*[np.asarray(f) for f in kj])
    size = CHUNK
    out_e, out_t = [], []
    inside = np.zeros(e, bool)
    evals = np.zeros(e, np.int64)
    status = np.zeros(e, np.int8)
    for lo, hi in chunks(e, size):
        sl = slice(lo, hi)
        take = lambda a: padded(a[sl], size, a[lo])   # noqa: E731
        args = (Kinematics(*[take(f) for f in ki]), Kinematics(*[take(f) for f in kj]),
                take(r), take(length), hi - lo, tol)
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
    rank = np.arange(ce.shape[0]) - np.repeat(np.cumsum(per) - per, per)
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
    return ArcPieces(starts_e[so], starts_t[so], ends_t[eo], first[so], last[eo], status,
                     evals)
