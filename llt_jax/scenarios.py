"""Built-in scenarios: the standard random swarm used by the demo, tests and benchmarks."""

from __future__ import annotations

import math

import numpy as np

from .swarm import Swarm

__all__ = ["standard_swarm", "area_side"]


def area_side(n: int, comm_range: float = 800.0, neighbours: float = 10.0) -> float:
    """Side of the square, m, giving a mean of ``neighbours`` UAVs within ``comm_range``
    (n pi r^2 / side^2 = neighbours, edge effects ignored)."""
    return math.sqrt(n * math.pi * comm_range ** 2 / neighbours)


def standard_swarm(n: int, seed: int = 0, comm_range: float = 800.0,
                   neighbours: float = 10.0, straight_fraction: float = 1 / 3,
                   speed=(10.0, 40.0), radius=(50.0, 600.0), altitude=(100.0, 300.0),
                   climb_rate: float = 0.0) -> Swarm:
    """Random swarm: uniform over a square sized for ``neighbours`` mean neighbours.

    Speeds uniform in ``speed`` m/s, turn radii uniform in ``radius`` m, altitudes
    uniform in ``altitude`` m, a ``straight_fraction`` flying straight and the
    rest turning CW or CCW with equal odds; headings uniform. With ``climb_rate``
    > 0 each UAV climbs at a rate uniform in [-climb_rate, climb_rate] m/s.
    Deterministic for a given seed (NumPy's PCG64).
    """
    rng = np.random.default_rng(seed)
    side = area_side(n, comm_range, neighbours)
    position = np.c_[rng.uniform(0, side, (n, 2)), rng.uniform(*altitude, n)]
    v = rng.uniform(*speed, n)
    r = rng.uniform(*radius, n)
    straight = rng.random(n) < straight_fraction
    direction = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    curvature = np.where(straight, 0.0, direction / r)
    heading = rng.uniform(-math.pi, math.pi, n)
    climb = rng.uniform(-climb_rate, climb_rate, n) if climb_rate > 0 else np.zeros(n)
    return Swarm.create(position, heading, v, curvature, climb)
