"""The large-swarm machinery: polynomial sincos, the division-free motion form, mask
ranks, the cell grid (against brute-force distances), pair lists against the dense
matrix on awkward swarms, pool-size and loop-layout independence, the spatial split."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import llt_jax
from llt_jax import Swarm, lifetime_links, lifetime_matrix, linked_pairs
from llt_jax.distributed import spatial_split
from llt_jax.engine import queue
from llt_jax.engine.pair import uav_table
from llt_jax.engine.prefix import compact, ranks
from llt_jax.engine.solve import owned_links
from llt_jax.motion import chord_velocity, displacement_velocity, kinematics
from llt_jax.trig import sincos

R, H = 800.0, 3600.0


def sorted_rows(pairs):
    pairs = np.asarray(pairs)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def brute_pairs(position, r=R):
    """(K, 2) pairs i < j with |p_i - p_j| < r, rows sorted, from all N^2 distances."""
    p = np.asarray(position, float)
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    return np.argwhere(np.triu(d2 < r * r, 1))


def links_equal_matrix(swarm, r=R, horizon=H):
    """lifetime_links gives exactly the linked pairs of lifetime_matrix (each once, i < j),
    with the same values."""
    m = np.asarray(lifetime_matrix(swarm, r, horizon))
    pairs, llt = (np.asarray(a) for a in lifetime_links(swarm, r, horizon))
    np.testing.assert_array_equal(sorted_rows(pairs), np.argwhere(np.triu(m > 0, 1)))
    np.testing.assert_array_equal(llt, m[pairs[:, 0], pairs[:, 1]])
    return m, pairs


def swarm_at(position, rng, straight=1 / 3):
    n = len(position)
    k = np.where(rng.uniform(size=n) < straight, 0.0,
                 rng.choice([-1.0, 1.0], n) / rng.uniform(50, 600, n))
    return Swarm.create(position, rng.uniform(-np.pi, np.pi, n), rng.uniform(10, 40, n), k,
                        np.zeros(n))


# --------------------------------------------------------------------------- numerics

def test_sincos_matches_libm():
    rng = np.random.default_rng(0)
    for top in (1.0, 1e3, 2 ** 20 * np.pi / 2):
        x = rng.uniform(-top, top, 200_000)
        s, c = (np.asarray(a) for a in jax.jit(sincos)(x))
        assert np.max(np.abs(s - np.sin(x))) <= 2.3e-16
        assert np.max(np.abs(c - np.cos(x))) <= 2.3e-16
    # beyond 2^20 pi/2 the stated bound 2.3e-16 + 2^-53 |x| (the reduction's product
    # rounding; tight when the compiler does not fuse it into an FMA)
    for top in (1e7, 1e10, 1e13):
        x = rng.uniform(-top, top, 50_000)
        s, c = (np.asarray(a) for a in jax.jit(sincos)(x))
        bound = 2.3e-16 + 2.0 ** -53 * np.abs(x)
        assert np.all(np.abs(s - np.sin(x)) <= bound)
        assert np.all(np.abs(c - np.cos(x)) <= bound)
    # quadrant boundaries and special values
    x = np.array([0.0, np.pi / 4, np.pi / 2, np.pi, 3 * np.pi / 2, -np.pi / 2, 1e-300])
    s, c = (np.asarray(a) for a in sincos(x))
    np.testing.assert_allclose(s, np.sin(x), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(c, np.cos(x), rtol=0, atol=2.3e-16)
    s, c = (np.asarray(a) for a in sincos(np.array([np.nan, np.inf, -np.inf])))
    assert np.all(np.isnan(s)) and np.all(np.isnan(c))
    # the derivative is the other one (the reduction is piecewise constant)
    assert float(jax.grad(lambda x: sincos(x)[0])(2.0)) == pytest.approx(np.cos(2.0), abs=1e-15)


def test_sincos_float32_is_libm(float32):
    x = jnp.linspace(-10, 10, 101, dtype=jnp.float32)
    s, c = sincos(x)
    assert s.dtype == jnp.float32
    np.testing.assert_array_equal(np.asarray(s), np.asarray(jnp.sin(x)))


def test_displacement_form_equals_mean_velocity_form():
    rng = np.random.default_rng(1)
    n = 400
    h = rng.uniform(-np.pi, np.pi, n)
    v = rng.uniform(0, 40, n)
    k = np.concatenate([rng.choice([-1, 1], n - 40) / rng.uniform(20, 1e4, n - 40),
                        np.zeros(20), rng.choice([-1, 1], 20) * 1e-12])
    w = k * v
    diam = np.where(w != 0, 2 * v / np.where(w != 0, w, 1), 0.0)
    for t in (0.0, 1e-3, 7.3, 500.0, 3600.0):
        dx, dy, vx, vy = (np.asarray(a) for a in
                          displacement_velocity(np.cos(h), np.sin(h), v, w, t, diam))
        mx, my, ux, uy = (np.asarray(a) for a in chord_velocity(np.cos(h), np.sin(h), v, w, t))
        np.testing.assert_allclose(dx, t * mx, rtol=0, atol=1e-9 * max(t, 1) * 40)
        np.testing.assert_allclose(dy, t * my, rtol=0, atol=1e-9 * max(t, 1) * 40)
        np.testing.assert_array_equal(vx, ux)
        np.testing.assert_array_equal(vy, uy)
    # against the centre/angle form of an arc: chord 2 R sin(phi/2)
    t = 100.0
    dx, dy, _, _ = (np.asarray(a) for a in displacement_velocity(1.0, 0.0, 30.0, 0.1, t, 600.0))
    np.testing.assert_allclose(np.hypot(dx, dy), 2 * 300.0 * abs(np.sin(0.05 * t)), atol=1e-10)


@pytest.mark.parametrize("n", [1, 31, 32, 33, 1000, 4097])
def test_ranks_and_compact_match_cumsum(n):
    rng = np.random.default_rng(n)
    m = rng.uniform(size=n) < 0.3
    r, total = ranks(jnp.asarray(m))
    np.testing.assert_array_equal(np.asarray(r), np.cumsum(m) - m)
    assert int(total) == m.sum()
    size = max(1, m.sum() // 2)
    idx, count, _ = compact(jnp.asarray(m), size)
    np.testing.assert_array_equal(np.asarray(idx)[:min(size, m.sum())],
                                  np.flatnonzero(m)[:size])
    assert int(count) == m.sum()


# --------------------------------------------------------------------------- candidates

def test_grid_pairs_match_brute_force_on_awkward_swarms():
    rng = np.random.default_rng(2)
    cases = {
        "uniform": np.c_[rng.uniform(0, 2e4, (2000, 2)), rng.uniform(100, 300, 2000)],
        # 600 UAVs in a disc of radius 300 m inside a sparse field
        "clump": np.r_[np.c_[rng.normal(0, 150, (600, 2)).clip(-300, 300),
                             rng.uniform(100, 300, 600)],
                       np.c_[rng.uniform(-2e4, 2e4, (1400, 2)), rng.uniform(100, 300, 1400)]],
        "collinear x": np.c_[np.sort(rng.uniform(0, 4e5, 2000)), np.zeros(2000),
                             np.full(2000, 200.0)],
        "diagonal": (lambda s: np.c_[s, s, 200 + 0 * s])(rng.uniform(0, 3e5, 2000)),
        "huge offset": 1e9 + np.c_[rng.uniform(0, 2e4, (2000, 2)), rng.uniform(0, 200, 2000)],
        # two clusters 1e9 m apart: the grid table cannot hold cells of R/2 across the gap
        "far apart": np.r_[np.c_[rng.uniform(0, 8e3, (1000, 2)), np.zeros(1000)],
                           np.c_[1e9 + rng.uniform(0, 8e3, (1000, 2)), np.zeros(1000)]],
        "coincident": np.zeros((1900, 3)) + np.arange(1900)[:, None] * [1e-9, 0, 0],
    }
    for name, pos in cases.items():
        assert len(pos) <= 2048, name                   # one padded size: one grid kernel
        swarm = swarm_at(pos, rng)
        np.testing.assert_array_equal(sorted_rows(linked_pairs(swarm, R)), brute_pairs(pos),
                                      err_msg=name)


def test_per_uav_ranges_in_the_grid():
    rng = np.random.default_rng(3)
    pos = np.c_[rng.uniform(0, 1e4, (1500, 2)), np.zeros(1500)]
    r = rng.uniform(100, 1500, 1500)
    r[7] = 5000.0                                        # one long-range UAV
    p = np.asarray(pos)
    d2 = ((p[:, None] - p[None]) ** 2).sum(-1)
    want = np.argwhere(np.triu(d2 < np.minimum(r[:, None], r[None]) ** 2, 1))
    np.testing.assert_array_equal(sorted_rows(linked_pairs(swarm_at(pos, rng), r)), want)


# --------------------------------------------------------------------------- pair lists

SWARM = {}


def standard():
    """The shared random swarm (one set of compiled kernels for several tests)."""
    if not SWARM:
        SWARM["s"] = llt_jax.standard_swarm(1500, key=4, climb_rate=2.0)
    return SWARM["s"]


@pytest.mark.slow
def test_links_equal_matrix_random_and_climbing():
    links_equal_matrix(standard())


@pytest.mark.slow
def test_links_equal_matrix_clump_within_one_range(monkeypatch):
    """2000 UAVs within one range of each other (every pair linked), flying in formation
    (same heading and speed, half of them on the same turn) or not (a few strays)."""
    # one solve loop for the 2e6 pairs: half the compile time (both layouts are tested
    # against each other below)
    monkeypatch.setattr(queue, "ONE_LOOP", 1 << 30)
    rng = np.random.default_rng(5)
    n = 2000
    a = rng.uniform(0, 2 * np.pi, n)
    rad = 0.45 * R * np.sqrt(rng.uniform(size=n))
    pos = np.c_[rad * np.cos(a), rad * np.sin(a), rng.uniform(150, 160, n)]
    k = np.where(np.arange(n) < n // 2, 1 / 300, 0.0)
    speed = np.where(np.arange(n) < n - 20, 25.0, rng.uniform(10, 40, n))
    swarm = Swarm.create(pos, np.full(n, 0.3), speed, k, np.zeros(n))
    m, got = links_equal_matrix(swarm, horizon=300.0)
    assert len(got) == n * (n - 1) // 2
    assert np.any(np.isfinite(m[np.triu_indices(n, 1)]))


@pytest.mark.slow
def test_links_equal_matrix_collinear_and_huge_coordinates():
    rng = np.random.default_rng(6)
    # collinear along x, 1e8 m from the origin (ulp 1.5e-8 m)
    line = np.c_[1e8 + np.sort(rng.uniform(0, 6e4, 1500)), np.full(1500, -3e7),
                 np.full(1500, 200.0)]
    links_equal_matrix(swarm_at(line, rng))


@pytest.mark.slow
def test_results_do_not_depend_on_pool_size_or_loop_layout(monkeypatch):
    """Each pair's evaluations depend on the pair alone: any pool, one loop or two."""
    swarm = standard()
    base, status, evals = (np.asarray(a) for a in lifetime_links(
        swarm, R, H, return_status=True, return_evaluations=True)[1:])
    assert np.any(evals > queue.FAST_STEPS)              # the slow pass is exercised
    other = np.asarray(lifetime_links(swarm, R, H, lanes=32)[1])
    np.testing.assert_array_equal(other, base)
    table = uav_table(kinematics(swarm), jnp.full(1500, R))
    pairs = jnp.asarray(linked_pairs(swarm, R), jnp.int32)
    one = jax.jit(lambda t, i, j: queue.solve_queue(t, i, j, i.shape[0], H, 0.01))
    a = np.asarray(one(table, pairs[:, 0], pairs[:, 1])[0])
    monkeypatch.setattr(queue, "ONE_LOOP", 0)            # force the two-loop layout
    two = jax.jit(lambda t, i, j: queue.solve_queue(t, i, j, i.shape[0], H, 0.01))
    b = np.asarray(two(table, pairs[:, 0], pairs[:, 1])[0])
    assert np.array_equal(np.isinf(a), np.isinf(b))
    fin = np.isfinite(a)
    # up to XLA rounding (the queue compiles one form per round, by the motion kinds it needs)
    assert np.max(np.abs(a[fin] - b[fin])) <= 1e-9


# --------------------------------------------------------------------------- spatial split

@pytest.mark.slow
def test_spatial_split_solves_every_pair_exactly_once():
    swarm = standard()
    pos = np.asarray(swarm.position)
    ranges = np.full(1500, R)
    pairs, llt = (np.asarray(a) for a in lifetime_links(swarm, R, H))
    want = dict(zip(map(tuple, pairs.tolist()), llt))
    seen = {}
    for k in range(2):
        local, own = spatial_split(pos, ranges, 2, k)
        part = jax.tree_util.tree_map(lambda f: np.asarray(f)[local], swarm)
        p, v = (np.asarray(a) for a in owned_links(part, R, H, jnp.asarray(own)))
        for (a, b), x in zip(local[p].tolist(), v):
            assert (a, b) not in seen
            seen[(a, b)] = x
    assert set(seen) == set(want)
    assert max(abs(seen[k] - want[k]) for k in want if np.isfinite(want[k])) <= 1e-9


def test_owned_links_checks_the_mask():
    swarm = llt_jax.standard_swarm(50, key=9)
    with pytest.raises(ValueError, match="own"):
        owned_links(swarm, R, H, np.ones(49, bool))
    with pytest.raises(ValueError, match="own"):
        owned_links(swarm, R, H, np.ones(50))
