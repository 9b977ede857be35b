"""Many max-min routes on one forest at once (the route study's per-tick batch).

:func:`forest_routes` is :func:`llt_jax.routing.forest.forest_route` for Q (source,
destination) pairs on the same :class:`~llt_jax.routing.forest.RouteForest`: the
optimum B from the forest's range minimum, then one breadth-first search per pair over
the links with lifetime >= B, all Q searches advancing level by level together (each
frontier entry is a (query, node) pair), so a tick's decisions cost a few NumPy calls
per level instead of a few per level and query. Same routes as ``forest_route``: fewest
hops among the routes of value B, each node's predecessor its lowest-id neighbour one
hop closer to the source.
"""

from __future__ import annotations

import numpy as np

from .forest import RouteForest, route_lifetime_between

__all__ = ["forest_routes"]


def forest_routes(forest: RouteForest, src, dst, *,
                  fewest_hops: bool = False) -> tuple[list, np.ndarray]:
    """Max-min routes (fewest hops among those) for Q pairs on one forest.

    Args:
      forest: from :func:`llt_jax.routing.forest.route_forest` (lifetimes > 0).
      src, dst: (Q,) integer node ids in [0, N), src != dst.
      fewest_hops: ignore the lifetimes: the fewest-hop route over every link (the
        routes of the same links weighed 1, from a forest built for other weights).

    Returns:
      ``(routes, values)``: a list of Q int64 arrays of node ids from source to
      destination (empty where no route) and (Q,) route values B, s (0 where none; 1
      where connected with ``fewest_hops``).
    """
    src = np.asarray(src, np.int64)
    dst = np.asarray(dst, np.int64)
    links = forest.links
    n = links.indptr.shape[0] - 1
    q = src.shape[0]
    b = np.asarray(route_lifetime_between(forest, src, dst)).reshape(q)
    if fewest_hops:             # every link's lifetime is >= the least positive float
        b = np.where(b > 0, np.nextafter(0.0, 1.0), 0.0)
    pred = np.full(q * n, n, np.int64)                 # (query, node) flat; n: not reached
    pred[np.arange(q) * n + src] = src
    fq = np.flatnonzero(b > 0)
    fv = src[fq]
    while fq.size:
        start = links.indptr[fv]
        count = links.indptr[fv + 1] - start
        owner_q, owner_v = np.repeat(fq, count), np.repeat(fv, count)
        entry = np.repeat(start - (np.cumsum(count) - count), count) + np.arange(owner_q.size)
        flat = owner_q * n + links.neighbour[entry]
        ok = (links.lifetime[entry] >= b[owner_q]) & (pred[flat] == n)
        flat, owner_q, owner_v = flat[ok], owner_q[ok], owner_v[ok]
        np.minimum.at(pred, flat, owner_v)   # links are distinct: one entry per (owner, nb)
        new = pred[flat] == owner_v
        fq, fv = owner_q[new], flat[new] - owner_q[new] * n
        keep = pred[fq * n + dst[fq]] == n               # stop a search at its destination
        fq, fv = fq[keep], fv[keep]
    routes = []
    for k in range(q):
        if not b[k] > 0:
            routes.append(np.zeros(0, np.int64))
            continue
        r = [int(dst[k])]
        while r[-1] != src[k]:
            r.append(int(pred[k * n + r[-1]]))
        routes.append(np.array(r[::-1], np.int64))
    return routes, (np.where(b > 0, 1.0, 0.0) if fewest_hops else b)
