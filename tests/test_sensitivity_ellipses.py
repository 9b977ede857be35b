"""Sensitivity (pair gradients, GPS-noise uncertainty, route-lifetime gradients) of a
mixed swarm: UAVs on ellipses, arcs and straights.

Every gradient is checked against central finite differences (float64, steps 1e-6 of
each field's scale) of the engine's lifetimes with the same Fourier terms K, for every
field of both UAVs including the three ellipse axes; the route lifetime's differences
go through a brute-force max-min route written here. The linearised standard
deviation is checked against Monte Carlo. float64: ``conftest.py`` turns x64 on for
the session (as for tests/test_gradients.py). On three pairs the gradients are also
checked against differences of the independent arc-length reference
(tests/ellipse_reference.py).

One swarm (N = 8), one pair list (all 28 pairs i < j) and one K for the whole module,
so that each kernel compiles once. The Monte-Carlo and route-gradient cases compile
programs of their own (the vmapped engine, the matrix's JVP) and are ``slow``.
"""

import itertools

import jax
import numpy as np
import pytest

import ellipse_reference as er
from llt_jax import Swarm, lifetime_pairs, swarm_terms
from llt_jax.sensitivity import best_route_lifetime, lifetime_uncertainty, pair_gradients
from llt_jax.swarm import EllipseAxes
from test_ellipse_lifetimes import STEP as REF_STEP
from test_ellipse_lifetimes import bump, reference_uav, richardson
from test_ellipse_lifetimes import read as read_one

R, H = 800.0, 600.0
KINDS = "EEEAAASS"        # ellipse, arc, straight rows
N = len(KINDS)
PAIRS = np.array(list(itertools.combinations(range(N), 2)))
FIELDS = ["x", "y", "z", "heading", "speed", "curvature", "climb_rate", "semi_major",
          "semi_minor", "orientation"]
SCALE = dict(x=1000.0, y=1000.0, z=100.0, heading=1.0, speed=10.0, climb_rate=1.0,
             semi_major=300.0, semi_minor=300.0, orientation=1.0)
MAX_RANGE_GRADIENT = 20.0   # s/m: 1 / d'(t*) below this is a transversal crossing
REL = 1e-5


def mixed_swarm() -> Swarm:
    """Three ellipses (b/a in [0.5, 0.8], some clockwise), three arcs, two straights,
    engine form (an ellipse row's position and heading fix its centre and phase), some
    climbing, in a 1.2 km box."""
    rng = np.random.default_rng(3)
    position = np.c_[rng.uniform(0, 1200, (N, 2)), rng.uniform(100, 300, N)]
    heading = rng.uniform(-np.pi, np.pi, N)
    speed = rng.uniform(10, 35, N)
    axes = np.zeros((3, N))
    curvature = np.zeros(N)
    for k, kind in enumerate(KINDS):
        if kind == "E":
            a = rng.uniform(250, 450)
            axes[:, k] = a, a * rng.uniform(0.5, 0.8), rng.uniform(-np.pi, np.pi)
            curvature[k] = rng.choice([-1, 1]) / a
        elif kind == "A":
            curvature[k] = rng.choice([-1, 1]) / rng.uniform(150, 500)
    climb = np.where(rng.uniform(size=N) < 0.5, rng.uniform(-1, 1, N), 0.0)
    return Swarm.create(position, heading, speed, curvature, climb, ellipse=EllipseAxes(*axes))


def read(grad: Swarm, field):
    """The gradients for ``field`` out of a gradient Swarm, one per pair."""
    return np.array([read_one(grad, field, q) for q in range(grad.heading.shape[0])])


def step(swarm, field, k):
    if field == "curvature":
        return 1e-6 * max(abs(float(swarm.curvature[k])), 1e-3)
    return 1e-6 * SCALE[field]


def differentiable(field, k):
    """Fields whose small changes keep the row's kind (axes only on ellipse rows)."""
    return field not in EllipseAxes._fields or KINDS[k] == "E"


@pytest.fixture(scope="module")
def case():
    """The swarm, its K, the engine's lifetimes of PAIRS and their +-h perturbations."""
    swarm = mixed_swarm()
    k_terms = swarm_terms(swarm)

    def llt(s):
        return np.asarray(lifetime_pairs(s, PAIRS, R, H, ellipse_terms=k_terms,
                                         capacity=len(PAIRS)))

    shifted = {}
    for field in FIELDS:
        for k in range(N):
            if differentiable(field, k):
                h = step(swarm, field, k)
                shifted[field, k] = (llt(bump(swarm, field, k, h)),
                                     llt(bump(swarm, field, k, -h)), h)
    return swarm, k_terms, llt(swarm), shifted


@pytest.fixture(scope="module")
def grads(case):
    return pair_gradients(case[0], R, H, pairs=PAIRS)


def transversal(g):
    """Pairs with a finite, well-conditioned first crossing."""
    llt, dr = np.asarray(g.lifetime), np.asarray(g.comm_range)
    return np.isfinite(llt) & (llt > 0) & (llt < H) & (dr < MAX_RANGE_GRADIENT)


def mix(p):
    return "".join(sorted(KINDS[p[0]] + KINDS[p[1]]))


@pytest.mark.filterwarnings("ignore:invalid value encountered in subtract")   # inf - inf
def test_pair_gradients_match_finite_differences(case, grads):
    swarm, k_terms, nominal, shifted = case
    g = grads
    assert k_terms == swarm_terms(swarm) and k_terms >= 8
    np.testing.assert_allclose(np.asarray(g.lifetime), nominal, rtol=1e-12, atol=0)
    ok = transversal(g)
    # the check covers ellipse-ellipse, ellipse-arc and ellipse-straight pairs
    assert {"EE", "AE", "ES"} <= {mix(p) for p in PAIRS[ok]}, PAIRS[ok]
    worst = 0.0
    for (field, k), (up, down, h) in shifted.items():
        fd = (up - down) / (2 * h)
        for side, grad in ((0, g.a), (1, g.b)):
            sel = ok & (PAIRS[:, side] == k)
            got, want = read(grad, field)[sel], fd[sel]
            err = np.abs(got - want)
            assert np.all(err <= REL * np.abs(want) + 1e-9), (field, k, PAIRS[sel], got, want)
            worst = max(worst, float(np.max(err / np.maximum(np.abs(want), 1e-9),
                                            initial=0.0)))
    # the range: dLLT/dr against r +- 1e-6 r
    hr = 1e-6 * R
    up, down = (np.asarray(lifetime_pairs(swarm, PAIRS, R + s, H, ellipse_terms=k_terms,
                                          capacity=len(PAIRS))) for s in (hr, -hr))
    fd = (up - down) / (2 * hr)
    np.testing.assert_allclose(np.asarray(g.comm_range)[ok], fd[ok], rtol=REL)
    print(f"pair_gradients vs central differences: worst relative error {worst:.2e} over "
          f"{int(ok.sum())} pairs")


@pytest.mark.slow
def test_pair_gradients_match_the_reference(case, grads):
    """Against the independent arc-length reference (its own motion formulas): the
    lifetime, and Richardson differences of its crossing for every field of both UAVs,
    on the latest transversal crossing of an ellipse pair, an ellipse-arc and an
    ellipse-straight pair."""
    swarm = case[0]
    g = grads
    llt, ok = np.asarray(g.lifetime), transversal(g)
    for kinds in ("EE", "AE", "ES"):
        q = max((llt[q], q) for q in np.flatnonzero(ok) if mix(PAIRS[q]) == kinds)[1]
        a, b = (int(u) for u in PAIRS[q])

        def crossing(s):
            return er.crossing_near(reference_uav(s, a), reference_uav(s, b), R, llt[q], 0.5)

        assert crossing(swarm) == pytest.approx(llt[q], abs=1e-7)
        for side, k in ((g.a, a), (g.b, b)):
            for field in FIELDS:
                if not differentiable(field, k) or (field == "curvature" and KINDS[k] != "A"):
                    continue
                h = REF_STEP.get(field, 1e-4 * abs(float(swarm.curvature[k])))
                want = richardson(crossing, swarm, field, k, h)
                got = read_one(side, field, q)
                assert abs(got - want) <= 1e-4 * max(abs(want), 1e-3), (kinds, k, field, got,
                                                                        want)


def test_pair_gradients_zeros(grads):
    g = grads
    llt = np.asarray(g.lifetime)
    flat = (llt == 0) | np.isinf(llt)
    assert (llt == 0).any() and np.isinf(llt).any()
    for grad in (g.a, g.b):
        for leaf in jax.tree_util.tree_leaves(grad):
            assert np.all(np.asarray(leaf)[flat] == 0)
    assert np.all(np.asarray(g.comm_range)[flat] == 0)
    for side, grad in ((0, g.a), (1, g.b)):
        kinds = np.array([KINDS[k] for k in PAIRS[:, side]])
        # an arc or straight side has no axes; an ellipse side's curvature magnitude is unused
        for field in EllipseAxes._fields:
            assert np.all(read(grad, field)[kinds != "E"] == 0)
        assert np.all(read(grad, "curvature")[kinds == "E"] == 0)
        assert np.any(read(grad, "semi_minor")[(kinds == "E") & ~flat] != 0)


@pytest.mark.slow
def test_circle_only_swarm_unchanged(case, grads):
    """Without ellipses: no ellipse gradients, and pairs of arcs and straights get the same
    numbers as in the mixed swarm (the ellipse rows here fly as arcs)."""
    swarm = case[0]
    g0 = pair_gradients(swarm._replace(ellipse=None), R, H, pairs=PAIRS)
    assert g0.a.ellipse is None and g0.b.ellipse is None
    assert g0.a.position.shape == (len(PAIRS), 3) and g0.b.climb_rate.shape == (len(PAIRS),)
    plain = np.array(["E" not in mix(p) for p in PAIRS])
    assert (plain & transversal(g0)).sum() >= 3
    for got, want in ((g0.lifetime, grads.lifetime), (g0.comm_range, grads.comm_range)):
        np.testing.assert_allclose(np.asarray(got)[plain], np.asarray(want)[plain],
                                   rtol=1e-12, atol=0)
    for got, want in ((g0.a, grads.a), (g0.b, grads.b)):
        for field in FIELDS[:7]:
            np.testing.assert_allclose(read(got, field)[plain], read(want, field)[plain],
                                       rtol=1e-12, atol=1e-15)
    empty = pair_gradients(swarm, R, H, pairs=np.zeros((0, 2), int))
    assert empty.a.ellipse is not None and empty.a.ellipse.orientation.shape == (0,)


@pytest.mark.slow
def test_pair_gradients_under_jit_need_the_terms(case):
    swarm = case[0]
    with pytest.raises(ValueError, match="pass ellipse_terms=K"):
        jax.jit(lambda s: pair_gradients(s, R, H, pairs=PAIRS).lifetime)(swarm)


def max_min_routes(m):
    """Brute-force best-route lifetimes: Floyd-Warshall in the (max, min) semiring."""
    b = np.array(m, float)
    np.fill_diagonal(b, np.inf)
    for k in range(b.shape[0]):
        b = np.maximum(b, np.minimum(b[:, k:k + 1], b[k:k + 1, :]))
    return b


def dense(llt):
    m = np.zeros((N, N))
    m[PAIRS[:, 0], PAIRS[:, 1]] = llt
    return m + m.T


@pytest.mark.slow
def test_best_route_lifetime_gradient(case):
    swarm, k_terms, nominal, shifted = case
    routes = max_min_routes(dense(nominal))
    # a route whose bottleneck is a transversal ellipse-ellipse link (found by brute force)
    src, dst = 0, 7
    assert 0 < routes[src, dst] < H
    value, grad = jax.value_and_grad(best_route_lifetime)(swarm, R, src, dst, H)
    assert float(value) == pytest.approx(routes[src, dst], rel=1e-12)
    moved = set()
    for (field, k), (up, down, h) in shifted.items():
        fd = (max_min_routes(dense(up))[src, dst] - max_min_routes(dense(down))[src, dst]) \
            / (2 * h)
        got = read_one(grad, field, k)
        assert abs(got - fd) <= REL * abs(fd) + 1e-9, (field, k, got, fd)
        if fd != 0:
            moved.add((KINDS[k], field))
    # the bottleneck is between two ellipses: their axes move the route lifetime
    assert {("E", "semi_major"), ("E", "semi_minor"), ("E", "orientation")} <= moved


SIGMA = dict(position_sigma=0.5, heading_sigma=1e-3, speed_sigma=0.05, curvature_sigma=1e-6,
             climb_sigma=0.01)


@pytest.mark.slow
def test_lifetime_uncertainty_linearised(case, grads):
    """Without Monte Carlo (fast): the nominal lifetimes, and curvature noise reaching arcs
    only (an ellipse row's curvature is its direction, not noised)."""
    swarm, _, nominal = case[:3]
    u = lifetime_uncertainty(swarm, R, H, pairs=PAIRS, n_samples=0, position_sigma=0.0,
                             curvature_sigma=1e-4)
    np.testing.assert_allclose(np.asarray(u.lifetime), nominal, rtol=1e-12, atol=0)
    assert np.all(np.isnan(np.asarray(u.mc_std))) and np.all(np.asarray(u.mc_count) == 0)
    kinds = [mix(p) for p in PAIRS]
    live = transversal(grads)
    ee = np.array([m == "EE" for m in kinds]) & live
    arcs = np.array(["A" in m for m in kinds]) & live
    assert ee.any() and arcs.any()
    lin = np.asarray(u.linear_std)
    assert np.all(lin[ee] == 0) and np.all(lin[arcs] > 0)


@pytest.mark.slow
def test_lifetime_uncertainty_linear_matches_monte_carlo(case, grads):
    swarm, _, nominal = case[:3]
    u = lifetime_uncertainty(swarm, R, H, pairs=PAIRS, n_samples=256, key=1, **SIGMA)
    np.testing.assert_allclose(np.asarray(u.lifetime), nominal, rtol=1e-12, atol=0)
    ok = transversal(grads) & (np.asarray(u.mc_count) == 256)
    assert {"EE", "AE", "ES"} <= {mix(p) for p in PAIRS[ok]}
    lin, mc = np.asarray(u.linear_std)[ok], np.asarray(u.mc_std)[ok]
    assert np.all(lin > 0)
    # 256 samples: the sample std is within 20 % of the true one at ~4.5 sigma
    np.testing.assert_allclose(mc, lin, rtol=0.2)
    print("linear / Monte-Carlo std:", np.round(lin / mc, 3))
    # curvature noise alone (large: it would flip an ellipse's direction): the ellipse
    # pairs' lifetimes do not move at all, the arcs' do
    u = lifetime_uncertainty(swarm, R, H, pairs=PAIRS, n_samples=256, key=2,
                             position_sigma=0.0, curvature_sigma=1e-2)
    kinds = [mix(p) for p in PAIRS]
    llt, std = np.asarray(u.lifetime), np.asarray(u.mc_std)
    ee = np.array([m == "EE" for m in kinds]) & (llt > 0) & np.isfinite(llt)
    assert ee.any() and np.all(np.asarray(u.mc_count)[ee] == 256)
    assert np.all(std[ee] <= 1e-9 * llt[ee])
    arcs = np.array(["A" in m for m in kinds]) & (llt > 0) & np.isfinite(llt)
    assert np.all(np.nan_to_num(std[arcs]) > 0)
