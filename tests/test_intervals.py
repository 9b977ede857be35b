"""Link intervals along plans: every [up, down] on which a pair is within range.

References are independent of the solver: closed forms for hand-made straight passes
(crossing, tangency, pause, 3-D), per-piece quadratic roots by ``np.roots`` on the
waypoints' linear interpolation (``np.interp``), and, for arcs, dense sampling of the
centre/angle positions of ``tests/reference.py`` refined by ``scipy.optimize.brentq``;
grazing excursions in and out of range built in closed form; the first break against
``plan_lifetimes``.
"""

import math
import warnings

import jax
import numpy as np
import pytest
from scipy.optimize import brentq

import ellipse_reference as eref
import reference as ref
from bench_traces import linear_intervals as linear_reference
import llt_jax
from llt_jax import (SolveError, Swarm, link_intervals, plan_from_segments,
                     plan_from_waypoints, plan_lifetimes)

TIME_TOL = 1e-6      # s: the bar against closed forms


# --------------------------------------------------------------------------- helpers

def waypoint_plan(tracks, end, start=None):
    """Plan through per-UAV (times, points) lists."""
    return plan_from_waypoints([np.asarray(t, float) for t, _ in tracks],
                               [np.asarray(p, float) for _, p in tracks], end, start=start)


def pair_intervals(li, a, b):
    sel = (li.i == a) & (li.j == b)
    return np.stack([li.up[sel], li.down[sel]], -1)


def random_tracks(rng, n, duration, side, height=200.0, pause=4.0):
    """Random-waypoint tracks (speeds 10-40 m/s, pauses), in plain NumPy."""
    tracks = []
    for _ in range(n):
        t, p = [0.0], [rng.uniform([0, 0, 0], [side, side, height])]
        while t[-1] < duration:
            q = rng.uniform([0, 0, 0], [side, side, height])
            t.append(t[-1] + np.linalg.norm(q - p[-1]) / rng.uniform(10, 40))
            p.append(q)
            if pause:
                t.append(t[-1] + rng.uniform(0, pause))
                p.append(q)
        tracks.append((np.array(t), np.array(p)))
    return tracks


def segments_of(plan, u):
    """Reference UAV dicts of a plan row's real segments, and their start times: arcs and
    straights in the centre/angle form of tests/reference.py, ellipse segments as orbits
    of tests/ellipse_reference.py (arc length by ellipeinc, no Fourier series)."""
    start = np.asarray(plan.start[u])
    seg = plan.segments
    out = []
    for k in np.flatnonzero(np.isfinite(start)):
        p = np.asarray(seg.position[u, k])
        h, v, kap, vz = (float(np.asarray(f[u, k])) for f in
                         (seg.heading, seg.speed, seg.curvature, seg.climb_rate))
        a = 0.0 if seg.ellipse is None else float(seg.ellipse.semi_major[u, k])
        if a > 0:
            b, psi = float(seg.ellipse.semi_minor[u, k]), float(seg.ellipse.orientation[u, k])
            out.append(eref.ellipse_from_row(p, h, int(np.sign(kap)), a, b, psi, v, vz))
        else:
            out.append(ref.from_engine_fields(p[None], np.array([h]), np.array([v]),
                                              np.array([kap]), np.array([vz]))[0])
    return out, start[np.isfinite(start)]


def track_positions(uavs, starts, t):
    """Positions along a row's segments at times t (segment k on [start_k, start_k+1))."""
    t = np.atleast_1d(np.asarray(t, float))
    k = np.maximum(np.searchsorted(starts, t, side="right") - 1, 0)
    out = np.empty((t.shape[0], 3))
    for s in np.unique(k):
        sel = k == s
        out[sel] = eref.positions(uavs[s], t[sel] - starts[s])
    return out


def sampled_reference(plan, a, b, r, t_s, t_e, dt=0.005):
    """In-range intervals of a pair of plan rows by dense sampling of the reference
    positions and brentq on each sign change."""
    ua, sa = segments_of(plan, a)
    ub, sb = segments_of(plan, b)

    def gap(t):
        return np.linalg.norm(track_positions(ua, sa, t) - track_positions(ub, sb, t), axis=-1) - r

    t = np.linspace(t_s, t_e, int(math.ceil((t_e - t_s) / dt)) + 1)
    g = gap(t)
    change = np.flatnonzero((g[1:] < 0) != (g[:-1] < 0))
    roots = [brentq(lambda x: float(gap(x)[0]), t[c], t[c + 1], xtol=1e-12, rtol=1e-15)
             for c in change]
    edges = np.r_[t_s, roots, t_e]
    inside = np.r_[g[0] < 0, [g[c + 1] < 0 for c in change]]
    return np.array([(edges[k], edges[k + 1]) for k in range(inside.shape[0]) if inside[k]]
                    ).reshape(-1, 2)


def assert_same_intervals(got, want, tol=TIME_TOL):
    assert got.shape == want.shape, (got, want)
    np.testing.assert_allclose(got, want, rtol=0, atol=tol)


# --------------------------------------------------------------------------- closed forms

def test_straight_crossing_closed_form():
    # a flies +x at 30 m/s along y = 0, b flies +y at 20 m/s along x = 500, 40 m above
    r, h = 400.0, 40.0
    plan = waypoint_plan([([0, 100], [[-1500, 0, h], [1500, 0, h]]),
                          ([0, 100], [[500, -1000, 0], [500, 1000, 0]])], 100.0)
    li = link_intervals(plan, r)
    # D(t) = (-2000 + 30 t, 1000 - 20 t, h): |D|^2 = r^2, solved with the plain formula
    qa, qb, qc = 30.0 ** 2 + 20.0 ** 2, 2 * (-2000 * 30 - 1000 * 20), 2000 ** 2 + 1000 ** 2 + h * h
    disc = math.sqrt(qb * qb - 4 * qa * (qc - r * r))
    want = np.array([[(-qb - disc) / (2 * qa), (-qb + disc) / (2 * qa)]])
    assert_same_intervals(pair_intervals(li, 0, 1), want)
    assert not li.up_censored.any() and not li.down_censored.any()
    # one range per UAV: the pair uses the smaller
    per_uav = link_intervals(plan, [1000.0, r])
    assert_same_intervals(pair_intervals(per_uav, 0, 1), want)


def test_tangency_and_near_tangency():
    # b passes a hovering UAV at closest distance dmin; in range iff dmin < r
    r, v = 300.0, 25.0

    def pass_at(dmin):
        return waypoint_plan([([0, 80], [[0, 0, 100], [0, 0, 100]]),
                              ([0, 80], [[-1000, dmin, 100], [1000, dmin, 100]])], 80.0)
    exact = link_intervals(pass_at(r), r)
    assert exact.i.size == 0                 # touching the range is not a link
    li = link_intervals(pass_at(r - 1e-3), r)
    half = math.sqrt(r * r - (r - 1e-3) ** 2) / v
    assert_same_intervals(pair_intervals(li, 0, 1), np.array([[40 - half, 40 + half]]))


def test_pause_inside_range_is_one_interval():
    # b flies to a point 100 m from a, pauses 20 s there, flies on: one interval
    r = 250.0
    b_t = [0, 30, 50, 80]
    b_p = [[-600, 100, 0], [150, 100, 0], [150, 100, 0], [900, 100, 0]]
    plan = waypoint_plan([([0, 80], [[0, 0, 0], [0, 0, 0]]), (b_t, b_p)], 80.0)
    li = link_intervals(plan, r)
    half = math.sqrt(r * r - 100 ** 2)             # in range while |x| < half
    v1, v2 = 750 / 30, 750 / 30
    want = np.array([[(-half + 600) / v1, 50 + (half - 150) / v2]])
    assert_same_intervals(pair_intervals(li, 0, 1), want)
    # the same with the prefilter cutting time finely (to rounding: other epoch starts)
    fine = link_intervals(plan, r, window=1.7)
    assert_same_intervals(pair_intervals(fine, 0, 1), pair_intervals(li, 0, 1), 1e-9)


def test_three_d_pass_overhead():
    # b flies over a at height 500: in range for |x| < sqrt(r^2 - 500^2)
    r, v = 800.0, 40.0
    plan = waypoint_plan([([0, 100], [[0, 0, 0], [0, 0, 0]]),
                          ([0, 100], [[-2000, 0, 500], [2000, 0, 500]])], 100.0)
    li = link_intervals(plan, r)
    half = math.sqrt(r * r - 500 ** 2) / v
    assert_same_intervals(pair_intervals(li, 0, 1), np.array([[50 - half, 50 + half]]))


def test_climbing_pair_leaves_range_vertically():
    # same xy, b climbs at 5 m/s from 100 m below to 900 m above: in range while |dz| < r
    r = 300.0
    plan = waypoint_plan([([0, 200], [[0, 0, 500], [0, 0, 500]]),
                          ([0, 200], [[0, 0, 400], [0, 0, 1400]])], 200.0)
    li = link_intervals(plan, r)
    assert_same_intervals(pair_intervals(li, 0, 1), np.array([[0.0, (100 + 300) / 5.0]]))
    assert li.up_censored[0] and not li.down_censored[0]


def test_window_edges_censor_and_clip():
    r = 400.0
    plan = waypoint_plan([([0, 100], [[-1500, 0, 0], [1500, 0, 0]]),
                          ([0, 100], [[-1500, 100, 0], [1500, 100, 0]])], 100.0)
    li = link_intervals(plan, r)                       # flying side by side: always linked
    assert_same_intervals(pair_intervals(li, 0, 1), np.array([[0.0, 100.0]]))
    assert li.up_censored.all() and li.down_censored.all()
    part = link_intervals(plan, r, 12.5, 60.0)
    assert (part.t_start, part.t_end) == (12.5, 60.0)
    assert_same_intervals(pair_intervals(part, 0, 1), np.array([[12.5, 60.0]]), 0)
    # a window reaching past the plan's end is refused: nothing is extrapolated
    with pytest.raises(ValueError, match=r"t_end: 130.0 s lies outside the plan's span"):
        link_intervals(plan, r, 90.0, 130.0)


# --------------------------------------------------------------------------- random traces

@pytest.fixture(scope="module")
def waypoint_case():
    rng = np.random.default_rng(7)
    tracks = random_tracks(rng, 14, 400.0, 2500.0)
    plan = waypoint_plan(tracks, 400.0, start=0.0)
    return tracks, plan, link_intervals(plan, 500.0)


def test_random_waypoints_against_piecewise_roots(waypoint_case):
    tracks, plan, li = waypoint_case
    total = 0
    for a in range(len(tracks)):
        for b in range(a + 1, len(tracks)):
            want = linear_reference(*tracks[a], *tracks[b], 500.0, 0.0, 400.0)
            assert_same_intervals(pair_intervals(li, a, b), want)
            total += want.shape[0]
    assert total == li.i.size > 20


def test_output_order_and_invariance_to_window(waypoint_case):
    _, plan, li = waypoint_case
    assert np.all(li.i < li.j) and np.all(li.up < li.down)
    key = li.i * 100 + li.j
    order = np.lexsort((li.up, key))
    np.testing.assert_array_equal(order, np.arange(li.i.size))
    same = (key[1:] == key[:-1])
    assert np.all(li.up[1:][same] > li.down[:-1][same])     # disjoint, not touching
    other = link_intervals(plan, 500.0, window=47.0)
    np.testing.assert_array_equal(other.i, li.i)
    np.testing.assert_allclose(other.up, li.up, rtol=0, atol=1e-9)
    np.testing.assert_allclose(other.down, li.down, rtol=0, atol=1e-9)


def test_chunking_does_not_change_the_intervals(waypoint_case, monkeypatch):
    # one window per chunk: every run of one straight segment pair is cut at each window
    # edge and its pieces merged there; the default solves a run once per chunk
    _, plan, li = waypoint_case
    monkeypatch.setattr("llt_jax.intervals.CHUNK_UAV_WINDOWS", 1)
    cut = link_intervals(plan, 500.0)
    for field in ("i", "j", "up_censored", "down_censored"):
        np.testing.assert_array_equal(getattr(cut, field), getattr(li, field))
    np.testing.assert_allclose(cut.up, li.up, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cut.down, li.down, rtol=0, atol=1e-9)


def assert_identical(got, want):
    """Every field of two LinkIntervals equal, bit for bit."""
    for field in got._fields:
        np.testing.assert_array_equal(np.asarray(getattr(got, field)),
                                      np.asarray(getattr(want, field)), err_msg=field)


@pytest.mark.parametrize("case", ["waypoint_case", "turning_case"])
def test_threads_give_the_serial_intervals_bit_for_bit(case, request, monkeypatch):
    # one window per chunk (many chunks to share out) on straight runs and on arcs (JAX
    # kernels called from the worker threads, under the caller's float64 setting)
    *_, plan, li = request.getfixturevalue(case)
    r = 500.0 if case == "waypoint_case" else 600.0
    monkeypatch.setattr("llt_jax.intervals.CHUNK_UAV_WINDOWS", 1)
    monkeypatch.setattr("llt_jax.batching.available_cores", lambda: 8)   # 1-core CI too
    serial = link_intervals(plan, r, threads=1)
    assert serial.i.size == li.i.size > 5
    for threads in (2, 3):
        assert_identical(link_intervals(plan, r, threads=threads), serial)


def test_threads_are_clamped_to_the_cores_and_checked(waypoint_case, monkeypatch):
    from llt_jax.batching import resolve_threads

    monkeypatch.setattr("llt_jax.batching.available_cores", lambda: 2)
    assert [resolve_threads(t) for t in (None, 1, 2, 64)] == [2, 1, 2, 2]
    monkeypatch.setattr("llt_jax.batching.available_cores", lambda: 1)
    assert [resolve_threads(t) for t in (None, 2)] == [1, 1]
    _, plan, li = waypoint_case
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="threads"):
            link_intervals(plan, 500.0, threads=bad)


def test_first_break_agrees_with_plan_lifetimes(waypoint_case):
    _, plan, li = waypoint_case
    first = li.up_censored
    pairs = np.stack([li.i[first], li.j[first]], -1)
    llt = plan_lifetimes(plan, 500.0, 0.0, pairs=pairs)
    down = li.down[first]
    ends = ~li.down_censored[first]
    np.testing.assert_allclose(llt[ends], down[ends], rtol=0, atol=TIME_TOL)
    assert np.all(np.isinf(llt[~ends]))


# --------------------------------------------------------------------------- arcs

@pytest.fixture(scope="module")
def turning_case():
    model = llt_jax.SmoothTurn(area=(0, 0, 2500, 2500), min_wait=10, max_wait=30)
    plan = llt_jax.smooth_turn_plan(jax.random.key(11), 6, 150.0, model)
    return plan, link_intervals(plan, 600.0)


def test_smooth_turn_against_sampled_reference(turning_case):
    plan, li = turning_case
    total = 0
    for a in range(6):
        for b in range(a + 1, 6):
            want = sampled_reference(plan, a, b, 600.0, 0.0, 150.0)
            assert_same_intervals(pair_intervals(li, a, b), want)
            total += want.shape[0]
    assert total == li.i.size >= 5


def test_smooth_turn_first_break_agrees_with_plan_lifetimes(turning_case):
    plan, li = turning_case
    first = li.up_censored
    llt = plan_lifetimes(plan, 600.0, 0.0, pairs=np.stack([li.i[first], li.j[first]], -1))
    ends = ~li.down_censored[first]
    np.testing.assert_allclose(llt[ends], li.down[first][ends], rtol=0, atol=TIME_TOL)


def test_loiter_circles_cross_range_every_lap():
    # two circular orbits, flown in opposite senses, whose centres are 650 m apart: the
    # pair comes in and out of range (600 m) again and again; one segment per lap
    a = llt_jax.circle_orbit([[0.0, 0.0]], 250.0, 35.0, 300.0)
    b = llt_jax.circle_orbit([[650.0, 0.0]], 200.0, 30.0, 300.0, direction=-1, altitude=50.0)
    plan = llt_jax.join_plans(a, b)
    li = link_intervals(plan, 600.0)
    want = sampled_reference(plan, 0, 1, 600.0, 0.0, 300.0)
    assert want.shape[0] >= 6
    assert_same_intervals(pair_intervals(li, 0, 1), want)


def one_segment_plan(uavs, end):
    f = ref.to_engine_fields(uavs)
    return plan_from_segments(np.arange(len(uavs)), np.zeros(len(uavs)), Swarm(
        f["position"], f["heading"], f["speed"], f["curvature"], f["climb_rate"]), end)


@pytest.mark.parametrize("depth, duration", [(0.01, 0.05), (0.05, 0.2), (0.2, 0.9)])
def test_grazing_exit_excursion_is_found(depth, duration):
    a, b, t_exit = ref.grazing_pair(depth, duration, 800.0, seed=3)
    end = t_exit + 30.0
    li = link_intervals(one_segment_plan([a, b], end), 800.0)
    got = pair_intervals(li, 0, 1)
    assert got.shape[0] == 2                         # out briefly, then back in
    assert got[0, 0] == 0.0 and abs(got[0, 1] - t_exit) < TIME_TOL
    back = brentq(lambda t: float(ref.distance(a, b, t)[0]) - 800.0, t_exit + 1e-6,
                  t_exit + 2 * duration, xtol=1e-12)
    assert abs(got[1, 0] - back) < TIME_TOL


def entry_pair(depth, speed=30.0, radius=150.0, height=60.0, r=800.0):
    """a circles (0, 0) at radius R; b hovers at (D, 0, height) with the closest 3-D
    distance r - depth; returns the UAVs, the closed-form first entry interval and the
    lap time (every lap dips in again)."""
    dmin_xy = math.sqrt((r - depth) ** 2 - height ** 2)
    d = dmin_xy + radius
    a = ref.uav([radius * math.cos(-1.0), radius * math.sin(-1.0), height], 1, speed,
                center=[0, 0], radius=radius)
    b = ref.uav([d, 0, 0], 0, 0.0, heading=0.0)
    # |p_a - p_b|_xy^2 = D^2 + R^2 - 2 D R cos(theta), theta(t) = -1 + (V/R) t
    c = (d * d + radius * radius + height * height - r * r) / (2 * d * radius)
    half = math.acos(c)
    omega = speed / radius
    return a, b, ((1.0 - half) / omega, (1.0 + half) / omega), 2 * math.pi / omega


@pytest.mark.parametrize("depth", [0.01, 0.04, 0.2])
def test_grazing_entry_excursion_is_found(depth):
    a, b, (t_in, t_out), lap = entry_pair(depth)
    assert t_out - t_in < 1.0                        # a brief dip into range each lap
    li = link_intervals(one_segment_plan([a, b], 40.0), 800.0)
    want = np.array([[t_in + k * lap, t_out + k * lap] for k in range(2)])
    assert want[-1, 1] < 40.0 < t_in + 2 * lap
    assert_same_intervals(pair_intervals(li, 0, 1), want)


# --------------------------------------------------------------------------- failures, input

def test_step_limit_is_reported_not_truncated(turning_case):
    plan, li = turning_case
    with pytest.raises(SolveError, match="max_steps=2"):
        link_intervals(plan, 600.0, max_steps=2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        part = link_intervals(plan, 600.0, max_steps=2, on_failure="warn")
    assert any("max_steps=2" in str(w.message) for w in caught)
    assert part.failed.shape[0] > 0 and np.all(part.failed_status == llt_jax.Status.MAX_STEPS)
    bad = set(map(tuple, part.failed.tolist()))
    assert not any((a, b) in bad for a, b in zip(part.i.tolist(), part.j.tolist()))
    assert li.failed.shape == (0, 2)


def test_bad_input_names_the_argument(waypoint_case):
    _, plan, _ = waypoint_case
    for kwargs, name in [(dict(t_start=10.0, t_end=10.0), "t_start, t_end"),
                         (dict(t_start=float("nan")), "t_start"), (dict(tol=-1.0), "tol"),
                         (dict(window=0.0), "window"), (dict(max_steps=0), "max_steps"),
                         (dict(on_failure="maybe"), "on_failure")]:
        with pytest.raises(ValueError, match=name):
            link_intervals(plan, 500.0, **kwargs)
    with pytest.raises(ValueError, match="comm_range"):
        link_intervals(plan, -5.0)
    with pytest.raises(ValueError, match="plan"):
        link_intervals("not a plan", 500.0)
    broken = plan._replace(segments=plan.segments._replace(
        speed=plan.segments.speed.at[2, 0].set(np.nan)))
    with pytest.raises(ValueError, match="speed: UAV 2 segment 0"):
        link_intervals(broken, 500.0)


def test_float32_plans_give_merged_intervals(float32):
    # x64 off: a float32 plan; pieces still meet exactly at window edges and changes
    r, h = 400.0, 40.0
    plan = waypoint_plan([([0, 100], [[-1500, 0, h], [1500, 0, h]]),
                          ([0, 100], [[500, -1000, 0], [500, 1000, 0]])], 100.0)
    assert plan.start.dtype == np.float32
    li = link_intervals(plan, r, window=3.0)
    qa, qb, qc = 30.0 ** 2 + 20.0 ** 2, 2 * (-2000 * 30 - 1000 * 20), 2000 ** 2 + 1000 ** 2 + h * h
    disc = math.sqrt(qb * qb - 4 * qa * (qc - r * r))
    want = np.array([[(-qb - disc) / (2 * qa), (-qb + disc) / (2 * qa)]])
    assert_same_intervals(pair_intervals(li, 0, 1), want, 1e-3)
    model = llt_jax.SmoothTurn(area=(0, 0, 2500, 2500), min_wait=10, max_wait=30)
    turning = link_intervals(llt_jax.smooth_turn_plan(jax.random.key(11), 6, 150.0, model),
                             600.0, window=7.0)
    key = turning.i * 6 + turning.j
    same = key[1:] == key[:-1]
    assert np.all(turning.up[1:][same] > turning.down[:-1][same] + 1e-3)   # merged, disjoint
    assert llt_jax.link_statistics(turning, 6).links == turning.i.size
