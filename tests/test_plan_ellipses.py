"""Plans with elliptical orbit segments: positions, states, link intervals, first breaks.

The reference is independent of the engine: each segment of a plan row becomes an
orbit of ``tests/ellipse_reference.py`` (arc length by ``scipy.special.ellipeinc``, its
inverse by Newton; no Fourier series) or an arc/straight of ``tests/reference.py``
(centre/angle form), started at the segment's start state; intervals come from dense
sampling of the pair distance refined by ``brentq``. First breaks of the every-crossing
mode (``link_intervals``) are checked against the first-crossing mode
(``plan_lifetimes``) on the same plan.
"""


import jax
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ellipse_reference as eref
from test_intervals import sampled_reference, segments_of, track_positions
from llt_jax.plans import check_plan
from llt_jax import (EllipseAxes, Swarm, circle_orbit, ellipse_orbit, join_plans,
                     link_intervals, plan_from_segments,
                     plan_lifetimes, plan_links, plan_positions, plan_state, read_trace,
                     recompute_lifetimes, write_trace)
from llt_jax.plans import plan_waypoints

jax.config.update("jax_enable_x64", True)

TIME_TOL = 1e-6     # s: the bar for interval endpoints
RANGE = 500.0


def mixed_plan(seed=0, n=5, end=240.0):
    """n UAVs near the origin, 2-3 segments each: ellipses (b/a 0.5-0.9, both
    directions, climbing), arcs and straights, segment starts placed at random (a plan
    may jump)."""
    rng = np.random.default_rng(seed)
    rows, starts, fields = [], [], {k: [] for k in
                                    ("position", "heading", "speed", "curvature",
                                     "climb_rate", "a", "b", "psi")}
    for u in range(n):
        changes = np.sort(rng.uniform(20.0, end - 20.0, rng.integers(1, 3)))
        for k, t0 in enumerate(np.r_[0.0, changes]):
            kind = ("ellipse", "arc", "straight")[(u + k) % 3]
            v = rng.uniform(10.0, 30.0)
            a = rng.uniform(150.0, 350.0) if kind == "ellipse" else 0.0
            curv = {"ellipse": 0.0, "arc": 1.0 / rng.uniform(100, 400),
                    "straight": 0.0}[kind] * rng.choice([-1.0, 1.0])
            rows.append(u)
            starts.append(t0)
            fields["position"].append(rng.uniform([-300, -300, 50], [300, 300, 150]))
            fields["heading"].append(rng.uniform(-np.pi, np.pi))
            fields["speed"].append(v)
            fields["climb_rate"].append(rng.uniform(-1.0, 1.0))
            fields["a"].append(a)
            fields["b"].append(a * rng.uniform(0.5, 0.9))
            fields["psi"].append(rng.uniform(-np.pi, np.pi))
            # an ellipse row's curvature carries its direction; its size is re-derived
            fields["curvature"].append(rng.choice([-1.0, 1.0]) / a if a else curv)
    f = {k: np.asarray(v) for k, v in fields.items()}
    seg = Swarm(f["position"], f["heading"], f["speed"], f["curvature"], f["climb_rate"],
                ellipse=EllipseAxes(f["a"], f["b"], f["psi"]))
    return plan_from_segments(np.asarray(rows), np.asarray(starts), seg, end)


@pytest.fixture(scope="module")
def plan():
    return mixed_plan()


def test_positions_follow_the_reference(plan):
    t = np.linspace(0.0, float(plan.end), 97)
    got = np.asarray(plan_positions(plan, t))
    for u in range(plan.start.shape[0]):
        want = track_positions(*segments_of(plan, u), t)
        np.testing.assert_allclose(got[:, u], want, rtol=0, atol=1e-6)


def test_state_on_an_ellipse_keeps_its_orbit(plan):
    s = plan_state(plan, 100.0)
    assert s.ellipse is not None
    on = np.asarray(s.ellipse.semi_major) > 0
    assert on.any()
    # the state restarts the same orbit: positions 30 s on agree with the plan's
    later = np.asarray(plan_positions(plan, 130.0))
    for u in np.flatnonzero(on):
        k = np.searchsorted(np.asarray(plan.start[u]), [100.0, 130.0], side="right")
        if k[0] != k[1]:
            continue    # a change between the two times
        o = eref.ellipse_from_row(np.asarray(s.position[u]), float(s.heading[u]),
                                  int(np.sign(float(s.curvature[u]))),
                                  float(s.ellipse.semi_major[u]), float(s.ellipse.semi_minor[u]),
                                  float(s.ellipse.orientation[u]), float(s.speed[u]),
                                  float(s.climb_rate[u]))
        np.testing.assert_allclose(eref.positions(o, [30.0])[0], later[u], atol=1e-6)


def test_link_intervals_against_sampled_reference(plan):
    li = link_intervals(plan, RANGE)
    n = plan.start.shape[0]
    checked = 0
    for a in range(n):
        for b in range(a + 1, n):
            want = sampled_reference(plan, a, b, RANGE, 0.0, float(plan.end), dt=0.01)
            sel = (li.i == a) & (li.j == b)
            got = np.stack([li.up[sel], li.down[sel]], -1)
            assert got.shape == want.shape, (a, b, got, want)
            np.testing.assert_allclose(got, want, rtol=0, atol=TIME_TOL)
            checked += want.shape[0]
    assert checked >= 5          # the scenario has intervals to check


@pytest.mark.slow
def test_first_break_of_every_crossing_mode_equals_first_crossing_mode(plan):
    t0 = 30.0
    li = link_intervals(plan, RANGE, t_start=t0)
    m = plan_lifetimes(plan, RANGE, t0)
    n = plan.start.shape[0]
    for a in range(n):
        for b in range(a + 1, n):
            sel = (li.i == a) & (li.j == b) & li.up_censored
            if not sel.any():
                assert m[a, b] == 0.0
                continue
            down = float(li.down[sel][0])
            want = np.inf if li.down_censored[sel][0] else down - t0
            assert m[a, b] == pytest.approx(want, abs=1e-6), (a, b)


def test_bad_ellipse_segment_names_uav_and_segment(plan):
    bad = plan._replace(segments=plan.segments._replace(ellipse=plan.segments.ellipse._replace(
        semi_minor=plan.segments.ellipse.semi_minor.at[1, 0].set(
            plan.segments.ellipse.semi_major[1, 0] * 2 + 1))))
    a = float(plan.segments.ellipse.semi_major[1, 0])
    if a > 0:
        with pytest.raises(ValueError, match=r"segments\.ellipse\.semi_minor: UAV 1 segment 0"):
            check_plan(bad)
    neg = plan._replace(segments=plan.segments._replace(ellipse=plan.segments.ellipse._replace(
        semi_major=plan.segments.ellipse.semi_major.at[2, 0].set(-1.0))))
    with pytest.raises(ValueError, match=r"semi_major: UAV 2 segment 0: expected a semi-major"):
        check_plan(neg)
    nan = plan._replace(segments=plan.segments._replace(ellipse=plan.segments.ellipse._replace(
        orientation=plan.segments.ellipse.orientation.at[0, 0].set(np.nan))))
    with pytest.raises(ValueError, match=r"orientation: UAV 0 segment 0: expected finite"):
        check_plan(nan)


@pytest.mark.parametrize("bound", [1.0, pytest.param(0.05, marks=pytest.mark.slow)])
def test_waypoints_follow_ellipse_segments_within_the_chord_error(plan, bound, tmp_path):
    """plan_waypoints (what write_trace writes) on ellipse segments: the waypoints'
    linear interpolation stays within max_chord_error of the reference track, and a
    BonnMotion trace written from the plan reads back the same waypoints."""
    times, points = plan_waypoints(plan, max_chord_error=bound)
    t = np.linspace(0.0, float(plan.end), 4001)
    starts = np.asarray(plan.start)
    for u in range(plan.start.shape[0]):
        want = track_positions(*segments_of(plan, u), t)
        got = np.stack([np.interp(t, times[u], points[u][:, k]) for k in range(3)], -1)
        # jumps between segments (a plan may jump) are the instants excluded
        real = starts[u][np.isfinite(starts[u])][1:]
        away = np.all(np.abs(t[:, None] - real[None, :]) > 1e-3, axis=1)
        err = np.linalg.norm(got - want, axis=1)[away]
        assert err.max() <= bound * (1 + 1e-6), (u, err.max())
    # a continuous plan (BonnMotion holds no jumps): loiter ellipses beside a circle
    loiter = join_plans(ellipse_orbit([[0.0, 0.0], [400.0, 0.0]], [300.0, 250.0],
                                      [100.0, 200.0], 20.0, 300.0, direction=[1, -1],
                                      altitude=[100.0, 120.0]),
                        circle_orbit([[0.0, 0.0]], 300.0, 20.0, 300.0))
    times, points = plan_waypoints(loiter, max_chord_error=bound)
    path = tmp_path / "loiter.movements.gz"
    write_trace(loiter, path, max_chord_error=bound)
    back = read_trace(path)
    for u in range(loiter.start.shape[0]):
        got = np.asarray(plan_positions(back, times[u]))[:, u]
        np.testing.assert_allclose(got, points[u], atol=1e-6)


@pytest.mark.slow
def test_recomputation_on_ellipse_segments(plan):
    """Links established at Hello ticks end where link_intervals says; the last
    prediction of every link (no change left before its break) is its true break."""
    links = plan_links(plan, RANGE, 2.0)
    li = link_intervals(plan, RANGE)
    done = np.isfinite(links.terminated)
    assert done.sum() >= 3
    for k in np.flatnonzero(done):
        (i, j), te, tb = links.pairs[k], links.established[k], links.terminated[k]
        sel = (li.i == min(i, j)) & (li.j == max(i, j)) & (li.up <= te) & (li.down >= te)
        assert sel.sum() == 1
        assert abs(float(li.down[sel][0]) - tb) < 1e-6
    preds = recompute_lifetimes(plan, links, RANGE)
    last = preds.remaining == 0
    assert np.sum(last) == done.sum()
    assert np.max(np.abs(preds.error[last])) < 1e-9


AXIS_FIELDS = ("semi_major", "semi_minor", "orientation")


@given(field=st.sampled_from(AXIS_FIELDS), u=st.integers(0, 4), s=st.integers(0, 2),
       value=st.sampled_from([np.nan, np.inf, -np.inf, -1.0, 0.0, 1e-3, 120.0, 400.0, 1e200]))
def test_hostile_ellipse_axes_are_named_or_obey_the_rules(plan, field, u, s, value):
    """A hostile axis value in one real segment: check_plan names that field, UAV and
    segment, or the value obeys the rules (finite, a >= 0; 0 < b <= a and a non-zero
    curvature where a > 0) and the plan's positions stay finite."""
    if not np.isfinite(float(plan.start[u, s])):
        s = 0                                    # padding rows are never flown
    axes = plan.segments.ellipse
    bad = plan._replace(segments=plan.segments._replace(ellipse=axes._replace(
        **{field: getattr(axes, field).at[u, s].set(value)})))
    try:
        check_plan(bad)
    except ValueError as e:
        msg = str(e)
        assert f": UAV {u} segment {s}:" in msg, msg
        assert msg.startswith(("plan.segments.ellipse.", "plan.segments.curvature")), msg
        return
    a = float(bad.segments.ellipse.semi_major[u, s])
    b = float(bad.segments.ellipse.semi_minor[u, s])
    c = float(bad.segments.curvature[u, s])
    assert np.isfinite([a, b, float(bad.segments.ellipse.orientation[u, s])]).all()
    assert a >= 0 and (a == 0 or (0 < b <= a and c != 0)), (a, b, c)
    t = np.linspace(0.0, float(bad.end), 7)
    assert np.isfinite(np.asarray(plan_positions(bad, t))).all()
