"""Elliptical orbits: the Fourier inverse arc length against an independent SciPy reference.

The reference walks the arc length with ``scipy.special.ellipeinc`` and inverts it with
``scipy.optimize.brentq`` (no series, no FFT); perimeters come from ``ellipe``.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import optimize

import llt_jax
from llt_jax import (Ellipse, Swarm, ellipse_coefficients, ellipse_error_bound,
                     ellipse_max_curvature, ellipse_perimeter, ellipse_position_velocity,
                     ellipse_positions, ellipse_state, ellipse_terms)
from llt_jax.ellipse import ellipse_phase
from ellipse_reference import ref_perimeter, ref_positions


# --------------------------------------------------------------------------- the reference

def orbit(center=(0.0, 0.0), a=1000.0, b=500.0, psi=0.0, direction=1, speed=20.0,
          phase=0.0, altitude=100.0, climb=0.0):
    return dict(center=center, a=a, b=b, psi=psi, direction=direction, speed=speed,
                phase=phase, altitude=altitude, climb=climb)


def make(orbits):
    return Ellipse.create(np.array([o["center"] for o in orbits], float),
                          [o["a"] for o in orbits], [o["b"] for o in orbits],
                          [o["psi"] for o in orbits], [o["direction"] for o in orbits],
                          [o["speed"] for o in orbits], [o["phase"] for o in orbits],
                          [o["altitude"] for o in orbits], [o["climb"] for o in orbits])


ORBITS = [
    orbit((100.0, -50.0), 1000.0, 900.0, 0.4, 1, 25.0, 0.3, 150.0, 0.5),
    orbit((-2000.0, 300.0), 800.0, 400.0, -2.0, -1, 18.0, 2.5, 120.0, -0.2),
    orbit((500.0, 500.0), 1500.0, 375.0, 1.1, 1, 30.0, -1.0, 200.0, 0.0),
    orbit((0.0, 0.0), 600.0, 90.0, 3.0, -1, 15.0, 0.0, 90.0, 0.0),       # b/a = 0.15
]


@pytest.fixture(scope="module")
def swarm_series():
    e = make(ORBITS)
    k = ellipse_terms(e, 1e-6)
    return e, k, ellipse_coefficients(e, k)


# --------------------------------------------------------------------------- accuracy

def test_positions_match_arc_length_reference(swarm_series):
    e, k, series = swarm_series
    period = max(ref_perimeter(o["a"], o["b"]) / o["speed"] for o in ORBITS)
    t = np.concatenate([np.linspace(0.0, 3 * period, 301), [7.3e4, 1e5 + 0.25]])
    got = np.asarray(ellipse_position_velocity(series, t[:, None])[0])      # (T, N, 3)
    bound = ellipse_error_bound(e, k)
    assert np.all(bound <= 1e-6)
    for i, o in enumerate(ORBITS):
        err = np.abs(got[:, i] - ref_positions(o, t)).max()
        assert err <= bound[i] + 1e-12 * o["a"], (i, err, bound[i])
        assert err < 1e-6


def test_error_bound_holds_and_is_not_vacuous():
    # few terms on purpose: the series error is then far above rounding and measurable
    o = orbit(a=1000.0, b=300.0, speed=1.0)
    e = make([o])
    perimeter = ref_perimeter(o["a"], o["b"])
    s = np.linspace(0.0, perimeter / 2, 4001)
    truth = ref_positions(o, s)
    full = ellipse_coefficients(e, 60, grid=256)     # c_k do not depend on K: truncate
    for k in (4, 12, 30, 60):
        series = full._replace(coefficients=full.coefficients[..., :k])
        got = np.asarray(ellipse_position_velocity(series, s[:, None])[0])
        err = np.hypot(*(got[:, 0, :2] - truth[:, :2]).T).max()
        bound = ellipse_error_bound(e, k, grid=256)[0]
        assert err <= bound, (k, err, bound)
        assert err >= bound / 300, (k, err, bound)        # same decay rate, modest constant


def test_terms_grow_as_stated_and_meet_the_tolerance():
    ks = []
    for ratio in (0.9, 0.5, 0.2, 0.1):
        e = make([orbit(a=1000.0, b=1000.0 * ratio)])
        k = ellipse_terms(e, 1e-6)
        assert ellipse_error_bound(e, k)[0] <= 1e-6 < ellipse_error_bound(e, k - 1)[0]
        ks.append(k)
    assert ks == sorted(ks) and ks[-1] > 500            # ~ (a/b)^2
    assert ellipse_terms(make([orbit(a=700.0, b=700.0)])) == 0


def test_perimeter_against_scipy():
    for ratio in (1.0, 0.99, 0.5, 0.1, 1e-3, 1e-6):
        got = float(ellipse_perimeter(1234.5, 1234.5 * ratio))
        assert abs(got - ref_perimeter(1234.5, 1234.5 * ratio)) <= 1e-13 * got, ratio


def test_periodic_with_scipy_perimeter(swarm_series):
    _, _, series = swarm_series
    periods = np.array([ref_perimeter(o["a"], o["b"]) / o["speed"] for o in ORBITS])
    assert np.allclose(np.asarray(series.perimeter), periods * [o["speed"] for o in ORBITS],
                       rtol=1e-13, atol=0)
    t = np.array([0.0, 17.3, 401.9])[:, None]
    p0 = np.asarray(ellipse_position_velocity(series, t)[0])
    for laps in (1, 7):
        p1 = np.asarray(ellipse_position_velocity(series, t + laps * periods)[0])
        climb = np.array([o["climb"] for o in ORBITS]) * laps * periods
        assert np.abs(p1[..., :2] - p0[..., :2]).max() < 1e-9
        assert np.allclose(p1[..., 2] - p0[..., 2], climb, rtol=0, atol=1e-9)


def test_speed_constant_over_many_periods(swarm_series):
    _, _, series = swarm_series
    t = np.linspace(0.0, 2e4, 20001)[:, None]                 # tens of laps
    v = np.asarray(ellipse_position_velocity(series, t)[1])
    speed = np.hypot(v[..., 0], v[..., 1])
    want = np.array([o["speed"] for o in ORBITS])
    assert np.abs(speed / want - 1).max() < 1e-9
    assert np.allclose(v[..., 2], [o["climb"] for o in ORBITS], rtol=0, atol=1e-15)


def test_velocity_is_the_derivative_of_position(swarm_series):
    _, _, series = swarm_series
    t = np.linspace(0.0, 500.0, 97)[:, None]
    h = 1e-4
    pos = lambda tt: np.asarray(ellipse_position_velocity(series, tt)[0])
    fd = (pos(t + h) - pos(t - h)) / (2 * h)
    v = np.asarray(ellipse_position_velocity(series, t)[1])
    assert np.abs(fd - v).max() < 1e-7
    jac = jax.vmap(jax.jacfwd(lambda tt: ellipse_position_velocity(series, tt)[0]))(
        jnp.asarray(t[:, 0]))
    assert np.abs(np.asarray(jac) - v).max() < 1e-7       # d/dt of the K-term series


def test_circle_equals_the_constant_curvature_arc():
    rng = np.random.default_rng(4)
    n = 6
    c = rng.uniform(-1e3, 1e3, (n, 2))
    r = rng.uniform(50.0, 2000.0, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    e0 = rng.uniform(-math.pi, math.pi, n)
    d = rng.choice([-1.0, 1.0], n)
    v = rng.uniform(5.0, 40.0, n)
    z = rng.uniform(50.0, 300.0, n)
    vz = rng.uniform(-2.0, 2.0, n)
    e = Ellipse.create(c, r, r, psi, d, v, e0, z, vz)
    theta = psi + e0
    p0 = np.column_stack([c + r[:, None] * np.column_stack([np.cos(theta), np.sin(theta)]), z])
    arc = Swarm.create(p0, theta + d * math.pi / 2, v, d / r, vz)
    t = np.array([0.0, 0.5, 13.0, 777.7, 5e3])
    want = np.asarray(llt_jax.positions(arc, t))
    got = np.asarray(ellipse_positions(e, t))
    assert np.abs(got - want).max() < 1e-9
    state = ellipse_state(ellipse_coefficients(e, 0), t[:, None])
    assert np.allclose(np.asarray(state.curvature), d / r, rtol=1e-12, atol=0)


@pytest.mark.slow
def test_cw_is_the_mirror_of_ccw():
    ccw = orbit((300.0, -100.0), 900.0, 350.0, 0.7, 1, 22.0, 1.2, 100.0, 0.3)
    cw = dict(ccw, direction=-1, phase=-ccw["phase"])
    e = make([ccw, cw])
    series = ellipse_coefficients(e, ellipse_terms(e))
    t = np.linspace(0.0, 400.0, 81)[:, None]
    p, v = (np.asarray(x) for x in ellipse_position_velocity(series, t))
    u = np.array([math.cos(ccw["psi"]), math.sin(ccw["psi"])])
    reflect = 2 * np.outer(u, u) - np.eye(2)                    # across the major axis
    c = np.asarray(ccw["center"])
    assert np.abs((p[:, 0, :2] - c) @ reflect.T - (p[:, 1, :2] - c)).max() < 1e-9
    assert np.abs(v[:, 0, :2] @ reflect.T - v[:, 1, :2]).max() < 1e-9
    assert np.allclose(p[:, 0, 2], p[:, 1, 2], rtol=0, atol=1e-12)


def test_curvature_bound_and_osculating_state(swarm_series):
    _, _, series = swarm_series
    t = np.linspace(0.0, 600.0, 6001)[:, None]
    state = ellipse_state(series, t)
    bound = np.asarray(ellipse_max_curvature(series.semi_major, series.semi_minor))
    kappa = np.asarray(state.curvature)
    assert np.all(np.abs(kappa) <= bound * (1 + 1e-12))
    assert np.all(np.abs(kappa).max(0) > 0.999 * bound)     # reached at the vertices
    assert np.array_equal(np.sign(kappa[0]), [o["direction"] for o in ORBITS])
    # curvature of the reference track by finite differences of the reference
    o, h = ORBITS[1], 1e-2
    tt = np.array([3.0, 40.0, 95.5])
    pts = [ref_positions(o, tt + k * h)[:, :2] for k in (-1, 0, 1)]
    vel, acc = (pts[2] - pts[0]) / (2 * h), (pts[2] - 2 * pts[1] + pts[0]) / h ** 2
    fd_kappa = (vel[:, 0] * acc[:, 1] - vel[:, 1] * acc[:, 0]) / o["speed"] ** 3
    got = np.asarray(ellipse_state(series, tt[:, None]).curvature)[:, 1]
    assert np.allclose(got, fd_kappa, rtol=1e-5, atol=0)
    heading = np.asarray(state.heading)
    vel = np.asarray(ellipse_position_velocity(series, t)[1])
    assert np.allclose(np.cos(heading), vel[..., 0] / np.hypot(vel[..., 0], vel[..., 1]),
                       atol=1e-12)


# --------------------------------------------------------------------------- phase and checks

def brute_distance(p, c, a, b, psi):
    """Distance from p to the ellipse by dense sampling + bounded scalar minimisation."""
    u = np.array([math.cos(psi), math.sin(psi)])
    v = np.array([-u[1], u[0]])
    d2 = lambda e: float(np.sum((c + a * math.cos(e) * u + b * math.sin(e) * v - p) ** 2))
    grid = np.linspace(-math.pi, math.pi, 4001)
    k = int(np.argmin([d2(g) for g in grid]))
    res = optimize.minimize_scalar(d2, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, 4000)]),
                                   method="bounded", options={"xatol": 1e-13})
    return math.sqrt(res.fun), res.x


def test_phase_of_points_on_the_ellipse():
    rng = np.random.default_rng(0)
    n = 40
    c = rng.uniform(-500, 500, (n, 2))
    a = rng.uniform(100, 2000, n)
    b = a * rng.uniform(0.25, 1.0, n)
    b[4:8] = a[4:8] * np.array([0.01, 0.03, 0.1, 1.0])
    psi = rng.uniform(-4, 4, n)
    e0 = rng.uniform(-math.pi, math.pi, n)
    e0[:4] = [0.0, math.pi / 2, math.pi, -math.pi / 2]        # on the axes
    u = np.column_stack([np.cos(psi), np.sin(psi)])
    v = np.column_stack([-u[:, 1], u[:, 0]])
    p = c + (a * np.cos(e0))[:, None] * u + (b * np.sin(e0))[:, None] * v
    got = ellipse_phase(p, c, a, b, psi)
    assert np.abs(np.angle(np.exp(1j * (got - e0)))).max() < 1e-9
    o = Ellipse.from_position(np.column_stack([p, np.full(n, 120.0)]), c, a, b, psi,
                              "ccw", 20.0)
    assert np.allclose(np.asarray(o.altitude), 120.0)
    assert np.abs(np.angle(np.exp(1j * (np.asarray(o.phase) - e0)))).max() < 1e-9
    round_ = np.flatnonzero(b >= 0.25 * a)                    # few terms: series start point
    sub = jax.tree_util.tree_map(lambda x: x[round_], o)
    start = np.asarray(ellipse_positions(sub, 0.0))
    assert np.abs(start[:, :2] - p[round_]).max() < 1e-6


@pytest.mark.slow
def test_nearest_point_distance_against_brute_force():
    # the distance the on-ellipse check uses
    from llt_jax.ellipse_points import nearest_point as _nearest_point
    rng = np.random.default_rng(1)
    for _ in range(30):
        a = rng.uniform(100, 1000)
        b = a * rng.uniform(0.1, 1.0)
        p = rng.uniform(-1.5 * a, 1.5 * a, 2)
        _, _, dist = _nearest_point(np.array([p[0]]), np.array([p[1]]), np.array([a]),
                                    np.array([b]))
        want, _ = brute_distance(p, np.zeros(2), a, b, 0.0)
        assert abs(dist[0] - want) < 1e-6 * a, (a, b, p, dist, want)
    # on an axis, inside the evolute and outside
    for p in ([0.0, 0.0], [300.0, 0.0], [990.0, 0.0], [1200.0, 0.0], [0.0, 10.0],
              [0.0, 900.0]):
        _, _, dist = _nearest_point(np.array([p[0]]), np.array([p[1]]), np.array([1000.0]),
                                    np.array([400.0]))
        want, _ = brute_distance(np.array(p), np.zeros(2), 1000.0, 400.0, 0.0)
        assert abs(dist[0] - want) < 1e-6, (p, dist, want)


def test_off_ellipse_position_rejected():
    c = np.array([[0.0, 0.0], [50.0, 50.0]])
    p = np.array([[1000.0, 0.0, 100.0], [50.0, 50.0 + 400.0 * (1 + 5e-6), 100.0]])
    with pytest.raises(ValueError, match=r"UAV 1 is not on its ellipse: distance from the "
                       r"ellipse = 0\.00(19|20)\d* m but tolerance = 1e-06 \* semi_major = "
                       r"0\.001 m"):
        Ellipse.from_position(p, c, 1000.0, 400.0, 0.0, 1, 20.0)
    p[1, 1] = 50.0 + 400.0 * (1 + 2e-6)                       # within 1e-6 a: accepted
    o = Ellipse.from_position(p, c, 1000.0, 400.0, 0.0, [1, -1], 20.0)
    assert np.allclose(np.asarray(o.phase), [0.0, math.pi / 2], atol=1e-12)
    assert np.array_equal(np.asarray(o.direction), [1.0, -1.0])


BAD = [
    (dict(semi_minor=1200.0), r"semi_minor: UAV 0: expected b <= semi_major a = 1000"),
    (dict(semi_minor=0.0), r"semi_minor: UAV 0: expected b > 0, got 0"),
    (dict(semi_minor=-3.0), r"semi_minor: UAV 0: expected b > 0"),
    (dict(semi_major=-5.0, semi_minor=-6.0), r"semi_major: UAV 0: expected a > 0"),
    (dict(semi_minor=[400.0, np.nan]), r"semi_minor: UAV 1: expected finite numbers, got nan"),
    (dict(semi_major=np.inf), r"semi_major: UAV 0: expected finite numbers, got inf"),
    (dict(phase=np.nan), r"phase: UAV 0: expected finite numbers"),
    (dict(speed=[20.0, -1.0]), r"speed: UAV 1: expected a speed >= 0, got -1"),
    (dict(speed=True), r"speed: expected numbers, got booleans"),
    (dict(orientation="north"), r"orientation: expected numbers"),
    (dict(direction=0), r"direction: UAV 0: an orbit turns"),
    (dict(direction=[1, "straight"]), r"direction: UAV 1: an orbit turns"),
    (dict(direction=2), r"state: UAV 0: unknown movement state 2"),
    (dict(altitude=[1.0, 2.0, 3.0]), r"altitude: expected a scalar or shape \(2,\)"),
    (dict(center=[[0.0, 0.0, 0.0]]), r"center: expected shape \(N, 2\)"),
    (dict(center=[[0.0, np.nan], [0.0, 0.0]]), r"center: UAV 0: expected finite numbers"),
]


@pytest.mark.parametrize("change,match", BAD)
def test_bad_parameters_rejected(change, match):
    args = dict(center=[[0.0, 0.0], [10.0, 0.0]], semi_major=1000.0, semi_minor=400.0,
                orientation=0.0, direction=1, speed=20.0, phase=0.0)
    args.update(change)
    with pytest.raises(ValueError, match=match):
        Ellipse.create(**args)


def test_bad_fields_rejected_by_the_engine_entry_points():
    good = make([orbit()])
    for field, value, match in [("semi_minor", [1500.0], "expected b <= semi_major"),
                                ("semi_minor", [np.nan], "expected finite numbers"),
                                ("direction", [0.5], r"expected \+1 \(CCW\) or -1")]:
        bad = good._replace(**{field: jnp.asarray(value)})
        for call in (lambda: ellipse_coefficients(bad, 4), lambda: ellipse_terms(bad),
                     lambda: ellipse_error_bound(bad, 4)):
            with pytest.raises(ValueError, match=match):
                call()
    with pytest.raises(ValueError, match=r"grid: expected an even number > 2 terms = 40"):
        ellipse_coefficients(good, 20, grid=32)
    with pytest.raises(ValueError, match=r"tol: expected a finite number > 0"):
        ellipse_terms(good, tol=float("nan"))
    thin = make([orbit(), orbit(a=1000.0, b=60.0)])
    with pytest.raises(ValueError, match=r"semi_minor: UAV 1: b/a = 0\.06 needs about \d+ "
                       r"Fourier terms .* max_terms = 1024"):
        ellipse_terms(thin, 1e-6)
    assert 1024 < ellipse_terms(thin, 1e-6, max_terms=4000) < 4000


# --------------------------------------------------------------------------- gradients

@pytest.mark.slow
@pytest.mark.parametrize("wrt", ["semi_major", "semi_minor", "speed", "t"])
def test_gradients_match_finite_differences_of_the_reference(wrt):
    o = orbit((30.0, -40.0), 900.0, 420.0, 0.6, -1, 21.0, 0.9, 110.0, 0.0)
    e = make([o])
    k = ellipse_terms(e, 1e-9)
    t0 = 83.0
    key = {"semi_major": "a", "semi_minor": "b", "speed": "speed"}

    def position(x):
        tt = x if wrt == "t" else t0
        ee = e if wrt == "t" else e._replace(**{wrt: jnp.reshape(x, (1,))})
        return ellipse_position_velocity(ellipse_coefficients(ee, k), tt)[0][0, :2]

    x0 = t0 if wrt == "t" else float(getattr(e, wrt)[0])
    jac = np.asarray(jax.jit(jax.jacrev(position))(jnp.asarray(x0)))
    assert np.all(np.isfinite(jac))
    h = 1e-4 * max(abs(x0), 1.0)

    def ref(x):
        if wrt == "t":
            return ref_positions(o, [x])[0, :2]
        return ref_positions(dict(o, **{key[wrt]: x}), [t0])[0, :2]

    fd = (ref(x0 + h) - ref(x0 - h)) / (2 * h)
    assert np.allclose(jac, fd, rtol=1e-6, atol=1e-7), (jac, fd)


def test_float32_positions_close_to_float64(float32):
    e = make(ORBITS[:3])
    series = ellipse_coefficients(e, 190)
    assert series.coefficients.dtype == jnp.float32
    t = np.linspace(0.0, 300.0, 31, dtype=np.float32)[:, None]
    got = np.asarray(ellipse_position_velocity(series, t)[0], float)
    for i, o in enumerate(ORBITS[:3]):
        assert np.abs(got[:, i] - ref_positions(o, t[:, 0])).max() < 2e-3   # ~1e-6 a


def test_gradient_at_a_circle_needs_one_term():
    o = orbit((0.0, 0.0), 500.0, 500.0, 0.3, 1, 20.0, 0.8, 100.0, 0.0)
    e = make([o])

    def jac(k):
        f = lambda b: ellipse_position_velocity(
            ellipse_coefficients(e._replace(semi_minor=jnp.reshape(b, (1,))), k), 37.0)[0][0, :2]
        return np.asarray(jax.jit(jax.jacfwd(f))(500.0))

    h = 1e-3        # one-sided: the reference needs b <= a
    r = lambda b: ref_positions(dict(o, b=b), [37.0])[0, :2]
    fd = (-3 * r(500.0) + 4 * r(500.0 - h) - r(500.0 - 2 * h)) / (-2 * h)
    assert np.allclose(jac(1), fd, rtol=1e-6, atol=1e-7)
    assert not np.allclose(jac(0), fd, rtol=1e-2)      # K = 0 drops dc_1/db (documented)
