"""Link lifetimes over several processes (hosts): the swarm split in space.

Every process holds the whole swarm (N rows are small) and solves the links of its own
slab of it: UAVs are cut into ``P`` slabs of equal count along x (the same cut in every
process, from the same data), and process k takes its slab plus a halo one range wide
beyond the slab's upper edge. A linked pair is solved by the process owning the UAV
with the lower slab: its partner is within one range in x, so inside that slab or its
halo. Pairs of two halo UAVs are never listed there, so every linked pair is solved
exactly once. Each pair's solve depends on that pair alone (:mod:`llt_jax.engine.queue`),
so the result equals the single-process one (with ellipses, to about an ulp; see there).
Results are exchanged with
``jax.experimental.multihost_utils.process_allgather`` over the ``jax.distributed``
runtime (on CPU: gloo); no other transport.

Start every process with :func:`jax.distributed.initialize` (same coordinator address,
``num_processes``, its own ``process_id``) before any other JAX call; on CPU set
``jax.config.update("jax_cpu_collectives_implementation", "gloo")`` first.
``examples/multi_process.py`` is a complete command line.
"""

from __future__ import annotations

import numpy as np

from .batching import padded
from .engine.options import (DEFAULT_HORIZON, DEFAULT_LANES, DEFAULT_MAX_STEPS, DEFAULT_TOL,
                             uav_ranges)
from .engine.solve import owned_links
from .engine.table import ellipse_terms_of
from .limits import require_concrete
from .swarm import Swarm, check_swarm

__all__ = ["spatial_split", "lifetime_links_distributed"]


def spatial_split(position, ranges, processes: int, index: int):
    """The UAVs process ``index`` of ``processes`` solves: its slab and its halo.

    Args:
      position: (N, 3) m (NumPy). ranges: (N,) m.
      processes: P >= 1. index: k in [0, P).

    Returns:
      (local (M,) int64 UAV indices, slab then halo, in increasing order; own (M,) bool,
      True for the slab's UAVs). Slab k holds the UAVs whose rank in x (ties by index) is
      in [k N / P, (k + 1) N / P); the halo, the later UAVs with x below the slab's
      largest x plus the largest range.
    """
    x = np.asarray(position, float)[:, 0]
    n = x.shape[0]
    order = np.lexsort((np.arange(n), x))           # by x, ties by index: the same everywhere
    lo, hi = n * index // processes, n * (index + 1) // processes
    slab = order[lo:hi]
    if slab.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    reach = x[order[hi - 1]] + float(np.max(ranges)) * (1.0 + 1e-4)
    end = hi + int(np.searchsorted(x[order[hi:]], reach, side="left"))
    local = np.sort(order[lo:end])
    own = np.isin(local, slab)
    return local.astype(np.int64), own


def lifetime_links_distributed(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *,
                               tol=DEFAULT_TOL, lanes: int = DEFAULT_LANES,
                               max_steps: int = DEFAULT_MAX_STEPS, on_failure: str = "raise",
                               return_status: bool = False, gather: bool = True):
    """:func:`~llt_jax.lifetime_links` with the swarm split over the processes of a
    ``jax.distributed`` run (module docstring); also works in a single process.

    Args:
      swarm, comm_range, horizon, tol, lanes, max_steps, on_failure: as in
        :func:`~llt_jax.lifetime_links` (the same swarm in every process).
      return_status: also return the status of each pair.
      gather: True: every process gets all links (``process_allgather``); False: each
        keeps the links it solved.

    Returns:
      (pairs (K, 2) int64 NumPy, i < j, rows sorted; lifetimes (K,) s), then status.

    Raises:
      TypeError: under ``jit`` (a host function; there use :func:`~llt_jax.lifetime_pairs`).
    """
    import jax

    require_concrete("lifetime_links_distributed", "it splits the swarm over the processes "
                     "on the host and its output size depends on the data", "lifetime_pairs "
                     "with a static pair list", swarm, comm_range, horizon, tol)
    swarm = check_swarm(swarm)
    terms = ellipse_terms_of(swarm, None, tol)[0]   # one K for every process's part
    n = swarm.position.shape[0]
    ranges = np.asarray(uav_ranges(comm_range, n, swarm.position.dtype))
    procs, me = jax.process_count(), jax.process_index()
    local, own = spatial_split(np.asarray(swarm.position), ranges, procs, me)
    part = jax.tree_util.tree_map(lambda f: np.asarray(f)[local], swarm)
    if local.size:
        pairs, llt, status = owned_links(part, ranges[local], horizon, own, tol=tol,
                                         lanes=lanes, max_steps=max_steps,
                                         on_failure=on_failure, return_status=True,
                                         what="lifetime_links_distributed",
                                         ellipse_terms=terms)
        pairs = local[np.asarray(pairs)]
        llt, status = np.asarray(llt), np.asarray(status)
    else:
        pairs = np.zeros((0, 2), np.int64)
        llt, status = np.zeros(0, np.asarray(swarm.position).dtype), np.zeros(0, np.int8)
    if gather and procs > 1:
        pairs, llt, status = _allgather(pairs, llt, status)
    key = np.lexsort((pairs[:, 1], pairs[:, 0]))
    out = (pairs[key], llt[key])
    return out + ((status[key],) if return_status else ())


def _allgather(pairs, llt, status):
    """Concatenate every process's rows (padded to the longest, then trimmed)."""
    from jax.experimental import multihost_utils

    counts = np.asarray(multihost_utils.process_allgather(np.array([pairs.shape[0]]),
                                                         tiled=True))
    top = max(1, int(counts.max()))
    got = [np.asarray(multihost_utils.process_allgather(padded(a, top, 0), tiled=False))
           for a in (pairs, llt, status)]
    return tuple(np.concatenate([g[k, :c] for k, c in enumerate(counts)]) for g in got)
