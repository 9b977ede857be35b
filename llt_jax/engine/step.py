"""The one pair step: a certified advance toward the first crossing, then a safeguarded
Newton/bisection refine inside the bracket. One distance evaluation per call.

A lane holds one pair's solve. Before the bracket closes, the lane jumps from t_lo by a
certified step (:mod:`llt_jax.engine.bounds`) toward L = r + tol/2, capped at the
horizon H; the first evaluation with d >= r closes the bracket [t_lo, t_hi], on which
d < r + tol/2. A step that reaches H with d(H) < r ends the solve at +inf; with
d(H) >= r it brackets like any other (a crossing inside the last step is a crossing).
Inside the bracket, Newton on g(t) = d(t) - r (exact derivative g' = D.W/|D|) is taken
when it lands strictly inside and the previous refine step at least halved the
bracket; otherwise bisection, so an oscillating g (a fast-circling pair) still
converges in at most twice the bisection count.

Lanes are structs of scalar arrays (:mod:`llt_jax.engine.pair`), so a whole step fuses
into one elementwise loop over the lanes.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ..motion import Kinematics
from ..numerics import safe_div
from .bounds import step_bound
from .pair import Pair, State, initial_state, pair_from_kinematics, state_at

__all__ = ["Lane", "relative_state", "initial_lane", "advance", "NEWTON_RTOL"]

#: Relative time step below which Newton has converged.
NEWTON_RTOL = 1e-10


class Lane(NamedTuple):
    """Per-pair solver state; ``state`` is the pair's state at t_last, the latest
    evaluated time. The bracket is closed once t_hi is finite."""

    t_lo: jnp.ndarray     # d < r here, and d < r + tol/2 on [0, t_lo]
    t_hi: jnp.ndarray     # d >= r here (inf until bracketed)
    t_last: jnp.ndarray
    state: State
    width: jnp.ndarray    # bracket width before the latest refine step (inf before)
    newton: jnp.ndarray   # the Newton step (r - d) / d' from t_last (inf at t = 0)
    steps: jnp.ndarray


def relative_state(ki: Kinematics, kj: Kinematics, t):
    """Relative position D = p_i - p_j at t and both velocities, each (..., 3) (one
    sincos per UAV)."""
    c = pair_from_kinematics(ki, kj)
    s = state_at(c, jnp.asarray(t))
    vz_i = jnp.broadcast_to(c.i.climb, s.vix.shape)
    vz_j = jnp.broadcast_to(c.j.climb, s.vjx.shape)
    return (jnp.stack([s.dx, s.dy, s.dz], -1), jnp.stack([s.vix, s.viy, vz_i], -1),
            jnp.stack([s.vjx, s.vjy, vz_j], -1))


def initial_lane(c: Pair) -> Lane:
    """The lanes of pairs at t = 0 (no evaluation needed: the state is the input)."""
    zero = jnp.zeros_like(c.dx)
    inf = jnp.full_like(c.dx, jnp.inf)
    return Lane(zero, inf, zero, initial_state(c), inf, inf, jnp.zeros(c.dx.shape, jnp.int32))


def _distance_dot(s: State, c: Pair):
    """|D| and D.W (W = v_i - v_j)."""
    d = jnp.sqrt(s.dx * s.dx + s.dy * s.dy + s.dz * s.dz)
    return d, s.dx * (s.vix - s.vjx) + s.dy * (s.viy - s.vjy) + s.dz * (c.i.climb - c.j.climb)


def advance(lane: Lane, c: Pair, tol, arcs: bool = False):
    """One distance evaluation: a certified step, or a Newton/bisection step once bracketed.

    Elementwise over lanes. Returns (new lane, finished, value): value is the lifetime
    when finished (+inf when no crossing within the horizon), meaningless otherwise.
    """
    eps = jnp.finfo(lane.t_lo.dtype).eps
    r = c.r
    bracketed = lane.t_hi < jnp.inf
    t_cert = lane.t_lo + step_bound(lane.state, c, r + 0.5 * tol, arcs)
    t_newton = lane.t_last + lane.newton
    width = lane.t_hi - lane.t_lo
    use_newton = (t_newton > lane.t_lo) & (t_newton < lane.t_hi) & (width <= 0.5 * lane.width)
    t_refine = jnp.where(use_newton, t_newton, 0.5 * (lane.t_lo + lane.t_hi))
    t_new = jnp.where(bracketed, t_refine, jnp.minimum(t_cert, c.horizon))

    s = state_at(c, t_new)
    d, dw = _distance_dot(s, c)
    crossed = d >= r
    past_horizon = ~bracketed & (t_cert >= c.horizon) & ~crossed
    t_lo = jnp.where(crossed, lane.t_lo, t_new)
    t_hi = jnp.where(crossed, t_new, lane.t_hi)
    # Newton on g = d - r: g' = D.W / d, so the step (r - d) / g' = (r - d) d / D.W;
    # converged when it is below the time tolerance: taking it (inside the bracket)
    # leaves an error of order its square
    correction = safe_div((r - d) * d, dw, jnp.inf)
    new = Lane(t_lo, t_hi, t_new, s, jnp.where(bracketed, width, jnp.inf), correction,
               lane.steps + 1)
    scale = jnp.maximum(t_new, 1.0)
    on_root = (jnp.abs(d - r) <= 4 * eps * r) | (
        jnp.abs(correction) <= jnp.maximum(NEWTON_RTOL, 4 * eps) * scale)
    narrow = t_hi - t_lo <= 4 * eps * jnp.maximum(t_hi, 1.0)
    polish = jnp.clip(t_new + jnp.where(jnp.isfinite(correction), correction, 0.0), t_lo, t_hi)
    root = jnp.where(on_root, polish, 0.5 * (t_lo + t_hi))
    finished = past_horizon | ((bracketed | crossed) & (on_root | narrow))
    value = jnp.where(past_horizon, jnp.inf, root)
    return new, finished, value
