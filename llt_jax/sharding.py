"""Pair lifetimes across devices: the pair list split over a mesh axis with ``shard_map``.

Every device holds the whole swarm (N rows are small) and solves its own slice
of the pair list with the same certified kernel as :func:`lifetime_pairs`; no
communication is needed until the results are gathered. Pairs are dealt out
round-robin so that neighbouring (similar) pairs spread over devices. On CPU,
``XLA_FLAGS=--xla_force_host_platform_device_count=4`` gives four devices to
try it; several hosts work the same way once ``jax.distributed.initialize``
has made their devices one mesh.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from .lifetimes import (DEFAULT_HORIZON, DEFAULT_LANES, DEFAULT_MAX_STEPS, DEFAULT_TOL,
                        _check_args, check_pairs, pairs_solve, uav_ranges)
from .swarm import Swarm, float_dtype

__all__ = ["lifetime_pairs_sharded"]


def lifetime_pairs_sharded(swarm: Swarm, pairs, comm_range, horizon=DEFAULT_HORIZON, *,
                           tol=DEFAULT_TOL, mesh: Mesh | None = None,
                           lanes: int = DEFAULT_LANES, max_steps: int = DEFAULT_MAX_STEPS):
    """:func:`lifetime_pairs` with the pairs split over the devices of a 1-D mesh.

    Args:
      swarm, comm_range, horizon, tol, lanes, max_steps: as in :func:`lifetime_pairs`
        (``horizon`` a scalar here).
      pairs: (P, 2) integer UAV indices.
      mesh: a 1-D :class:`jax.sharding.Mesh`; default: every device of ``jax.devices()``.

    Returns:
      (P,) lifetimes, s, equal to :func:`lifetime_pairs` on one device.
    """
    _check_args(horizon, tol)
    n = swarm.position.shape[0]
    pairs = np.asarray(check_pairs(pairs, n))
    if mesh is None:
        mesh = Mesh(np.array(jax.devices()), ("pairs",))
    if len(mesh.axis_names) != 1:
        raise ValueError(f"mesh: expected a 1-D mesh, got axes {mesh.axis_names}")
    axis = mesh.axis_names[0]
    k = mesh.size
    p = pairs.shape[0]
    per = max(1, -(-p // k))
    # round-robin deal: slot s of device d holds pair d + k s; padding pairs (0, 0) give inf
    order = np.arange(per * k).reshape(per, k).T.reshape(-1)
    padded = np.zeros((per * k, 2), np.int64)
    padded[:p] = pairs
    dealt = padded[order]
    dtype = float_dtype(swarm)
    ranges = uav_ranges(comm_range, n, dtype)

    def local(pi, pj, swarm, ranges):
        return pairs_solve(swarm, ranges, pi, pj, horizon, tol, per, lanes, max_steps,
                           False)[0]

    solve = jax.jit(jax.shard_map(local, mesh=mesh, in_specs=(
        PartitionSpec(axis), PartitionSpec(axis), PartitionSpec(), PartitionSpec()),
        out_specs=PartitionSpec(axis), check_vma=False))
    out = solve(jnp.asarray(dealt[:, 0]), jnp.asarray(dealt[:, 1]), swarm, ranges)
    back = np.empty(per * k, np.int64)
    back[order] = np.arange(per * k)
    return jnp.asarray(out)[back[:p]]
