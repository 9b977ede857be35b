"""Loiter patterns as plans: closed, periodic, on their tracks, and solvable by plan_lifetimes.

The tracks are checked against their geometric description written here (circles and
straights in the pattern's frame), joints through the independent reference motion
(centre/angle form), lifetimes against dense sampling plus a SciPy root finder.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import reference as ref
from llt_jax import (circle_orbit, ellipse_orbit, figure_eight, join_plans, loiter_period,
                     plan_lifetimes, plan_positions, plan_state, racetrack, segment_counts)

CENTRES = np.array([[0.0, 0.0], [1500.0, -700.0], [-300.0, 2500.0]])
RADII = np.array([150.0, 320.0, 80.0])
STRAIGHTS = np.array([600.0, 0.0, 1200.0])
SPEEDS = np.array([22.0, 30.0, 15.0])
THETAS = np.array([0.3, -2.2, 1.4])
DIRS = np.array([1, -1, -1])
PHASES = np.array([0.0, 0.37, 1.81])
ALTS = np.array([100.0, 150.0, 220.0])
HORIZON = 900.0


def build(kind):
    common = dict(orientation=THETAS, direction=DIRS, altitude=ALTS, phase=PHASES)
    if kind == "circle":
        return circle_orbit(CENTRES, RADII, SPEEDS, HORIZON, **common)
    if kind == "racetrack":
        return racetrack(CENTRES, RADII, STRAIGHTS, SPEEDS, HORIZON, **common)
    return figure_eight(CENTRES, RADII, SPEEDS, HORIZON, **common)


KINDS = ["circle", "racetrack", "figure_eight"]


def period(kind):
    return loiter_period(kind, RADII, SPEEDS, STRAIGHTS if kind == "racetrack" else 0.0)


def local(points, i):
    """Points (T, 2) in UAV i's pattern frame (origin c, x along the orientation)."""
    d = points - CENTRES[i]
    c, s = math.cos(THETAS[i]), math.sin(THETAS[i])
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def off_track(kind, xy, i):
    """Distance of local points from the pattern's track, from its geometric description."""
    r, half = RADII[i], STRAIGHTS[i] / 2
    x, y = xy[:, 0], xy[:, 1]
    if kind == "circle":
        return np.abs(np.hypot(x, y) - r)
    if kind == "figure_eight":
        return np.minimum(np.abs(np.hypot(x - r, y) - r), np.abs(np.hypot(x + r, y) - r))
    on_straight = np.where(np.abs(x) <= half, np.abs(np.abs(y) - r), np.inf)
    right = np.where(x >= half, np.abs(np.hypot(x - half, y) - r), np.inf)
    left = np.where(x <= -half, np.abs(np.hypot(x + half, y) - r), np.inf)
    return np.minimum(on_straight, np.minimum(right, left))


def real_segments(plan, i):
    start = np.asarray(plan.start[i])
    k = int(np.sum(np.isfinite(start)))
    f = {n: np.asarray(v[i, :k]) for n, v in plan.segments._asdict().items() if v is not None}
    uavs = ref.from_engine_fields(f["position"], f["heading"], f["speed"], f["curvature"],
                                  f["climb_rate"])
    return start[:k], uavs


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("kind", KINDS)
def test_closed_at_every_joint(kind):
    plan = build(kind)
    for i in range(3):
        start, uavs = real_segments(plan, i)
        assert start[0] == 0.0 and np.all(np.diff(start) > 0) and start[-1] < HORIZON
        for k in range(len(uavs) - 1):
            u, nxt = uavs[k], uavs[k + 1]
            end = ref.positions(u, start[k + 1] - start[k])[0]
            assert np.abs(end - nxt["position"]).max() < 1e-9, (kind, i, k)
            if u["state"] == 0:
                tangent = u["heading"]
            else:
                tangent = math.atan2(end[1] - u["center"][1], end[0] - u["center"][0]) \
                    + u["state"] * math.pi / 2
            assert abs(wrap(tangent - nxt["heading"])) < 1e-9, (kind, i, k)
    # segments a lap: 1, 4 (2 without straights), 2
    per_lap = {"circle": [1, 1, 1], "racetrack": [4, 2, 4], "figure_eight": [2, 2, 2]}[kind]
    laps = HORIZON / period(kind)
    counts = segment_counts(plan)
    assert np.all(np.abs(counts - laps * np.array(per_lap)) <= 2)


@pytest.mark.parametrize("kind", KINDS)
def test_periodic_and_on_the_track(kind):
    plan = build(kind)
    t = np.linspace(0.0, HORIZON, 9001)
    p = np.asarray(plan_positions(plan, t))
    for i in range(3):
        assert np.abs(off_track(kind, local(p[:, i, :2], i), i)).max() < 1e-9
        assert np.allclose(p[:, i, 2], ALTS[i], rtol=0, atol=1e-12)
    per = period(kind)
    t0 = np.array([0.0, 3.7, 55.5, 123.4])
    for i in range(3):
        a = np.asarray(plan_positions(plan, t0))[:, i]
        for laps in (1, 2):
            b = np.asarray(plan_positions(plan, t0 + laps * per[i]))[:, i]
            assert np.abs(a - b).max() < 1e-9, (kind, i, laps)
        # not periodic at a shorter time: the lap is the period
        c = np.asarray(plan_positions(plan, t0 + 0.37 * per[i]))[:, i]
        assert np.abs(a - c).max() > 1.0


@pytest.mark.parametrize("kind", KINDS)
def test_speed_constant_and_sense_of_rotation(kind):
    plan = build(kind)
    t = np.linspace(1.0, HORIZON - 1.0, 4001)
    h = 1e-4
    v = (np.asarray(plan_positions(plan, t + h)) - np.asarray(plan_positions(plan, t - h))) \
        / (2 * h)
    speed = np.hypot(v[..., 0], v[..., 1])
    assert np.abs(speed / SPEEDS - 1).max() < 1e-7
    p = np.asarray(plan_positions(plan, t))
    for i in range(3):
        xy = local(p[:, i, :2], i)
        c, s = math.cos(THETAS[i]), math.sin(THETAS[i])
        vl = np.column_stack([c * v[:, i, 0] + s * v[:, i, 1], -s * v[:, i, 0] + c * v[:, i, 1]])
        if kind == "figure_eight":   # +x lobe in `direction`, the other lobe the other way
            about = np.where(xy[:, :1] > 0, [RADII[i], 0.0], [-RADII[i], 0.0])
            want = np.where(xy[:, 0] > 0, DIRS[i], -DIRS[i])
        else:
            about, want = 0.0, DIRS[i]
        rel = xy - about
        turn = rel[:, 0] * vl[:, 1] - rel[:, 1] * vl[:, 0]
        away = np.abs(xy[:, 0]) > 1e-3 * RADII[i]          # off the crossing point
        want = np.broadcast_to(want, turn.shape)
        assert np.all(np.sign(turn[away]) == want[away]), (kind, i)


def test_phase_and_reference_points():
    t = np.array([0.0])
    common = dict(orientation=0.5, altitude=80.0)
    c = np.array([[10.0, 20.0]])
    rot = np.array([math.cos(0.5), math.sin(0.5)])
    left = np.array([-rot[1], rot[0]])
    p = np.asarray(circle_orbit(c, 100.0, 10.0, 60.0, **common).segments.position[0, 0])
    assert np.allclose(p[:2], c[0] + 100.0 * rot)
    p = np.asarray(plan_positions(racetrack(c, 100.0, 400.0, 10.0, 60.0, **common), t))[0, 0]
    assert np.allclose(p[:2], c[0] - 200.0 * rot - 100.0 * left)
    p = np.asarray(plan_positions(racetrack(c, 100.0, 400.0, 10.0, 60.0, direction="cw",
                                            **common), t))[0, 0]
    assert np.allclose(p[:2], c[0] - 200.0 * rot + 100.0 * left)
    # a quarter lap of a figure-eight: the far point of the +orientation lobe
    p = np.asarray(plan_positions(figure_eight(c, 100.0, 10.0, 60.0, phase=0.25, **common),
                                  t))[0, 0]
    assert np.allclose(p[:2], c[0] + 200.0 * rot)
    # phase is taken mod 1, and the state matches the plan
    a = racetrack(c, 100.0, 400.0, 10.0, 60.0, phase=0.3, **common)
    b = racetrack(c, 100.0, 400.0, 10.0, 60.0, phase=-2.7, **common)
    assert np.allclose(np.asarray(plan_positions(a, [0.0, 30.0])),
                       np.asarray(plan_positions(b, [0.0, 30.0])), atol=1e-9)
    s = plan_state(a, 12.0)
    assert np.allclose(np.asarray(s.position), np.asarray(plan_positions(a, 12.0)), atol=1e-9)


def test_cw_is_the_mirror_of_ccw():
    c = np.array([[0.0, 0.0], [0.0, 0.0]])
    t = np.linspace(0.0, 300.0, 301)
    for build_one in (lambda d, ph: racetrack(c[:1], 90.0, 300.0, 20.0, 300.0, direction=d,
                                              phase=ph),
                      lambda d, ph: figure_eight(c[:1], 90.0, 20.0, 300.0, direction=d,
                                                 phase=ph)):
        ccw = np.asarray(plan_positions(build_one(1, 0.1), t))[:, 0]
        cw = np.asarray(plan_positions(build_one(-1, 0.1), t))[:, 0]
        assert np.allclose(cw[:, 0], ccw[:, 0], atol=1e-9)
        assert np.allclose(cw[:, 1], -ccw[:, 1], atol=1e-9)


BAD = [
    (dict(radius=0.0), r"radius: UAV 0: expected a radius > 0, got 0"),
    (dict(radius=[100.0, -1.0]), r"radius: UAV 1: expected a radius > 0"),
    (dict(straight=-5.0), r"straight: UAV 0: expected a length >= 0"),
    (dict(speed=0.0), r"speed: UAV 0: expected a speed > 0"),
    (dict(speed=[20.0, np.nan]), r"speed: UAV 1: expected finite numbers, got nan"),
    (dict(phase=np.inf), r"phase: UAV 0: expected finite numbers, got inf"),
    (dict(altitude=[1.0]), r"altitude: expected a scalar or shape \(2,\)"),
    (dict(center=[0.0, 0.0]), r"center: expected shape \(N, 2\)"),
    (dict(direction="straight"), r"direction: UAV 0: an orbit turns"),
    (dict(horizon=0.0), r"horizon: expected a finite number > 0 s"),
    (dict(horizon=np.nan), r"horizon: expected a finite number > 0 s"),
    (dict(horizon="long"), r"horizon: expected a finite number > 0 s, got .long."),
]


@pytest.mark.parametrize("change,match", BAD)
def test_bad_inputs_rejected(change, match):
    args = dict(center=[[0.0, 0.0], [500.0, 0.0]], radius=100.0, straight=300.0,
                speed=20.0, horizon=100.0, direction=1, altitude=50.0, phase=0.0)
    args.update(change)
    with pytest.raises(ValueError, match=match):
        racetrack(args.pop("center"), args.pop("radius"), args.pop("straight"),
                  args.pop("speed"), args.pop("horizon"), **args)
    with pytest.raises(ValueError, match=r"pattern: expected one of"):
        loiter_period("square", 1.0, 1.0)


def true_breaks(plan, pairs, comm_range, t0, horizon, dt=0.02):
    """First crossing per pair by dense sampling of plan_positions, refined by brentq.

    Certified: |d'| <= L = V_i + V_j, so d <= (d_m + d_(m+1) + L dt) / 2 between two
    samples; every interval before the first sample out of range is checked below r.
    """
    t = np.arange(t0, t0 + horizon + dt, dt)
    p = np.asarray(plan_positions(plan, t))
    speed = np.asarray(plan.segments.speed[:, 0])
    out = []
    for i, j in pairs:
        d = np.linalg.norm(p[:, i] - p[:, j], axis=1)
        peak = (d[:-1] + d[1:] + (speed[i] + speed[j]) * dt) / 2
        out_of = np.flatnonzero(d >= comm_range)
        if not out_of.size:
            assert peak.max() < comm_range
            out.append(math.inf)
            continue
        k = out_of[0]
        if k == 0:                                     # not linked at t0
            out.append(0.0)
            continue
        gap = lambda tt: np.linalg.norm(np.diff(np.asarray(
            plan_positions(plan, tt))[:, [i, j]], axis=1)[:, 0], axis=-1) - comm_range
        for m in np.flatnonzero(peak[:k - 1] >= comm_range):   # resample 100x finer
            sub = gap(np.linspace(t[m], t[m + 1], 101)) + comm_range
            fine = (sub[:-1] + sub[1:] + (speed[i] + speed[j]) * dt / 100) / 2
            assert fine.max() < comm_range             # no earlier excursion missed
        out.append(brentq(lambda tt: float(gap(np.array([tt]))[0]), t[k - 1], t[k],
                          xtol=1e-12, rtol=1e-14) - t0)
    return np.array(out)


def test_plan_lifetimes_of_loitering_uavs():
    horizon = 1500.0
    a = racetrack([[0.0, 0.0]], 200.0, 800.0, 25.0, horizon, orientation=0.2, altitude=120.0)
    b = figure_eight([[450.0, 600.0], [150.0, 100.0]], [260.0, 120.0], [18.0, 21.0], horizon,
                     orientation=[-0.8, 1.0], direction=[-1, 1], altitude=[150.0, 110.0],
                     phase=[0.6, 0.1])
    c = circle_orbit([[250.0, -50.0]], 150.0, 20.0, horizon, altitude=100.0, phase=0.5)
    plan = join_plans(a, b, c)
    assert plan.start.shape[0] == 4 and float(plan.end) == horizon
    pairs = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [2, 3], [1, 3]])
    comm_range = 1000.0
    kinds = []
    for t0, h in ((0.0, 1200.0), (217.3, 900.0)):
        got = plan_lifetimes(plan, comm_range, t0, h, pairs=pairs, capacity=64)
        want = true_breaks(plan, pairs, comm_range, t0, h)
        assert np.array_equal(np.isinf(got), np.isinf(want)), (t0, got, want)
        fin = np.isfinite(want)
        assert np.abs(got[fin] - want[fin]).max() < 1e-6, (t0, got, want)
        kinds += [0 if w == 0 else 2 if np.isinf(w) else 1 for w in want]
    assert kinds.count(1) >= 3 and kinds.count(0) >= 2 and kinds.count(2) >= 4
    dense = plan_lifetimes(plan, comm_range, 0.0, 1200.0, capacity=64)
    assert dense.shape == (4, 4) and np.allclose(dense, dense.T)


# --------------------------------------------------------------------------- ellipses

MINORS = np.array([90.0, 320.0, 30.0])     # b/a 0.6, 1 (a circle), 0.375


def test_ellipse_orbit_on_its_track_at_constant_speed_and_periodic():
    """On x^2/a^2 + y^2/b^2 = 1 in the pattern frame, |dp/dt| = V by central differences,
    period loiter_period, reference point the vertex c + a u, a quarter perimeter the
    co-vertex (c + d b v), the sense of rotation from ``direction``."""
    plan = ellipse_orbit(CENTRES, RADII, MINORS, SPEEDS, HORIZON, orientation=THETAS,
                         direction=DIRS, altitude=ALTS, phase=PHASES)
    assert plan.start.shape == (3, 1) and plan.segments.ellipse is not None
    t = np.linspace(1.0, HORIZON - 1.0, 301)
    p = np.asarray(plan_positions(plan, t))
    h = 1e-3
    v = np.asarray(plan_positions(plan, t + h)) - np.asarray(plan_positions(plan, t - h))
    for i in range(3):
        xy = local(p[:, i, :2], i)
        np.testing.assert_allclose((xy[:, 0] / RADII[i]) ** 2 + (xy[:, 1] / MINORS[i]) ** 2,
                                   1.0, atol=1e-9)
        np.testing.assert_allclose(p[:, i, 2], ALTS[i], atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(v[:, i, :2], axis=1) / (2 * h), SPEEDS[i],
                                   rtol=1e-5)
        # the sense of rotation: the local angular momentum's sign is the direction
        vl = local(p[:, i, :2] + v[:, i, :2], i) - xy
        assert np.all(np.sign(xy[:, 0] * vl[:, 1] - xy[:, 1] * vl[:, 0]) == DIRS[i])
    lap = loiter_period("ellipse", RADII, SPEEDS, semi_minor=MINORS)
    back = np.asarray(plan_positions(plan, np.minimum(t + lap[0], HORIZON)))[:, 0]
    keep = t + lap[0] <= HORIZON
    np.testing.assert_allclose(back[keep], p[keep, 0], atol=1e-6)
    ref_pts = ellipse_orbit(CENTRES, RADII, MINORS, SPEEDS, HORIZON, orientation=THETAS,
                            direction=DIRS, phase=[0.0, 0.25, 0.25])
    q = local(np.asarray(plan_positions(ref_pts, 0.0))[:, :2], 0)
    np.testing.assert_allclose(q[0], [RADII[0], 0.0], atol=1e-9)
    for i in (1, 2):
        qi = local(np.asarray(plan_positions(ref_pts, 0.0))[i:i + 1, :2], i)[0]
        np.testing.assert_allclose(qi, [0.0, DIRS[i] * MINORS[i]], atol=1e-6)


def test_ellipse_orbit_joins_other_patterns_and_rejects_bad_axes():
    ell = ellipse_orbit(CENTRES[:1], 300.0, 150.0, 20.0, 300.0)
    circ = circle_orbit(CENTRES[1:], RADII[1:], SPEEDS[1:], 300.0)
    both = join_plans(ell, circ)
    np.testing.assert_allclose(np.asarray(plan_positions(both, 123.0)),
                               np.r_[np.asarray(plan_positions(ell, 123.0)),
                                     np.asarray(plan_positions(circ, 123.0))], atol=1e-9)
    for kw, match in ((dict(semi_minor=400.0), r"semi_minor: UAV 0: expected 0 < semi_minor"),
                      (dict(semi_minor=0.0), r"semi_minor: UAV 0"),
                      (dict(semi_major=-1.0), r"semi_major: UAV 0: expected a semi-major"),
                      (dict(speed=0.0), r"speed: UAV 0: expected a speed > 0"),
                      (dict(semi_minor=np.nan), r"semi_minor: UAV 0: expected finite")):
        args = dict(semi_major=300.0, semi_minor=150.0, speed=20.0)
        args.update(kw)
        with pytest.raises(ValueError, match=match):
            ellipse_orbit(CENTRES[:1], args["semi_major"], args["semi_minor"], args["speed"],
                          300.0)
