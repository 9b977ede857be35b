"""Random-waypoint test traces (a plan through random 3-D waypoints), shared by the trace
statistics tests."""

import numpy as np

from llt_jax import plan_from_waypoints


def random_waypoint_plan(seed, n, duration, box, speeds, pause=0.0):
    """N UAVs flying between uniform random waypoints in the box [0, box] (3 numbers, m)
    at uniform random speeds in ``speeds`` (m/s); with probability ``pause`` a leg is a
    2-10 s pause instead. Returns the plan over [0, duration]."""
    rng = np.random.default_rng(seed)
    times, points = [], []
    for _ in range(n):
        t, p = [0.0], [rng.uniform([0, 0, 0], box)]
        while t[-1] < duration:
            if pause and rng.random() < pause:
                t.append(t[-1] + rng.uniform(2, 10))
                p.append(p[-1])
                continue
            q = rng.uniform([0, 0, 0], box)
            t.append(t[-1] + np.linalg.norm(q - p[-1]) / rng.uniform(*speeds))
            p.append(q)
        times.append(np.array(t))
        points.append(np.array(p))
    return plan_from_waypoints(times, points, duration)
