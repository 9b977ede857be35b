"""The lane queue: many pair solves batched so that short and long ones do not wait for
each other.

Under ``vmap`` a ``while_loop`` runs every lane until the slowest is done. So the linked
pairs sit in a queue and a pool of W lanes works through it in rounds of :data:`ROUND`
steps: between rounds, the lanes whose pair finished write its outcome and take the
next entries of the queue, so the pool stays full until the queue runs dry and only the
last few slow pairs run alone. On CPU every array a step writes is a pass of an XLA
kernel over the lanes, so the bookkeeping (outcomes written by scatter, free lanes
ranked by population counts of 32-lane bit words, one gather of the UAV table per side)
is paid once a round, and a lane that finishes inside a round keeps its state until the
round ends. W is sized to the work: about 1/64 of the queue, a power of two between
:data:`MIN_LANES` and ``lanes`` (2048 by default: larger pools leave the caches).

Two passes make every pair's sequence of evaluations depend on that pair alone, not on
the pool size or on which pairs share a device, so results are bit-identical however
the work is split. The fast pass gives each pair up to :data:`FAST_STEPS` evaluations
with the cheap bounds; a pair that is not done by then (a slow circling pair, about 1 %)
is deferred and solved again from t = 0 in the slow pass, which adds the arc/disc bound
(two atan2 and two acos more per step) in a pool an eighth the size. A pair that still
has not finished after ``max_steps`` evaluations of the slow pass is reported as
:data:`~llt_jax.status.Status.MAX_STEPS` with a NaN lifetime.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..status import Status
from .pair import pair_of
from .prefix import compact, ranks
from .step import advance, initial_lane

__all__ = ["solve_queue", "pool_size", "DEFAULT_LANES", "DEFAULT_MAX_STEPS", "FAST_STEPS",
           "MIN_LANES", "ROUND"]

DEFAULT_LANES = 2048
DEFAULT_MAX_STEPS = 1 << 16   # evaluations per pair in the slow pass before giving up
FAST_STEPS = 32               # evaluations per pair in the fast pass before deferral
MIN_LANES = 32               # a multiple of 32 (the ranks' bit words)
_SHARE = 64                   # queue entries per lane the pool is sized for
_SLOW = 8                     # the slow pass's pool is this many times smaller
_RUNNING, _STOPPED, _IDLE = -1.0, -2.0, -3.0   # lane outcome codes (lifetimes are >= 0)
ROUND = 4                     # steps between refills


def pool_size(entries: int, lanes: int) -> int:
    """Lanes for a queue of ``entries``: about entries / 64, a power of two in
    [MIN_LANES, max(lanes, MIN_LANES)] (static)."""
    top = max(MIN_LANES, 1 << (max(lanes, 1).bit_length() - 1))
    want = max(MIN_LANES, min(top, -(-entries // _SHARE)))
    return min(top, 1 << (want - 1).bit_length())


def _select(mask, new, old):
    return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), new, old)


def _run_pass(table, qi, qj, horizon, entries, count, pool, cap, arcs, tol, out, evals,
              offset):
    """Solve queue entries ``entries[:count]`` with at most ``cap`` evaluations each.

    A finished entry e writes its lifetime and evaluation count (plus ``offset``) to
    ``out[e]`` / ``evals[e]``; one stopped at ``cap`` is marked in ``deferred[e]``. Returns
    (out, evals, deferred). A lane's outcome is one array in the loop state (a lifetime
    >= 0, or a negative code) written out at the start of the next round, so that XLA
    computes the outcome logic once, not once per array it feeds.
    """
    p = qi.shape[0]
    last = entries.shape[0] - 1

    def body(c):
        ptr, e, live, outcome, used, lane, out, evals, deferred = c
        fin, stop = outcome >= 0, outcome == _STOPPED
        slot = jnp.where(fin, e, p)                    # retire last round's outcomes
        out = out.at[slot].set(outcome, mode="drop")
        evals = evals.at[slot].set(used + offset, mode="drop")
        deferred = deferred.at[jnp.where(stop, e, p)].set(True, mode="drop")
        free = ~live | fin | stop
        rank, n_free = ranks(free)               # refill free lanes from the queue
        take = free & (ptr + rank < count)
        e = jnp.where(take, entries[jnp.minimum(ptr + rank, last)], e)
        ptr = jnp.minimum(ptr + n_free, count)
        pair = pair_of(table, qi[e], qj[e], horizon[e])
        lane = _select(take, initial_lane(pair), lane)
        live = (live & ~free) | take
        outcome = jnp.where(live, _RUNNING, _IDLE)

        def inner(_, c):   # ROUND steps; a lane that is done runs on, its outcome kept
            lane, outcome, used = c
            lane, done, value = advance(lane, pair, tol, arcs)
            running = outcome == _RUNNING
            outcome = jnp.where(running & done, value,
                                jnp.where(running & (lane.steps >= cap), _STOPPED, outcome))
            return lane, outcome, jnp.where(running, lane.steps, used)

        lane, outcome, used = jax.lax.fori_loop(0, ROUND, inner, (lane, outcome, used))
        return ptr, e, live, outcome, used, lane, out, evals, deferred

    def busy(c):
        return (c[0] < count) | jnp.any(c[2])

    e0 = jnp.zeros(pool, jnp.int32)
    lane0 = initial_lane(pair_of(table, qi[e0], qj[e0], horizon[e0]))
    carry = (jnp.zeros((), jnp.int32), e0, jnp.zeros(pool, bool),
             jnp.full(pool, _RUNNING, lane0.t_lo.dtype), lane0.steps, lane0, out, evals,
             jnp.zeros(p, bool))
    carry = jax.lax.while_loop(busy, body, carry)
    return carry[6], carry[7], carry[8]


def solve_queue(table, qi, qj, count, horizon, tol, *, lanes: int = DEFAULT_LANES,
                max_steps: int = DEFAULT_MAX_STEPS):
    """Lifetimes of the first ``count`` pairs of the queue (qi, qj), all linked at t = 0.

    Args:
      table: the (F, N) UAV table (:func:`~llt_jax.engine.pair.uav_table`).
      qi, qj: (P,) int UAV indices; entries past ``count`` are ignored.
      count: traced int, the number of real queue entries.
      horizon: s, a scalar or one per queue entry. tol: m.
      lanes: the largest pool (the pool is sized to P, :func:`pool_size`).
      max_steps: evaluations per pair in the slow pass.

    Returns:
      (lifetime (P,), status (P,) int8, evaluations (P,) int32); entries past ``count``
      are 0 / OK / 0; pairs stopped at ``max_steps`` are NaN / MAX_STEPS.
    """
    p = qi.shape[0]
    dtype = table.dtype
    horizon = jnp.broadcast_to(jnp.asarray(horizon, dtype), (p,))
    count = jnp.minimum(jnp.asarray(count, jnp.int32), p)
    out = jnp.zeros(p, dtype)
    evals = jnp.zeros(p, jnp.int32)
    fast = min(FAST_STEPS, max_steps)
    pool = pool_size(p, lanes)
    out, evals, slow = _run_pass(table, qi, qj, horizon, jnp.arange(p, dtype=jnp.int32), count,
                                 pool, fast, False, tol, out, evals, 0)
    if max_steps > FAST_STEPS:
        entries, n_slow, _ = compact(slow, p)
        out, evals, slow = _run_pass(table, qi, qj, horizon, entries, n_slow,
                                     max(MIN_LANES, pool // _SLOW), max_steps, True, tol, out,
                                     evals, FAST_STEPS)
    failed = jnp.where(slow, jnp.arange(p, dtype=jnp.int32), p)
    out = out.at[failed].set(jnp.nan, mode="drop")
    evals = evals.at[failed].set(fast + (max_steps if max_steps > FAST_STEPS else 0),
                                 mode="drop")
    status = jnp.where(slow, jnp.int8(Status.MAX_STEPS), jnp.int8(Status.OK))
    return out, status, evals
