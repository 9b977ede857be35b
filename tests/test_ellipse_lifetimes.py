"""Link lifetimes of mixed swarms (ellipses, arcs, straights) against an independent reference.

The reference (:mod:`ellipse_reference`) walks each ellipse by arc length with SciPy's
incomplete elliptic integral and finds first crossings by dense sampling and ``brentq``;
the engine uses a Fourier series and certified steps. Every engine call here has the
same swarm size N, the same ``ellipse_terms`` and the same ``capacity``, so that the
kernels compile once.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ellipse_reference as er
import llt_jax
import reference as ref
from engine_cases import engine_swarm
from llt_jax import Ellipse, Status, Swarm, lifetime_links, lifetime_matrix, lifetime_pairs
from llt_jax.ellipse import ellipse_swarm, swarm_terms
from llt_jax.swarm import EllipseAxes

R = 800.0            # m
H = 600.0            # s
N = 15               # every swarm here, so that the kernels compile once
CAP = N * (N - 1) // 2
TRANSVERSAL = 0.05   # m/s: |d'(t*)| above which a crossing time is well conditioned
FIELDS = ["x", "y", "z", "heading", "speed", "climb_rate", "curvature", "semi_major",
          "semi_minor", "orientation"]


@pytest.fixture(scope="module")
def terms():
    """Fourier terms K for every swarm of this module: enough for 1e-8 m on an ellipse
    with a = 2000 m, b/a = 0.35 (each swarm's own need is checked against it)."""
    return swarm_terms(ellipse_swarm(Ellipse.create([[0.0, 0.0]], 2000.0, 700.0, 0.0, 1,
                                                    20.0, 0.0)))


def matrix(swarm, terms, comm_range=R, horizon=H, **kw):
    """Eager lifetime_matrix with this module's static options, as NumPy."""
    assert swarm.position.shape[0] == N
    if swarm.ellipse is not None and np.any(np.asarray(swarm.ellipse.semi_major) > 0):
        assert swarm_terms(swarm) <= terms
    return np.asarray(lifetime_matrix(swarm, comm_range, horizon, ellipse_terms=terms,
                                      capacity=CAP, **kw))


# --------------------------------------------------------------------------- swarms

def mixed_uavs(seed, side=1500.0, n_each=5):
    """A third ellipses (b/a in [0.4, 0.95], centres in the middle of the box), a third
    arcs, a third straights; speeds 10-40 m/s, some climbing; shuffled."""
    rng = np.random.default_rng(seed)

    def climb():
        return float(rng.choice([0.0, rng.uniform(-0.5, 0.5)]))

    out = []
    for _ in range(n_each):
        a = rng.uniform(200.0, 450.0)
        out.append(er.ellipse_uav(rng.uniform(0.3 * side, 0.7 * side, 2), a,
                                  a * rng.uniform(0.4, 0.95), rng.uniform(-math.pi, math.pi),
                                  int(rng.choice([-1, 1])), rng.uniform(10.0, 40.0),
                                  rng.uniform(-math.pi, math.pi), rng.uniform(100.0, 300.0),
                                  climb()))
    for _ in range(n_each):
        p = (rng.uniform(0, side), rng.uniform(0, side), rng.uniform(100.0, 300.0))
        rad, th = rng.uniform(80.0, 600.0), rng.uniform(-math.pi, math.pi)
        out.append(ref.uav(p, int(rng.choice([-1, 1])), rng.uniform(10.0, 40.0),
                           center=(p[0] - rad * math.cos(th), p[1] - rad * math.sin(th)),
                           radius=rad, climb_rate=climb()))
    for _ in range(n_each):
        p = (rng.uniform(0, side), rng.uniform(0, side), rng.uniform(100.0, 300.0))
        out.append(ref.uav(p, 0, rng.uniform(10.0, 40.0), heading=rng.uniform(-math.pi, math.pi),
                           climb_rate=climb()))
    return [out[k] for k in rng.permutation(len(out))]


def hello_swarm(uavs):
    """The same swarm through the report's Hello fields (Swarm.from_hello)."""
    rows = []
    for u in uavs:
        if er.is_ellipse(u):
            rows.append((er.positions(u, [0.0])[0], "ccw" if u["direction"] > 0 else "cw",
                         u["center"], u["a"], u["speed"], np.nan, u["climb"], u["b"], u["psi"]))
        else:
            state = {1: "ccw", -1: "cw", 0: "straight"}[u["state"]]
            center = (np.nan, np.nan) if u["center"] is None else u["center"]
            radius = np.nan if u["radius"] is None else u["radius"]
            rows.append((u["position"], state, center, radius, u["speed"], u["heading"],
                         u["climb_rate"], np.nan, np.nan))
    cols = list(zip(*rows))
    return Swarm.from_hello(np.array(cols[0]), list(cols[1]), np.array(cols[2], float),
                            np.array(cols[3]), np.array(cols[4]), np.array(cols[5]),
                            np.array(cols[6]), semi_minor=np.array(cols[7]),
                            orientation=np.array(cols[8]))


def kind(u):
    return "E" if er.is_ellipse(u) else ("A" if u["state"] else "S")


@pytest.fixture(scope="module")
def mixed(terms):
    """The mixed swarm, its engine matrix and the reference crossings of every pair."""
    uavs = mixed_uavs(2)
    swarm = engine_swarm(uavs)
    return uavs, swarm, matrix(swarm, terms), er.first_crossings(uavs, R, H)


def picks(mixed):
    """Pairs for the gradient checks: the latest transversal crossing of an ellipse pair
    and of an ellipse with an arc, a pair at 0 and a pair at +inf."""
    uavs, _, _, crossings = mixed

    def latest(kinds):
        ok = [(c.time, p) for p, c in crossings.items()
              if "".join(sorted(kind(uavs[p[0]]) + kind(uavs[p[1]]))) == kinds
              and math.isfinite(c.time) and c.time > 0 and abs(c.rate) > 0.5]
        return max(ok)[1]

    zero = next(p for p, c in crossings.items() if c.time == 0)
    inf = next(p for p, c in crossings.items() if math.isinf(c.time))
    return [latest("EE"), latest("AE"), zero, inf]


# --------------------------------------------------------------------------- the reference

def test_reference_inverse_matches_brentq():
    for a, b in [(1000.0, 950.0), (450.0, 180.0), (1500.0, 375.0), (700.0, 700.0)]:
        s = np.random.default_rng(1).uniform(-3, 5, 60) * er.ref_perimeter(a, b)
        exact = er.ref_anomaly(a, b, s)
        assert np.abs(er.anomaly(a, b, s) - exact).max() < 1e-12
        assert np.abs(er.anomaly(a, b, s, newton=0) - exact).max() * a < 1e-8    # sampling


def test_reference_crossings_match_closed_forms():
    rng = np.random.default_rng(3)
    for _ in range(3):
        a = ref.uav(rng.uniform(0, 500, 3), 0, rng.uniform(10, 40),
                    heading=rng.uniform(-3, 3), climb_rate=rng.uniform(-1, 1))
        b = ref.uav(rng.uniform(0, 500, 3), 0, rng.uniform(10, 40),
                    heading=rng.uniform(-3, 3), climb_rate=rng.uniform(-1, 1))
        want = ref.straight_pair_break(a, b, R)
        assert abs(er.first_crossing(a, b, R, 1e3).time - want) < 1e-9
    # a circle walked by arc length is the reference's centre/angle arc
    arc = ref.uav((300.0, 0.0, 120.0), -1, 25.0, center=(0.0, 0.0), radius=300.0,
                  climb_rate=0.3)
    circle = er.ellipse_uav((0.0, 0.0), 300.0, 300.0, 1.1, -1, 25.0, -1.1, 120.0, 0.3)
    t = np.linspace(0.0, 500.0, 101)
    assert np.abs(er.positions(circle, t) - ref.positions(arc, t)).max() < 1e-9
    other = ref.uav((900.0, 200.0, 100.0), 0, 12.0, heading=2.0)
    assert abs(er.first_crossing(circle, other, R, H).time
               - ref.first_break(arc, other, R, H)) < 1e-9


# --------------------------------------------------------------------------- 1. accuracy

def test_mixed_swarm_against_reference(mixed):
    uavs, _, m, crossings = mixed
    worst, seen = 0.0, set()
    for (i, j), c in crossings.items():
        got = m[i, j]
        kinds = "".join(sorted(kind(uavs[i]) + kind(uavs[j])))
        if c.time == 0:
            assert got == 0, (i, j, got)
            continue
        assert c.peak < -0.05, (i, j, c)       # no near-graze: the reference resolves it
        if math.isinf(c.time):
            assert math.isinf(got), (i, j, got, c)
            seen.add(kinds + " inf")
            continue
        assert abs(c.rate) > TRANSVERSAL, (i, j, c)
        assert abs(got - c.time) <= 1e-6, (i, j, got, c)
        worst = max(worst, abs(got - c.time))
        seen.add(kinds + (" late" if c.time > 100 else ""))
    # the swarm exercises every kind of pair, late crossings (laps later) and +inf
    assert {"EE", "AE", "ES", "AA", "AS", "SS", "EE late", "AE late", "EE inf",
            "AE inf"} <= seen, seen
    print(f"worst |engine - reference| = {worst:.2e} s")


def test_hello_fields_give_the_same_swarm(mixed, terms):
    uavs, swarm, m, _ = mixed
    hello = hello_swarm(uavs)
    for f in ("position", "speed", "climb_rate"):
        assert np.allclose(getattr(hello, f), getattr(swarm, f), rtol=0, atol=1e-9), f
    assert np.abs(np.angle(np.exp(1j * (np.asarray(hello.heading)
                                        - np.asarray(swarm.heading))))).max() < 1e-10
    assert np.allclose(hello.curvature, swarm.curvature, rtol=1e-9, atol=0)
    for got, want in zip(hello.ellipse, swarm.ellipse):
        assert np.array_equal(np.asarray(got), np.asarray(want))
    assert np.allclose(matrix(hello, terms), m, rtol=0, atol=1e-8, equal_nan=False)


# --------------------------------------------------------------------------- 2. grazing

@pytest.fixture(scope="module")
def grazing():
    return grazing_uavs()


def grazing_uavs():
    """Six grazing pairs (ellipse-ellipse and ellipse-straight, 1.2 / 5 / 20 cm deep),
    20 km apart, and three hovering UAVs far away: a swarm of N rows."""
    rng = np.random.default_rng(7)
    pairs = []
    for depth in (0.012, 0.05, 0.2):
        major = rng.uniform(300, 450)
        a = er.ellipse_uav((0.0, 0.0), major, major * rng.uniform(0.45, 0.9), rng.uniform(-3, 3),
                           int(rng.choice([-1, 1])), rng.uniform(20, 35), rng.uniform(-3, 3),
                           150.0, 0.0)
        creeper = ref.uav((700.0, 150.0, 170.0), 0, 0.4, heading=math.atan2(150.0, 700.0))
        other = er.ellipse_uav((620.0, 180.0), 300.0, rng.uniform(130, 280), rng.uniform(-3, 3),
                               int(rng.choice([-1, 1])), rng.uniform(15, 30),
                               rng.uniform(-3, 3), 200.0, rng.uniform(-0.3, 0.3))
        pairs += [er.grazing_pair(a, creeper, R, depth), er.grazing_pair(a, other, R, depth)]
    uavs = []
    for k, g in enumerate(pairs):
        shift = np.array([20e3 * (k + 1), 0.0, 0.0])
        uavs += [er.moved(g.a, shift), er.moved(g.b, shift)]
    uavs += [ref.uav((-20e3 * k, -30e3, 100.0), 0, 0.0, heading=0.0) for k in range(N - 12)]
    return pairs, uavs


def test_grazing_excursions_are_found(grazing, terms):
    pairs, uavs = grazing
    m = matrix(engine_swarm(uavs), terms)
    worst = 0.0
    for k, g in enumerate(pairs):
        assert g.exit - g.entry < 0.8                      # a short excursion
        assert abs(g.depth - [0.012, 0.05, 0.2][k // 2]) < 1e-8
        a, b = uavs[2 * k], uavs[2 * k + 1]
        # the reference sees the excursion as the first crossing, from the moved UAVs too
        c = er.first_crossing(a, b, R, H)
        assert abs(c.time - g.entry) < 1e-9, (k, c, g.entry)
        # and the pair is back in range for long: skipping the excursion is far off
        after = g.exit + 1e-3
        later = er.first_crossing(er.advanced(a, after), er.advanced(b, after), R, H - after)
        assert later.time > 10.0, (k, later)
        got = m[2 * k, 2 * k + 1]
        assert abs(got - g.entry) < 1e-3, (k, got, g)
        assert abs(got - g.entry) < 1e-6, (k, got, g)      # and it is transversal
        worst = max(worst, abs(got - g.entry))
    print(f"grazing: worst |engine - entry| = {worst:.2e} s")
    apart = ~np.eye(N, dtype=bool)
    for k in range(len(pairs)):
        apart[2 * k, 2 * k + 1] = apart[2 * k + 1, 2 * k] = False
    assert np.all(m[apart] == 0)                           # the pairs are far apart


# --------------------------------------------------------------------------- 3. circles

def test_circle_as_ellipse_equals_the_arc(mixed, terms):
    uavs, swarm, m, _ = mixed
    rng = np.random.default_rng(5)
    circles = []
    for u in uavs:
        if er.is_ellipse(u) or u["state"] == 0:
            circles.append(u)
            continue
        theta = math.atan2(u["position"][1] - u["center"][1], u["position"][0] - u["center"][0])
        psi = rng.uniform(-math.pi, math.pi)
        circles.append(er.ellipse_uav(u["center"], u["radius"], u["radius"], psi, u["state"],
                                      u["speed"], theta - psi, u["position"][2],
                                      u["climb_rate"]))
    as_ellipse = engine_swarm(circles)
    axes = np.asarray(as_ellipse.ellipse.semi_major)
    arcs = [k for k, u in enumerate(uavs) if kind(u) == "A"]
    assert np.all(axes[arcs] > 0) and np.array_equal(axes[arcs],
                                                     np.asarray(as_ellipse.ellipse.semi_minor)[arcs])
    got = matrix(as_ellipse, terms)
    assert np.array_equal(np.isinf(got), np.isinf(m)) and np.array_equal(got == 0, m == 0)
    fin = np.isfinite(m)
    err = np.abs(got[fin] - m[fin]).max()
    assert err <= 1e-7
    print(f"circle as ellipse: worst |difference| = {err:.2e} s")


# --------------------------------------------------------------------------- 4. invariances

def same_lifetimes(got, want, atol):
    assert np.array_equal(np.isinf(got), np.isinf(want))
    assert np.array_equal(got == 0, want == 0)
    fin = np.isfinite(want)
    err = np.abs(got[fin] - want[fin]).max()
    assert err <= atol, err
    return err


def test_rigid_motion_invariance(mixed, terms):
    _, swarm, m, _ = mixed
    alpha, shift = 2.2, np.array([3100.0, -1700.0, 45.0])
    rot = np.array([[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]])
    p = np.asarray(swarm.position)
    moved = swarm._replace(
        position=jnp.asarray(np.column_stack([p[:, :2] @ rot.T, p[:, 2]]) + shift),
        heading=swarm.heading + alpha,
        ellipse=swarm.ellipse._replace(orientation=swarm.ellipse.orientation + alpha))
    print(f"rigid motion: {same_lifetimes(matrix(moved, terms), m, 1e-7):.2e} s")


def test_scaling_invariance(mixed, terms):
    _, swarm, m, _ = mixed
    s = 1.7
    e = swarm.ellipse
    scaled = swarm._replace(position=swarm.position * s, speed=swarm.speed * s,
                            curvature=swarm.curvature / s, climb_rate=swarm.climb_rate * s,
                            ellipse=e._replace(semi_major=e.semi_major * s,
                                               semi_minor=e.semi_minor * s))
    print(f"scaling: {same_lifetimes(matrix(scaled, terms, comm_range=R * s), m, 1e-7):.2e} s")


def test_time_shift(mixed, terms):
    uavs, _, m, _ = mixed
    t0 = 41.3
    later = [er.advanced(u, t0) for u in uavs]
    got = matrix(engine_swarm(later), terms, horizon=H - t0)
    alive = m > t0
    alive[np.eye(N, dtype=bool)] = False
    assert alive.sum() >= 10
    print(f"time shift: {same_lifetimes(got[alive], m[alive] - t0, 1e-6):.2e} s")
    # pairs broken by t0: 0 if apart at t0, else (linked again) the reference from t0
    again = []
    for i, j in zip(*np.nonzero(np.triu(~alive & (m <= t0), 1))):
        d = float(er.distance(later[i], later[j], [0.0])[0])
        if d >= R:
            assert got[i, j] == 0, (i, j, got[i, j])
        else:
            again.append((i, j))
    for (i, j), c in er.first_crossings(later, R, H - t0, pairs=again).items():
        assert abs(got[i, j] - c.time) < 1e-6 or got[i, j] == c.time, (i, j, got[i, j], c)


# --------------------------------------------------------------------------- 5. front ends

@pytest.mark.slow
def test_front_ends_agree(mixed, terms):
    uavs, swarm, m, crossings = mixed
    assert np.array_equal(m, m.T) and np.all(np.isinf(np.diag(m)))
    pairs, llt = lifetime_links(swarm, R, H, ellipse_terms=terms)
    pairs, llt = np.asarray(pairs), np.asarray(llt)
    linked = {p for p, c in crossings.items() if c.time > 0}
    assert {tuple(p) for p in pairs.tolist()} == linked and len(pairs) == len(linked)
    assert np.allclose(llt, m[pairs[:, 0], pairs[:, 1]], rtol=1e-12, atol=0)
    every = np.array([(i, j) for i in range(N) for j in range(N)])
    got = np.asarray(lifetime_pairs(swarm, every, R, H, ellipse_terms=terms))
    assert np.allclose(got.reshape(N, N), m, rtol=1e-12, atol=0)
    # one process of the spatial split (every pair solved here, one K for the whole swarm)
    pd, ld = llt_jax.lifetime_links_distributed(swarm, R, H)
    assert np.array_equal(np.asarray(pd), pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))])
    assert np.allclose(np.asarray(ld), m[np.asarray(pd)[:, 0], np.asarray(pd)[:, 1]],
                       rtol=1e-12, atol=0)


# --------------------------------------------------------------------------- 6. gradients

def edit(swarm, field, k, change):
    """The swarm with field ``field`` ("x", "y", "z", a Swarm or an EllipseAxes field) of
    UAV k replaced by change(old value)."""
    if field in "xyz":
        p = np.array(swarm.position)
        p[k, "xyz".index(field)] = change(p[k, "xyz".index(field)])
        return swarm._replace(position=jnp.asarray(p))
    if field in EllipseAxes._fields:
        v = np.array(getattr(swarm.ellipse, field))
        v[k] = change(v[k])
        return swarm._replace(ellipse=swarm.ellipse._replace(**{field: jnp.asarray(v)}))
    v = np.array(getattr(swarm, field))
    v[k] = change(v[k])
    return swarm._replace(**{field: jnp.asarray(v)})


def bump(swarm, field, k, h):
    """The swarm with field ``field`` of UAV k moved by h."""
    return edit(swarm, field, k, lambda v: v + h)


def read(grad, field, k):
    """d/d(field of UAV k) out of a gradient Swarm."""
    if field in "xyz":
        return float(grad.position[k, "xyz".index(field)])
    if field in EllipseAxes._fields:
        return float(getattr(grad.ellipse, field)[k])
    return float(getattr(grad, field)[k])


def richardson(f, swarm, field, k, h):
    """df/d(field of UAV k): central differences at h and h/2, Richardson-extrapolated
    (error O(h^4); long lifetimes are far from linear in the inputs)."""
    def central(step):
        return (f(bump(swarm, field, k, step)) - f(bump(swarm, field, k, -step))) / (2 * step)
    return (4 * central(h / 2) - central(h)) / 3


STEP = dict(x=0.05, y=0.05, z=0.05, heading=1e-4, speed=2e-3, climb_rate=1e-3,
            semi_major=0.05, semi_minor=0.05, orientation=1e-4)


def reference_uav(swarm, k):
    """Reference dict of row k of an engine swarm (its ellipse from position and heading)."""
    f = {name: np.asarray(getattr(swarm, name)) for name in
         ("position", "heading", "speed", "curvature", "climb_rate")}
    a, b, psi = (float(np.asarray(x)[k]) for x in swarm.ellipse)
    if a > 0:
        return er.ellipse_from_row(f["position"][k], float(f["heading"][k]),
                                   1 if f["curvature"][k] > 0 else -1, a, b, psi,
                                   float(f["speed"][k]), float(f["climb_rate"][k]))
    return ref.from_engine_fields(*(f[name][k:k + 1] for name in f))[0]


@pytest.mark.slow
def test_gradients_match_finite_differences(mixed, terms):
    uavs, swarm, m, crossings = mixed
    chosen = picks(mixed)
    (i, j), (p, q) = chosen[0], chosen[1]

    def entry(s, a, b):
        return lifetime_matrix(s, R, H, ellipse_terms=terms, capacity=CAP)[a, b]

    # one traced grad serves every pair (indices as arrays, not Python ints)
    grad_of = jax.grad(entry)
    grads = [grad_of(swarm, jnp.int32(a), jnp.int32(b)) for a, b in chosen]
    grad = grads[0]
    # (forward mode: jax.grad runs the engine's custom JVP and transposes it)
    worst = dict(grad=0.0, reference=0.0)
    for (a, b), row in (((i, j), 0), ((p, q), 1)):
        t_star = m[a, b]
        fwd_row = grads[row]
        for k in (a, b):
            for field in FIELDS:
                if field == "curvature" and kind(uavs[k]) == "E":
                    # the magnitude of an ellipse row's curvature is not used
                    assert read(fwd_row, field, k) == 0
                    continue
                if (field in EllipseAxes._fields and kind(uavs[k]) != "E") or \
                        (field == "curvature" and kind(uavs[k]) == "S"):
                    continue
                h = STEP.get(field, 1e-4 * abs(float(swarm.curvature[k])))
                fd = richardson(lambda s: matrix(s, terms)[a, b], swarm, field, k, h)
                # the same derivative of the reference's own lifetime
                ref_fd = richardson(lambda s: er.crossing_near(
                    reference_uav(s, a), reference_uav(s, b), R, t_star, 0.5), swarm, field, k, h)
                fwd = read(fwd_row, field, k)
                scale = max(abs(fd), 1e-3)
                assert abs(fwd - fd) <= 1e-4 * scale, (a, b, k, field, fwd, fd)
                assert abs(ref_fd - fd) <= 1e-4 * scale, (a, b, k, field, ref_fd, fd)
                worst["grad"] = max(worst["grad"], abs(fwd - fd) / scale)
                worst["reference"] = max(worst["reference"], abs(ref_fd - fd) / scale)
    # UAVs outside the pair do not move its lifetime; 0 and +inf pairs have zero gradients
    others = [k for k in range(N) if k not in (i, j)]
    for leaf in jax.tree_util.tree_leaves(grad):
        assert np.all(np.asarray(leaf)[others] == 0)
    for g in grads[2:]:
        for leaf in jax.tree_util.tree_leaves(g):
            assert np.all(np.asarray(leaf) == 0)
    print("gradients: worst relative difference to the engine's FD", worst)


# --------------------------------------------------------------------------- 7. jit

@pytest.mark.slow
def test_jit_matches_eager_and_flags_bad_axes(mixed, terms):
    uavs, swarm, m, _ = mixed
    run = jax.jit(lambda s: lifetime_matrix(s, R, H, ellipse_terms=terms, return_status=True))
    got, status = (np.asarray(x) for x in run(swarm))
    same_lifetimes(got, m, 1e-9)
    assert np.all(status == Status.OK)
    with pytest.raises(ValueError, match="ellipse_terms"):
        jax.jit(lambda s: lifetime_matrix(s, R, H))(swarm)
    k = next(k for k, u in enumerate(uavs) if kind(u) == "E")
    for field, value in (("semi_minor", 1.2 * float(swarm.ellipse.semi_major[k])),
                         ("semi_minor", np.nan), ("semi_minor", -5.0),
                         ("orientation", np.nan), ("curvature", 0.0)):
        got, status = (np.asarray(x) for x in run(edit(swarm, field, k, lambda _: value)))
        hit = np.zeros((N, N), bool)
        hit[k, :] = hit[:, k] = True
        assert np.all(np.isnan(got[hit])) and np.all(status[hit] == Status.BAD_INPUT), field
        same_lifetimes(got[~hit], m[~hit], 1e-9)
        assert np.all(status[~hit] == Status.OK)


# --------------------------------------------------------------------------- 8. bad input

def hello_args(**change):
    """Hello fields of three UAVs: an ellipse (UAV 1), an arc and a straight."""
    e0 = 0.7
    p1 = np.array([500.0 * math.cos(e0), 300.0 * math.sin(e0), 100.0])
    args = dict(position=np.array([[0.0, 400.0, 100.0], p1, [50.0, 50.0, 90.0]]),
                state=["ccw", "cw", "straight"], center=np.zeros((3, 2)),
                radius=np.array([400.0, 500.0, np.nan]), speed=np.array([20.0, 25.0, 15.0]),
                heading=np.array([np.nan, np.nan, 0.3]), climb_rate=None,
                semi_minor=np.array([np.nan, 300.0, np.nan]), orientation=np.zeros(3))
    for k, v in change.items():
        if isinstance(v, tuple):
            arr = np.array(args[k], dtype=float)
            arr[v[0]] = v[1]
            v = arr
        args[k] = v
    return args


def test_hello_ellipse_row_accepted():
    s = Swarm.from_hello(**hello_args())
    assert np.array_equal(np.asarray(s.ellipse.semi_major), [0.0, 500.0, 0.0])
    assert float(s.curvature[1]) < 0 and float(s.curvature[0]) == 1 / 400.0
    on_circle = (1, [500.0 * math.cos(0.7), 500.0 * math.sin(0.7), 100.0])
    for circle in (np.nan, 500.0):                                # NaN or b == a: the circle
        plain = Swarm.from_hello(**hello_args(semi_minor=(1, circle), position=on_circle))
        assert plain.ellipse is None and float(plain.curvature[1]) == -1 / 500.0


@pytest.mark.parametrize("change,match", [
    (dict(position=(1, [500.0 * math.cos(0.7) + 1.0, 300.0 * math.sin(0.7), 100.0])),
     r"position: UAV 1 is not on its ellipse"),
    (dict(semi_minor=(1, 520.0)), r"semi_minor: UAV 1: expected 0 < semi_minor <= radius"),
    (dict(semi_minor=(1, -3.0)), r"semi_minor: UAV 1: expected 0 < semi_minor"),
    (dict(semi_minor=(1, 0.0)), r"semi_minor: UAV 1: expected 0 < semi_minor"),
    (dict(orientation=(1, np.nan)), r"orientation: UAV 1: expected a finite angle"),
])
def test_hello_bad_ellipse_rows(change, match):
    with pytest.raises(ValueError, match=match):
        Swarm.from_hello(**hello_args(**change))


@pytest.mark.parametrize("change,match", [
    (dict(semi_minor=600.0), r"ellipse\.semi_minor: UAV 1: expected semi_minor <= semi_major"),
    (dict(semi_minor=0.0), r"ellipse\.semi_minor: UAV 1: expected a semi-minor axis > 0"),
    (dict(curvature=0.0), r"curvature: UAV 1: expected a non-zero curvature on an ellipse"),
    (dict(orientation=np.nan), r"ellipse\.orientation: UAV 1: expected finite numbers"),
])
def test_create_bad_ellipse_rows(change, match):
    good = Swarm.from_hello(**hello_args())
    f = {name: np.array(getattr(good, name)) for name in ("position", "heading", "speed",
                                                         "curvature", "climb_rate")}
    axes = {name: np.array(v) for name, v in good.ellipse._asdict().items()}
    for name, value in change.items():
        (f if name in f else axes)[name][1] = value
    with pytest.raises(ValueError, match=match):
        Swarm.create(**f, ellipse=EllipseAxes(**axes))


@pytest.mark.parametrize("call", [
    lambda s: llt_jax.turn_centers(s),
], ids=["turn_centers"])
def test_arc_only_functions_refuse_ellipses(call, request):
    swarm = Swarm.from_hello(**hello_args())
    name = request.node.callspec.id
    with pytest.raises(ValueError, match=rf"{name} supports arcs and straights only, not "
                                         r"elliptical orbits"):
        call(swarm)


# --------------------------------------------------------------------------- 9. positions

def test_advance_swarm_follows_the_reference(mixed):
    """advance_swarm moves ellipse rows along their orbit (the plan evaluator's step):
    positions against the arc-length reference, the state restarting the same orbit."""
    uavs, swarm, _, _ = mixed
    for dt in (0.0, 37.5, 400.0):
        moved = llt_jax.advance_swarm(swarm, dt)
        for k, u in enumerate(uavs):
            np.testing.assert_allclose(np.asarray(moved.position[k]), er.positions(u, [dt])[0],
                                       rtol=0, atol=1e-6, err_msg=f"{k} {kind(u)} {dt}")
    again = llt_jax.advance_swarm(llt_jax.advance_swarm(swarm, 150.0), 250.0)
    np.testing.assert_allclose(np.asarray(again.position),
                               np.asarray(llt_jax.advance_swarm(swarm, 400.0).position),
                               rtol=0, atol=1e-6)


@pytest.mark.slow
def test_positions_follow_the_reference(mixed):
    uavs, swarm, _, _ = mixed
    t = np.concatenate([np.linspace(0.0, H, 61), [1234.5, 5e3]])
    got = np.asarray(llt_jax.positions(swarm, t))
    worst = {}
    for k, u in enumerate(uavs):
        err = np.abs(got[:, k] - er.positions(u, t)).max()
        assert err < 1e-6, (k, kind(u), err)
        worst[kind(u)] = max(worst.get(kind(u), 0.0), err)
    print("positions: worst error (m) by kind", worst)


def test_a_swarm_as_a_one_segment_plan_has_the_same_lifetimes(mixed):
    """The swarm as a plan (one segment per UAV, ellipses included): plan_lifetimes and
    the first interval of link_intervals (the every-crossing mode) give the swarm's
    lifetime matrix (the first-crossing mode)."""
    _, swarm, m, _ = mixed
    n = swarm.position.shape[0]
    plan = llt_jax.plan_from_segments(np.arange(n), np.zeros(n), swarm, H)
    got = llt_jax.plan_lifetimes(plan, R, 0.0)
    np.testing.assert_allclose(got, np.asarray(m), rtol=1e-9, atol=1e-9)
    li = llt_jax.link_intervals(plan, R)
    first = li.up_censored
    down = np.where(li.down_censored, np.inf, li.down)[first]
    np.testing.assert_allclose(down, np.asarray(m)[li.i[first], li.j[first]], rtol=1e-9,
                               atol=1e-9)
    assert first.sum() == int(np.sum(np.triu(np.asarray(m) > 0, 1)))


# --------------------------------------------------------------------------- 10. K given

def test_too_few_terms_are_refused_and_too_thin_names_the_uav(mixed, terms):
    _, swarm, _, _ = mixed
    rows = np.flatnonzero(np.asarray(swarm.ellipse.semi_major) > 0)
    with pytest.raises(ValueError, match=r"ellipse_terms: K = 1 terms leave a proven position "
                                         r"error of .* m on UAV \d+ .*K >= \d+"):
        lifetime_matrix(swarm, R, H, ellipse_terms=1, capacity=CAP)
    # a smaller solver tol asks for more terms (the series may use tol / 8)
    assert swarm_terms(swarm, 1e-9) > swarm_terms(swarm)
    # the error names the swarm's UAV, not its index among the ellipses
    k = int(rows[-1])
    b = np.array(swarm.ellipse.semi_minor)
    b[k] = 0.02 * float(swarm.ellipse.semi_major[k])
    thin = swarm._replace(ellipse=swarm.ellipse._replace(semi_minor=jnp.asarray(b)))
    with pytest.raises(ValueError, match=rf"semi_minor: UAV {k}: b/a = 0.02 needs about"):
        lifetime_matrix(thin, R, H, capacity=CAP)


@pytest.mark.slow
def test_positions_under_jit_and_a_mixed_pair(mixed, terms):
    uavs, swarm, m, _ = mixed
    t = jnp.asarray([0.0, 77.7, 300.0])
    got = jax.jit(lambda s, t: llt_jax.positions(s, t, ellipse_terms=terms))(swarm, t)
    assert np.allclose(np.asarray(got), np.asarray(llt_jax.positions(swarm, t)), rtol=0,
                       atol=1e-7)
    on = np.asarray(swarm.ellipse.semi_major) > 0
    link = on[:, None] & ~on[None, :] & (m > 0) & np.isfinite(m)
    i, j = (int(x[0]) for x in np.nonzero(link))   # an ellipse linked to an arc or straight
    one = lambda k: jax.tree_util.tree_map(lambda f: f[k], swarm)   # noqa: E731
    lone = one(j)._replace(ellipse=None)        # a single UAV without ellipse axes
    for a, b in ((one(i), lone), (lone, one(i))):
        got = float(llt_jax.pair_lifetime(a, b, R, H, ellipse_terms=terms))
        assert got == pytest.approx(m[i, j], rel=1e-12, abs=1e-12)
