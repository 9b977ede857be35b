"""plan_from_waypoints' checks, made on all UAVs at once: hostile waypoint lists get the
error of the first problem in the documented order (every UAV's times, then every UAV's
positions, then per UAV the waypoint count and the time order), naming the UAV."""

import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from llt_jax import plan_from_waypoints, plan_positions

DEFECTS = ("none", "nan_time", "inf_position", "backwards", "count", "empty", "flat_position",
           "text")


def _waypoints(rng, counts):
    times = [np.cumsum(rng.uniform(0.5, 5.0, k)) for k in counts]
    points = [rng.uniform(-500, 500, (k, 3)) for k in counts]
    return times, points


def _inject(times, points, uav, defect, rng):
    """The waypoints with one defect at ``uav``, and the message expected for it."""
    t, p = times[uav], points[uav]
    k = int(rng.integers(0, t.shape[0]))
    if defect == "nan_time":
        t[k] = np.nan
        return f"times: UAV {uav}: waypoint {k}: expected finite numbers"
    if defect == "inf_position":
        p[k, int(rng.integers(0, 3))] = np.inf
        return f"positions: UAV {uav}: waypoint {k}: expected finite numbers"
    if defect == "backwards":
        if t.shape[0] < 2:
            times[uav] = t = np.array([t[0], t[0] + 1.0])
            points[uav] = np.vstack([p, p])
        t[1] = t[0] - 0.25
        return (f"times: UAV {uav}: waypoint 1 at t = {t[1]} comes before waypoint 0 at "
                f"t = {t[0]}")
    if defect == "count":
        points[uav] = np.vstack([p, p[:1]])
        return f"positions: UAV {uav}: expected {t.shape[0]} waypoints like times, got " \
               f"{t.shape[0] + 1}"
    if defect == "empty":
        times[uav] = np.zeros(0)
        return f"times: UAV {uav}: expected a non-empty array of shape (K), got (0,)"
    if defect == "flat_position":
        points[uav] = p.ravel()
        return f"positions: UAV {uav}: expected a non-empty array of shape (K, 3), got " \
               f"({p.size},)"
    if defect == "text":
        times[uav] = ["0", "one"]
        return None                          # NumPy's own conversion error
    return None


@given(st.lists(st.integers(1, 4), min_size=1, max_size=6), st.sampled_from(DEFECTS),
       st.integers(0, 5), st.integers(0, 2**16))
def test_one_defect_is_named(counts, defect, uav, seed):
    rng = np.random.default_rng(seed)
    times, points = _waypoints(rng, counts)
    uav = uav % len(counts)
    want = _inject(times, points, uav, defect, rng)
    if defect == "none":
        plan = plan_from_waypoints(times, points, 30.0, start=0.0)
        for i, (t, p) in enumerate(zip(times, points)):     # positions at the waypoints
            got = np.asarray(plan_positions(plan, t))[:, i]
            assert np.allclose(got, p, rtol=0, atol=1e-9)
        return
    with pytest.raises(ValueError) as err:
        plan_from_waypoints(times, points, 30.0, start=0.0)
    if want is not None:
        assert str(err.value).startswith(want), (str(err.value), want)
    else:
        assert "could not convert" in str(err.value)


def test_first_problem_in_check_order():
    rng = np.random.default_rng(1)
    times, points = _waypoints(rng, [3, 3, 3, 3, 3])
    points[0][1, 2] = np.nan          # positions are checked after every UAV's times
    times[3][2] = np.inf
    with pytest.raises(ValueError, match=re.escape("times: UAV 3: waypoint 2: expected finite")):
        plan_from_waypoints(times, points, 30.0)
    times, points = _waypoints(rng, [3, 3, 3, 3, 3])
    times[1][2] = times[1][0] - 1.0   # the order of times comes after finite positions
    points[4][0, 0] = np.nan
    with pytest.raises(ValueError, match="positions: UAV 4: waypoint 0: expected finite"):
        plan_from_waypoints(times, points, 30.0)
    times, points = _waypoints(rng, [3, 3, 3])
    times[2][1] = times[2][0] - 1.0   # per UAV: its count, then its order
    points[1] = points[1][:2]
    times.append(np.array([0.0]))
    with pytest.raises(ValueError, match="times, positions: expected one array per UAV each"):
        plan_from_waypoints(times, points, 30.0)
    with pytest.raises(ValueError, match="positions: UAV 1: expected 3 waypoints like times"):
        plan_from_waypoints(times[:3], points, 30.0)


def test_generators_and_uav_boundaries():
    """Inputs may be any iterables; a time drop across two UAVs is not a problem."""
    times = [np.array([0.0, 5.0, 9.0]), np.array([1.0, 2.0])]
    points = [np.zeros((3, 3)), np.ones((2, 3))]
    plan = plan_from_waypoints((t for t in times), iter(points), 10.0)
    assert np.asarray(plan.start).shape[0] == 2
    assert np.allclose(np.asarray(plan_positions(plan, 1.5))[1], 1.0)
