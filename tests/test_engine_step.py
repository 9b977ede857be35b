"""llt_jax.engine.step: ``advance`` iterated from ``initial_lane`` finds the first crossing.

The reference crossing comes from dense sampling of the reference motions (2 cm of
distance between samples) and ``brentq`` (:mod:`ellipse_reference`); grazing pairs from
:func:`reference.grazing_swarm` leave range for well under a second. Every solve here runs
through one jitted loop per table layout (with and without ellipse rows), the arc/disc
bound switched by a traced flag.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ellipse_reference as er
import engine_cases as cases
import reference as ref
from llt_jax import Swarm, lifetime_pairs
from llt_jax.engine.pair import pair_of
from llt_jax.engine.step import advance, initial_lane

jax.config.update("jax_enable_x64", True)

R = 800.0          # m
TOL = 0.01         # m
H = 300.0          # s
MAX_EVALS = 4096


@jax.jit
def solve(table, horizon, arcs):
    """First crossings of the pairs (2k, 2k + 1) of a UAV table by iterating ``advance``
    until each lane reports finished (its first report is kept). Returns (value,
    finished, steps)."""
    i = jnp.arange(0, table.shape[1], 2)
    c = pair_of(table, i, i + 1, horizon)

    def body(carry):
        lane, done, value, k = carry
        lane, fin, v = advance(lane, c, TOL, arcs)
        return lane, done | fin, jnp.where(done, value, v), k + 1

    lane = initial_lane(c)
    carry = (lane, jnp.zeros(i.shape, bool), jnp.full(i.shape, jnp.nan), 0)
    _, done, value, k = jax.lax.while_loop(
        lambda c: (c[3] < MAX_EVALS) & ~jnp.all(c[1]), body, carry)
    return value, done, k


def run(pairs, horizon=H, arcs=False, ranges=R, axes=True):
    """:func:`solve` on up to BATCH pairs."""
    k = len(pairs)
    value, done, _ = solve(cases.pair_table(pairs, ranges, axes),
                           cases.padded(np.broadcast_to(horizon, (k,))), jnp.asarray(arcs))
    assert np.all(np.asarray(done))
    return np.asarray(value)[:k]


def linked_pairs(seed, kinds, per_kind):
    """Random pairs of ``kinds`` linked at t = 0 (d < R)."""
    rng = np.random.default_rng(seed)
    out = []
    for kind in kinds:
        while sum(1 for _ in out if _[2] == kind) < per_kind:
            a, b = cases.random_pair(rng, kind, spread=500.0)
            if er.distance(a, b, [0.0])[0] < R - 1.0:
                out.append((a, b, kind))
    return [(a, b) for a, b, _ in out]


@pytest.fixture(scope="module")
def mixed():
    """Linked pairs of every kind and their reference first crossings."""
    pairs = linked_pairs(3, cases.KINDS, 3)
    uavs = [u for p in pairs for u in p]
    crossings = er.first_crossings(uavs, R, H, pairs=[(2 * k, 2 * k + 1)
                                                      for k in range(len(pairs))])
    return pairs, [crossings[(2 * k, 2 * k + 1)] for k in range(len(pairs))]


def test_first_crossing_matches_reference(mixed):
    pairs, crossings = mixed
    plain, arcs = run(pairs), run(pairs, arcs=True)
    finite = 0
    for k, c in enumerate(crossings):
        if math.isinf(c.time):
            if c.peak < -TOL:               # never within tol of the range
                assert math.isinf(plain[k]) and math.isinf(arcs[k]), (k, plain[k], c)
            continue
        assert c.peak < -0.05, (k, c)       # no near-graze before (the reference resolves it)
        if abs(c.rate) > 0.05:              # transversal: the time is well conditioned
            finite += 1
            assert abs(plain[k] - c.time) < 1e-9, (k, plain[k], c)
            assert abs(arcs[k] - c.time) < 1e-9, (k, arcs[k], c)
    assert finite >= len(pairs) // 2


def test_horizon_cuts_the_search(mixed):
    """+inf when the crossing lies beyond the horizon; the crossing itself when the
    horizon is just past it (a crossing inside the last step is a crossing)."""
    pairs, crossings = mixed
    pick = [k for k, c in enumerate(crossings)
            if math.isfinite(c.time) and c.time > 1.0 and abs(c.rate) > 0.05]
    sub = [pairs[k] for k in pick]
    times = np.array([crossings[k].time for k in pick])
    assert np.all(np.isinf(run(sub, horizon=0.5 * times)))
    got = run(sub, horizon=times + 1e-3)
    np.testing.assert_allclose(got, times, rtol=0, atol=1e-9)


def test_grazing_excursions_are_found():
    """Excursions 1-20 cm deep lasting 0.05-0.9 s: the first exit, not the later one."""
    swarm = ref.grazing_swarm(n=6, comm_range=R, seed=4)
    pairs = [(g["a"], g["b"]) for g in swarm]
    want = np.array([g["t_exit"] for g in swarm])
    for arcs in (False, True):
        got = run(pairs, horizon=want + 100.0, arcs=arcs, axes=False)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_circling_within_range_is_never_broken():
    rng = np.random.default_rng(9)
    p = np.array([0.0, 0.0, 100.0])
    pairs = [(cases.arc(rng, p, 1, 20.0, 150.0), cases.arc(rng, p + [100, 0, 0], -1, 30.0, 90.0)),
             (cases.arc(rng, p, 1, 30.0, 900.0, angle=1.0),
              cases.arc(rng, p + [300, 0, 0], 1, 30.0, 900.0, angle=1.0))]
    assert np.all(np.isinf(run(pairs, horizon=1e6, axes=False)))


def test_range_itself_stops_at_once():
    """DESIGN.md: linked means d < r. The engine's own loop, started on a pair exactly r
    apart and receding (the queue only takes linked pairs; the front end sorts them
    out), stops at t = 0."""
    a = ref.uav((0.0, 0.0, 100.0), 0, 20.0, heading=math.pi)
    b = ref.uav((R, 0.0, 100.0), 0, 0.0, heading=0.0)
    assert 0.0 <= run([(a, b)], axes=False)[0] < 1e-9


@pytest.mark.slow
def test_range_itself_is_not_linked():
    """Through the front end: a pair exactly r apart has lifetime 0 whether it approaches
    or recedes; a hair inside r it is linked."""
    position = np.array([[0.0, 0.0, 100.0], [R, 0.0, 100.0], [R - 1e-6, 0.0, 100.0]])
    for heading, receding in ((0.0, False), (math.pi, True)):
        swarm = Swarm.create(position, [heading, 0.0, 0.0], [20.0, 0.0, 0.0])
        got = np.asarray(lifetime_pairs(swarm, [[0, 1], [0, 2]], R, H))
        assert got[0] == 0.0
        want = 1e-6 / 20.0 if receding else (2 * R - 1e-6) / 20.0
        assert got[1] == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_every_crossing_refines_each_crossing_in_a_few_evaluations():
    """Newton closing in on a root from one side (the bracket does not shrink from the
    other) must not be interrupted by bisections, and an evaluation that lands on the
    root is pushed across it: on a mixed swarm (ellipses, arcs, straights; 91 pairs over
    400 s), each crossing takes at most 5 evaluations from the one that closes its
    bracket to its report (the halving-of-the-bracket rule took up to 42)."""
    from llt_jax import swarm_terms
    from llt_jax.engine.step import advance_every
    from llt_jax.engine.table import solver_table
    from test_engine_crossings import H as H_EVERY
    from test_engine_crossings import R as R_EVERY
    from test_engine_crossings import mixed_swarm

    swarm, _ = mixed_swarm(3)
    n = swarm.position.shape[0]
    table = jnp.asarray(solver_table(swarm, np.full(n, R_EVERY), swarm_terms(swarm)))
    i, j = (jnp.asarray(k) for k in np.triu_indices(n, 1))
    c = pair_of(table, i, j, jnp.full(i.shape, H_EVERY))

    @jax.jit
    def worst_refine(c):
        def body(carry):
            lane, worst, count, crossings, done, k = carry
            open_before = lane.t_hi < jnp.inf
            lane, found, at_end, _ = advance_every(lane, c, TOL)
            count = jnp.where(open_before | (lane.t_hi < jnp.inf) | found, count + 1, count)
            worst = jnp.where(found, jnp.maximum(worst, count), worst)
            crossings = crossings + (found & ~done)
            count = jnp.where(found, 0, count)
            return lane, worst, count, crossings, done | at_end, k + 1

        zero = jnp.zeros(i.shape, jnp.int32)
        carry = (initial_lane(c, every=True), zero, zero, zero, jnp.zeros(i.shape, bool), 0)
        out = jax.lax.while_loop(lambda s: ~jnp.all(s[4]) & (s[5] < MAX_EVALS), body, carry)
        return out[1], out[3], out[4]

    worst, crossings, done = (np.asarray(x) for x in worst_refine(c))
    assert done.all() and crossings.sum() >= 100
    assert worst.max() <= 5, np.bincount(worst)
