"""Constant-curvature motion: one formula for arcs and straight lines.

With turn angle phi = kappa V t, the horizontal displacement after t seconds
is the chord

    V t sinc(phi/2) (cos(psi + phi/2), sin(psi + phi/2)),

smooth through kappa = 0, and the velocity is V (cos(psi + phi), sin(psi + phi)).
Altitude changes linearly at the climb rate. Writing the displacement as
t * (mean velocity) keeps differences of nearby UAVs accurate in float32.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .ellipse import (ellipse_coefficients, ellipse_position_velocity, ellipse_state,
                      swarm_orbits, swarm_terms)
from .numerics import sinc_from_sin, wrap_angle
from .swarm import Swarm, check_swarm
from .trig import sincos

__all__ = ["positions", "velocities", "turn_centers", "advance_swarm", "swarm_series",
           "Kinematics", "kinematics",
           "mean_velocity_and_velocity", "chord_velocity", "displacement_velocity"]

class Kinematics(NamedTuple):
    """Per-UAV motion constants in the form the kernels use (heading as a unit vector)."""

    position: jnp.ndarray   # (..., 3) m
    direction: jnp.ndarray  # (..., 2) unit heading (cos psi, sin psi)
    speed: jnp.ndarray      # (...,) m/s
    curvature: jnp.ndarray  # (...,) 1/m
    climb_rate: jnp.ndarray  # (...,) m/s


def kinematics(swarm: Swarm) -> Kinematics:
    """Precompute the unit heading of every UAV (one sincos per UAV, not per evaluation)."""
    h = jnp.asarray(swarm.heading)
    return Kinematics(jnp.asarray(swarm.position), jnp.stack([jnp.cos(h), jnp.sin(h)], -1),
                      jnp.asarray(swarm.speed), jnp.asarray(swarm.curvature),
                      jnp.asarray(swarm.climb_rate))


def _turned(hx, hy, turn_rate, t):
    """phi/2 = omega t / 2, sin(phi/2), and the heading rotated by phi/2 and by phi (one
    sincos: (cos, sin)(psi + phi/2) and (cos, sin)(psi + phi) are rotations of the stored
    heading)."""
    half = 0.5 * turn_rate * t
    s, c = sincos(half)
    mx, my = hx * c - hy * s, hy * c + hx * s          # heading rotated by phi/2
    return half, s, mx, my, mx * c - my * s, my * c + mx * s


def chord_velocity(hx, hy, speed, turn_rate, t):
    """Mean horizontal velocity over [0, t] and the velocity at t, scalar components.

    Args (elementwise, broadcast): hx, hy the unit heading at time 0; speed V, m/s;
    turn_rate omega = kappa V, rad/s (0 straight); t, s.

    Returns:
      (mx, my, vx, vy), m/s: position at t is p0 + t m, |m| = V sinc(phi/2).
    """
    half, s, mx, my, vx, vy = _turned(hx, hy, turn_rate, t)
    chord = speed * sinc_from_sin(half, s)
    return chord * mx, chord * my, speed * vx, speed * vy


def displacement_velocity(hx, hy, speed, turn_rate, t, diameter):
    """Horizontal displacement over [0, t] and the velocity at t, without a division.

    The same motion as :func:`chord_velocity` (the engine's form): the chord is
    ``diameter * sin(phi/2)`` with ``diameter`` = 2 V / omega (precomputed per UAV, 0
    when straight), or V t (1 - x^2/6 + x^4/120) with x = phi/2 when |x| < 1e-3
    (truncation error below 1e-22 relative), which also covers straight flight.

    Returns:
      (dx, dy, vx, vy): displacement m, velocity m/s.
    """
    half, s, mx, my, vx, vy = _turned(hx, hy, turn_rate, t)
    x2 = half * half
    length = jnp.where(jnp.abs(half) < 1e-3, speed * t * (1.0 - x2 / 6.0 + x2 * x2 / 120.0),
                       diameter * s)
    return length * mx, length * my, speed * vx, speed * vy


def mean_velocity_and_velocity(k: Kinematics, t):
    """Mean velocity over [0, t] and velocity at t, both (..., 3) m/s.

    Position at t is ``k.position + t * mean`` (:func:`chord_velocity`, stacked).
    """
    mx, my, vx, vy = chord_velocity(k.direction[..., 0], k.direction[..., 1], k.speed,
                                    k.curvature * k.speed, t)
    vz = k.climb_rate * jnp.ones_like(mx)
    return jnp.stack([mx, my, vz], -1), jnp.stack([vx, vy, vz], -1)


def _motion(swarm: Swarm, t, terms):
    """Positions and velocities (..., N, 3) at times t (..., 1); UAVs on ellipses follow
    their ellipse (:mod:`llt_jax.ellipse`, ``terms`` Fourier terms, default for 1e-8 m)."""
    mean, v = mean_velocity_and_velocity(kinematics(swarm), t)
    p = jnp.asarray(swarm.position) + t[..., None] * mean
    if swarm.ellipse is None:
        return p, v
    pe, ve = ellipse_position_velocity(swarm_series(swarm, terms), t)
    on = (jnp.asarray(swarm.ellipse.semi_major) > 0)[..., None]
    return jnp.where(on, pe, p), jnp.where(on, ve, v)


def positions(swarm: Swarm, t, *, ellipse_terms: int | None = None) -> jnp.ndarray:
    """Positions of every UAV at time(s) t (on its arc, straight or ellipse).

    Args:
      swarm: the swarm at time 0.
      t: scalar or array of times, s (broadcast against the UAV axis as ``t[..., None]``).
      ellipse_terms: Fourier terms of the ellipses' series (static; default
        :func:`llt_jax.swarm_terms`, which needs concrete axes: give it under ``jit``).

    Returns:
      (..., N, 3) positions, m.
    """
    return _motion(swarm, jnp.asarray(t)[..., None], ellipse_terms)[0]


def velocities(swarm: Swarm, t, *, ellipse_terms: int | None = None) -> jnp.ndarray:
    """Velocities of every UAV at time(s) t, (..., N, 3) m/s (arguments as positions)."""
    return _motion(swarm, jnp.asarray(t)[..., None], ellipse_terms)[1]


def turn_centers(swarm: Swarm) -> jnp.ndarray:
    """Horizontal turn centres p + (1/kappa) * left normal of the heading, (N, 2) m.

    Straight rows (kappa = 0) get NaN. Swarms with ellipses are refused (ValueError).
    """
    if swarm.ellipse is not None:
        check_swarm(swarm, ellipses="turn_centers")
    k = jnp.asarray(swarm.curvature)
    inv = jnp.where(k != 0, 1.0 / jnp.where(k != 0, k, 1.0), jnp.nan)
    h = jnp.asarray(swarm.heading)
    left = jnp.stack([-jnp.sin(h), jnp.cos(h)], -1)
    return jnp.asarray(swarm.position)[:, :2] + inv[:, None] * left


def advance_swarm(swarm: Swarm, dt, *, ellipse_terms: int | None = None,
                  series=None) -> Swarm:
    """Every UAV moved on by ``dt`` along its own motion (arc, straight or ellipse).

    Args:
      swarm: the swarm (any leading shape, e.g. (N,) or a plan's (N, S) segments).
      dt: s, a scalar or one per UAV (broadcast against ``swarm.speed``).
      ellipse_terms: Fourier terms of the ellipses' series (static; default
        :func:`llt_jax.swarm_terms`, which needs concrete axes: give it under ``jit``).
      series: the ellipses' :class:`~llt_jax.EllipseSeries` at the swarm's time, with
        the swarm's leading shape (e.g. :func:`llt_jax.plans.segment_series`), when
        already known: the series is then not computed again.

    Returns:
      The swarm at time +dt. Arcs and straights: p + dt * (mean velocity over dt) (the
      chord of :mod:`llt_jax.motion`), heading psi + kappa V dt wrapped to [-pi, pi),
      speed, curvature and climb rate unchanged. Ellipse rows: the point and tangent
      on the ellipse at +dt (:func:`llt_jax.ellipse_state`), the ellipse's own
      curvature there (its sign the direction), the same axes.
    """
    dt = jnp.broadcast_to(jnp.asarray(dt, jnp.asarray(swarm.speed).dtype),
                          jnp.shape(swarm.speed))
    mean, _ = mean_velocity_and_velocity(kinematics(swarm), dt)
    out = swarm._replace(
        position=jnp.asarray(swarm.position) + dt[..., None] * mean,
        heading=wrap_angle(jnp.asarray(swarm.heading) + swarm.curvature * swarm.speed * dt))
    if swarm.ellipse is None:
        return out
    if series is None:
        series = swarm_series(swarm, ellipse_terms)
    e = ellipse_state(series, dt)
    on = jnp.asarray(swarm.ellipse.semi_major) > 0
    return jax.tree_util.tree_map(
        lambda el, arc: jnp.where(on.reshape(on.shape + (1,) * (arc.ndim - on.ndim)), el, arc),
        e._replace(ellipse=swarm.ellipse), out)


def swarm_series(swarm: Swarm, ellipse_terms: int | None = None):
    """The :class:`~llt_jax.EllipseSeries` of a swarm's rows (any leading shape; rows
    off an ellipse get a unit circle's, never used), ``ellipse_terms`` Fourier terms
    (static; default :func:`llt_jax.swarm_terms`)."""
    shape = jnp.shape(swarm.speed)
    flat = jax.tree_util.tree_map(lambda a: jnp.reshape(a, (-1,) + jnp.shape(a)[len(shape):]),
                                  swarm)
    terms = swarm_terms(flat) if ellipse_terms is None else ellipse_terms
    series = ellipse_coefficients(swarm_orbits(flat), terms)
    return jax.tree_util.tree_map(lambda a: a.reshape(shape + a.shape[1:]), series)
