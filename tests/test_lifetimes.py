"""The engine against the independent float64 reference, closed forms and invariances."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import random_uavs, swarm_of

import llt_jax
import reference as ref
import llt_jax.scenarios
from llt_jax import Swarm, lifetime_matrix, lifetime_pairs, pair_lifetime

R = 800.0


def same(a, b, atol=1e-9):
    """Equal 0 / inf structure and finite values within atol (compiled kernels may differ
    by a few ulps)."""
    a, b = np.asarray(a), np.asarray(b)
    return (np.array_equal(np.isinf(a), np.isinf(b)) and np.array_equal(a == 0, b == 0)
            and np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=0, atol=atol))


def linked_pairs(m):
    i, j = np.nonzero(np.triu(np.asarray(m) > 0, 1))
    return list(zip(i, j))


def check_against_reference(uavs, m, comm_range=R, horizon=600.0, atol=1e-6, limit=None):
    m = np.asarray(m)
    n = len(uavs)
    checked = 0
    for i in range(n):
        for j in range(i + 1, n):
            r = comm_range if np.ndim(comm_range) == 0 else min(comm_range[i], comm_range[j])
            want = ref.first_break(uavs[i], uavs[j], r, horizon)
            got = m[i, j]
            if math.isinf(want):
                assert math.isinf(got), (i, j, got)
            else:
                assert abs(got - want) <= atol, (i, j, got, want)
            checked += want > 0
            if limit and checked >= limit:
                return checked
    return checked


@pytest.mark.parametrize("states", [(-1, 1), (0, 1), (0,)], ids=["arc-arc", "arc-straight",
                                                                  "straight-straight"])
def test_report_cases_against_reference(states):
    rng = np.random.default_rng(len(states) * 7 + states[0])
    if states == (0, 1):   # one UAV of each kind in every pair
        uavs = random_uavs(rng, 4, 1200, states=(1, -1)) + random_uavs(rng, 4, 1200, states=(0,))
        uavs = [uavs[k] for k in (0, 4, 1, 5, 2, 6, 3, 7)]
    else:
        uavs = random_uavs(rng, 8, 1200, states=states)
    m = lifetime_matrix(swarm_of(uavs), R, 600.0)
    assert check_against_reference(uavs, m) >= 6


def test_straight_pairs_closed_form():
    rng = np.random.default_rng(3)
    uavs = random_uavs(rng, 12, 1500, states=(0,), climb=3.0)
    m = np.asarray(lifetime_matrix(swarm_of(uavs), R, 1e6))
    n_checked = 0
    for i, j in linked_pairs(m):
        want = ref.straight_pair_break(uavs[i], uavs[j], R)
        assert abs(m[i, j] - want) <= 1e-6 * max(1.0, want)
        n_checked += 1
    assert n_checked >= 10


def test_climb_and_altitude():
    rng = np.random.default_rng(11)
    uavs = random_uavs(rng, 8, 900, climb=4.0, altitude=(0, 700))
    m = lifetime_matrix(swarm_of(uavs), R, 600.0)
    assert check_against_reference(uavs, m) >= 6
    # the altitude difference alone can break a link the report's 2-D distance keeps
    a = ref.uav((0, 0, 0), 0, 0.0, heading=0.0)
    b = ref.uav((100, 0, 0), 0, 0.0, heading=0.0, climb_rate=10.0)
    got = float(lifetime_matrix(swarm_of([a, b]), R)[0, 1])
    assert abs(got - math.sqrt(R ** 2 - 100 ** 2) / 10.0) < 1e-9


def test_per_uav_ranges():
    rng = np.random.default_rng(5)
    uavs = random_uavs(rng, 8, 1000)
    ranges = rng.uniform(500, 900, 8)
    m = lifetime_matrix(swarm_of(uavs), ranges, 600.0)
    assert check_against_reference(uavs, m, comm_range=ranges) >= 4


def test_grazing_pairs_report_first_exit():
    pairs = ref.grazing_swarm(n=8)
    uavs = [u for p in pairs for u in (p["a"], p["b"])]
    m = np.asarray(lifetime_matrix(swarm_of(uavs), R))
    for k, p in enumerate(pairs):
        assert 0.01 <= p["depth"] <= 0.21 and p["duration"] < 1.0
        assert abs(m[2 * k, 2 * k + 1] - p["t_exit"]) < 1e-6, p


def test_special_pairs():
    still = ref.uav((0, 0, 100), 0, 0.0, heading=0.0)
    same = [ref.uav((0, 0, 100), 1, 30.0, center=(0, 200), radius=200.0),
            ref.uav((0, 0, 100), 1, 30.0, center=(0, 200), radius=200.0)]   # coincident
    twin = [ref.uav((0, 0, 100), -1, 25.0, center=(0, -700), radius=700.0),
            ref.uav((300, 0, 100), -1, 25.0, center=(300, -700), radius=700.0)]  # identical motion
    at_range = [still, ref.uav((R, 0, 100), 0, 0.0, heading=0.0)]
    cases = {"coincident": (same, math.inf), "identical motion": (twin, math.inf),
             "zero speed": ([still, ref.uav((10, 0, 100), 0, 0.0, heading=1.0)], math.inf),
             "exactly at range": (at_range, 0.0)}
    for name, (pair, want) in cases.items():
        m = np.asarray(lifetime_matrix(swarm_of(pair), R))
        assert m[0, 1] == want and m[1, 0] == want, name
        assert np.all(np.isinf(np.diag(m))), name
    # a straight UAV leaving a hovering one: closed form 790 / 20 s
    m = lifetime_matrix(swarm_of([still, ref.uav((10, 0, 100), 0, 20.0, heading=0.0)]), R)
    assert abs(float(m[0, 1]) - 39.5) < 1e-9


def test_horizon_gives_inf():
    a = ref.uav((0, 0, 0), 0, 0.0, heading=0.0)
    b = ref.uav((0, 0, 0), 0, 10.0, heading=0.0)   # breaks at 80 s
    s = swarm_of([a, b])
    assert math.isinf(float(lifetime_matrix(s, R, 79.0)[0, 1]))
    assert abs(float(lifetime_matrix(s, R, 81.0)[0, 1]) - 80.0) < 1e-9


def advance(swarm, s):
    """Every UAV moved on by s seconds along its own motion."""
    return Swarm(llt_jax.positions(swarm, s),
                 swarm.heading + swarm.curvature * swarm.speed * s,
                 swarm.speed, swarm.curvature, swarm.climb_rate)


def test_invariances():
    swarm = llt_jax.scenarios.standard_swarm(120, key=4, climb_rate=2.0)
    m = np.asarray(lifetime_matrix(swarm, R, 3000.0))
    assert np.array_equal(m, m.T)
    finite = np.isfinite(m) & (m > 0)
    # rigid motion of the whole swarm: rotation about z plus translation
    th = 0.7
    rot = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    moved = swarm._replace(position=np.asarray(swarm.position) @ rot.T + [1234.0, -567.0, 89.0],
                           heading=swarm.heading + th)
    m2 = np.asarray(lifetime_matrix(moved, R, 3000.0))
    assert np.allclose(m2[finite], m[finite], rtol=0, atol=1e-6)
    assert np.array_equal(m2 == 0, m == 0) and np.array_equal(np.isinf(m2), np.isinf(m))
    # scaling every length and speed by k keeps every lifetime
    k = 2.5
    scaled = Swarm(swarm.position * k, swarm.heading, swarm.speed * k, swarm.curvature / k,
                   swarm.climb_rate * k)
    m3 = np.asarray(lifetime_matrix(scaled, R * k, 3000.0))
    assert np.allclose(m3[finite], m[finite], rtol=1e-9, atol=1e-6)
    # advancing every UAV by s < LLT lowers those lifetimes by s
    s = 3.0
    later = np.asarray(lifetime_matrix(advance(swarm, s), R, 3000.0 - s))
    keep = finite & (m > s + 1e-3)
    assert keep.sum() > 100
    assert np.allclose(later[keep], m[keep] - s, rtol=0, atol=1e-6)


@pytest.mark.slow
def test_i_j_swap_and_pairs_api():
    swarm = llt_jax.scenarios.standard_swarm(80, key=9)
    m = np.asarray(lifetime_matrix(swarm, R))
    i, j = np.nonzero(np.ones_like(m, bool))
    pairs = np.c_[i, j]
    got = np.asarray(lifetime_pairs(swarm, pairs, R)).reshape(m.shape)
    assert same(got, m)
    assert same(got, got.T)   # (i, j) and (j, i) are solved separately here
    one = pair_lifetime(jax.tree_util.tree_map(lambda a: a[3], swarm),
                        jax.tree_util.tree_map(lambda a: a[int(np.argmax(m[3] < np.inf))], swarm),
                        R)
    assert float(one) == m[3, int(np.argmax(m[3] < np.inf))]


def test_random_swarm_against_reference_sample():
    rng = np.random.default_rng(21)
    uavs = random_uavs(rng, 30, 2500, climb=1.0)
    m = lifetime_matrix(swarm_of(uavs), R, 600.0)
    assert check_against_reference(uavs, m, limit=25) >= 25


@pytest.mark.slow
def test_float32_accuracy(float32):
    rng = np.random.default_rng(8)
    uavs = random_uavs(rng, 24, 2000)
    s32 = swarm_of(uavs)
    assert s32.position.dtype == jnp.float32
    m = np.asarray(lifetime_matrix(s32, R, 600.0))
    assert m.dtype == np.float32
    n_checked = 0
    for i, j in linked_pairs(m):
        want = ref.first_break(uavs[i], uavs[j], R, 600.0)
        if math.isinf(want):
            assert math.isinf(m[i, j])
            continue
        # transversal crossings: |d'(t*)| well away from 0
        t = np.array([want - 1e-3, want + 1e-3])
        rate = np.diff(ref.distance(uavs[i], uavs[j], t))[0] / 2e-3
        if rate > 0.5:
            assert abs(m[i, j] - want) <= 1e-3, (i, j, m[i, j], want)
            n_checked += 1
        if n_checked >= 20:
            break
    assert n_checked >= 15


@pytest.mark.slow
def test_buffer_overflow_is_loud_and_nan_not_wrong():
    swarm = llt_jax.scenarios.standard_swarm(60, key=2)
    full = np.asarray(lifetime_matrix(swarm, R))
    with pytest.raises(llt_jax.SolveError, match="capacity=10"):
        lifetime_matrix(swarm, R, capacity=10)
    short, status = lifetime_matrix(swarm, R, capacity=10, on_failure="ignore",
                                    return_status=True)
    short, status = np.asarray(short), np.asarray(status)
    off = ~np.eye(60, dtype=bool)
    unknown = np.isnan(short)
    assert unknown[off].sum() > 0 and np.all(np.isinf(np.diag(short)))
    assert np.all(status[unknown] == llt_jax.Status.OVERFLOW)
    assert np.all(status[~unknown] == llt_jax.Status.OK)
    assert same(short[~unknown], full[~unknown])   # what was solved is right
    pairs = np.argwhere(np.triu(full > 0, 1))
    with pytest.raises(llt_jax.SolveError, match="capacity"):
        lifetime_pairs(swarm, pairs, R, capacity=10)
    with pytest.warns(RuntimeWarning, match="capacity"):
        some, st = lifetime_pairs(swarm, pairs, R, capacity=10, on_failure="warn",
                                  return_status=True)
    some, st = np.asarray(some), np.asarray(st)
    solved = ~np.isnan(some)
    assert solved.sum() == 10 and np.all(st[~solved] == llt_jax.Status.OVERFLOW)
    assert same(some[solved], full[pairs[solved, 0], pairs[solved, 1]])


@pytest.mark.slow
def test_links_coo_matches_dense():
    swarm = llt_jax.scenarios.standard_swarm(400, key=12, climb_rate=1.0)
    ranges = np.random.default_rng(0).uniform(600, 900, 400)
    m = np.asarray(lifetime_matrix(swarm, ranges))
    pairs, llt = llt_jax.lifetime_links(swarm, ranges)
    pairs, llt = np.asarray(pairs), np.asarray(llt)
    want = np.argwhere(np.triu(m > 0, 1))
    assert np.all(pairs[:, 0] < pairs[:, 1])
    assert sorted(map(tuple, pairs)) == sorted(map(tuple, want))   # brute-force N^2 links
    assert same(llt, m[pairs[:, 0], pairs[:, 1]])


@pytest.mark.slow
def test_under_jit_and_bucketing():
    swarm = llt_jax.scenarios.standard_swarm(50, key=1)
    eager = np.asarray(lifetime_matrix(swarm, R))
    jitted = np.asarray(jax.jit(lambda s: lifetime_matrix(s, R))(swarm))
    # different buffer and pool sizes: each pair's solve depends on that pair alone, but
    # XLA's code for other shapes may round differently (a few ulps, amplified by Newton)
    assert same(eager, jitted)
    # 50 and 52 UAVs share one padded size, hence one compiled kernel
    from llt_jax.batching import bucket
    assert bucket(50) == bucket(52)
    assert all(n <= bucket(n) <= max(64, 2 * n) for n in range(1, 1025))
    assert all(n <= bucket(n) <= 1.13 * n for n in range(1025, 50000, 37))
    assert len({bucket(n) for n in range(1, 1025)}) == 5   # few kernels for small swarms


def test_evaluation_counts_are_few():
    swarm = llt_jax.scenarios.standard_swarm(300, key=0)
    m, e = lifetime_matrix(swarm, R, return_evaluations=True)
    m, e = np.asarray(m), np.asarray(e)
    linked = np.triu(m > 0, 1)
    assert np.all(e[linked] >= 1) and np.all(e[~linked & np.triu(np.ones_like(linked), 1)] == 0)
    assert np.median(e[linked]) <= 8


@pytest.mark.slow
def test_per_pair_horizon():
    swarm = llt_jax.scenarios.standard_swarm(60, key=6)
    m = np.asarray(lifetime_matrix(swarm, R))
    i, j = np.nonzero(np.triu(m > 0, 1))
    pairs = np.c_[i, j]
    cut = np.where(np.arange(len(i)) % 2 == 0, 0.5, 2.0) * np.where(np.isfinite(m[i, j]),
                                                                     m[i, j], 100.0)
    got = np.asarray(lifetime_pairs(swarm, pairs, R, cut))
    want = np.where(m[i, j] < cut, m[i, j], np.inf)
    assert np.allclose(got[np.isfinite(want)], want[np.isfinite(want)], atol=1e-9)
    assert np.array_equal(np.isinf(got), np.isinf(want))
    with pytest.raises(ValueError, match="horizon"):
        lifetime_pairs(swarm, pairs, R, -cut)


def test_grazing_pairs_with_both_uavs_on_arcs():
    """The same grazing pairs with the slow UAV on a 1e6 m arc instead of a line, so the
    arc/disc bound of small lane pools is in play; the first exit moves by < 1e-8 s."""
    pairs = ref.grazing_swarm(n=8)
    uavs = []
    for p in pairs:
        b = p["b"]
        rad = 1e6
        left = np.array([-np.sin(b["heading"]), np.cos(b["heading"])])
        centre = np.asarray(b["position"][:2]) + rad * left
        uavs += [p["a"], ref.uav(b["position"], 1, b["speed"], center=tuple(centre), radius=rad,
                                 climb_rate=b.get("climb_rate", 0.0))]
    m = np.asarray(lifetime_matrix(swarm_of(uavs), R))
    for k, p in enumerate(pairs):
        assert abs(m[2 * k, 2 * k + 1] - p["t_exit"]) < 1e-6, p


@pytest.mark.slow
def test_circling_pairs_long_horizon_against_reference():
    """Arc/arc pairs that stay linked for minutes (the slow tail of the solver)."""
    rng = np.random.default_rng(17)
    uavs = random_uavs(rng, 10, 700, states=(-1, 1), radius=(50, 250))
    m = np.asarray(lifetime_matrix(swarm_of(uavs), R, 1500.0))
    long = [(i, j) for i, j in linked_pairs(m) if 60 < m[i, j] < 1500]
    assert len(long) >= 3
    for i, j in long[:4]:
        want = ref.first_break(uavs[i], uavs[j], R, 1500.0)
        assert abs(m[i, j] - want) < 1e-6, (i, j, m[i, j], want)


@pytest.mark.slow
def test_nearly_straight_equal_turn_rates(float32):
    """Two UAVs with the same tiny curvature (radius 1e12 m) behave as straight ones,
    in float32 too: the circle bound must not lose them to cancellation."""
    a = dict(position=[0.0, 0.0, 100.0], heading=0.0, speed=20.0)
    b = dict(position=[100.0, 0.0, 100.0], heading=0.0, speed=30.0)
    for kappa in (0.0, 1e-12):
        s = Swarm.create([a["position"], b["position"]], [0.0, 0.0], [20.0, 30.0],
                         [kappa, kappa * 20.0 / 30.0])   # equal turn rates kappa V
        got = float(lifetime_matrix(s, R)[0, 1])
        assert abs(got - 70.0) < 1e-3, (kappa, got)   # (800 - 100) / (30 - 20)
