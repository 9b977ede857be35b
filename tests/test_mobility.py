"""Smooth-turn mobility: continuity, the area, the CW/CCW rule, distributions, positions.

Every check reads the plan's segments and recomputes what it needs with the
independent reference (centre/angle form) or closed forms.
"""

import math

import jax
import numpy as np
import pytest
from scipy import stats

import reference as ref
from llt_jax import (Plan, SmoothTurn, Swarm, advance_swarm, plan_positions, plan_state,
                     segment_counts, smooth_turn_plan)
from llt_jax.mobility import _generate

SMALL = SmoothTurn(area=(0.0, 0.0, 1500.0, 1200.0), min_wait=5.0, max_wait=40.0,
                   min_radius=50.0, max_radius=400.0, straight_prob=0.5, min_straight=3.0,
                   climb_prob=0.3, max_climb_rate=3.0)
HUGE = (-1e7, -1e7, 1e7, 1e7)


def segments(plan):
    """Per UAV, the real segments as (start, end, reference UAV dict) tuples."""
    start = np.asarray(plan.start)
    f = {k: np.asarray(v) for k, v in plan.segments._asdict().items() if v is not None}
    out = []
    for i in range(start.shape[0]):
        k_n = int(np.sum(np.isfinite(start[i])))
        uavs = ref.from_engine_fields(f["position"][i, :k_n], f["heading"][i, :k_n],
                                      f["speed"][i, :k_n], f["curvature"][i, :k_n],
                                      f["climb_rate"][i, :k_n])
        ends = list(start[i, 1:k_n]) + [float(plan.end)]
        out.append([(start[i, k], ends[k], uavs[k]) for k in range(k_n)])
    return out


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.fixture(scope="module")
def small_plan():
    return smooth_turn_plan(jax.random.key(3), 60, 3600.0, SMALL)


def test_continuity_at_every_change(small_plan):
    n_checked = 0
    for segs in segments(small_plan):
        for (t0, t1, u), (_, _, nxt) in zip(segs, segs[1:]):
            end = ref.positions(u, t1 - t0)[0]
            assert np.allclose(end, nxt["position"], rtol=0, atol=1e-6), (t0, t1)
            if u["state"] == 0:
                tangent = u["heading"]
            else:   # tangent of the reference circle at the end point
                tangent = math.atan2(end[1] - u["center"][1], end[0] - u["center"][0]) \
                    + u["state"] * math.pi / 2
            assert abs(wrap(tangent - nxt["heading"])) < 1e-9
            n_checked += 1
    assert n_checked > 60 * 100


def test_area_never_left_closed_form_and_dense(small_plan):
    x0, y0, x1, y1 = SMALL.area
    z0, z1 = SMALL.altitude
    for segs in segments(small_plan):
        for t0, t1, u in segs:
            if u["state"]:   # the whole circle lies inside
                (cx, cy), r = u["center"], u["radius"]
                assert x0 <= cx - r and cx + r <= x1 and y0 <= cy - r and cy + r <= y1
            else:            # a straight segment: both ends inside (convex area)
                for p in ref.positions(u, [0.0, t1 - t0]):
                    assert x0 <= p[0] <= x1 and y0 <= p[1] <= y1
            z = ref.positions(u, [0.0, t1 - t0])[:, 2]
            assert np.all((z >= z0 - 1e-9) & (z <= z1 + 1e-9))
    p = np.asarray(plan_positions(small_plan, np.arange(0.0, 3600.0, 0.25)))
    assert p[..., 0].min() >= x0 and p[..., 0].max() <= x1
    assert p[..., 1].min() >= y0 and p[..., 1].max() <= y1
    # the border is really met: UAVs come within a few metres of it
    assert min(p[..., 0].min() - x0, x1 - p[..., 0].max()) < 5.0
    # and in float64 a feasible motion always existed (no rounding fallback was needed)
    steps = int(math.ceil(1.5 * 3600.0 / 22.5)) + 16     # as smooth_turn_plan: a cached kernel
    start, _, last_t, fallbacks = _generate(jax.random.key(3), 60, steps, SMALL, None)
    assert int(fallbacks) == 0 and float(last_t.min()) >= 3600.0


def test_area_never_left_tight_float32(float32):
    model = SmoothTurn(area=(0.0, 0.0, 800.0, 800.0), wait="exponential", mean_wait=20.0,
                       radius="gaussian", curvature_std=1 / 100, min_radius=40.0,
                       straight_prob=0.2, speed_per_segment=True, speed=(5.0, 40.0))
    plan = smooth_turn_plan(jax.random.key(11), 40, 7200.0, model)
    assert plan.start.dtype == np.float32
    x0, y0, x1, y1 = model.area
    p = np.asarray(plan_positions(plan, np.arange(0.0, 7200.0, 0.5)), np.float64)
    assert p[..., 0].min() >= x0 and p[..., 0].max() <= x1
    assert p[..., 1].min() >= y0 and p[..., 1].max() <= y1
    v = np.asarray(plan.segments.speed)              # speeds drawn per segment
    assert np.mean(v[:, 1:] != v[:, :1]) > 0.5 and v.min() >= 5.0 and v.max() <= 40.0


def test_cw_ccw_never_adjacent(small_plan):
    opposite = 0
    for segs in segments(small_plan):
        last, straight = 0, math.inf
        for t0, t1, u in segs:
            s = u["state"]
            if s:
                if last and s != last:
                    assert straight >= SMALL.min_straight - 1e-9, (t0, straight)
                    opposite += 1
                last, straight = s, 0.0
            else:
                straight += t1 - t0
    assert opposite > 100   # the rule was exercised


@pytest.fixture(scope="module")
def uniform_plan():
    """The report's model (waits 30-90 s, radii 50-600 m) with no border in reach."""
    model = SmoothTurn(area=HUGE, min_wait=30.0, max_wait=90.0, min_radius=50.0,
                       max_radius=600.0)
    return smooth_turn_plan(jax.random.key(5), 150, 3600.0, model)


def test_wait_and_radius_distributions(uniform_plan):
    plan = uniform_plan
    start = np.asarray(plan.start)
    kappa = np.asarray(plan.segments.curvature)
    real = start[:, :-1] < 1800.0   # chosen by start time: no bias toward short waits
    waits = start[:, 1:][real] - start[:, :-1][real]
    assert waits.min() >= 30.0 and waits.max() <= 90.0
    assert stats.kstest(waits, stats.uniform(30.0, 60.0).cdf).pvalue > 1e-3
    k = kappa[np.isfinite(start)]
    turns = k[k != 0]
    assert abs(np.mean(k == 0) - 1 / 3) < 0.025 and abs(np.mean(turns > 0) - 0.5) < 0.035
    assert stats.kstest(1 / np.abs(turns), stats.uniform(50.0, 550.0).cdf).pvalue > 1e-3

    model = SmoothTurn(area=HUGE, wait="exponential", mean_wait=60.0, radius="gaussian",
                       curvature_std=1 / 200, min_radius=100.0, min_straight=0.01)
    plan = smooth_turn_plan(jax.random.key(6), 150, 3600.0, model)
    start = np.asarray(plan.start)
    kappa = np.asarray(plan.segments.curvature)[:, :-1]
    real = (start[:, :-1] < 1800.0) & (kappa != 0)
    waits = start[:, 1:][real] - start[:, :-1][real]
    assert stats.kstest(waits, stats.expon(scale=60.0).cdf).pvalue > 1e-3
    k = np.abs(kappa[real])
    cap = 1 / 100.0      # |kappa| ~ half-normal, clipped at 1 / min_radius
    p_cap = 2 * stats.norm.sf(cap, scale=1 / 200)
    assert abs(np.mean(k >= cap * (1 - 1e-12)) - p_cap) < 0.015
    below = k[k < cap * (1 - 1e-12)]
    truncated = stats.truncnorm(0.0, cap * 200, scale=1 / 200)
    assert stats.kstest(below, truncated.cdf).pvalue > 1e-3


def test_reproducible_and_prefix_stable(small_plan):
    again = smooth_turn_plan(jax.random.key(3), 60, 3600.0, SMALL)
    other = smooth_turn_plan(jax.random.key(4), 60, 3600.0, SMALL)
    longer = smooth_turn_plan(jax.random.key(3), 60, 3600.0, SMALL, capacity=400)
    for x, y, w in zip(jax.tree_util.tree_leaves(small_plan), jax.tree_util.tree_leaves(again),
                       jax.tree_util.tree_leaves(longer)):
        assert np.array_equal(np.asarray(x), np.asarray(y))
        assert np.array_equal(np.asarray(x), np.asarray(w))   # the scan length changes nothing
    assert not np.array_equal(np.asarray(small_plan.start), np.asarray(other.start))


def test_speeds_altitudes_and_climbs(small_plan, uniform_plan):
    v = np.asarray(uniform_plan.segments.speed)
    z = np.asarray(uniform_plan.segments.position)[..., 2]
    assert np.all(v == v[:, :1]) and v.min() >= 10.0 and v.max() <= 40.0
    assert np.all(z == z[:, :1]) and np.all(np.asarray(uniform_plan.segments.climb_rate) == 0)
    assert z.min() >= 100.0 and z.max() <= 300.0 and np.unique(z[:, 0]).size == z.shape[0]
    climbs = np.asarray(small_plan.segments.climb_rate)[np.isfinite(np.asarray(small_plan.start))]
    assert 0.2 < np.mean(climbs != 0) < 0.4 and np.abs(climbs).max() <= 3.0


def test_positions_and_state_against_reference(small_plan):
    segs = segments(small_plan)
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 3600, 400))
    got = np.asarray(plan_positions(small_plan, t))
    for i in range(0, 60, 7):
        for k, tt in enumerate(t):
            t0, t1, u = next(s for s in segs[i] if s[0] <= tt < s[1])
            assert np.allclose(got[k, i], ref.positions(u, tt - t0)[0], rtol=0, atol=1e-6)
    s = plan_state(small_plan, 1234.5)
    assert np.allclose(np.asarray(s.position), np.asarray(plan_positions(small_plan, 1234.5)),
                       rtol=0, atol=1e-9)
    for i in range(0, 60, 5):
        t0, t1, u = next(x for x in segs[i] if x[0] <= 1234.5 < x[1])
        p = ref.positions(u, 1234.5 - t0)[0]
        want = u["heading"] if u["state"] == 0 else math.atan2(
            p[1] - u["center"][1], p[0] - u["center"][0]) + u["state"] * math.pi / 2
        assert abs(wrap(float(s.heading[i]) - want)) < 1e-9
        assert float(s.curvature[i]) == (0.0 if u["state"] == 0 else u["state"] / u["radius"])
    # per-row times and a change at exactly t counts as made
    start = np.asarray(small_plan.start)
    rows = np.array([0, 3, 3])
    times = np.array([start[0, 2], start[3, 5], 17.0])
    st = plan_state(small_plan, times, rows)
    assert np.array_equal(np.asarray(st.position[:2]),
                          np.asarray(small_plan.segments.position)[[0, 3], [2, 5]])
    assert len(segment_counts(small_plan)) == 60


def test_advance_swarm_matches_reference():
    uavs = [ref.uav((0, 0, 10), 1, 20.0, center=(0, 100), radius=100.0, climb_rate=2.0),
            ref.uav((5, 5, 0), 0, 15.0, heading=2.0)]
    s = Swarm.from_hello(np.array([u["position"] for u in uavs]), [1, 0],
                         np.array([[0, 100], [0, 0]], float), np.array([100.0, 1.0]),
                         np.array([20.0, 15.0]), np.array([0.0, 2.0]), np.array([2.0, 0.0]))
    moved = advance_swarm(s, np.array([30.0, 7.0]))
    for k, (u, dt) in enumerate(zip(uavs, (30.0, 7.0))):
        assert np.allclose(np.asarray(moved.position[k]), ref.positions(u, dt)[0], atol=1e-9)
    assert abs(float(moved.heading[0]) - wrap(0.0 + 20.0 / 100.0 * 30.0)) < 1e-12


def test_initial_swarm_and_bad_input():
    model = SmoothTurn(area=(0.0, 0.0, 2000.0, 2000.0))
    init = Swarm.create(np.array([[1000.0, 1000.0, 150.0], [300.0, 1700.0, 120.0]]),
                        np.array([0.3, -2.0]), np.array([20.0, 30.0]))
    plan = smooth_turn_plan(jax.random.key(0), 2, 600.0, model, initial=init)
    assert np.array_equal(np.asarray(plan.segments.position[:, 0]), np.asarray(init.position))
    assert np.array_equal(np.asarray(plan.segments.heading[:, 0]), np.asarray(init.heading))
    bad_init = init._replace(position=init.position.at[1, 0].set(10.0),
                             heading=init.heading.at[1].set(0.0))
    with pytest.raises(ValueError, match="initial: UAV 1"):
        smooth_turn_plan(jax.random.key(0), 2, 600.0, model, initial=bad_init)
    cases = {"area": model._replace(area=(0.0, 0.0, 150.0, 1e4)),
             "wait": model._replace(wait="poisson"),
             "radius": model._replace(radius="cauchy"),
             "min_straight": model._replace(min_straight=0.0),
             "speed": model._replace(speed=(0.0, 10.0)),
             "min_wait": model._replace(min_wait=50.0, max_wait=40.0),
             "straight_prob": model._replace(straight_prob=1.5)}
    for field, m in cases.items():
        with pytest.raises(ValueError, match=field):
            smooth_turn_plan(jax.random.key(0), 2, 600.0, m)
    with pytest.raises(ValueError, match="duration"):
        smooth_turn_plan(jax.random.key(0), 2, -1.0, model)
    with pytest.raises(ValueError, match="capacity"):   # the kernel of the test above
        smooth_turn_plan(jax.random.key(3), 60, 1e6, SMALL, capacity=400)
    with pytest.raises(ValueError, match="uavs"):
        plan_state(plan, 1.0, np.array([5]))
    assert isinstance(plan, Plan)
