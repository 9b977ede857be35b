"""A pair's motion in scalar components: the layout the solver's lanes carry.

Every array here is one scalar component over the lanes (struct of arrays, no (..., 3)
stacks), so that XLA fuses a distance evaluation into few elementwise loops. The UAVs
sit in one (F, N) table whose columns are gathered for a block of lanes in one
operation (XLA gathers a column of F values for about the price of one value), with the
per-UAV quantities the bounds need (1/omega, 2V/omega, V/|omega|, ...) computed once
per UAV instead of once per step. The motion itself is
:func:`llt_jax.motion.displacement_velocity`, the one place it is written.

**Ellipses.** A swarm with elliptical orbits gets :data:`~llt_jax.ellipse.ORBIT_ROWS` + K
more rows (:func:`llt_jax.ellipse.orbit_rows`: the offset to the centre, the axes, the
arc angle and its rate, the series). Its lanes then evaluate both motions and keep the
one each UAV flies (under ``vmap`` a branch would run both anyway); the state also
carries each UAV's offset to its *anchor* (the centre of its circle or ellipse, itself
when straight), which the bounds use. A swarm without ellipses runs the same code
without those rows and fields.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ..ellipse import ORBIT_ROWS, orbit_point
from ..motion import Kinematics, displacement_velocity
from ..numerics import safe_div

__all__ = ["Uav", "Orbit", "UAV_ROWS", "uav_table", "uav_rows", "Pair", "pair_of",
           "pair_from_columns",
           "State", "state_at", "initial_state", "circle_anchor",
           "distance_rate"]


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


class Orbit(NamedTuple):
    """Per-UAV constants of the ellipse motion (rows of :func:`llt_jax.ellipse.orbit_rows`)."""

    on: jnp.ndarray       # 1 on an ellipse, 0 on an arc or straight
    ox: jnp.ndarray       # c - p at t = 0, m
    oy: jnp.ndarray
    ux: jnp.ndarray       # unit major axis
    uy: jnp.ndarray
    a: jnp.ndarray        # m
    b: jnp.ndarray
    sigma0: jnp.ndarray   # arc angle at t = 0, rad
    rate: jnp.ndarray     # d sigma / dt, rad/s (its sign is the direction)
    coefficients: jnp.ndarray   # (K, ...) the series of E(sigma)


UAV_ROWS = len(Uav._fields)


def _split(columns):
    """(Uav, Orbit or None) from table columns (F, ...)."""
    uav = Uav(*columns[:UAV_ROWS])
    if columns.shape[0] == UAV_ROWS:
        return uav, None
    rest = columns[UAV_ROWS:]
    return uav, Orbit(*rest[:ORBIT_ROWS], rest[ORBIT_ROWS:])


def uav_rows(x, y, z, hx, hy, speed, turn, climb, rng) -> Uav:
    """:class:`Uav` with the derived quantities filled in (elementwise)."""
    inv = safe_div(1.0, turn, 0.0)
    v2 = speed * speed + climb * climb
    moving = v2 > 0    # double where: sqrt'(0) would turn zero cotangents into NaN
    return Uav(x, y, z, rng, hx, hy, speed, turn, climb, inv, 2.0 * speed * inv,
               speed * jnp.abs(inv), jnp.where(moving, jnp.sqrt(jnp.where(moving, v2, 1.0)), 0.0),
               speed * jnp.abs(turn))


def uav_table(kin: Kinematics, ranges, orbits=None):
    """(F, N) table of :class:`Uav` rows from the kinematics and the (N,) ranges, and the
    ellipse rows ``orbits`` ((9 + K, N), :func:`llt_jax.ellipse.orbit_rows`) below them
    when given: an ellipse UAV's radius row is then its semi-major axis (it never leaves
    the disc of radius a about its centre) and its acceleration bound V^2 a / b^2."""
    p, h = kin.position, kin.direction
    u = uav_rows(p[:, 0], p[:, 1], p[:, 2], h[:, 0], h[:, 1], kin.speed,
                 kin.curvature * kin.speed, kin.climb_rate, ranges)
    if orbits is None:
        return jnp.stack(u)
    o = Orbit(*orbits[:ORBIT_ROWS], orbits[ORBIT_ROWS:])
    on = o.on > 0
    u = u._replace(radius=jnp.where(on, o.a, u.radius),
                   accel=jnp.where(on, u.speed * u.speed * o.a / (o.b * o.b), u.accel))
    return jnp.concatenate([jnp.stack(u), orbits])


class Pair(NamedTuple):
    """Motion constants of pairs (i, j), each field one value per pair."""

    dx: jnp.ndarray       # p_i - p_j at t = 0, m
    dy: jnp.ndarray
    dz: jnp.ndarray
    i: Uav
    j: Uav
    r: jnp.ndarray        # range r_ij = min(r_i, r_j), m
    horizon: jnp.ndarray  # s
    oi: Orbit | None = None   # ellipse constants (swarms with ellipses only)
    oj: Orbit | None = None


def _pair(ui: Uav, uj: Uav, r, horizon, oi=None, oj=None) -> Pair:
    return Pair(ui.x - uj.x, ui.y - uj.y, ui.z - uj.z, ui, uj, r,
                jnp.broadcast_to(horizon, jnp.shape(ui.x)), oi, oj)


def pair_of(table, i, j, horizon) -> Pair:
    """The pairs (i, j) of a :func:`uav_table`, r_ij = min(r_i, r_j); ``horizon``
    broadcast to them. One gather of the table per side."""
    return pair_from_columns(jnp.take(table, i, axis=1), jnp.take(table, j, axis=1), horizon)


def pair_from_columns(ti, tj, horizon, orbits=(True, True)) -> Pair:
    """The pairs whose UAVs' table columns are ``ti``, ``tj`` (F, P) (gathered once; a
    solver loop builds the pair from them inside its step, where the row slices fuse).
    ``orbits``: static, per side, whether to keep the ellipse rows (False: that side's
    UAVs are known to fly arcs and straights, and its motion is the cheap one)."""
    (ui, oi), (uj, oj) = _split(ti), _split(tj)
    return _pair(ui, uj, jnp.minimum(ui.range, uj.range), horizon, oi if orbits[0] else None,
                 oj if orbits[1] else None)


class State(NamedTuple):
    """Relative position D = p_i - p_j and the horizontal velocities at one time; with
    ellipses also each UAV's offset to its anchor (None: the bounds derive it from the
    velocity, J v / omega)."""

    dx: jnp.ndarray
    dy: jnp.ndarray
    dz: jnp.ndarray
    vix: jnp.ndarray
    viy: jnp.ndarray
    vjx: jnp.ndarray
    vjy: jnp.ndarray
    oix: jnp.ndarray | None = None
    oiy: jnp.ndarray | None = None
    ojx: jnp.ndarray | None = None
    ojy: jnp.ndarray | None = None


def circle_anchor(u: Uav, vx, vy):
    """Offset from a UAV to the centre of its circle, J v / omega (0 when straight)."""
    return -vy * u.inv_turn, vx * u.inv_turn


def _move(u: Uav, o: Orbit | None, t):
    """Displacement since t = 0, velocity and (with an orbit) the anchor offset at t.

    With an orbit the lanes evaluate both motions and keep the one each UAV flies (a
    branch on the lanes as a whole costs more than the select inside XLA's CPU
    conditionals); the queue runs a side without orbit when none of its lanes needs one
    (:func:`~llt_jax.engine.queue.solve_queue`).
    """
    dx, dy, vx, vy = displacement_velocity(u.hx, u.hy, u.speed, u.turn, t, u.diameter)
    if o is None:
        return dx, dy, vx, vy, None, None
    rx, ry, tx, ty, w = orbit_point(o.sigma0 + o.rate * t, o.coefficients, o.a, o.b, o.ux,
                                    o.uy, axis=0, unrolled=True)
    gain = jnp.where(o.rate < 0, -u.speed, u.speed) / w
    on = o.on > 0
    ellipse = o.ox + rx, o.oy + ry, gain * tx, gain * ty, -rx, -ry
    return tuple(jnp.where(on, e, c)
                 for e, c in zip(ellipse, (dx, dy, vx, vy, *circle_anchor(u, vx, vy))))


def state_at(c: Pair, t) -> State:
    """The pair's state at t (two motion evaluations, one sincos each; two more each with
    ellipses)."""
    ix, iy, vix, viy, oix, oiy = _move(c.i, c.oi, t)
    jx, jy, vjx, vjy, ojx, ojy = _move(c.j, c.oj, t)
    return State(c.dx + (ix - jx), c.dy + (iy - jy), c.dz + t * (c.i.climb - c.j.climb),
                 vix, viy, vjx, vjy, oix, oiy, ojx, ojy)


def initial_state(c: Pair) -> State:
    """The state at t = 0, read off the constants (no evaluation); with orbits it carries
    both UAVs' anchor offsets."""
    vix, viy = c.i.speed * c.i.hx, c.i.speed * c.i.hy
    vjx, vjy = c.j.speed * c.j.hx, c.j.speed * c.j.hy
    s = State(c.dx, c.dy, c.dz, vix, viy, vjx, vjy)
    if c.oi is None and c.oj is None:
        return s

    def anchor(u, o, vx, vy):
        cx, cy = circle_anchor(u, vx, vy)
        if o is None:
            return cx, cy
        on = o.on > 0
        return jnp.where(on, o.ox, cx), jnp.where(on, o.oy, cy)

    return s._replace(**dict(zip(("oix", "oiy", "ojx", "ojy"),
                                 (*anchor(c.i, c.oi, vix, viy), *anchor(c.j, c.oj, vjx, vjy)))))


def distance_rate(s: State, c: Pair):
    """|D| and d'(t) = D.W / |D| (0 at D = 0)."""
    d = jnp.sqrt(s.dx * s.dx + s.dy * s.dy + s.dz * s.dz)
    dw = s.dx * (s.vix - s.vjx) + s.dy * (s.viy - s.vjy) + s.dz * (c.i.climb - c.j.climb)
    return d, safe_div(dw, d, 0.0)
