"""BonnMotion's mobility metrics (relative speed, spatial dependence, average node speed,
relative mobility) against hand-worked cases and a dense-sampling NumPy reference, and
the partition difference: BonnMotion's rule for splitting components, emulated, against
ours."""

import functools
import math
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from llt_jax import (Swarm, advance_swarm, link_intervals, link_statistics, plan_from_segments,
                     plan_from_waypoints, plan_positions)
from llt_jax.mobility_stats import mobility_statistics
from waypoint_traces import random_waypoint_plan


def temporal_reference(plan, t_s, t_e, window, dt=0.05):
    """The temporal dependence on a midpoint grid of step dt: every pair of grid times
    with 0 <= t' - t <= window, those on the band's two edges (t' = t and t' - t =
    window, a multiple of dt) at half weight (trapezoid rule across the band), velocities
    by central differences of plan_positions."""
    k = int(round((t_e - t_s) / dt))
    t = t_s + (np.arange(k) + 0.5) * (t_e - t_s) / k
    h = 1e-5
    v = (np.asarray(plan_positions(plan, t + h)) - np.asarray(plan_positions(plan, t - h))) \
        / (2 * h)
    lag = np.round((t[None, :] - t[:, None]) / dt)
    steps = round(window / dt)
    weight = np.where((lag > 0) & (lag < steps), 1.0, 0.0) + 0.5 * ((lag == 0) | (lag == steps))
    total = count = 0.0
    for u in range(v.shape[1]):
        s = np.linalg.norm(v[:, u], axis=1)
        ok = s > 1e-9
        vu, su = v[ok, u], s[ok]
        d = (vu @ vu.T) / np.outer(su, su) * np.minimum.outer(su, su) / np.maximum.outer(su, su)
        w = weight[np.ix_(ok, ok)] * (np.abs(d) > 1e-6)
        total += (w * d).sum()
        count += w.sum()
    return total / count


def dense_reference(plan, r, t_s, t_e, factor=2.0, dt=2e-3):
    """Every metric from its definition on a midpoint grid of step dt: positions from
    plan_positions, velocities by central differences of those positions."""
    k = int(round((t_e - t_s) / dt))
    t = t_s + (np.arange(k) + 0.5) * (t_e - t_s) / k
    h = 1e-5
    p = np.asarray(plan_positions(plan, t))
    ahead, behind = (np.asarray(plan_positions(plan, t + s)) for s in (h, -h))
    v = (ahead - behind) / (2 * h)
    edges = np.asarray(plan_positions(plan, np.r_[t_s, 0.5 * (t[1:] + t[:-1]), t_e]))
    n = p.shape[1]
    dep = dep_n = rs = rs_n = tv = 0.0
    for i in range(n):
        for j in range(i + 1, n):
            d = np.linalg.norm(p[:, i] - p[:, j], axis=1)
            de = np.linalg.norm(edges[:, i] - edges[:, j], axis=1)
            tv += np.abs(np.diff(de)).sum()
            near = d < factor * r
            si, sj = np.linalg.norm(v[:, i], axis=1), np.linalg.norm(v[:, j], axis=1)
            ok = near & (si > 1e-9) & (sj > 1e-9)
            cos = np.sum(v[ok, i] * v[ok, j], axis=1) / (si[ok] * sj[ok])
            val = cos * np.minimum(si[ok], sj[ok]) / np.maximum(si[ok], sj[ok])
            val = val[np.abs(val) > 1e-6]
            dep += val.sum()
            dep_n += val.size
            rel = np.linalg.norm(v[near, i] - v[near, j], axis=1)
            rel = rel[rel > 1e-6]
            rs += rel.sum()
            rs_n += rel.size
    path = np.linalg.norm(np.diff(edges, axis=0), axis=2).sum(axis=0)
    pairs = n * (n - 1) / 2
    return dict(average_speed=path.mean() / (t_e - t_s),
                relative_mobility=tv / (pairs * (t_e - t_s)),
                spatial_dependence=dep / dep_n, relative_speed=rs / rs_n)


def random_waypoints(seed, n, duration):
    return random_waypoint_plan(seed, n, duration, [600, 600, 60], (5, 25), pause=0.2)


def test_hand_worked_head_on_and_parallel():
    # 0 and 1 fly head-on along x at 10 m/s from 400 m apart; 2 flies beside 0 (same
    # velocity, 50 m off in y): window [0, 40], range 100, cut 200 m
    times = [np.array([0.0, 40.0])] * 3
    points = [np.array([[0, 0, 0], [400, 0, 0]]), np.array([[400, 0, 0], [0, 0, 0]]),
              np.array([[0, 50, 0], [400, 50, 0]])]
    plan = plan_from_waypoints(times, points, 40.0)
    st = mobility_statistics(plan, 100.0)
    assert st.average_speed == pytest.approx(10.0, rel=1e-12)
    assert st.temporal_dependence == pytest.approx(1.0, rel=1e-12)     # straight lines
    # (0,1): d = |400 - 20 t|, within 200 m on t in (10, 30), D = -1, RS = 20 m/s;
    # (1,2): d = sqrt((400 - 20 t)^2 + 50^2) < 200 on |400 - 20 t| < sqrt(37500);
    # (0,2): D = 1 but RS = 0, always 50 m apart
    w12 = 2 * math.sqrt(200.0 ** 2 - 50.0 ** 2) / 20.0
    assert st.dependence_time == pytest.approx(20.0 + w12 + 40.0, rel=1e-12)
    assert st.spatial_dependence == pytest.approx((-20.0 - w12 + 40.0) / (60.0 + w12),
                                                  rel=1e-12)
    assert st.relative_speed == pytest.approx(20.0, rel=1e-12)
    assert st.relative_speed_time == pytest.approx(20.0 + w12, rel=1e-12)
    # total variation: (0,1) 400 down to 0 and back to 400; (1,2) 2 (sqrt(400^2 + 50^2) - 50)
    tv = 800.0 + 2 * (math.hypot(400.0, 50.0) - 50.0)
    assert st.relative_mobility == pytest.approx(tv / (3 * 40.0), rel=1e-12)
    # no cut: (0,1) and (1,2) over all 40 s
    wide = mobility_statistics(plan, 100.0, dependence_factor=None)
    assert wide.spatial_dependence == pytest.approx(-1 / 3, rel=1e-12)
    assert wide.relative_speed == pytest.approx(20.0, rel=1e-12)


def test_temporal_dependence_hand_worked():
    # +x at 10 m/s for 10 s, then back at 5 m/s for 10 s: D = 1 within a leg, -0.5 across
    plan = plan_from_waypoints([np.array([0.0, 10.0, 20.0])],
                               [np.array([[0, 0, 0], [100, 0, 0], [50, 0, 0]])], 20.0)
    # window 5 s: within each leg the band area is 10 * 5 - 5^2 / 2, across them 5^2 / 2
    st = mobility_statistics(plan, 1.0, temporal_window=5.0)
    assert st.temporal_dependence == pytest.approx((2 * 37.5 - 0.5 * 12.5) / 87.5, rel=1e-12)
    # a window beyond the whole span: 2 * 10^2 / 2 with D = 1, 10 * 10 with D = -0.5
    st = mobility_statistics(plan, 1.0, temporal_window=100.0)
    assert st.temporal_dependence == pytest.approx((100.0 - 50.0) / 200.0, rel=1e-12)


def test_pauses_and_window():
    # one UAV pauses half the window: its path is the flown part only; no other UAV moves
    times = [np.array([0.0, 10.0, 20.0]), np.array([0.0, 20.0])]
    points = [np.array([[0, 0, 0], [30, 40, 0], [30, 40, 0]]), np.array([[0, 0, 0]] * 2)]
    plan = plan_from_waypoints(times, points, 20.0)
    st = mobility_statistics(plan, 10.0)
    assert st.average_speed == pytest.approx((50.0 / 20.0) / 2, rel=1e-12)
    assert math.isnan(st.spatial_dependence)       # one of the two never moves
    assert st.relative_speed == pytest.approx(5.0, rel=1e-12)
    assert st.relative_speed_time == pytest.approx(4.0, rel=1e-12)   # within 20 m: 4 s
    sub = mobility_statistics(plan, 10.0, 5.0, 15.0)
    assert sub.average_speed == pytest.approx(25.0 / 10.0 / 2, rel=1e-12)
    assert sub.relative_mobility == pytest.approx(25.0 / 10.0, rel=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_waypoint_traces_against_dense_sampling(seed):
    plan = random_waypoints(seed, 5, 90.0)
    st = mobility_statistics(plan, 150.0, 3.0, 87.0, temporal_window=30.0)
    want = dense_reference(plan, 150.0, 3.0, 87.0)
    want["temporal_dependence"] = temporal_reference(plan, 3.0, 87.0, 30.0)
    for name, value in want.items():
        # spatial dependence averages terms of both signs in [-1, 1]: absolute error
        assert getattr(st, name) == pytest.approx(value, rel=2e-3, abs=1e-4), name


def test_arcs_against_dense_sampling():
    # four UAVs on arcs (and straight stretches) that change, continuously, at t = 25
    rng = np.random.default_rng(3)
    first = Swarm(rng.uniform([0, 0, 50], [300, 300, 80], (4, 3)), rng.uniform(-3, 3, 4),
                  rng.uniform(10, 30, 4), np.array([1 / 80, -1 / 120, 0.0, 1 / 60]),
                  rng.uniform(-1, 1, 4))
    at = advance_swarm(first, 25.0)
    second = Swarm(np.asarray(at.position), np.asarray(at.heading) + 0.3,
                   rng.uniform(10, 30, 4), np.array([-1 / 50, 1 / 90, 1 / 70, 0.0]),
                   rng.uniform(-1, 1, 4))
    uav = np.repeat(np.arange(4), 2)
    start = np.tile([0.0, 25.0], 4)
    fields = ("position", "heading", "speed", "curvature", "climb_rate")
    seg = Swarm(*(np.stack([np.asarray(getattr(first, f)), np.asarray(getattr(second, f))],
                           1).reshape((8,) + np.shape(getattr(first, f))[1:]) for f in fields))
    plan = plan_from_segments(uav, start, seg, 50.0)
    st = mobility_statistics(plan, 120.0, temporal_window=20.0)
    want = dense_reference(plan, 120.0, 0.0, 50.0)
    want["temporal_dependence"] = temporal_reference(plan, 0.0, 50.0, 20.0)
    for name, value in want.items():
        # spatial dependence averages terms of both signs in [-1, 1]: absolute error
        assert getattr(st, name) == pytest.approx(value, rel=2e-3, abs=1e-4), name


def test_bad_arguments_name_them():
    plan = random_waypoints(0, 2, 10.0)
    with pytest.raises(ValueError, match="comm_range"):
        mobility_statistics(plan, -1.0)
    with pytest.raises(ValueError, match="arc_step"):
        mobility_statistics(plan, 1.0, arc_step=0.0)
    with pytest.raises(ValueError, match="t_start < t_end"):
        mobility_statistics(plan, 1.0, 5.0, 5.0)
    with pytest.raises(ValueError, match="dependence_factor"):
        mobility_statistics(plan, 1.0, dependence_factor=math.nan)
    with pytest.raises(ValueError, match="plan"):
        mobility_statistics(object(), 1.0)


# ----------------------------------------------------------------- partitions vs BonnMotion

def bonnmotion_rule(li, n, resplit_every_break):
    """Components over time kept as BonnMotion's Statistics (overall mode) keeps them:
    merged at every link-up; at a link-down, the component that held the link is
    recomputed from the links up then, but only for the breaks it counts (up after the
    window start, down before its end) unless ``resplit_every_break``. Returns the time
    averages of the component count, of the partitioning degree and the path
    availability, from labels held between events."""
    t_s, t_e = li.t_start, li.t_end
    events = sorted([(u, 1, a, b) for a, b, u in zip(li.i, li.j, li.up)]
                    + [(d, 0, a, b) for a, b, d in zip(li.i, li.j, li.down)])
    label = list(range(n))
    up = {}
    count = pdeg = 0.0
    avail = np.zeros((n, n))
    t_old = t_s
    for t, rise, a, b in events + [(t_e, None, None, None)]:
        lab = np.array(label)
        sizes = np.bincount(lab, minlength=2 * n)
        count += len(set(label)) * (t - t_old)
        pdeg += float(np.sum(sizes * (n - sizes))) * (t - t_old)
        avail += (lab[:, None] == lab[None, :]) * (t - t_old)
        t_old = t
        if rise is None:
            break
        if rise:
            up[(a, b)] = t
        else:
            began = up.pop((a, b))
            if resplit_every_break or (began > t_s and t < t_e):
                gone = label[a]
                for x in range(n):
                    if label[x] == gone:
                        label[x] = x + n          # singletons with fresh labels
        g = nx.Graph()
        g.add_edges_from(up)
        for x, y in g.edges:                       # merge along every link up now
            lx, ly = label[x], label[y]
            if lx != ly:
                label = [lx if z == ly else z for z in label]
    iu = np.triu_indices(n, 1)
    pairs = avail[iu]
    big_t = t_e - t_s
    return (count / big_t, pdeg / (big_t * n * (n - 1)),
            pairs[pairs > 0].sum() / ((pairs > 0).sum() * big_t))


def intervals(rows, t_start, t_end):
    rows = np.array(rows, float).reshape(-1, 4)
    return SimpleNamespace(i=rows[:, 0].astype(int), j=rows[:, 1].astype(int), up=rows[:, 2],
                           down=rows[:, 3], t_start=t_start, t_end=t_end)


def test_ours_is_bonnmotion_with_a_resplit_at_every_break():
    plan = random_waypoints(4, 10, 200.0)
    li = link_intervals(plan, 180.0)
    assert li.i.size > 10 and np.any(li.up_censored & ~li.down_censored)
    st = link_statistics(li, 10)
    exact = bonnmotion_rule(li, 10, True)
    np.testing.assert_allclose(exact, [st.mean_partitions, st.partitioning_degree,
                                       st.path_availability], rtol=1e-12)
    # stale components are unions of true ones: never more of them
    assert bonnmotion_rule(li, 10, False)[0] <= exact[0] + 1e-12


def test_bonnmotion_keeps_a_component_whose_initial_link_broke():
    # (0,1) up from the start to t = 4; (2,3) up on [2, 8] (a counted break): BonnMotion
    # never splits {0, 1}: 2 components on [4, 8) where there are 3, 3 on [8, 10) where
    # there are 4
    li = intervals([[0, 1, 0, 4], [2, 3, 2, 8]], 0.0, 10.0)
    st = link_statistics(li, 4)
    assert st.mean_partitions == pytest.approx((3 * 2 + 2 * 2 + 3 * 4 + 4 * 2) / 10)
    bm = bonnmotion_rule(li, 4, False)[0]
    assert bm == pytest.approx((3 * 2 + 2 * 2 + 2 * 4 + 3 * 2) / 10)
    assert bm < st.mean_partitions


# ----------------------------------------------------------------- the stats command

def head_on_trace(tmp_path):
    """The head-on case above as a BonnMotion file: 0 and 1 meet head-on, 2 flies beside 0."""
    (tmp_path / "ho.params").write_text("model=Hand\nduration=40\nnn=3\nx=500\ny=500\n")
    (tmp_path / "ho.movements").write_text("0 0 0 40 400 0\n0 400 0 40 0 0\n0 0 50 40 400 50\n")
    return tmp_path / "ho.movements"


def test_stats_command_json_fields_units_and_timeline(tmp_path, capsys):
    import json

    from llt_jax.cli import main
    from llt_jax.link_stats import SCALARS

    path = head_on_trace(tmp_path)
    assert main(["stats", str(path), "--range", "100", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert not {"times", "degree", "components"} & set(got)          # no per-event arrays
    assert set(SCALARS) <= set(got) and got["range"] == 100.0
    assert got["units"]["relative_speed"] == "m/s" and got["units"]["mean_partitions"] == "1"
    assert got["bonnmotion"]["spatial_dependence"] == "avg. degree of spatial dependence"
    assert got["relative_speed"] == pytest.approx(20.0, rel=1e-9)
    assert got["average_speed"] == pytest.approx(10.0, rel=1e-9)
    assert got["relative_mobility"] == pytest.approx(
        (800.0 + 2 * (math.hypot(400.0, 50.0) - 50.0)) / 120.0, rel=1e-9)
    assert main(["stats", str(path), "--range", "100", "--json", "--timeline"]) == 0
    timed = json.loads(capsys.readouterr().out)
    # 2 is linked to 0 throughout (50 m); (0,1) within 100 m on (15, 25), (1,2) while
    # |400 - 20 t| < sqrt(100^2 - 50^2)
    w = math.sqrt(100.0 ** 2 - 50.0 ** 2) / 20.0
    assert timed["components"] == [2, 1, 1, 1, 2]
    np.testing.assert_allclose(timed["times"], [0, 15, 20 - w, 20 + w, 25], atol=1e-9)
    assert main(["stats", str(path), "--range", "100", "--json", "--no-mobility"]) == 0
    assert "relative_speed" not in json.loads(capsys.readouterr().out)
    assert main(["stats", str(path), "--range", "100"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[:3] == ["metric", "value", "unit"]
    row = next(x for x in table if x.startswith("relative_speed "))
    assert row.split()[1:4] == ["20", "m/s", "avg."] and row.endswith("relative speed *")
    assert main(["stats", str(path), "--range", "100", "--timeline"]) == 2
    assert "--timeline: only with --json" in capsys.readouterr().err


@functools.lru_cache(maxsize=1)
def invariance_case():
    """A 4-UAV waypoint plan, its statistics and its waypoints (computed once)."""
    plan = random_waypoints(5, 4, 60.0)
    base = mobility_statistics(plan, 150.0, 2.0, 58.0, temporal_window=20.0)
    real = np.isfinite(np.asarray(plan.start))
    # the plan's segments start at its waypoints
    times = [np.asarray(plan.start)[u, real[u]] for u in range(4)]
    points = [np.asarray(plan.segments.position)[u, real[u]] for u in range(4)]
    return base, times, points


@given(st.floats(-math.pi, math.pi), st.tuples(*[st.floats(-1e4, 1e4)] * 3),
       st.floats(-1e3, 1e3))
def test_rigid_motion_and_time_shift_invariance(angle, shift, dt):
    # every metric is a function of relative geometry and of time differences only
    base, times, points = invariance_case()
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    moved = plan_from_waypoints([t + dt for t in times],
                                [p @ rot.T + np.array(shift) for p in points], 60.0 + dt)
    got = mobility_statistics(moved, 150.0, 2.0 + dt, 58.0 + dt, temporal_window=20.0)
    for name in base._fields:
        assert getattr(got, name) == pytest.approx(getattr(base, name), rel=1e-6, abs=1e-9), \
            name
