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
:data:`MIN_LANES` and ``lanes`` (2048 by default: larger pools leave the caches); an
eighth of that where one pool also runs the slow pass (:func:`solve_queue`).

Two passes make every pair's sequence of evaluations depend on that pair alone, not on
the pool size or on which pairs share a device, and each pair is oriented by its UAVs'
data (:func:`_oriented`), not their indices, so results are bit-identical however the
work is split and however the swarm is ordered, relabelled or cut. With ellipses this
holds to a few ulps only: which compiled form of a round runs, with or without a side's
ellipse motion, depends on the other lanes, and XLA's forms may round differently (one
loop per kind, each with one form, made it exact but cost 1.6-1.9x on a mixed swarm).
The fast pass gives each pair up to :data:`FAST_STEPS` evaluations with the cheap
bounds; a pair that is not done by then (a slow circling pair, about 1 %) is deferred
and solved again from t = 0 in the slow pass, which adds the arc/disc bound (two atan2
and two acos more per step) in a pool an eighth the size. A pair that still has not
finished after ``max_steps`` evaluations of the slow pass is reported as
:data:`~llt_jax.status.Status.MAX_STEPS` with a NaN lifetime.

With ellipses the pairs that :func:`~llt_jax.engine.bounds.orbit_bound` proves never
leave the range (both UAVs on closed orbits, the support-function reach within it) are
taken out of the queue before either pass: lifetime +inf, no evaluation (a third of
1000 UAVs on ellipses: 266 of 4,711 pairs, 7,183 of 45,449 evaluations). Without
ellipses the disc bound is exact and certifies them at the first step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..numerics import tree_select
from ..status import Status
from .bounds import anchors, orbit_bound
from .options import DEFAULT_LANES, DEFAULT_MAX_STEPS
from ..ellipse import ORBIT_ROWS
from .pair import UAV_ROWS, pair_from_columns, pair_of
from .prefix import ranks, refill
from .step import advance, initial_lane

__all__ = ["solve_queue", "pool_size", "DEFAULT_LANES", "DEFAULT_MAX_STEPS", "FAST_STEPS",
           "MIN_LANES", "ROUND", "ONE_LOOP"]

FAST_STEPS = 32               # evaluations per pair in the fast pass before deferral
MIN_LANES = 32               # a multiple of 32 (the ranks' bit words)
_SHARE = 64                   # queue entries per lane the pool is sized for
_SLOW = 8                     # the slow pass's pool is this many times smaller
_RUNNING, _STOPPED, _IDLE = -1.0, -2.0, -3.0   # lane outcome codes (lifetimes are >= 0)
ROUND = 4                     # steps between refills
ONE_LOOP = 1 << 17            # queues up to this length: both passes in one loop


def pool_size(entries: int, lanes: int) -> int:
    """Lanes for a queue of ``entries``: about entries / 64, a power of two in
    [MIN_LANES, max(lanes, MIN_LANES)] (static)."""
    top = max(MIN_LANES, 1 << (max(lanes, 1).bit_length() - 1))
    want = max(MIN_LANES, min(top, -(-entries // _SHARE)))
    return min(top, 1 << (want - 1).bit_length())


def _phases(table, qi, qj, horizon, count, tol, state, first: int, last: int, pool: int,
            fast: int, max_steps: int, slow: bool):
    """Run phases ``first``..``last`` (0: the fast pass over the queue, 1: the slow pass
    over the deferred list) in one ``while_loop`` with ``pool`` lanes.

    ``state`` = (out, evals, deferred, n_deferred, failed) over the P queue entries, in
    and out. ``slow``: whether a slow pass exists (else a pair stopped at ``fast`` fails).
    """
    p = qi.shape[0]
    dtype = table.dtype
    ellipses = table.shape[0] > UAV_ROWS

    def body(c):
        phase, ptr, e, live, outcome, used, lane, (out, evals, deferred, n_def, failed) = c
        fin, stop = outcome >= 0, outcome == _STOPPED
        slot = jnp.where(fin, e, p)                    # retire last round's outcomes
        out = out.at[slot].set(outcome, mode="drop")
        evals = evals.at[slot].set(used + phase * FAST_STEPS, mode="drop")
        # stopped at the cap: deferred to the slow pass (phase 0), else failed
        defer = stop & (phase == 0) if slow else jnp.zeros_like(stop)
        rank, n_new = ranks(defer)
        deferred = deferred.at[jnp.where(defer, n_def + rank, p)].set(e, mode="drop")
        n_def = n_def + n_new
        failed = failed.at[jnp.where(stop & ~defer, e, p)].set(True, mode="drop")
        live = live & ~(fin | stop)
        switch = (ptr >= jnp.where(phase == 0, count, n_def)) & ~jnp.any(live)
        phase = jnp.where(switch, phase + 1, phase)    # past ``last``: done
        ptr = jnp.where(switch, 0, ptr)
        n_src = jnp.where(phase > last, 0, jnp.where(phase == 0, count, n_def))
        take, k, ptr = refill(~live, ptr, n_src)
        k = jnp.minimum(k, p - 1)
        e = jnp.where(take, jnp.where(phase == 0, k, deferred[k]), e)
        cols = jnp.take(table, qi[e], axis=1), jnp.take(table, qj[e], axis=1), horizon[e]
        lane = tree_select(take, initial_lane(pair_from_columns(*cols)), lane)
        live = live | take
        outcome = jnp.where(live, _RUNNING, _IDLE)
        cap = jnp.where(phase == 0, fast, max_steps)

        def steps(orbits, arcs):   # ROUND steps; a lane that is done runs on, its outcome kept
            def inner(_, c):
                lane, outcome, used = c
                lane, done, value = advance(lane, pair_from_columns(*cols, orbits), tol, arcs)
                running = outcome == _RUNNING
                outcome = jnp.where(running & done, value,
                                    jnp.where(running & (lane.steps >= cap), _STOPPED, outcome))
                return lane, outcome, jnp.where(running, lane.steps, used)

            def run(c):
                lane, outcome, used = c
                if ellipses:   # a side without orbit derives its anchors inside
                    lane = lane._replace(state=_drop_anchors(lane.state, orbits))
                lane, outcome, used = jax.lax.fori_loop(0, ROUND, inner, (lane, outcome, used))
                if ellipses:   # back to one lane layout: every side's anchors
                    s = lane.state
                    full = dict(zip(("oix", "oiy", "ojx", "ojy"),
                                    anchors(s, pair_from_columns(*cols))))
                    lane = lane._replace(state=s._replace(**full))
                return lane, outcome, used
            return run

        # the compiled forms of a round, chosen once a round (a branch per step costs
        # its operand copies every step): the fast pass by the kinds of motion its lanes
        # need (the queue is ordered by kind, the ellipse UAV first: most rounds need
        # the ellipse motion on no side or on side i only), the slow pass (about 1 % of
        # the pairs, the arc bound on) in one form
        both = (True, True)
        forms = ([steps((False, False), False), steps((True, False), False),
                  steps(both, False)] if ellipses else [steps(both, False)]) \
            if first == 0 else []
        if last == 1:
            forms.append(steps(both, True))
        if len(forms) == 1:
            lane, outcome, used = forms[0]((lane, outcome, used))
        else:
            if ellipses:
                on_i = jnp.any(live & (cols[0][UAV_ROWS] > 0))
                on_j = jnp.any(live & (cols[1][UAV_ROWS] > 0))
                kind = jnp.where(on_j, 2, jnp.where(on_i, 1, 0))
            else:
                kind = jnp.zeros((), jnp.int32)
            kind = jnp.where(phase == 1, len(forms) - 1, kind) if last == 1 else kind
            lane, outcome, used = jax.lax.switch(kind, forms, (lane, outcome, used))
        return (phase, ptr, e, live, outcome, used, lane,
                (out, evals, deferred, n_def, failed))

    e0 = jnp.zeros(pool, jnp.int32)
    lane0 = initial_lane(pair_of(table, qi[e0], qj[e0], horizon[e0]))
    zero = jnp.zeros((), jnp.int32)
    carry = (zero + first, zero, e0, jnp.zeros(pool, bool), jnp.full(pool, _IDLE, dtype),
             lane0.steps, lane0, state)
    return jax.lax.while_loop(lambda c: c[0] <= last, body, carry)[-1]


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

    Queues up to :data:`ONE_LOOP` entries run both passes in one ``while_loop`` (one
    loop; each round a ``lax.switch`` picks the slow pass's form, with the arc bound, or
    the fast pass's, without: a ``lax.cond`` inside every step instead cost 1.7x at
    N = 1000 in its operand copies), which halves the compile time, with an eighth of
    the lanes; longer ones give the slow pass
    its own loop with an eighth of the lanes, so that its last few long pairs do not drag
    the whole pool.
    """
    p = qi.shape[0]
    dtype = table.dtype
    horizon = jnp.broadcast_to(jnp.asarray(horizon, dtype), (p,))
    count = jnp.minimum(jnp.asarray(count, jnp.int32), p)
    pool = pool_size(p, lanes)
    fast = min(FAST_STEPS, max_steps)
    slow = max_steps > FAST_STEPS
    state = (jnp.zeros(p, dtype), jnp.zeros(p, jnp.int32), jnp.zeros(p, jnp.int32),
             jnp.zeros((), jnp.int32), jnp.zeros(p, bool))
    qi, qj = _oriented(table, qi, qj)
    perm = never = None
    if table.shape[0] > UAV_ROWS:
        qi, qj, horizon, perm, count, never = _by_kind(table, qi, qj, horizon, count)
    args = (table, qi, qj, horizon, count, tol)
    if slow and p > ONE_LOOP:
        state = _phases(*args, state, 0, 0, pool, fast, max_steps, slow)
        state = _phases(*args, state, 1, 1, max(MIN_LANES, pool // _SLOW), fast, max_steps, slow)
    else:
        # the one pool also runs the slow pass, whose few long pairs would drag a pool
        # sized for the fast pass (measured at N = 10^4: 2.4x slower with 2048 lanes)
        one = max(MIN_LANES, pool // _SLOW) if slow else pool
        state = _phases(*args, state, 0, 1 if slow else 0, one, fast, max_steps, slow)
    out, evals, _, _, failed = state
    out = jnp.where(failed, jnp.nan, out)
    evals = jnp.where(failed, fast + (max_steps if slow else 0), evals)
    status = jnp.where(failed, jnp.int8(Status.MAX_STEPS), jnp.int8(Status.OK))
    if never is not None:
        out = jnp.where(never, jnp.inf, out)
    if perm is not None:
        out, status, evals = (jnp.zeros_like(a).at[perm].set(a) for a in (out, status, evals))
    return out, status, evals


def _drop_anchors(state, orbits):
    """The state without the anchor offsets of the sides run without orbit."""
    keep_i, keep_j = orbits
    return state._replace(**({} if keep_i else dict(oix=None, oiy=None)),
                          **({} if keep_j else dict(ojx=None, ojy=None)))


def _oriented(table, qi, qj):
    """Each pair as (side i, side j) by the two UAVs' data, not by their indices: an
    ellipse UAV on side i in a mixed pair, else the UAV with the smaller (x, y, z) first
    (ties, UAVs at one position: the smaller index). A pair's arithmetic, and so its
    bits, then do not change when the swarm is relabelled, shuffled or cut."""
    x, y, z = table[0], table[1], table[2]
    xi, xj, yi, yj, zi, zj = x[qi], x[qj], y[qi], y[qj], z[qi], z[qj]
    swap = (xi > xj) | ((xi == xj) & ((yi > yj) | ((yi == yj) & (zi > zj))))
    if table.shape[0] > UAV_ROWS:
        on = table[UAV_ROWS] > 0
        oi, oj = on[qi], on[qj]
        swap = (oj & ~oi) | ((oi == oj) & swap)
    return jnp.where(swap, qj, qi), jnp.where(swap, qi, qj)


def _by_kind(table, qi, qj, horizon, count):
    """The queue (:func:`_oriented`: the ellipse UAV first in a mixed pair) ordered by how
    many of a pair's UAVs fly ellipses (0, 1, 2; stable), so that lanes mostly share one
    motion (:func:`~llt_jax.engine.pair.state_at`), and the pairs that
    :func:`~llt_jax.engine.bounds.orbit_bound` proves never leave the range behind them,
    out of the solve (no evaluation: a pair of ellipses whose discs reach past the range
    would otherwise step through the whole horizon). Returns (qi, qj, horizon, perm,
    count, never): entry k of the new queue is entry perm[k] of the old, ``count`` the
    entries to solve, ``never`` (P,) the proven ones (lifetime +inf)."""
    on = table[UAV_ROWS] > 0
    kind = on[qi].astype(jnp.int32) + on[qj].astype(jnp.int32)
    real = jnp.arange(qi.shape[0]) < count
    # the motion rows alone: the ellipses' series would be gathered for nothing
    head = table[:UAV_ROWS + ORBIT_ROWS]
    c = pair_of(head, qi, qj, horizon)
    never = real & orbit_bound(c, c.r)
    kind = jnp.where(never, 3, jnp.where(real, kind, 4))
    perm = jnp.argsort(kind, stable=True)
    return qi[perm], qj[perm], horizon[perm], perm, count - jnp.sum(never, dtype=count.dtype), \
        never[perm]
