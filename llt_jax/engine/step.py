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
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ..motion import Kinematics, mean_velocity_and_velocity
from ..numerics import safe_div
from .bounds import certified_step

__all__ = ["Lane", "relative_state", "initial_lane", "advance", "NEWTON_RTOL"]

#: Relative time step below which Newton has converged.
NEWTON_RTOL = 1e-10


class Lane(NamedTuple):
    """Per-pair solver state. D, vi, vj are the relative position and the two velocities
    at t_last, the latest evaluated time."""

    t_lo: jnp.ndarray     # d < r here, and d < r + tol/2 on [0, t_lo]
    t_hi: jnp.ndarray     # d >= r here (inf until bracketed)
    t_last: jnp.ndarray
    D: jnp.ndarray
    vi: jnp.ndarray
    vj: jnp.ndarray
    width: jnp.ndarray    # bracket width before the latest refine step (inf before)
    bracketed: jnp.ndarray
    steps: jnp.ndarray


def relative_state(ki: Kinematics, kj: Kinematics, t):
    """Relative position D = p_i - p_j at t and both velocities (one sincos per UAV)."""
    mi, vi = mean_velocity_and_velocity(ki, t)
    mj, vj = mean_velocity_and_velocity(kj, t)
    return (ki.position - kj.position) + t * (mi - mj), vi, vj


def initial_lane(ki: Kinematics, kj: Kinematics, dtype) -> Lane:
    """The lane of a pair at t = 0 (no evaluation needed: the state is the input)."""
    zero = jnp.zeros((), dtype)
    inf = jnp.full((), jnp.inf, dtype)
    vi = jnp.concatenate([ki.speed * ki.direction, ki.climb_rate[None]])
    vj = jnp.concatenate([kj.speed * kj.direction, kj.climb_rate[None]])
    return Lane(zero, inf, zero, ki.position - kj.position, vi, vj, inf,
                jnp.zeros((), bool), jnp.zeros((), jnp.int32))


def advance(lane: Lane, ki: Kinematics, kj: Kinematics, r, horizon, tol, arcs=False):
    """One distance evaluation: a certified step, or a Newton/bisection step once bracketed.

    Returns (new lane, finished, value): value is the lifetime when finished (+inf when
    no crossing within the horizon), meaningless otherwise.
    """
    dtype = lane.D.dtype
    eps = jnp.finfo(dtype).eps
    d_last = jnp.linalg.norm(lane.D)
    t_cert = lane.t_lo + certified_step(lane.D, lane.vi, lane.vj, ki, kj, r + 0.5 * tol, arcs)
    rate = safe_div(lane.D @ (lane.vi - lane.vj), d_last, 0.0)   # d'(t_last)
    t_newton = lane.t_last + safe_div(r - d_last, rate, jnp.inf)
    width = lane.t_hi - lane.t_lo
    use_newton = (t_newton > lane.t_lo) & (t_newton < lane.t_hi) & (width <= 0.5 * lane.width)
    t_refine = jnp.where(use_newton, t_newton, 0.5 * (lane.t_lo + lane.t_hi))
    t_new = jnp.where(lane.bracketed, t_refine, jnp.minimum(t_cert, horizon))

    D, vi, vj = relative_state(ki, kj, t_new)
    d = jnp.linalg.norm(D)
    crossed = d >= r
    past_horizon = ~lane.bracketed & (t_cert >= horizon) & ~crossed
    t_lo = jnp.where(crossed, lane.t_lo, t_new)
    t_hi = jnp.where(crossed, t_new, lane.t_hi)
    bracketed = lane.bracketed | crossed
    new = Lane(t_lo, t_hi, t_new, D, vi, vj, jnp.where(lane.bracketed, width, jnp.inf),
               bracketed, lane.steps + 1)

    # converged when the next Newton correction is below the time tolerance: taking it
    # (inside the bracket) leaves an error of order its square
    scale = jnp.maximum(t_new, 1.0)
    correction = safe_div(r - d, safe_div(D @ (vi - vj), d, 0.0), jnp.inf)
    on_root = (jnp.abs(d - r) <= 4 * eps * r) | (
        jnp.abs(correction) <= jnp.maximum(NEWTON_RTOL, 4 * eps) * scale)
    narrow = t_hi - t_lo <= 4 * eps * jnp.maximum(t_hi, 1.0)
    polish = jnp.clip(t_new + jnp.where(jnp.isfinite(correction), correction, 0.0), t_lo, t_hi)
    root = jnp.where(on_root, polish, 0.5 * (t_lo + t_hi))
    finished = past_horizon | (bracketed & (on_root | narrow))
    value = jnp.where(past_horizon, jnp.inf, root)
    return new, finished, value
