"""The lane queue: many pair solves batched so that short and long ones do not wait for
each other.

Under ``vmap`` a ``while_loop`` runs every lane until the slowest is done. So the linked
pairs sit in a queue and a fixed pool of lanes works through it: a lane that finishes
takes the next pair. When the queue is empty the pool shrinks by 8x at a time (the
still-active lanes are compacted) so the last slow pairs do not drag the whole pool.

Two passes make every pair's sequence of evaluations depend on that pair alone, not on
the pool size or on which pairs share a device, so results are bit-identical however
the work is split. The fast pass gives each pair up to :data:`FAST_STEPS` evaluations
with the cheap bounds; a pair that is not done by then (a slow circling pair, about 1 %)
is deferred and solved again from t = 0 in the slow pass, which adds the arc/disc bound
(two atan2 and two acos more per step) in a small pool. A pair that still has not
finished after ``max_steps`` evaluations of the slow pass is reported as
:data:`~llt_jax.status.Status.MAX_STEPS` with a NaN lifetime.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..motion import Kinematics
from ..status import Status
from .step import advance, initial_lane

__all__ = ["solve_queue", "compact", "DEFAULT_LANES", "DEFAULT_MAX_STEPS", "FAST_STEPS"]

DEFAULT_LANES = 1024
DEFAULT_MAX_STEPS = 1 << 16   # evaluations per pair in the slow pass before giving up
FAST_STEPS = 32               # evaluations per pair in the fast pass before deferral
_SHRINK = 8
_MIN_LANES = 16


def compact(mask, size: int):
    """Flat indices of the first ``size`` True entries of ``mask`` (cumsum + binary search).

    Returns (indices (size,), count, ranks): entries past ``count`` are padding; ``ranks``
    is the inclusive running count (a True entry with rank > size did not fit).
    """
    ranks = jnp.cumsum(mask, dtype=jnp.int32)
    targets = jnp.arange(1, size + 1, dtype=jnp.int32)
    idx = jnp.searchsorted(ranks, targets, side="left")
    return jnp.minimum(idx, mask.shape[0] - 1), ranks[-1], ranks


def _take(tree, idx):
    return jax.tree_util.tree_map(lambda a: a[idx], tree)


def _select(mask, new, old):
    return jax.tree_util.tree_map(
        lambda a, b: jnp.where(mask.reshape((-1,) + (1,) * (b.ndim - 1)), a, b), new, old)


def _pool_sizes(first: int):
    sizes = [first]
    while sizes[-1] // _SHRINK >= _MIN_LANES:
        sizes.append(sizes[-1] // _SHRINK)
    return sizes + [0]


def _run_pass(pair_kin, order, count, p, pool, cap, arcs, tol, out, evals, offset):
    """Solve the queue entries ``order[:count]`` with at most ``cap`` evaluations each.

    Finished pairs write their lifetime and evaluation count (plus ``offset``) to
    ``out``/``evals`` at their queue index. Returns (out, evals, capped, n_capped): the
    queue indices of the pairs stopped at ``cap``, in a buffer of ``order``'s length.
    """
    dtype = out.dtype
    n_order = order.shape[0]
    init = jax.vmap(lambda pk: initial_lane(pk[0], pk[1], dtype))
    step = jax.vmap(lambda lane, pk: advance(lane, *pk, tol, arcs))

    def lanes_step(c, refill):
        q, pk, lane, out, evals, ptr, capped, n_capped = c
        active = q < p
        lane, done, value = step(lane, pk)
        finished = active & done
        stopped = active & ~done & (lane.steps >= cap)
        slot = jnp.where(finished, q, p)
        out = out.at[slot].set(value, mode="drop")
        evals = evals.at[slot].set(lane.steps + offset, mode="drop")
        cslot = jnp.where(stopped, n_capped + jnp.cumsum(stopped) - 1, n_order)
        capped = capped.at[cslot].set(q, mode="drop")
        n_capped = n_capped + jnp.sum(stopped, dtype=jnp.int32)
        release = finished | stopped
        q = jnp.where(release, p, q)
        if refill:   # released lanes take the next pairs of the queue
            cand = ptr + jnp.cumsum(release) - 1
            take = release & (cand < count)
            q = jnp.where(take, order[jnp.minimum(cand, n_order - 1)], q)
            new_pk = pair_kin(q)
            pk = _select(take, new_pk, pk)
            lane = _select(take, init(new_pk), lane)
            ptr = jnp.minimum(ptr + jnp.sum(release, dtype=ptr.dtype), count)
        return q, pk, lane, out, evals, ptr, capped, n_capped

    sizes = _pool_sizes(min(pool, n_order))
    first = jnp.arange(sizes[0])
    q = jnp.where(first < count, order[jnp.minimum(first, n_order - 1)], p)
    pk = pair_kin(q)
    carry = (q, pk, init(pk), out, evals, jnp.minimum(jnp.int32(sizes[0]), count),
             jnp.full((n_order,), p, jnp.int32), jnp.zeros((), jnp.int32))
    for phase, (size, nxt) in enumerate(zip(sizes[:-1], sizes[1:])):
        refill = phase == 0
        if phase > 0:   # compact the still-active lanes into a smaller pool
            q, pk, lane = carry[:3]
            active = q < p
            idx = jnp.nonzero(active, size=size, fill_value=0)[0]
            keep = jnp.arange(size) < jnp.sum(active)
            carry = (jnp.where(keep, q[idx], p), _take(pk, idx), _take(lane, idx)) + carry[3:]

        def cond(c, nxt=nxt, refill=refill):
            busy = jnp.sum(c[0] < p) > nxt
            return (busy | (c[5] < count)) if refill else busy

        carry = jax.lax.while_loop(cond, lambda c, refill=refill: lanes_step(c, refill), carry)
    return carry[3], carry[4], carry[6], carry[7]


def solve_queue(kin: Kinematics, ranges, qi, qj, count, horizon, tol, *,
                lanes: int = DEFAULT_LANES, max_steps: int = DEFAULT_MAX_STEPS):
    """Lifetimes of the first ``count`` pairs of the queue (qi, qj), all linked at t = 0.

    Args:
      kin: per-UAV motion constants (N rows). ranges: (N,) m.
      qi, qj: (P,) int UAV indices; entries past ``count`` are ignored.
      count: traced int, the number of real queue entries.
      horizon: s, a scalar or one per queue entry. tol: m.
      lanes: pool size of the fast pass (the slow pass uses lanes / 8).
      max_steps: evaluations per pair in the slow pass.

    Returns:
      (lifetime (P,), status (P,) int8, evaluations (P,) int32); entries past ``count``
      are 0 / OK / 0; pairs stopped at ``max_steps`` are NaN / MAX_STEPS.
    """
    p = qi.shape[0]
    dtype = kin.position.dtype
    horizon = jnp.broadcast_to(horizon, (p,))
    count = jnp.minimum(jnp.asarray(count, jnp.int32), p)

    def pair_kin(q):   # gathered once per refill and kept in the loop state
        qc = jnp.minimum(q, p - 1)
        i, j = qi[qc], qj[qc]
        return _take(kin, i), _take(kin, j), jnp.minimum(ranges[i], ranges[j]), horizon[qc]

    out = jnp.zeros(p, dtype)
    evals = jnp.zeros(p, jnp.int32)
    status = jnp.zeros(p, jnp.int8)
    fast = min(FAST_STEPS, max_steps)
    out, evals, slow, n_slow = _run_pass(pair_kin, jnp.arange(p, dtype=jnp.int32), count, p,
                                         lanes, fast, False, tol, out, evals, 0)
    if max_steps > FAST_STEPS:
        out, evals, slow, n_slow = _run_pass(pair_kin, slow, n_slow, p,
                                             max(_MIN_LANES, lanes // _SHRINK), max_steps, True,
                                             tol, out, evals, FAST_STEPS)
    failed = jnp.where(jnp.arange(p) < n_slow, slow, p)
    out = out.at[failed].set(jnp.nan, mode="drop")
    evals = evals.at[failed].set(fast + (max_steps if max_steps > FAST_STEPS else 0),
                                 mode="drop")
    status = status.at[failed].set(jnp.int8(Status.MAX_STEPS), mode="drop")
    return out, status, evals
