"""Built-in scenarios: the standard random swarm used by the demo, tests and benchmarks."""

from __future__ import annotations

import math

import numpy as np

from .ellipse_points import curvature_at_heading
from .keys import as_key, uniforms
from .limits import check_bounds, check_number
from .swarm import EllipseAxes, Swarm

__all__ = ["standard_swarm", "area_side"]


def area_side(n: int, comm_range: float = 800.0, neighbours: float = 10.0) -> float:
    """Side of the square, m, giving a mean of ``neighbours`` UAVs within ``comm_range``
    (n pi r^2 / side^2 = neighbours, edge effects ignored)."""
    return math.sqrt(n * math.pi * comm_range ** 2 / neighbours)


def standard_swarm(n: int, key=0, comm_range: float = 800.0,
                   neighbours: float = 10.0, straight_fraction: float = 1 / 3,
                   speed=(10.0, 40.0), radius=(50.0, 600.0), altitude=(100.0, 300.0),
                   climb_rate: float = 0.0, ellipse_fraction: float = 0.0,
                   axis_ratio=(0.4, 0.9)) -> Swarm:
    """Random swarm: uniform over a square sized for ``neighbours`` mean neighbours.

    Speeds uniform in ``speed`` m/s, turn radii uniform in ``radius`` m, altitudes
    uniform in ``altitude`` m, a ``straight_fraction`` flying straight and the
    rest turning CW or CCW with equal odds; headings uniform. With ``climb_rate``
    > 0 each UAV climbs at a rate uniform in [-climb_rate, climb_rate] m/s. With
    ``ellipse_fraction`` > 0 that fraction of the UAVs (taken from the turning ones) flies
    ellipses instead of circles: semi-major axis the drawn radius, b / a uniform in
    ``axis_ratio``, major axis uniform in direction, each UAV where its position and
    heading put it (the swarm is otherwise the same as with ``ellipse_fraction`` = 0).
    ``key``: a ``jax.random`` key or an int seed; the same key gives the same swarm in
    float32 and float64 (only the final arrays take the session's precision).

    Raises:
      ValueError: naming the argument: n not an integer >= 0; comm_range, neighbours or
        the radii not finite > 0; a fraction outside [0, 1] (or NaN); speeds or
        climb_rate < 0; axis_ratio outside (0, 1]; a (low, high) pair with low > high.
    """
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n: expected an integer >= 0 (the number of UAVs), got {n!r}")
    comm_range = check_number("comm_range", comm_range, low=0, low_open=True, unit="m")
    neighbours = check_number("neighbours", neighbours, low=0, low_open=True)
    straight_fraction = check_number("straight_fraction", straight_fraction, low=0, high=1)
    ellipse_fraction = check_number("ellipse_fraction", ellipse_fraction, low=0, high=1)
    speed = check_bounds("speed", speed, low=0, unit="m/s")
    radius = check_bounds("radius", radius, low=0, low_open=True, unit="m")
    altitude = check_bounds("altitude", altitude, unit="m")
    climb_rate = check_number("climb_rate", climb_rate, low=0, unit="m/s")
    axis_ratio = check_bounds("axis_ratio", axis_ratio, low=0, high=1, low_open=True)
    u = uniforms(key, (9, n))
    side = area_side(n, comm_range, neighbours)

    def between(lo_hi, x):
        return lo_hi[0] + (lo_hi[1] - lo_hi[0]) * x

    position = np.c_[side * u[0], side * u[1], between(altitude, u[2])]
    v = between(speed, u[3])
    r = between(radius, u[4])
    straight = u[5] < straight_fraction
    direction = np.where(u[6] < 0.5, -1.0, 1.0)
    curvature = np.where(straight, 0.0, direction / r)
    heading = between((-math.pi, math.pi), u[7])
    climb = between((-climb_rate, climb_rate), u[8]) if climb_rate > 0 else np.zeros(n)
    if not ellipse_fraction > 0:
        return Swarm.create(position, heading, v, curvature, climb)
    if straight_fraction + ellipse_fraction > 1:
        raise ValueError(f"ellipse_fraction: expected <= 1 - straight_fraction = "
                         f"{1 - straight_fraction:g}, got {ellipse_fraction:g}")
    import jax

    w = uniforms(jax.random.fold_in(as_key(key), 1), (2, n))
    on = (u[5] >= straight_fraction) & (u[5] < straight_fraction + ellipse_fraction)
    a = np.where(on, r, 0.0)
    b = a * between(axis_ratio, w[0])
    psi = np.where(on, between((-math.pi, math.pi), w[1]), 0.0)
    bend = curvature_at_heading(heading - psi, np.where(on, a, 1.0), np.where(on, b, 1.0))
    curvature = np.where(on, direction * bend, curvature)
    return Swarm.create(position, heading, v, curvature, climb, EllipseAxes(a, b, psi))
