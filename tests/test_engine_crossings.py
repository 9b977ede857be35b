"""The every-crossing mode of the engine (engine/step.advance_every, engine/crossings).

References: the first-crossing mode on the same pairs (lifetime_pairs: the first exit
of every-crossing mode must be the same crossing), dense sampling of the independent
float64 motion of tests/reference.py and tests/ellipse_reference.py refined by brentq
(every crossing, entries included), and the bound ``lower_bound`` against sampled
distances. Pool size and queue order must not change a bit.
"""

import math

import jax
import numpy as np
import pytest
from scipy.optimize import brentq

import ellipse_reference as er
import reference as ref
from llt_jax import EllipseAxes, Swarm, lifetime_pairs, swarm_terms
from llt_jax.engine.bounds import lower_bound
from llt_jax.engine.crossings import curved_pieces
from llt_jax.engine.pair import initial_state, pair_of, state_at
from llt_jax.engine.table import solver_table
from llt_jax.status import Status

jax.config.update("jax_enable_x64", True)

R = 600.0
H = 400.0
TOL = 0.01


def mixed_swarm(seed, n=14, side=1200.0):
    """A third ellipses (b/a 0.5-0.95, both senses), a third arcs, a third straights,
    some climbing; the engine fields and the reference dicts of the same motion."""
    rng = np.random.default_rng(seed)
    pos = np.c_[rng.uniform(0, side, (n, 2)), rng.uniform(50, 150, n)]
    head = rng.uniform(-np.pi, np.pi, n)
    speed = rng.uniform(8.0, 35.0, n)
    climb = np.where(rng.uniform(size=n) < 0.3, rng.uniform(-0.5, 0.5, n), 0.0)
    kind = np.arange(n) % 3
    a = np.where(kind == 0, rng.uniform(150.0, 400.0, n), 0.0)
    b = a * rng.uniform(0.5, 0.95, n)
    psi = rng.uniform(-np.pi, np.pi, n)
    sense = rng.choice([-1.0, 1.0], n)
    curv = np.where(kind == 0, sense / np.maximum(a, 1.0),
                    np.where(kind == 1, sense / rng.uniform(80.0, 600.0, n), 0.0))
    swarm = Swarm.create(pos, head, speed, curv, climb, ellipse=EllipseAxes(a, b, psi))
    # the engine re-derives an ellipse row's curvature from where it lies on its orbit
    uavs = []
    for k in range(n):
        if kind[k] == 0:
            uavs.append(er.ellipse_from_row(pos[k], head[k], int(sense[k]), a[k], b[k], psi[k],
                                            speed[k], climb[k]))
        else:
            uavs.append(ref.from_engine_fields(pos[k:k + 1], head[k:k + 1], speed[k:k + 1],
                                               curv[k:k + 1], climb[k:k + 1])[0])
    return swarm, uavs


@pytest.fixture(scope="module")
def case():
    swarm, uavs = mixed_swarm(3)
    n = swarm.position.shape[0]
    terms = swarm_terms(swarm)
    table = np.asarray(solver_table(swarm, np.full(n, R), terms))
    i, j = np.triu_indices(n, 1)
    return swarm, uavs, table, i, j, terms


def pieces(table, i, j, length, **kw):
    return curved_pieces(table[:, i], table[:, j], np.full(i.shape, length), tol=TOL, **kw)


def reference_crossings(a, b, r, t_end, dt=0.01):
    def gap(t):
        return er.distance(a, b, t) - r
    t = np.linspace(0.0, t_end, int(math.ceil(t_end / dt)) + 1)
    g = gap(t)
    change = np.flatnonzero((g[1:] < 0) != (g[:-1] < 0))
    return np.array([brentq(lambda x: float(gap(np.array([x]))[0]), t[c], t[c + 1],
                            xtol=1e-12, rtol=1e-15) for c in change]), g[0] < 0


def test_first_exit_equals_the_first_crossing_mode(case):
    swarm, _, table, i, j, terms = case
    res = pieces(table, i, j, H)
    assert np.all(res.status == Status.OK)
    llt = np.asarray(lifetime_pairs(swarm, np.c_[i, j], R, H, ellipse_terms=terms))
    linked = llt > 0
    assert linked.sum() >= 10 and np.isfinite(llt).sum() >= 5
    starts = res.at_start
    got = np.full(i.shape, 0.0)
    got[res.epoch[starts]] = np.where(res.at_end[starts], np.inf, res.b[starts])
    np.testing.assert_allclose(got, llt, rtol=1e-9, atol=1e-9)


def test_every_crossing_against_sampled_reference(case):
    _, uavs, table, i, j, _ = case
    res = pieces(table, i, j, H)
    seen = 0
    for e in range(i.shape[0]):
        want, inside = reference_crossings(uavs[i[e]], uavs[j[e]], R, H)
        sel = res.epoch == e
        got = np.sort(np.r_[res.a[sel & ~res.at_start], res.b[sel & ~res.at_end]])
        assert got.shape == want.shape, (e, got, want)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
        assert inside == bool(np.any(res.at_start[sel]))
        seen += want.size
    assert seen >= 15      # entries and exits both occur


def test_pool_size_and_queue_order_do_not_change_a_bit(case):
    _, _, table, i, j, _ = case
    base = pieces(table, i, j, H)
    small = pieces(table, i, j, H, lanes=32)
    perm = np.random.default_rng(1).permutation(i.shape[0])
    shuffled = pieces(table, i[perm], j[perm], H, lanes=64)
    for f in ("epoch", "a", "b", "at_start", "at_end"):
        assert np.array_equal(getattr(base, f), getattr(small, f))
    inv = np.argsort(perm)
    for e in range(i.shape[0]):
        mine = base.epoch == e
        theirs = shuffled.epoch == inv[e]
        assert np.array_equal(base.a[mine], shuffled.a[theirs])
        assert np.array_equal(base.b[mine], shuffled.b[theirs])
    assert np.array_equal(base.evaluations, shuffled.evaluations[inv])


def test_step_limit_is_reported(case):
    _, _, table, i, j, _ = case
    res = pieces(table, i, j, H, max_steps=3)
    assert np.any(res.status == Status.MAX_STEPS)
    assert np.all((res.status == Status.MAX_STEPS) | (res.evaluations <= 3))


def test_lower_bound_keeps_the_distance_above_its_level(case):
    """From every pair out of range at t = 0 (and at later states along the motion),
    the sampled reference distance stays above L on [0, h]."""
    swarm, uavs, table, i, j, _ = case
    c = pair_of(table, i, j, H)
    checked = 0
    for t0 in (0.0, 55.0, 170.0):
        s = initial_state(c) if t0 == 0 else state_at(c, np.full(i.shape, t0))
        d = np.sqrt(np.asarray(s.dx) ** 2 + np.asarray(s.dy) ** 2 + np.asarray(s.dz) ** 2)
        L = np.minimum(d, R) - 50.0
        h = np.asarray(lower_bound(s, c, L))
        for e in np.flatnonzero((d > L) & np.isfinite(h) & (h > 0))[:40]:
            tt = t0 + np.linspace(0.0, min(h[e], H), 400)
            dist = er.distance(uavs[i[e]], uavs[j[e]], tt)
            assert dist.min() >= L[e] - 1e-6, (e, t0, dist.min(), L[e])
            checked += 1
    assert checked >= 20


def test_settled_epochs_skip_the_lanes_and_match_the_reference(case):
    """Epochs whose first certified step covers them (in range, or out of it, throughout)
    take no evaluation; the sampled reference has no crossing on them, and the in-range
    ones come back as one whole piece."""
    _, uavs, table, i, j, _ = case
    length = 15.0
    res = pieces(table, i, j, length)
    settled = np.flatnonzero(res.evaluations == 0)
    whole = {e for e in res.epoch[res.at_start & res.at_end]}
    kinds = {"in": 0, "out": 0}
    for e in settled:
        want, inside = reference_crossings(uavs[i[e]], uavs[j[e]], R, length)
        assert want.size == 0, (e, want)
        sel = res.epoch == e
        if inside:
            assert e in whole and sel.sum() == 1 and res.a[sel][0] == 0.0
            assert res.b[sel][0] == length
            kinds["in"] += 1
        else:
            assert not sel.any()
            kinds["out"] += 1
    assert kinds["in"] >= 5 and kinds["out"] >= 5, kinds
    assert np.all(res.evaluations[np.setdiff1d(np.arange(i.shape[0]), settled)] >= 1)
