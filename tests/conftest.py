"""Shared test setup: the tests run in float64 unless a test asks for float32.

The library never flips ``jax_enable_x64`` on import; the test session does,
as a caller may.
"""

import sys
from pathlib import Path

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, settings

jax.config.update("jax_enable_x64", True)

# Property-based tests: bounded, deterministic and quick on 2 cores (the whole hypothesis
# suite is meant to stay under a minute). JAX compiles on a new shape, so examples are few.
settings.register_profile("llt", max_examples=25, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("llt")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "benchmarks"))

import reference as ref  # noqa: E402

import llt_jax  # noqa: E402


def swarm_of(uavs):
    """Engine swarm from reference UAV dicts, through the report's Hello fields."""
    n = len(uavs)
    center = [u["center"] if u["state"] else (np.nan, np.nan) for u in uavs]
    radius = [u["radius"] if u["state"] else np.nan for u in uavs]
    heading = [u["heading"] if u.get("heading") is not None else 0.0 for u in uavs]
    return llt_jax.Swarm.from_hello(
        np.array([u["position"] for u in uavs], float), [u["state"] for u in uavs],
        np.array(center, float), np.array(radius, float),
        np.array([u["speed"] for u in uavs], float), np.array(heading, float),
        np.array([u.get("climb_rate", 0.0) for u in uavs], float)) if n else None


def random_uavs(rng, n, side, states=(-1, 0, 1), speed=(10, 40), radius=(50, 600),
                altitude=(100, 300), climb=0.0):
    """Random report-style UAVs in a square of the given side."""
    out = []
    for _ in range(n):
        s = int(rng.choice(states))
        p = (rng.uniform(0, side), rng.uniform(0, side), rng.uniform(*altitude))
        v = rng.uniform(*speed)
        vz = rng.uniform(-climb, climb) if climb else 0.0
        if s:
            r = rng.uniform(*radius)
            a = rng.uniform(-np.pi, np.pi)
            c = (p[0] - r * np.cos(a), p[1] - r * np.sin(a))
            out.append(ref.uav(p, s, v, center=c, radius=r, climb_rate=vz))
        else:
            out.append(ref.uav(p, 0, v, heading=rng.uniform(-np.pi, np.pi), climb_rate=vz))
    return out


@pytest.fixture
def float32():
    """Run the test body with x64 off (float32 arrays)."""
    with jax.enable_x64(False):
        yield
