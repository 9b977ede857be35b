"""Constant-curvature motion against the report's centre/angle form (tests/reference.py)."""

import jax
import numpy as np
from conftest import random_uavs, swarm_of

import llt_jax
import reference as ref


def test_positions_match_centre_angle_form():
    rng = np.random.default_rng(0)
    uavs = random_uavs(rng, 30, 2000, climb=3.0)
    swarm = swarm_of(uavs)
    t = np.linspace(0.0, 500.0, 101)
    got = np.asarray(llt_jax.positions(swarm, t))            # (T, N, 3)
    for k, u in enumerate(uavs):
        assert np.allclose(got[:, k], ref.positions(u, t), rtol=0, atol=1e-8)


def test_velocity_is_the_derivative_and_speed_is_kept():
    swarm = llt_jax.standard_swarm(40, key=1, climb_rate=2.0)
    t, h = 37.0, 1e-4
    v = np.asarray(llt_jax.velocities(swarm, t))
    p = lambda t: np.asarray(llt_jax.positions(swarm, t))
    fd = (p(t + h) - p(t - h)) / (2 * h)
    assert np.allclose(v, fd, rtol=0, atol=1e-6)
    assert np.allclose(np.hypot(v[:, 0], v[:, 1]), np.asarray(swarm.speed), rtol=1e-12)


def test_smooth_through_zero_curvature():
    base = llt_jax.Swarm.create([[0.0, 0.0, 100.0]] * 3, [0.3] * 3, [30.0] * 3,
                                [0.0, 1e-9, -1e-9], [0.0] * 3)
    t = np.array([0.0, 10.0, 100.0, 1000.0])
    p = np.asarray(llt_jax.positions(base, t))
    # a radius of 1e9 m bends a 30 km path by at most (3e4)^2 / 2e9 = 0.45 m
    assert np.allclose(p[:, 1], p[:, 0], atol=0.46) and np.allclose(p[:, 2], p[:, 0], atol=0.46)
    straight = np.c_[30 * t * np.cos(0.3), 30 * t * np.sin(0.3), np.full(4, 100.0)]
    assert np.allclose(p[:, 0], straight, atol=1e-9)
    # gradients with respect to curvature are finite at exactly 0
    g = jax.grad(lambda k: llt_jax.positions(base._replace(curvature=k), 10.0).sum())(
        base.curvature)
    assert np.all(np.isfinite(np.asarray(g)))


def test_turn_centers():
    rng = np.random.default_rng(2)
    uavs = random_uavs(rng, 20, 1000, states=(-1, 1))
    c = np.asarray(llt_jax.turn_centers(swarm_of(uavs)))
    assert np.allclose(c, [u["center"] for u in uavs], atol=1e-8)
