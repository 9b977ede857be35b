"""A pair's motion in scalar components: the layout the solver's lanes carry.

Every array here is one scalar component over the lanes (struct of arrays, no (..., 3)
stacks), so that XLA fuses a distance evaluation into few elementwise loops. The UAVs
sit in one (F, N) table whose columns are gathered for a block of lanes in one
operation (XLA gathers a column of F values for about the price of one value), with the
per-UAV quantities the bounds need (1/omega, 2V/omega, V/|omega|, ...) computed once
per UAV instead of once per step. The motion itself is
:func:`llt_jax.motion.displacement_velocity`, the one place it is written.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ..motion import Kinematics, displacement_velocity
from ..numerics import safe_div

__all__ = ["Uav", "uav_table", "uav_rows", "Pair", "pair_of", "pair_from_columns",
           "pair_from_kinematics",
           "State", "state_at", "initial_state", "distance_rate"]


class Uav(NamedTuple):
    """Per-UAV constants (any shape; the rows of :func:`uav_table`)."""

    x: jnp.ndarray          # position at t = 0, m (the first four rows: the link test's)
    y: jnp.ndarray
    z: jnp.ndarray
    range: jnp.ndarray      # m
    hx: jnp.ndarray         # unit heading at t = 0
    hy: jnp.ndarray
    speed: jnp.ndarray      # V, m/s (horizontal)
    turn: jnp.ndarray       # omega = kappa V, rad/s
    climb: jnp.ndarray      # m/s
    inv_turn: jnp.ndarray   # 1 / omega, s (0 when straight)
    diameter: jnp.ndarray   # 2 V / omega, m, signed (0 when straight)
    radius: jnp.ndarray     # V / |omega|, m (0 when straight)
    speed3: jnp.ndarray     # |v| = sqrt(V^2 + vz^2), m/s
    accel: jnp.ndarray      # V |omega|, m/s^2


def uav_rows(x, y, z, hx, hy, speed, turn, climb, rng) -> Uav:
    """:class:`Uav` with the derived quantities filled in (elementwise)."""
    inv = safe_div(1.0, turn, 0.0)
    v2 = speed * speed + climb * climb
    moving = v2 > 0    # double where: sqrt'(0) would turn zero cotangents into NaN
    return Uav(x, y, z, rng, hx, hy, speed, turn, climb, inv, 2.0 * speed * inv,
               speed * jnp.abs(inv), jnp.where(moving, jnp.sqrt(jnp.where(moving, v2, 1.0)), 0.0),
               speed * jnp.abs(turn))


def uav_table(kin: Kinematics, ranges):
    """(F, N) table of :class:`Uav` rows from the kinematics and the (N,) ranges."""
    p, h = kin.position, kin.direction
    return jnp.stack(uav_rows(p[:, 0], p[:, 1], p[:, 2], h[:, 0], h[:, 1], kin.speed,
                              kin.curvature * kin.speed, kin.climb_rate, ranges))


class Pair(NamedTuple):
    """Motion constants of pairs (i, j), each field one value per pair."""

    dx: jnp.ndarray       # p_i - p_j at t = 0, m
    dy: jnp.ndarray
    dz: jnp.ndarray
    i: Uav
    j: Uav
    r: jnp.ndarray        # range r_ij = min(r_i, r_j), m
    horizon: jnp.ndarray  # s


def _pair(ui: Uav, uj: Uav, r, horizon) -> Pair:
    return Pair(ui.x - uj.x, ui.y - uj.y, ui.z - uj.z, ui, uj, r,
                jnp.broadcast_to(horizon, jnp.shape(ui.x)))


def pair_of(table, i, j, horizon) -> Pair:
    """The pairs (i, j) of a :func:`uav_table`, r_ij = min(r_i, r_j); ``horizon``
    broadcast to them. One gather of the table per side."""
    return pair_from_columns(jnp.take(table, i, axis=1), jnp.take(table, j, axis=1), horizon)


def pair_from_columns(ti, tj, horizon) -> Pair:
    """The pairs whose UAVs' table columns are ``ti``, ``tj`` (F, P) (gathered once; a
    solver loop builds the pair from them inside its step, where the row slices fuse)."""
    ui, uj = Uav(*ti), Uav(*tj)
    return _pair(ui, uj, jnp.minimum(ui.range, uj.range), horizon)


def pair_from_kinematics(ki: Kinematics, kj: Kinematics, r=jnp.inf, horizon=jnp.inf,
                         climb_i=None, climb_j=None) -> Pair:
    """Pair from two :class:`~llt_jax.motion.Kinematics` (same leading shape)."""
    def one(k, climb):
        p, h = k.position, k.direction
        return uav_rows(p[..., 0], p[..., 1], p[..., 2], h[..., 0], h[..., 1], k.speed,
                        k.curvature * k.speed, k.climb_rate if climb is None else climb,
                        jnp.broadcast_to(r, k.speed.shape))
    return _pair(one(ki, climb_i), one(kj, climb_j), jnp.broadcast_to(r, ki.speed.shape),
                 horizon)


class State(NamedTuple):
    """Relative position D = p_i - p_j and the horizontal velocities at one time."""

    dx: jnp.ndarray
    dy: jnp.ndarray
    dz: jnp.ndarray
    vix: jnp.ndarray
    viy: jnp.ndarray
    vjx: jnp.ndarray
    vjy: jnp.ndarray


def state_at(c: Pair, t) -> State:
    """The pair's state at t (two motion evaluations, one sincos each)."""
    def move(u):
        return displacement_velocity(u.hx, u.hy, u.speed, u.turn, t, u.diameter)
    ix, iy, vix, viy = move(c.i)
    jx, jy, vjx, vjy = move(c.j)
    return State(c.dx + (ix - jx), c.dy + (iy - jy), c.dz + t * (c.i.climb - c.j.climb),
                 vix, viy, vjx, vjy)


def initial_state(c: Pair) -> State:
    """The state at t = 0, read off the constants (no evaluation)."""
    return State(c.dx, c.dy, c.dz, c.i.speed * c.i.hx, c.i.speed * c.i.hy,
                 c.j.speed * c.j.hx, c.j.speed * c.j.hy)


def distance_rate(s: State, c: Pair):
    """|D| and d'(t) = D.W / |D| (0 at D = 0)."""
    d = jnp.sqrt(s.dx * s.dx + s.dy * s.dy + s.dz * s.dz)
    dw = s.dx * (s.vix - s.vjx) + s.dy * (s.viy - s.vjy) + s.dz * (c.i.climb - c.j.climb)
    return d, safe_div(dw, d, 0.0)
