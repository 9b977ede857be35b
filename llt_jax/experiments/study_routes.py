"""Many max-min routes at once (the route study's batches).

:func:`forest_routes` is :func:`llt_jax.routing.forest.forest_route` for Q (source,
destination) pairs on the same :class:`~llt_jax.routing.forest.RouteForest`: the
optimum B from the forest's range minimum, then :func:`block_routes`, one breadth-first
search per pair over the links with lifetime >= B, all Q searches advancing level by
level together (each frontier entry is a (query, node) pair), so a batch of decisions
costs a few NumPy calls per level instead of a few per level and query. Same routes as
``forest_route``: fewest hops among the routes of value B, each node's predecessor its
lowest-id neighbour one hop closer to the source.

:func:`block_routes` also serves graphs made of disjoint blocks of nodes (the study
lays the graphs of many Hello ticks side by side, one block of N nodes each): a query
only ever visits its own block, so its search state is one block wide.
"""

from __future__ import annotations

import numpy as np

from ..routing.forest import LinkAdjacency, RouteForest, route_lifetime_between

__all__ = ["forest_routes", "block_routes", "block_locals"]


def block_locals(links: LinkAdjacency, width: int):
    """Per adjacency entry, its row's node and its neighbour as ids within their block of
    ``width`` nodes (blocks start at multiples of ``width``): for :func:`block_routes`."""
    n = links.indptr.shape[0] - 1
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(links.indptr)) % width
    return rows, links.neighbour.astype(np.int64) % width


def block_routes(links: LinkAdjacency, src, dst, b, base, width: int, locals_=None) -> list:
    """Fewest-hop routes over the links with lifetime >= b, Q searches together.

    Args:
      links: CSR adjacency of the whole graph (node ids in [0, len(indptr) - 1)).
      src, dst: (Q,) int64 node ids (global), src != dst, in the block of the query.
      b: (Q,) thresholds, s; a query with b <= 0 (no route) gets an empty route.
      base: (Q,) int64 first node of each query's block, a multiple of ``width``, the
        nodes per block (every node a query can reach lies in [base, base + width)).
      locals_: :func:`block_locals` of ``links`` (computed when not given).

    Returns:
      Q int64 arrays of global node ids from source to destination (empty where
      ``b <= 0``); each node's predecessor its lowest-id neighbour one hop closer.
    """
    q = src.shape[0]
    pred = np.full(q * width, width, np.int64)       # (query, local node); width: not reached
    local_src, local_dst = src - base, dst - base
    pred[np.arange(q) * width + local_src] = local_src
    row_local, nb_local = block_locals(links, width) if locals_ is None else locals_
    fq = np.flatnonzero(b > 0)
    fv = src[fq]
    while fq.size:
        start = links.indptr[fv]
        count = links.indptr[fv + 1] - start
        owner_q = np.repeat(fq, count)
        entry = np.repeat(start - (np.cumsum(count) - count), count) + np.arange(owner_q.size)
        flat = owner_q * width + nb_local[entry]
        ok = (links.lifetime[entry] >= b[owner_q]) & (pred[flat] == width)
        flat, owner_q, owner_v = flat[ok], owner_q[ok], row_local[entry[ok]]
        np.minimum.at(pred, flat, owner_v)   # links are distinct: one entry per (owner, nb)
        new = pred[flat] == owner_v
        fq = owner_q[new]
        local = flat[new] - fq * width
        keep = pred[fq * width + local_dst[fq]] == width  # stop a search at its destination
        fq = fq[keep]
        fv = local[keep] + base[fq]
    # walk every route back from its destination together (pred: one hop closer)
    q_ids = np.arange(q) * width
    cur = local_dst.copy()
    steps = [cur]
    going = (b > 0) & (cur != local_src)
    while going.any():
        cur = np.where(going, pred[q_ids + cur], cur)
        steps.append(cur)
        going &= cur != local_src
    walk = np.stack(steps, 1) + base[:, None]          # (Q, longest + 1), src repeated
    length = np.argmax(walk == src[:, None], axis=1) + 1
    return [walk[k, length[k] - 1::-1].copy() if b[k] > 0 else np.zeros(0, np.int64)
            for k in range(q)]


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
    n = forest.links.indptr.shape[0] - 1
    q = src.shape[0]
    b = np.asarray(route_lifetime_between(forest, src, dst)).reshape(q)
    if fewest_hops:             # every link's lifetime is >= the least positive float
        b = np.where(b > 0, np.nextafter(0.0, 1.0), 0.0)
    routes = block_routes(forest.links, src, dst, b, np.zeros(q, np.int64), n)
    return routes, (np.where(b > 0, 1.0, 0.0) if fewest_hops else b)
