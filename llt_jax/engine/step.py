"""The one certified advance: a bounded step toward the other side of the range, then a
safeguarded Newton/bisection refine inside the bracket. One distance evaluation per call.

A lane holds one pair's solve on [0, H] (H the pair's ``horizon``: the lifetime horizon,
or an epoch's length). Before the bracket closes the lane jumps from t_lo by a
certified step: inside the range (d < r) toward L = r + tol/2
(:func:`~llt_jax.engine.bounds.step_bound`), outside it toward L = r - tol/2
(:func:`~llt_jax.engine.bounds.lower_bound`), capped at H; so no excursion across the
range deeper than tol/2 is skipped. The first evaluation on the other side of r closes
the bracket [t_lo, t_hi]. Inside it, Newton on g(t) = d(t) - r (exact derivative
g' = D.W/|D|) is taken when it lands strictly inside and is at most half the latest
refine step (rtsafe's rule); otherwise bisection. So the refine steps at least halve
every two evaluations: an oscillating g (a fast-circling pair) still converges in at
most twice the bisection count, and Newton closing in on the root from one side (the
bracket then does not shrink) is not interrupted by bisections.

Two modes share this step:

* **first crossing** (:func:`advance`; lifetimes): the lane starts in range and
  finishes at the first crossing (the bracket narrow, or Newton's correction below
  :data:`NEWTON_RTOL` relative, then polished by that correction) or at H (+inf);
* **every crossing** (:func:`advance_every`; link intervals, ground truth along
  plans): the lane starts on either side; a crossing is reported once its bracket is a
  few 1e-10 s wide (a converged Newton step is pushed across the root so that the
  bracket closes from both sides), and the march resumes at the bracket's far end, on
  the other side: what is skipped is the refined bracket itself.

Lanes are structs of scalar arrays (:mod:`llt_jax.engine.pair`), so a whole step fuses
into one elementwise loop over the lanes.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ..numerics import in_range, safe_div, tree_select
from .bounds import lower_bound, step_bound
from .pair import Pair, State, initial_state, state_at

__all__ = ["Lane", "initial_lane", "advance", "advance_every", "NEWTON_RTOL"]

#: Relative time step below which Newton has converged.
NEWTON_RTOL = 1e-10


class Lane(NamedTuple):
    """Per-pair solver state; ``state`` is the pair's state at t_last, the latest
    evaluated time. The bracket is closed once t_hi is finite. ``inside`` and ``hi`` (the
    state at t_hi) are carried in every-crossing mode only (None in first-crossing mode,
    where the lane is always inside)."""

    t_lo: jnp.ndarray     # on the lane's side here; certified up to here
    t_hi: jnp.ndarray     # on the other side (inf until bracketed)
    t_last: jnp.ndarray
    state: State
    last_step: jnp.ndarray   # size of the latest refine step, s (inf before the bracket)
    newton: jnp.ndarray   # the Newton step (r - d) / d' from t_last (inf at t = 0)
    steps: jnp.ndarray
    inside: jnp.ndarray | None = None
    hi: State | None = None


def initial_lane(c: Pair, every: bool = False) -> Lane:
    """The lanes of pairs at t = 0 (no evaluation needed: the state is the input).
    ``every``: every-crossing mode (the side at t = 0 from the link test)."""
    zero = jnp.zeros_like(c.dx)
    inf = jnp.full_like(c.dx, jnp.inf)
    s = initial_state(c)
    lane = Lane(zero, inf, zero, s, inf, inf, jnp.zeros(c.dx.shape, jnp.int32))
    if not every:
        return lane
    return lane._replace(inside=in_range(s.dx * s.dx + s.dy * s.dy + s.dz * s.dz, c.r), hi=s)


def _time_tol(t, dtype):
    return jnp.maximum(NEWTON_RTOL, 4 * jnp.finfo(dtype).eps) * jnp.maximum(jnp.abs(t), 1.0)


def _step(lane: Lane, c: Pair, tol, arcs, every: bool):
    """The shared part: choose t_new (certified step or refine), evaluate, update the
    bracket. Returns (lane with the new bracket and state, crossed, at_end, d, correction)."""
    dtype = lane.t_lo.dtype
    r = c.r
    inside = True if lane.inside is None else lane.inside
    bracketed = lane.t_hi < jnp.inf
    up = step_bound(lane.state, c, r + 0.5 * tol, arcs)
    h = up if not every else jnp.where(inside, up, lower_bound(lane.state, c, r - 0.5 * tol))
    t_cert = jnp.minimum(lane.t_lo + h, c.horizon)
    t_newton = lane.t_last + lane.newton
    if every:   # push a converged Newton step across the root: the bracket closes
        # within 2 eps_t of the root (d = r exactly included) the pushed step crosses it
        # and leaves a bracket of at most 3 eps_t, which is reported (advance_every)
        eps_t = _time_tol(t_newton, dtype)
        toward = jnp.where(lane.t_last == lane.t_lo, 1.0, -1.0)
        t_newton = jnp.where(jnp.abs(lane.newton) <= 2 * eps_t,
                             jnp.clip(t_newton + toward * eps_t, lane.t_lo, lane.t_hi), t_newton)
    # Newton when it lands inside the bracket and is at most half the latest refine step
    # (rtsafe's rule: a bracket that Newton shrinks from one side only still converges)
    newton = ((t_newton > lane.t_lo) & (t_newton < lane.t_hi)
              & (jnp.abs(lane.newton) <= 0.5 * lane.last_step))
    t_refine = jnp.where(newton, t_newton, 0.5 * (lane.t_lo + lane.t_hi))
    t_new = jnp.where(bracketed, t_refine, t_cert)

    s = state_at(c, t_new)
    d2 = s.dx * s.dx + s.dy * s.dy + s.dz * s.dz
    d = jnp.sqrt(d2)
    dw = s.dx * (s.vix - s.vjx) + s.dy * (s.viy - s.vjy) + s.dz * (c.i.climb - c.j.climb)
    crossed = in_range(d2, r) != inside
    at_end = ~bracketed & ~crossed & (t_new >= c.horizon)
    # Newton on g = d - r: g' = D.W / d, so the step (r - d) / g' = (r - d) d / D.W
    correction = safe_div((r - d) * d, dw, jnp.inf)
    new = lane._replace(t_lo=jnp.where(crossed, lane.t_lo, t_new),
                        t_hi=jnp.where(crossed, t_new, lane.t_hi), t_last=t_new, state=s,
                        last_step=jnp.where(bracketed, jnp.abs(t_new - lane.t_last), jnp.inf),
                        newton=correction,
                        steps=lane.steps + 1,
                        hi=None if lane.hi is None else tree_select(crossed, s, lane.hi))
    return new, crossed, at_end, d, correction


def _polished(lane: Lane, correction):
    """The root estimate: the last Newton correction from t_last, kept in the bracket."""
    return jnp.clip(lane.t_last + jnp.where(jnp.isfinite(correction), correction, 0.0),
                    lane.t_lo, lane.t_hi)


def advance(lane: Lane, c: Pair, tol, arcs: bool = False):
    """First-crossing mode: one distance evaluation.

    Elementwise over lanes. Returns (new lane, finished, value): value is the lifetime
    when finished (+inf when no crossing within the horizon), meaningless otherwise.
    """
    eps = jnp.finfo(lane.t_lo.dtype).eps
    bracketed = lane.t_hi < jnp.inf
    new, crossed, past_horizon, d, correction = _step(lane, c, tol, arcs, False)
    # converged when the Newton step is below the time tolerance: taking it (inside the
    # bracket) leaves an error of order its square
    scale = jnp.maximum(new.t_last, 1.0)
    on_root = (jnp.abs(d - c.r) <= 4 * eps * c.r) | (
        jnp.abs(correction) <= jnp.maximum(NEWTON_RTOL, 4 * eps) * scale)
    narrow = new.t_hi - new.t_lo <= 4 * eps * jnp.maximum(new.t_hi, 1.0)
    root = jnp.where(on_root, _polished(new, correction), 0.5 * (new.t_lo + new.t_hi))
    finished = past_horizon | ((bracketed | crossed) & (on_root | narrow))
    return new, finished, jnp.where(past_horizon, jnp.inf, root)


def advance_every(lane: Lane, c: Pair, tol, arcs: bool = False):
    """Every-crossing mode: one distance evaluation.

    Elementwise over lanes. Returns (new lane, found, at_end, root): ``found``: a
    crossing at ``root`` (the lane already stands past it, at t_hi on the other side);
    ``at_end``: the lane reached the horizon without crossing.
    """
    dtype = lane.t_lo.dtype
    new, _, at_end, _, correction = _step(lane, c, tol, arcs, True)
    bracketed = new.t_hi < jnp.inf
    found = bracketed & (new.t_hi - new.t_lo <= 4 * _time_tol(new.t_hi, dtype))
    root = _polished(new, jnp.where(jnp.isfinite(correction), correction, 0.0))
    inf = jnp.full_like(new.t_hi, jnp.inf)
    resumed = new._replace(t_lo=new.t_hi, t_hi=inf, t_last=new.t_hi, state=new.hi,
                           last_step=inf, inside=~new.inside)
    return tree_select(found, resumed, new), found, at_end, root
