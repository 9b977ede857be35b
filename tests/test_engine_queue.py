"""llt_jax.engine.queue: the lane pool changes how the work is scheduled, never a bit.

One random swarm (arcs with small radii, straights, climbs), its linked pairs found by
brute force, padded into a long queue so that the pool size follows ``lanes``:
results must be bit-identical for other pool sizes, a permuted queue and swapped
pairs; ``max_steps`` turns exactly the pairs that need more evaluations into NaN /
MAX_STEPS; the padding past ``count`` stays 0 / OK / 0. The values themselves are
checked against the reference in test_engine_step (the same ``advance``) and here on a
sample.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ellipse_reference as er
import engine_cases as cases
from conftest import random_uavs, swarm_of
from llt_jax import Status
from llt_jax.ellipse import orbit_rows
from llt_jax.engine.pair import uav_table
from llt_jax.engine.queue import FAST_STEPS, ONE_LOOP, pool_size, solve_queue
from llt_jax.motion import kinematics

jax.config.update("jax_enable_x64", True)

R, H, TOL = 800.0, 600.0, 0.01
N = 60
P = 1 << 15          # queue length: pools of 64 (lanes >= 512) or 32 lanes (lanes = 256)

solve = jax.jit(solve_queue, static_argnames=("lanes", "max_steps"))


def linked(position, r=R):
    d = np.linalg.norm(position[:, None] - position[None], axis=-1)
    return np.nonzero(np.triu(d < r, 1))


def padded(qi, qj, size=P):
    pi, pj = np.zeros(size, np.int32), np.zeros(size, np.int32)
    pi[:qi.size], pj[:qj.size] = qi, qj
    return jnp.asarray(pi), jnp.asarray(pj)


def run(table, qi, qj, count, size=P, **kw):
    out = solve(table, *padded(qi, qj, size), count, H, TOL, **kw)
    return tuple(np.asarray(a) for a in out)


@pytest.fixture(scope="module")
def case():
    uavs = random_uavs(np.random.default_rng(0), N, 2500.0, radius=(40, 400), climb=1.0)
    swarm = swarm_of(uavs)
    qi, qj = linked(np.asarray(swarm.position))
    table = uav_table(kinematics(swarm), jnp.full(N, R))
    return uavs, table, qi, qj, run(table, qi, qj, qi.size)


def same(a, b):
    """Bit-identical, NaN included."""
    for x, y in zip(a, b):
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x.view(np.uint8), y.view(np.uint8))


def test_pool_sizes_differ_here():
    assert pool_size(P, 2048) // 8 == 64 and pool_size(P, 256) // 8 == 32


def test_padding_and_status(case):
    _, _, qi, _, (llt, status, evals) = case
    k = qi.size
    assert 200 < k < P
    assert np.all(llt[k:] == 0) and np.all(status[k:] == Status.OK) and np.all(evals[k:] == 0)
    assert np.all(status[:k] == Status.OK) and not np.any(np.isnan(llt[:k]))
    assert np.all(llt[:k] > 0) and np.all(evals[:k] >= 1)
    assert np.sum(evals[:k] > FAST_STEPS) >= 2       # some pairs went to the slow pass


def test_sample_matches_reference(case):
    """A few pairs, the slow-pass ones among them, against the reference crossing."""
    uavs, _, qi, qj, (llt, _, evals) = case
    pick = list(np.argsort(evals[:qi.size])[-3:]) + [0, 7, 19]
    got = er.first_crossings(uavs, R, H, pairs=[(int(qi[k]), int(qj[k])) for k in pick])
    for k in pick:
        c = got[(int(qi[k]), int(qj[k]))]
        assert c.peak < -0.05, c                       # no near-graze
        if math.isinf(c.time):
            assert math.isinf(llt[k])
        else:
            assert abs(llt[k] - c.time) < 1e-8, (k, llt[k], c)


def test_other_pool_size_is_bit_identical(case):
    _, table, qi, qj, base = case
    same(run(table, qi, qj, qi.size, lanes=256), base)


def test_order_and_orientation_do_not_change_a_bit(case):
    _, table, qi, qj, base = case
    k = qi.size
    perm = np.random.default_rng(5).permutation(k)
    llt, status, evals = run(table, qi[perm], qj[perm], k)
    same((llt[:k], status[:k], evals[:k]), tuple(a[:k][perm] for a in base))
    same(run(table, qj, qi, k), base)


@pytest.mark.parametrize("max_steps,limit", [
    (4, 4), pytest.param(40, FAST_STEPS + 40, marks=pytest.mark.slow)])
def test_max_steps_fails_exactly_the_long_pairs(case, max_steps, limit):
    """Without a slow pass (max_steps <= FAST_STEPS) a pair needing more than max_steps
    evaluations is NaN / MAX_STEPS; with one, a pair deferred to the slow pass fails when
    it needs more than max_steps there. Every other pair keeps its bits."""
    _, table, qi, qj, (llt0, _, ev0) = case
    k = qi.size
    llt, status, evals = (a[:k] for a in run(table, qi, qj, k, max_steps=max_steps))
    long = ev0[:k] > limit
    assert 0 < long.sum() < k, (max_steps, long.sum())
    assert np.all(status[long] == Status.MAX_STEPS) and np.all(np.isnan(llt[long]))
    assert np.all(evals[long] == min(max_steps, FAST_STEPS) + (max_steps > FAST_STEPS) * max_steps)
    assert np.all(status[~long] == Status.OK)
    same((llt[~long], evals[~long]), (llt0[:k][~long], ev0[:k][~long]))


@pytest.mark.slow
def test_other_layouts_are_bit_identical(case):
    """The fast pass alone in pools of 32 and 512 lanes; the two-loop form of queues longer
    than ONE_LOOP (its own pools of 2048 and 256 lanes) against the one-loop form."""
    _, table, qi, qj, base = case
    k = qi.size
    same(run(table, qi, qj, k, max_steps=FAST_STEPS, lanes=32),
         run(table, qi, qj, k, max_steps=FAST_STEPS))
    two = run(table, qi, qj, k, size=ONE_LOOP + 32)
    same(tuple(a[:k] for a in two), tuple(a[:k] for a in base))


@pytest.mark.slow
def test_ellipse_queue_is_stable_and_right():
    """With ellipses the doc promises a few ulps across pool sizes and orders (the
    compiled form of a round depends on the other lanes); values against the reference."""
    rng = np.random.default_rng(8)
    uavs = [u for kind in cases.KINDS for _ in range(3)
            for u in cases.random_pair(rng, kind, spread=500.0)]
    swarm = cases.engine_swarm(uavs)
    n = len(uavs)
    qi, qj = linked(np.asarray(swarm.position))
    table = uav_table(kinematics(swarm), jnp.full(n, R), orbit_rows(swarm, cases.ELLIPSE_TERMS))
    k = qi.size
    base = run(table, qi, qj, k)
    other = run(table, qj[::-1], qi[::-1], k, lanes=256)
    np.testing.assert_allclose(other[0][:k][::-1], base[0][:k], rtol=1e-13, atol=1e-13)
    got = er.first_crossings(uavs, R, H, pairs=list(zip(qi.tolist(), qj.tolist())))
    for e, (i, j) in enumerate(zip(qi, qj)):
        c = got[(int(i), int(j))]
        if math.isinf(c.time):
            assert math.isinf(base[0][e]) or c.peak > -TOL
        elif c.peak < -0.05 and abs(c.rate) > 0.05:
            assert abs(base[0][e] - c.time) < 1e-8, (i, j, base[0][e], c)
