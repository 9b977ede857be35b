"""Many max-min routes at once (the route study's batches).

:func:`forest_routes` is :func:`llt_jax.routing.forest.forest_route` for Q (source,
destination) pairs on the same :class:`~llt_jax.routing.forest.RouteForest`: the
optimum B from the forest's range minimum, then :func:`block_routes`, one breadth-first
search per pair over the links with lifetime >= B, all Q searches advancing level by
level together (each frontier entry is a (query, node) pair), so a batch of decisions
costs a few NumPy calls per level instead of a few per level and query. Same routes as
``forest_route``: fewest hops among the routes of value B, each node's predecessor its
lowest-id neighbour one hop closer to the source.

:func:`block_search` (and :func:`block_routes`, its routes as lists) also serves graphs
made of disjoint blocks of nodes (the study lays the graphs of many Hello ticks side by
side, one block of N nodes each): a query only ever visits its own block, so its search
state is one block wide. It also returns the adjacency entry of each route link (the
study reads the links' true interval ends from them). :func:`hop_search` is the same
search with every link allowed, on neighbour bit masks (:func:`adjacency_bits`): a
level costs a few words per frontier node instead of a few steps per adjacency entry.
"""

from __future__ import annotations

import numpy as np

from ..routing.forest import LinkAdjacency, RouteForest, route_lifetime_between

__all__ = ["forest_routes", "block_routes", "block_search", "block_locals", "hop_search",
           "adjacency_bits"]


#: Packed search state: a node's predecessor (local id) in the high bits, the adjacency
#: entry that reached it in the low ones, so one minimum picks both.
_ENTRY_BITS = 32


def block_locals(links: LinkAdjacency, width: int):
    """Per adjacency entry, its row's node (local id, within its block of ``width`` nodes;
    blocks start at multiples of ``width``) packed with the entry's own index, and its
    neighbour's local id: for :func:`block_search`."""
    n = links.indptr.shape[0] - 1
    size = links.neighbour.shape[0]
    if size >= 1 << _ENTRY_BITS or width >= 1 << (62 - _ENTRY_BITS):
        raise ValueError(f"links: {size} adjacency entries of blocks of {width} nodes are "
                         f"too many for the packed search state (< 2**{_ENTRY_BITS} entries)")
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(links.indptr)) % width
    return ((rows << _ENTRY_BITS) | np.arange(size, dtype=np.int64),
            links.neighbour.astype(np.int64) % width)


def block_search(links: LinkAdjacency, src, dst, b, base, width: int, locals_=None):
    """Fewest-hop routes over the links with lifetime >= b, Q searches together.

    Args:
      links: CSR adjacency of the whole graph (node ids in [0, len(indptr) - 1)).
      src, dst: (Q,) int64 node ids (global), src != dst, in the block of the query.
      b: (Q,) thresholds, s; a query with b <= 0 (no route) gets an empty route.
      base: (Q,) int64 first node of each query's block, a multiple of ``width``, the
        nodes per block (every node a query can reach lies in [base, base + width)).
      locals_: :func:`block_locals` of ``links`` (computed when not given).

    Returns:
      ``(hops, walk, entries)``: (Q,) int64 links on each route (0: none, where ``b <= 0``
      or the destination is out of reach); (Q, H + 1) int64 local node ids (global minus
      ``base``) from the destination back to the source, row q valid in columns
      0 .. hops[q]; (Q, max(H, 1)) int64 the adjacency entry of each of those links
      (column c: between walk[:, c] and walk[:, c + 1]; -1 past the route). Each node's
      predecessor is its lowest-id neighbour one hop closer to the source.
    """
    q = src.shape[0]
    none = np.int64(width) << _ENTRY_BITS           # not reached (above every packed state)
    pred = np.full(q * width, none, np.int64)       # (query, local node): packed state
    qoff = np.arange(q, dtype=np.int64) * width
    local_src, local_dst = src - base, dst - base
    pred[qoff + local_src] = local_src << _ENTRY_BITS
    row_key, nb_local = block_locals(links, width) if locals_ is None else locals_
    indptr, lifetime = links.indptr, links.lifetime
    # queries whose threshold every link passes (fewest hops) first: the frontier keeps
    # query order, so their entries lead each level and skip the lifetime test
    every = b <= lifetime.min(initial=np.inf)
    fq = np.r_[np.flatnonzero(every & (b > 0)), np.flatnonzero(~every & (b > 0))]
    fv = src[fq]
    while fq.size:
        start = indptr[fv]
        count = indptr[fv + 1] - start
        at = np.repeat(np.arange(fq.size), count)
        entry = (start - (np.cumsum(count) - count))[at]
        entry += np.arange(at.size)
        flat = qoff[fq][at] + nb_local[entry]
        ok = pred[flat] == none
        split = int(count[:np.count_nonzero(every[fq])].sum())
        ok[split:] &= lifetime[entry[split:]] >= b[fq][at[split:]]
        flat, owner, key = flat[ok], fq[at[ok]], row_key[entry[ok]]
        np.minimum.at(pred, flat, key)  # links are distinct: one entry per (owner, nb)
        new = pred[flat] == key
        fq, flat = owner[new], flat[new]
        keep = pred[qoff[fq] + local_dst[fq]] == none  # stop a search at its destination
        fq = fq[keep]
        fv = flat[keep] - qoff[fq] + base[fq]
    # walk every route back from its destination together
    hops = np.zeros(q, np.int64)
    cur = local_dst.copy()
    going = (b > 0) & (pred[qoff + cur] != none)
    steps, entries = [cur], []
    while going.any():
        state = pred[qoff + cur]
        cur = np.where(going, state >> _ENTRY_BITS, cur)
        entries.append(np.where(going, state & ((1 << _ENTRY_BITS) - 1), -1))
        steps.append(cur)
        hops += going
        going &= cur != local_src
    walk = np.stack(steps, 1)
    used = np.stack(entries, 1) if entries else np.full((q, 1), -1, np.int64)
    return hops, walk, used


def block_routes(links: LinkAdjacency, src, dst, b, base, width: int, locals_=None) -> list:
    """:func:`block_search` as Q int64 arrays of global node ids from source to
    destination (empty where no route)."""
    hops, walk, _ = block_search(links, src, dst, b, base, width, locals_)
    walk = walk + base[:, None]
    return [walk[k, hops[k]::-1].copy() if hops[k] else np.zeros(0, np.int64)
            for k in range(src.shape[0])]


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


def adjacency_bits(links: LinkAdjacency, width: int, rows: int) -> np.ndarray:
    """(rows, W) uint64 neighbour sets of the first ``rows`` nodes of ``links`` as bit
    masks of local ids (node ids within blocks of ``width`` nodes), W = ceil(width / 64):
    for :func:`hop_search`."""
    words = -(-width // 64)
    end = int(links.indptr[rows])
    node = np.repeat(np.arange(rows, dtype=np.int64), np.diff(links.indptr[:rows + 1]))
    nb = links.neighbour[:end].astype(np.int64) % width
    bits = np.zeros(rows * words, np.uint64)
    np.bitwise_or.at(bits, node * words + (nb >> 6), np.left_shift(np.uint64(1),
                                                                   (nb & 63).astype(np.uint64)))
    return bits.reshape(rows, words)


def _lowest_bit(masks: np.ndarray) -> np.ndarray:
    """Index of the lowest set bit of each row of (R, W) uint64 masks (each row nonzero)."""
    word = np.argmax(masks != 0, axis=1)
    w = masks[np.arange(masks.shape[0]), word]
    low = w & (~w + np.uint64(1))                   # the lowest set bit alone
    return word * 64 + np.frexp(low.astype(np.float64))[1] - 1


def hop_search(bits: np.ndarray, src, dst, base, width: int):
    """Fewest-hop routes over every link, Q breadth-first searches together on neighbour
    bit masks (:func:`adjacency_bits`): a level costs one mask per frontier node, not one
    step per adjacency entry. Same routes as :func:`block_search` with every link
    allowed (each node's predecessor its lowest-id neighbour one hop closer).

    Args:
      bits: (B, W) uint64 from :func:`adjacency_bits` (global node ids < B).
      src, dst, base, width: as :func:`block_search` (src != dst).

    Returns:
      ``(hops, walk)`` as :func:`block_search` (hops 0 where out of reach).
    """
    q = src.shape[0]
    words = bits.shape[1]
    local_src, local_dst = src - base, dst - base
    one = np.uint64(1)
    dword, dbit = local_dst >> 6, one << (local_dst & 63).astype(np.uint64)
    seen = np.zeros((q, words), np.uint64)
    seen[np.arange(q), local_src >> 6] = one << (local_src & 63).astype(np.uint64)
    levels = [seen.copy()]                           # levels[l]: (Q, W) nodes at hop l
    hops = np.zeros(q, np.int64)
    qs, pv = np.arange(q), src                       # frontier (query, node), by query
    starts = np.arange(q)
    while qs.size:
        # np.take: a row gather several times faster than fancy indexing of (B, W) rows
        new = np.bitwise_or.reduceat(np.take(bits, pv, axis=0), starts, axis=0)
        new &= ~np.take(seen, qs, axis=0)
        seen[qs] |= new
        level = np.zeros((q, words), np.uint64)
        level[qs] = new
        levels.append(level)
        hit = (new[np.arange(qs.size), dword[qs]] & dbit[qs]) != 0
        hops[qs[hit]] = len(levels) - 1
        go = ~hit & new.any(axis=1)
        qs, new = qs[go], new[go]
        # the new frontier's (query, node) pairs (a flat search of a bool view is the
        # fastest way NumPy has to list set bits; "<u8": the bytes in little-endian order
        # on any host, a no-op on the usual ones)
        at = np.flatnonzero(np.unpackbits(new.astype("<u8", copy=False).view(np.uint8),
                                          axis=1, bitorder="little").view(bool))
        r = at // (64 * words)
        c = at - r * (64 * words)
        starts = np.flatnonzero(np.diff(r, prepend=-1))
        qs, pv = qs[r], c + base[qs[r]]
        qs = qs[starts]
    # walk back: the lowest-id neighbour one level closer to the source
    walk = np.zeros((q, int(hops.max(initial=0)) + 1), np.int64)
    walk[:, 0] = local_dst
    stack = np.concatenate(levels)                  # row l q: level l of query q
    act = np.flatnonzero(hops > 0)
    cur, d = local_dst[act], hops[act]
    step = 0
    while act.size:
        step += 1
        cur = _lowest_bit(np.take(bits, cur + base[act], axis=0)
                          & np.take(stack, (d - 1) * q + act, axis=0))
        walk[act, step] = cur
        d = d - 1
        left = d > 0
        act, cur, d = act[left], cur[left], d[left]
    return hops, walk
