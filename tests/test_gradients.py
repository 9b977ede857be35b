"""Gradients of link and route lifetimes against the independent float64 reference.

Every derivative is checked against central finite differences of
``reference.first_break`` (dense sampling + Brent, its own motion formulas),
never of the engine, except where ``jax.test_util.check_grads`` checks the
engine's JVP/VJP against its own values.
"""

import importlib.util
import itertools
import math
from pathlib import Path

import jax
import jax.test_util  # noqa: F401  (check_grads)
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import random_uavs, swarm_of

import reference as ref
from llt_jax import Swarm, lifetime_matrix, pair_lifetime
from llt_jax import route_lifetimes, widest_route
from llt_jax import (best_route_lifetime, bottleneck_links,
                     differentiable_route_lifetime, differentiable_route_lifetimes,
                     lifetime_uncertainty, pair_gradients)

R, H = 800.0, 600.0
HS = 200.0   # horizon of the swarm tests (keeps the reference's dense sampling short)
ROOT = Path(__file__).resolve().parent.parent

# The report's three cases, in engine form (climbing, at different altitudes).
CASES = {
    "arc-arc": (dict(position=[0., 0., 120.], heading=0.4, speed=25., curvature=1 / 250.,
                     climb_rate=1.5),
                dict(position=[350., -200., 180.], heading=2.5, speed=30., curvature=-1 / 400.,
                     climb_rate=-0.8)),
    "arc-straight": (dict(position=[0., 0., 120.], heading=-0.7, speed=22., curvature=-1 / 300.,
                          climb_rate=0.6),
                     dict(position=[-250., 300., 90.], heading=1.1, speed=18., curvature=0.,
                          climb_rate=1.2)),
    "straight-straight": (dict(position=[0., 0., 120.], heading=0.3, speed=24., curvature=0.,
                               climb_rate=-1.0),
                          dict(position=[200., 150., 200.], heading=2.2, speed=15., curvature=0.,
                               climb_rate=0.7)),
}
# (name, field, component) of the 7 per-UAV parameters, with central-difference steps
PARAMS = [("x", "position", 0), ("y", "position", 1), ("z", "position", 2),
          ("heading", "heading", None), ("speed", "speed", None),
          ("curvature", "curvature", None), ("climb_rate", "climb_rate", None)]
STEP = dict(x=1e-3, y=1e-3, z=1e-3, heading=1e-6, speed=1e-5, curvature=1e-7,
            climb_rate=1e-5, comm_range=1e-3)


def single(u) -> Swarm:
    return Swarm(jnp.asarray(u["position"], float), *(jnp.asarray(u[k], float) for k in
                                                      ("heading", "speed", "curvature",
                                                       "climb_rate")))


def ref_uav(u):
    return ref.from_engine_fields(np.array([u["position"]]), u["heading"], u["speed"],
                                  u["curvature"], u["climb_rate"])[0]


def shifted(u, field, comp, h):
    u = {k: (list(v) if isinstance(v, list) else v) for k, v in u.items()}
    if comp is None:
        u[field] = u[field] + h
    else:
        u[field][comp] += h
    return u


def ref_lifetime(a, b, r=R):
    return ref.first_break(ref_uav(a), ref_uav(b), r, H)


_FD = {}


def reference_gradient(case):
    """Central differences of the reference: {'a': {name: d}, 'b': {...}, 'comm_range': d}."""
    if case not in _FD:
        a, b = CASES[case]
        out = {"a": {}, "b": {}}
        for side in ("a", "b"):
            for name, field, comp in PARAMS:
                h = STEP[name]
                pa = [shifted(a, field, comp, s * h) if side == "a" else a for s in (1, -1)]
                pb = [shifted(b, field, comp, s * h) if side == "b" else b for s in (1, -1)]
                up, down = ref_lifetime(pa[0], pb[0]), ref_lifetime(pa[1], pb[1])
                out[side][name] = (up - down) / (2 * h)
        h = STEP["comm_range"]
        out["comm_range"] = (ref_lifetime(a, b, R + h) - ref_lifetime(a, b, R - h)) / (2 * h)
        _FD[case] = out
    return _FD[case]


def as_table(ga, gb, gr):
    out = {"a": {}, "b": {}, "comm_range": float(gr)}
    for side, g in (("a", ga), ("b", gb)):
        for name, field, comp in PARAMS:
            v = np.asarray(getattr(g, field))
            out[side][name] = float(v[comp] if comp is not None else v)
    return out


def assert_matches(got, want, rtol=2e-5):
    for side in ("a", "b"):
        for name in want[side]:
            w, g = want[side][name], got[side][name]
            scale = max(abs(w), 1e-3)
            assert abs(g - w) <= rtol * scale, (side, name, g, w)
    assert abs(got["comm_range"] - want["comm_range"]) <= rtol * abs(want["comm_range"])


def lifetime_fn(a, b, r):
    return pair_lifetime(a, b, r, H)


# one signature for every reverse-mode pair test: they share the compiled kernels
GRAD = jax.grad(lifetime_fn, argnums=(0, 1, 2))


# --------------------------------------------------------------------------- pair form

@pytest.mark.slow
@pytest.mark.parametrize("mode", ["reverse", "forward"])
@pytest.mark.parametrize("case", list(CASES))
def test_pair_gradient_every_field_against_reference(case, mode):
    a, b = CASES[case]
    t = float(lifetime_fn(single(a), single(b), R))
    assert t == pytest.approx(ref_lifetime(a, b), abs=1e-7)
    diff = jax.grad if mode == "reverse" else jax.jacfwd
    ga, gb, gr = diff(lifetime_fn, argnums=(0, 1, 2))(single(a), single(b), jnp.asarray(R))
    want = reference_gradient(case)
    assert_matches(as_table(ga, gb, gr), want)
    # every field matters in these cases (none of the checks is vacuous)
    assert all(abs(v) > 1e-4 for s in "ab" for v in want[s].values())


def scaled(case):
    """Pair lifetime as a function of natural-unit offsets u (1 m, 10 mrad, 0.1 m/s,
    1e-5 1/m, 0.1 m/s per unit; 1 m of range), at u = 0."""
    a, b = (single(u) for u in CASES[case])
    scale = Swarm(jnp.ones(3), jnp.asarray(1e-2), jnp.asarray(0.1), jnp.asarray(1e-5),
                  jnp.asarray(0.1))

    def f(ua, ub, ur):
        move = lambda s, u: jax.tree_util.tree_map(lambda x, k, d: x + k * d, s, scale, u)
        return pair_lifetime(move(a, ua), move(b, ub), R + ur, H)

    zero = jax.tree_util.tree_map(jnp.zeros_like, a)
    return f, (zero, zero, jnp.asarray(0.0))


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_check_grads(case):
    f, args = scaled(case)
    jax.test_util.check_grads(f, args, order=1, modes=("fwd", "rev"), eps=1e-3,
                              atol=1e-6, rtol=1e-5)


@pytest.mark.slow
def test_vmap_jit_and_jvp_agree():
    a = [single(CASES[c][0]) for c in CASES]
    b = [single(CASES[c][1]) for c in CASES]
    stack = lambda xs: jax.tree_util.tree_map(lambda *v: jnp.stack(v), *xs)
    batched = jax.jit(jax.vmap(GRAD, in_axes=(0, 0, None)))(stack(a), stack(b), jnp.asarray(R))
    for k, case in enumerate(CASES):
        got = as_table(*jax.tree_util.tree_map(lambda x: x[k], batched))
        assert_matches(got, reference_gradient(case))
    # a directional derivative (jvp under vmap) equals the gradient's dot product
    tangent = jax.tree_util.tree_map(lambda x: jnp.full_like(x, 0.01), stack(a))
    _, dt = jax.vmap(lambda x, y, v: jax.jvp(lambda s: lifetime_fn(s, y, R), (x,), (v,)))(
        stack(a), stack(b), tangent)
    dots = sum(jnp.sum(0.01 * g.reshape(3, -1), -1) for g in jax.tree_util.tree_leaves(batched[0]))
    np.testing.assert_allclose(dt, dots, rtol=1e-10)


def test_zero_gradient_at_zero_inf_and_diagonal():
    a, b = (single(u) for u in CASES["arc-arc"])
    far = a._replace(position=a.position + jnp.array([5000.0, 0.0, 0.0]))
    same = a
    for x, y, want in ((a, far, 0.0), (a, same, math.inf)):
        assert float(lifetime_fn(x, y, R)) == want
        for g in jax.tree_util.tree_leaves(GRAD(x, y, jnp.asarray(R))):
            assert np.all(np.asarray(g) == 0.0)
        for g in jax.tree_util.tree_leaves(jax.jacfwd(lifetime_fn, argnums=(0, 1, 2))(x, y, R)):
            assert np.all(np.asarray(g) == 0.0)


# --------------------------------------------------------------------------- grazing

def test_grazing_closest_approach_large_finite_and_exact():
    """Straight UAV passing a hovering one: its closest approach y0 -> r at t = 0
    makes the crossing tangential; dLLT/dr = 1/d'(t*) ~ 1/sqrt(r - y0)."""
    previous = 0.0
    for eps in (1e-2, 1e-4, 1e-6):
        y0 = R * (1 - eps)
        a = dict(position=[0., 0., 100.], heading=0.0, speed=20., curvature=0., climb_rate=0.)
        b = dict(position=[0., y0, 100.], heading=0.0, speed=0., curvature=0., climb_rate=0.)
        gr = float(GRAD(single(a), single(b), jnp.asarray(R))[2])
        h = 1e-3 * (R - y0)
        closed = lambda r: ref.straight_pair_break(ref_uav(a), ref_uav(b), r)
        want = (closed(R + h) - closed(R - h)) / (2 * h)
        assert np.isfinite(gr) and gr == pytest.approx(want, rel=1e-5)
        assert gr > 5 * previous   # grows like eps^-1/2 (x10 per step here)
        previous = gr


def test_grazing_excursion_against_reference():
    """A shallow excursion (1 mm beyond the range for 0.5 s): d'(t*) is small, the
    gradient is large and still matches the reference (tol below the depth)."""
    a, b, t_exit = ref.grazing_pair(1e-3, 0.5, R, seed=3)
    s = swarm_of([a, b])
    one = [jax.tree_util.tree_map(lambda x, k=k: x[k], s) for k in (0, 1)]
    f = lambda a, b, r: pair_lifetime(a, b, r, H, tol=1e-5)
    assert float(f(*one, R)) == pytest.approx(t_exit, abs=1e-6)
    gr = float(jax.grad(f, argnums=(0, 1, 2))(*one, jnp.asarray(R))[2])
    h = 1e-6
    want = (ref.first_break(a, b, R + h, H) - ref.first_break(a, b, R - h, H)) / (2 * h)
    assert gr > 20 and gr == pytest.approx(want, rel=1e-4)


# --------------------------------------------------------------------------- matrix form

def special_swarm():
    """Random UAVs plus pairs that are identical (+inf), coincident at t0 but flying
    apart, hovering on top of each other (+inf), and one far from everyone (0)."""
    rng = np.random.default_rng(11)
    uavs = random_uavs(rng, 8, 1000, climb=2.0)
    uavs.append(dict(uavs[0]))                                       # 8 = 0: +inf
    uavs.append(ref.uav(uavs[1]["position"], 0, 15.0, heading=0.5))  # 9 on 1 at t0
    uavs.append(ref.uav((99.0, 99.0, 150.0), 0, 0.0))                # 10 hovering
    uavs.append(ref.uav((99.0, 99.0, 150.0), 0, 0.0))                # 11 on 10: +inf
    uavs.append(ref.uav((1e5, 0.0, 150.0), 1, 20.0, center=(1e5, 300.0), radius=300.0))
    return uavs, swarm_of(uavs)


def direction(swarm, rng):
    """A random direction in all fields (natural units) and in the range; the speed of
    hovering UAVs stays (the reference takes no negative speed)."""
    n = swarm.size
    moving = np.asarray(swarm.speed) > 0
    return Swarm(jnp.asarray(rng.normal(size=(n, 3))), jnp.asarray(1e-3 * rng.normal(size=n)),
                 jnp.asarray(0.1 * rng.normal(size=n) * moving),
                 jnp.asarray(1e-5 * rng.normal(size=n)),
                 jnp.asarray(0.1 * rng.normal(size=n))), float(rng.normal())


def reference_matrix(swarm, r, horizon=None):
    uavs = ref.from_engine_fields(*[np.asarray(f) for f in swarm[:5]])
    n = len(uavs)
    m = np.full((n, n), np.inf)
    for i, j in itertools.combinations(range(n), 2):
        m[i, j] = m[j, i] = ref.first_break(uavs[i], uavs[j], r,
                                            HS if horizon is None else horizon)
    return m


_SPECIAL = {}


def special_reference():
    """(swarm, direction v, range direction vr, step h, reference LLT at -h, 0, +h)."""
    if not _SPECIAL:
        _, swarm = special_swarm()
        v, vr = direction(swarm, np.random.default_rng(0))
        # h = 1e-3 of the direction: 1 mm, 1 urad, 1e-4 m/s, 1e-8 1/m. Much larger and
        # truncation shows (some lifetimes here are strongly curved in the inputs); much
        # smaller and the reference's straight UAVs, turned into arcs of radius ~1/(h
        # kappa'), lose ~R * 1e-16 m to cancellation.
        h = 1e-3
        move = lambda s: jax.tree_util.tree_map(lambda x, d: x + s * h * d, swarm, v)
        _SPECIAL.update(swarm=swarm, v=v, vr=vr, h=h, minus=reference_matrix(move(-1), R - h * vr),
                        zero=reference_matrix(swarm, R), plus=reference_matrix(move(1), R + h * vr))
    return _SPECIAL


@pytest.mark.slow
def test_matrix_gradients_forward_reverse_and_special_pairs():
    """Directional derivatives of the whole matrix (jvp) and of a weighted sum (grad)
    against the reference; finite everywhere and exactly 0 on 0 / +inf / diagonal."""
    sp = special_reference()
    swarm, v, vr, h = sp["swarm"], sp["v"], sp["vr"], sp["h"]
    m0 = np.asarray(lifetime_matrix(swarm, R, HS))
    np.testing.assert_allclose(m0, sp["zero"], atol=1e-6)
    solved = np.isfinite(m0) & (m0 > 0)
    off = ~np.eye(swarm.size, dtype=bool)
    assert np.sum(np.triu(solved, 1)) >= 10
    assert np.any(m0[off] == 0) and np.any(np.isinf(m0[off]))
    assert np.isfinite(m0[1, 9]) and m0[0, 8] == m0[10, 11] == np.inf
    with np.errstate(invalid="ignore"):   # inf - inf off the solved pairs
        fd = (sp["plus"] - sp["minus"]) / (2 * h)
    fd = np.where(solved, fd, 0.0)
    f = lambda s, r: lifetime_matrix(s, r, HS)
    _, tangent = jax.jvp(f, (swarm, jnp.asarray(R)), (v, jnp.asarray(vr)))
    tangent = np.asarray(tangent)
    np.testing.assert_allclose(tangent, fd, rtol=1e-5, atol=1e-6)
    assert np.all(tangent[~solved] == 0.0)
    w = np.random.default_rng(1).normal(size=m0.shape)

    def loss(s, r):
        llt = f(s, r)
        return jnp.sum(jnp.where(jnp.isfinite(llt), w * llt, 0.0))

    gs, gr = jax.grad(loss, argnums=(0, 1))(swarm, jnp.asarray(R))
    for leaf in jax.tree_util.tree_leaves((gs, gr)):
        assert np.all(np.isfinite(np.asarray(leaf)))
    dot = sum(float(jnp.vdot(g, d)) for g, d in zip(gs[:5], v[:5])) + float(gr) * vr
    assert abs(dot - np.sum(w * fd)) <= 1e-5 * np.sum(np.abs(w * fd))
    assert dot == pytest.approx(float(np.sum(w * tangent)), rel=1e-10)   # VJP = JVP^T
    # the per-pair helper: finite, and its 15 numbers per pair give the same derivative
    g = pair_gradients(swarm, R, horizon=HS)
    i, j = np.asarray(g.pairs).T
    assert len(i) == np.sum(np.triu(m0 > 0, 1))
    for leaf in jax.tree_util.tree_leaves((g.a, g.b, g.comm_range)):
        assert np.all(np.isfinite(np.asarray(leaf)))
    along = float(vr) * np.asarray(g.comm_range)
    for side, u in ((g.a, i), (g.b, j)):
        for grad_f, v_f in zip(side[:5], v[:5]):
            term = np.asarray(grad_f) * np.asarray(v_f)[u]
            along = along + np.sum(term.reshape(len(i), -1), -1)
    np.testing.assert_allclose(along, fd[i, j], rtol=1e-5, atol=1e-6)
    k = int(np.argmax(np.isfinite(np.asarray(g.lifetime))))
    one = lambda s, n: jax.tree_util.tree_map(lambda f: f[n], s)
    ga, gb, gr = GRAD(one(swarm, i[k]), one(swarm, j[k]), jnp.asarray(R))
    for x, y in zip((*ga[:5], *gb[:5], gr), (*one(g.a, k)[:5], *one(g.b, k)[:5],
                                             g.comm_range[k])):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-12, atol=1e-15)


# --------------------------------------------------------------------------- uncertainty

def _clean(u, uav_list, sigma_scale):
    """Pairs whose distance has no local maximum within 20 sigma of the range before the
    break (near miss) and whose excursion beyond it is deeper than that (reference)."""
    keep = []
    for k, (i, j) in enumerate(np.asarray(u.pairs)):
        t = float(u.lifetime[k])
        ts = np.arange(0.0, min(t + 120.0, HS), 0.01)
        d = ref.distance(uav_list[i], uav_list[j], ts)
        peak = np.flatnonzero((d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:])) + 1
        before, after = peak[ts[peak] < t], peak[ts[peak] > t]
        ok = (before.size == 0 or d[before].max() < R - 20 * sigma_scale)
        ok &= (after.size == 0 or d[after[0]] > R + 20 * sigma_scale)
        keep.append(ok)
    return np.array(keep)


MC_SAMPLES = 1500


def mc_swarm():
    return special_swarm()   # same pairs as the matrix test: shares its compiled kernels


@pytest.mark.slow
def test_linearised_and_monte_carlo_agree_at_small_noise():
    uavs, swarm = mc_swarm()
    n = MC_SAMPLES
    u = lifetime_uncertainty(swarm, R, HS, position_sigma=0.05, speed_sigma=0.005,
                             heading_sigma=5e-5, n_samples=n, key=7)
    u = jax.tree_util.tree_map(np.asarray, u)
    finite = np.isfinite(u.lifetime)
    full = finite & (u.mc_count == n) & (np.abs(u.range_gradient) < 2.0)
    full &= _clean(u, uavs, 0.05)
    assert full.sum() >= 15
    ratio = u.mc_std[full] / u.linear_std[full]
    assert np.all(np.abs(ratio - 1) <= 0.10), ratio
    assert np.all(np.abs(u.mc_mean[full] - u.lifetime[full]) <= 0.2 * u.linear_std[full] + 1e-9)
    # the linearised std is the gradient's norm weighted by the sigmas
    g = pair_gradients(swarm, R, horizon=HS)
    var = sum(np.sum((s * np.asarray(getattr(x, f)).reshape(len(u.lifetime), -1)) ** 2, -1)
              for x in (g.a, g.b) for f, s in (("position", 0.05), ("speed", 0.005),
                                               ("heading", 5e-5)))
    np.testing.assert_allclose(u.linear_std, np.sqrt(var), rtol=1e-12)
    assert np.all(u.linear_std[~finite] == 0)


@pytest.mark.slow
def test_uncertainty_without_noise_and_bad_input():
    _, swarm = mc_swarm()
    u = lifetime_uncertainty(swarm, R, HS, position_sigma=0.0, n_samples=MC_SAMPLES,
                             key=jax.random.key(1))
    u = jax.tree_util.tree_map(np.asarray, u)
    fin = np.isfinite(u.lifetime)
    assert np.all(u.linear_std == 0)
    np.testing.assert_allclose(u.mc_mean[fin], u.lifetime[fin], rtol=1e-13)
    assert np.all(u.mc_std[fin] <= 1e-12) and np.all(u.mc_count[fin] == MC_SAMPLES)
    assert np.all(u.mc_count[~fin] == 0) and np.all(np.isnan(u.mc_std[~fin]))
    m = np.asarray(u.matrix("lifetime", swarm.size, fill=-1.0))
    i, j = u.pairs.T
    assert np.all(m[i, j] == u.lifetime) and np.all(m[j, i] == u.lifetime)
    assert np.sum(m != -1) == 2 * len(i)
    with pytest.raises(ValueError, match="position_sigma"):
        lifetime_uncertainty(swarm, R, position_sigma=np.ones(4), n_samples=0)
    with pytest.raises(ValueError, match="speed_sigma"):
        lifetime_uncertainty(swarm, R, position_sigma=1.0, speed_sigma=-1.0, n_samples=0)


# --------------------------------------------------------------------------- routes

def brute_force_bottlenecks(x):
    """B and, per pair, the set of bottleneck links of every best simple route."""
    n = x.shape[0]
    best = np.zeros((n, n))
    links = {}
    for i, j in itertools.combinations(range(n), 2):
        others = [k for k in range(n) if k not in (i, j)]
        found = []
        for m in range(len(others) + 1):
            for mid in itertools.permutations(others, m):
                path = (i, *mid, j)
                w = [x[p, q] for p, q in zip(path[:-1], path[1:])]
                if min(w) > 0:
                    found.append((min(w), path, w))
        if not found:
            continue
        b = max(f[0] for f in found)
        best[i, j] = best[j, i] = b
        links[i, j] = {tuple(sorted((p[k], p[k + 1]))) for v, p, w in found if v == b
                       for k in range(len(w)) if w[k] == b}
    np.fill_diagonal(best, np.inf)
    return best, links


@pytest.mark.parametrize("ties", [False, True])
def test_bottleneck_links_against_brute_force(ties):
    rng = np.random.default_rng(4)
    n = 7
    x = rng.uniform(1, 100, (n, n))
    if ties:
        x = np.round(x / 25) * 25
    x[rng.random((n, n)) < 0.4] = 0.0
    x[0, 1] = np.inf
    x = np.triu(x, 1)
    x = x + x.T
    np.fill_diagonal(x, np.inf)
    best, links = brute_force_bottlenecks(x)
    got = np.asarray(bottleneck_links(x))
    b = np.asarray(differentiable_route_lifetimes(jnp.asarray(x)))
    np.testing.assert_array_equal(b, np.asarray(route_lifetimes(x)))
    np.testing.assert_array_equal(b, best)
    for i, j in itertools.permutations(range(n), 2):
        k, l = got[i, j]
        if best[i, j] == 0 or np.isinf(best[i, j]):
            assert k == l == -1
        else:
            assert (k, l) in links[min(i, j), max(i, j)], (i, j, (k, l))


def max_min(m):
    """All-pairs bottleneck by Floyd-Warshall in (max, min): the test's reference."""
    b = np.where(m > 0, m, 0.0)
    for k in range(m.shape[0]):
        b = np.maximum(b, np.minimum(b[:, k:k + 1], b[k:k + 1, :]))
    return b


@pytest.mark.slow
def test_route_gradient_against_reference():
    sp = special_reference()
    swarm, v, vr, h = sp["swarm"], sp["v"], sp["vr"], sp["h"]
    m = np.asarray(lifetime_matrix(swarm, R, HS))
    b = max_min(m)
    # a relayed route whose bottleneck lifetime is no other link's (UAV 8 copies UAV 0,
    # so some routes tie exactly, and B is not differentiable there)
    links = m[np.triu_indices_from(m, 1)]
    unique = np.vectorize(lambda x: np.sum(links == x) == 1)(b)
    src, dst = np.unravel_index(np.argmax(np.where(np.isfinite(b) & (m < b) & unique, b, 0)),
                                b.shape)
    assert 0 < b[src, dst] < np.inf and m[src, dst] < b[src, dst]
    fd = (max_min(sp["plus"])[src, dst] - max_min(sp["minus"])[src, dst]) / (2 * h)
    assert fd != 0
    f = lambda s, r: best_route_lifetime(s, r, int(src), int(dst), HS)
    value, tangent = jax.jvp(f, (swarm, jnp.asarray(R)), (v, jnp.asarray(vr)))
    assert float(value) == pytest.approx(b[src, dst], abs=1e-9)
    assert float(tangent) == pytest.approx(fd, rel=1e-5)
    gs, gr = jax.grad(f, argnums=(0, 1))(swarm, jnp.asarray(R))
    dot = sum(float(jnp.vdot(g, d)) for g, d in zip(gs[:5], v[:5])) + float(gr) * vr
    assert dot == pytest.approx(fd, rel=1e-5)
    # the same through widest_route's (fewest-hop) route
    route, life = widest_route(m, int(src), int(dst))
    g2 = jax.grad(lambda s, r: differentiable_route_lifetime(route, lifetime_matrix(s, r, HS)),
                  argnums=(0, 1))(swarm, jnp.asarray(R))
    for x, y in zip(jax.tree_util.tree_leaves(g2), jax.tree_util.tree_leaves((gs, gr))):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-12, atol=0)
    assert float(differentiable_route_lifetime(route, m)) == life


def test_route_lifetime_subgradient_at_a_tie():
    x = jnp.array([[np.inf, 5.0, 0.0, 3.0],
                   [5.0, np.inf, 3.0, 0.0],
                   [0.0, 3.0, np.inf, 3.0],
                   [3.0, 0.0, 3.0, np.inf]])   # 0-3 and 0-1-2-3 both live 3 s
    g = np.asarray(jax.grad(lambda x: differentiable_route_lifetimes(x)[0, 3])(x))
    assert np.sum(g) == 1.0 and g.max() == 1.0   # one active link, a subgradient
    k, l = np.argwhere(g == 1)[0]
    assert float(x[k, l]) == 3.0
    assert float(differentiable_route_lifetime([0, 1, 2, 3], x)) == 3.0
    assert float(differentiable_route_lifetime([2], x)) == math.inf
    assert float(differentiable_route_lifetime([], x)) == 0.0


# --------------------------------------------------------------------------- example

def test_relay_example_improves_exact_objective():
    spec = importlib.util.spec_from_file_location("relay_placement",
                                                  ROOT / "examples" / "relay_placement.py")
    relay = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(relay)
    res = relay.optimise_relay(steps=40)

    def exact(circle):   # the reference's route lifetime A -> B for a loiter circle
        return max_min(reference_matrix(relay.relay_swarm(*circle), relay.RANGE,
                                        relay.HORIZON))[0, 1]

    before, after = exact(relay.INITIAL), exact(res.best)
    assert before == pytest.approx(res.initial, abs=1e-6)
    assert after == pytest.approx(res.best_value, abs=1e-6)
    assert after > before + 15.0
