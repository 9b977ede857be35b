"""Pair lifetimes across devices: the pair list split over a mesh axis with ``shard_map``.

Every device holds the whole swarm (N rows are small) and solves its own slice of the
pair list with the same certified kernel as :func:`llt_jax.lifetime_pairs`; no
communication is needed until the results are gathered. Pairs are dealt out
round-robin so that neighbouring (similar) pairs spread over devices. Each pair's
solve depends on that pair alone (:mod:`llt_jax.engine.queue`), so the result is
bit-identical to the single-device call (with ellipses, to about an ulp). The compiled
program is cached per mesh and static shape, so repeated calls do not recompile. On CPU,
``XLA_FLAGS=--xla_force_host_platform_device_count=4`` gives four devices to try it;
several hosts work the same way once ``jax.distributed.initialize`` has made their
devices one mesh.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from .batching import padded
from .engine.options import (DEFAULT_HORIZON, DEFAULT_LANES, DEFAULT_MAX_STEPS, DEFAULT_TOL,
                             check_options, check_pairs, uav_ranges)
from .engine.solve import pairs_solve
from .engine.table import ellipse_terms_of
from .limits import require_concrete
from .status import check_status, status_counts
from .swarm import Swarm, check_swarm

__all__ = ["lifetime_pairs_sharded"]


@functools.lru_cache(maxsize=32)
def _sharded_solver(mesh: Mesh, per: int, lanes: int, max_steps: int, terms):
    """jit(shard_map(pairs_solve)) for one mesh and static sizes (``terms``: the ellipses'
    Fourier terms, None without), built once."""
    axis = mesh.axis_names[0]

    def local(pi, pj, swarm, ranges, horizon, tol, rows):
        return pairs_solve(swarm, ranges, pi, pj, horizon, tol, per, lanes, max_steps, terms,
                           rows)[:2]

    shard, whole = PartitionSpec(axis), PartitionSpec()
    return jax.jit(jax.shard_map(local, mesh=mesh, in_specs=(shard, shard, whole, whole,
                                                             whole, whole, whole),
                                 out_specs=(shard, shard), check_vma=False))


def lifetime_pairs_sharded(swarm: Swarm, pairs, comm_range, horizon=DEFAULT_HORIZON, *,
                           tol=DEFAULT_TOL, mesh: Mesh | None = None,
                           lanes: int = DEFAULT_LANES, max_steps: int = DEFAULT_MAX_STEPS,
                           on_failure: str = "raise", return_status: bool = False,
                           ellipse_terms: int | None = None):
    """:func:`~llt_jax.lifetime_pairs` with the pairs split over the devices of a 1-D mesh.

    Args:
      swarm, comm_range, horizon, tol, lanes, max_steps, on_failure, ellipse_terms: as in
        :func:`~llt_jax.lifetime_pairs` (``horizon`` a scalar here).
      pairs: (P, 2) integer UAV indices.
      mesh: a 1-D :class:`jax.sharding.Mesh`; default: every device of ``jax.devices()``.
      return_status: also return the (P,) int8 status.

    Returns:
      (P,) lifetimes, s, identical to :func:`~llt_jax.lifetime_pairs` on one device.

    Raises:
      TypeError: under ``jit`` (a host function; there use :func:`~llt_jax.lifetime_pairs`).
    """
    require_concrete("lifetime_pairs_sharded", "it deals the pairs to the devices on the "
                     "host and calls its own jitted solver", "lifetime_pairs (jit places it "
                     "on devices by the inputs' shardings)", swarm, pairs, comm_range,
                     horizon, tol)
    check_options(horizon, tol, lanes=lanes, max_steps=max_steps, on_failure=on_failure)
    swarm = check_swarm(swarm)
    terms, rows = ellipse_terms_of(swarm, ellipse_terms, tol)
    if swarm.ellipse is not None and rows is None:   # every row's series (a static shape)
        rows = np.arange(swarm.position.shape[0], dtype=np.int32)
    n = swarm.position.shape[0]
    pairs = np.asarray(check_pairs(pairs, n))
    if mesh is None:
        mesh = Mesh(np.array(jax.devices()), ("pairs",))
    if len(mesh.axis_names) != 1:
        raise ValueError(f"mesh: expected a 1-D mesh, got axes {mesh.axis_names}")
    k = mesh.size
    p = pairs.shape[0]
    per = max(1, -(-p // k))
    # round-robin deal: slot s of device d holds pair d + k s; padding pairs (0, 0) give inf
    order = np.arange(per * k).reshape(per, k).T.reshape(-1)
    dealt = padded(np.asarray(pairs, np.int64), per * k, 0)[order]
    dtype = swarm.position.dtype
    ranges = uav_ranges(comm_range, n, dtype)
    solve = _sharded_solver(mesh, per, lanes, max_steps, terms)
    llt, status = solve(jnp.asarray(dealt[:, 0]), jnp.asarray(dealt[:, 1]), swarm, ranges,
                        jnp.asarray(horizon, dtype), jnp.asarray(tol, dtype),
                        None if rows is None else jnp.asarray(rows))
    back = np.empty(per * k, np.int64)
    back[order] = np.arange(per * k)
    llt, status = jnp.asarray(llt)[back[:p]], jnp.asarray(status)[back[:p]]
    check_status(status_counts(status), on_failure, "lifetime_pairs_sharded",
                 max_steps=max_steps, capacity=per)
    return (llt, status) if return_status else llt
