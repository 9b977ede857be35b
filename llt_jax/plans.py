"""Plans: piecewise constant-curvature trajectories of N UAVs, and their evaluation.

A :class:`Plan` holds S padded segments per UAV; segment k of UAV i is the engine's
constant-curvature motion (:mod:`llt_jax.motion`) from its start time until the next
segment's. The smooth-turn model (:mod:`llt_jax.mobility`), ground truth
(:mod:`llt_jax.ground_truth`), recomputation and traces all share this one form.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .motion import advance_swarm, kinematics, mean_velocity_and_velocity
from .swarm import Swarm

__all__ = ["Plan", "plan_positions", "plan_state", "segment_counts", "segment_index",
           "take_segments", "positions_at", "states_at"]


class Plan(NamedTuple):
    """Piecewise constant-curvature trajectories of N UAVs, S segments each (a pytree).

    Attributes:
      start: (N, S) segment start times, s, ascending per row; ``start[:, 0]``
        is the plan's first time; unused (padding) entries are +inf.
      segments: a :class:`Swarm` whose leaves have shape (N, S) (position
        (N, S, 3)): each segment's state at its start time. Padding repeats the
        last segment.
      end: () s; the plan was generated up to this time. Positions later are
        the last segment extrapolated.

    Segment k of UAV i holds on [start[i, k], start[i, k+1]).
    """

    start: jnp.ndarray
    segments: Swarm
    end: jnp.ndarray



def take_segments(plan: Plan, uav, seg) -> Swarm:
    return jax.tree_util.tree_map(lambda a: a[uav, seg], plan.segments)


@jax.jit
def segment_index(start, t):
    """Index of the segment holding at t, per UAV row of ``start`` (0 before the plan)."""
    idx = jax.vmap(lambda row, tt: jnp.searchsorted(row, tt, side="right"))(start, t)
    return jnp.maximum(idx - 1, 0)


@jax.jit
def positions_at(plan: Plan, t):
    n = plan.start.shape[0]
    tt = jnp.broadcast_to(t[:, None], (t.shape[0], n)).T            # (N, T)
    k = segment_index(plan.start, tt)                               # (N, T)
    uav = jnp.arange(n)[:, None]
    seg = take_segments(plan, uav, k)
    dt = tt - plan.start[uav, k]
    mean, _ = mean_velocity_and_velocity(kinematics(seg), dt)
    return jnp.swapaxes(seg.position + dt[..., None] * mean, 0, 1)   # (T, N, 3)


def plan_positions(plan: Plan, t) -> jnp.ndarray:
    """Positions of every UAV of a plan at time(s) t.

    Args:
      plan: the plan.
      t: s, a scalar or a 1-D array of times.

    Returns:
      (N, 3) for a scalar t, else (T, N, 3) positions, m: in the segment k with
      start[k] <= t < start[k+1], p_k + (t - start[k]) * (mean velocity), the
      chord formula of :mod:`llt_jax.motion`.
    """
    dtype = plan.start.dtype
    t = jnp.asarray(t, dtype)
    if t.ndim > 1:
        raise ValueError(f"t: expected a scalar or a 1-D array of times, got shape {t.shape}")
    out = positions_at(plan, jnp.atleast_1d(t))
    return out[0] if t.ndim == 0 else out


@jax.jit
def states_at(plan: Plan, uav, t):
    k = segment_index(plan.start[uav], t[:, None])[:, 0]
    seg = take_segments(plan, uav, k)
    return advance_swarm(seg, t - plan.start[uav, k])


def plan_state(plan: Plan, t, uavs=None) -> Swarm:
    """The swarm state a plan gives at time t: what each UAV would broadcast then.

    Args:
      plan: the plan.
      t: s, a scalar, or one time per row of ``uavs``.
      uavs: optional (M,) integer UAV indices (default: all N UAVs, in order).

    Returns:
      A :class:`Swarm` with one row per requested UAV: position and heading at
      t along the active segment (a change at exactly t counts as made), and
      that segment's speed, curvature and climb rate.
    """
    n = plan.start.shape[0]
    uav = jnp.arange(n) if uavs is None else jnp.asarray(uavs)
    if uav.ndim != 1 or not jnp.issubdtype(uav.dtype, jnp.integer):
        raise ValueError(f"uavs: expected a 1-D integer array, got shape {uav.shape} "
                         f"dtype {uav.dtype}")
    if uav.size and (int(uav.min()) < 0 or int(uav.max()) >= n):
        raise ValueError(f"uavs: indices must lie in [0, {n}), got [{int(uav.min())}, "
                         f"{int(uav.max())}]")
    t = jnp.asarray(t, plan.start.dtype)
    if t.ndim > 1 or (t.ndim == 1 and t.shape[0] != uav.shape[0]):
        raise ValueError(f"t: expected a scalar or one time per UAV ({uav.shape[0]},), "
                         f"got shape {t.shape}")
    return states_at(plan, uav, jnp.broadcast_to(t, uav.shape))


def segment_counts(plan: Plan) -> np.ndarray:
    """(N,) number of real (unpadded) segments of every UAV."""
    return np.sum(np.isfinite(np.asarray(plan.start)), axis=1)

