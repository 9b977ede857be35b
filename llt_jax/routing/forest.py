"""Max-min routes from a pair list (COO): the maximum spanning forest and its queries.

For swarms too big for an N x N matrix. The route lifetime ``B[s, d] = max over
routes R of min_{l in R} LLT_l`` is the bottleneck on the path between s and d in a
maximum spanning forest. The forest comes from Boruvka's algorithm vectorised in
NumPy (every component takes its longest-lived link at once; O(log N) rounds of
O(K) work) over links totally ordered by (lifetime descending, then input row), so
it is exactly Kruskal's with a stable sort.

Queries rest on the leaf order of the Kruskal reconstruction tree: merge the forest
links in decreasing lifetime, each merge appending one component's leaf list to the
other's. Every component of ``{links with LLT >= t}`` is then a contiguous range of
leaves, so with ``gap[k] = B[order[k-1], order[k]]`` (the merge weight between
consecutive leaves; 0 where a component starts) and ``p = position``,

    B[s, d] = min(gap[p_s + 1], ..., gap[p_d])        (p_s < p_d),

a range minimum: O(1) per pair from a sparse table, O(N) for one source (running
minima outward from ``p_s``), and the same ``(order, gap)`` the dense all-pairs fill
of :mod:`llt_jax.routing.dense` reads. The route itself (fewest hops among routes
of the best lifetime) is a breadth-first search over the links with
``LLT >= B[s, d]`` on a CSR adjacency of all links.

Units: seconds for lifetimes; node ids are 0 .. N-1. Everything here is NumPy on
the host (graph algorithms with data-dependent sizes); arrays out are NumPy.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .checks import check_node

__all__ = ["RouteForest", "LinkAdjacency", "route_forest", "route_lifetime_between",
           "route_lifetimes_from", "forest_route", "merge_order", "maximum_forest",
           "leaf_order", "spanning_order", "adjacency_entries", "TreeLifts",
           "tree_lifts", "link_lifts", "lifted_lifetime_between"]


class LinkAdjacency(NamedTuple):
    """All links as a CSR adjacency (each link listed from both ends).

    Attributes:
      indptr: (N + 1,) int64; the links of node v are entries ``indptr[v]:indptr[v+1]``.
      neighbour: (2K,) int32 (int64 from 2**31 nodes), the node at the other end.
      lifetime: (2K,) float, the link's lifetime, seconds.
    """

    indptr: np.ndarray
    neighbour: np.ndarray
    lifetime: np.ndarray


class RouteForest(NamedTuple):
    """Maximum spanning forest of a link list, arranged for route queries (NumPy arrays).

    Attributes:
      order: (N,) int64, the nodes in the leaf order of the Kruskal reconstruction
        tree; each component is a contiguous run, components by smallest node id.
      position: (N,) int64, ``position[order[k]] = k``.
      gap: (N,) float, ``gap[k] = B[order[k-1], order[k]]`` seconds; ``gap[0] = inf``
        and 0 where a component starts.
      component: (N,) int64, component id of each node, 0 .. C-1 in leaf order
        (component 0 holds node 0).
      table: (L, N) float, sparse table of ``gap``: ``table[l, k] = min(gap[k : k +
        2**l])`` (shorter at the end), L = max(1, bit length of N - 1).
      tree: (M, 2) int64, the forest's links (i < j), M = N - C, by decreasing
        lifetime (ties by input row).
      tree_lifetime: (M,) float, their lifetimes, seconds.
      links: :class:`LinkAdjacency` of all links with LLT > 0 (for :func:`forest_route`).
    """

    order: np.ndarray
    position: np.ndarray
    gap: np.ndarray
    component: np.ndarray
    table: np.ndarray
    tree: np.ndarray
    tree_lifetime: np.ndarray
    links: LinkAdjacency


# --------------------------------------------------------------------------- input

def _count(n_uavs) -> int:
    whole = isinstance(n_uavs, (int, np.integer)) or (
        isinstance(n_uavs, np.ndarray) and n_uavs.shape == () and n_uavs.dtype.kind in "iu")
    if not whole or isinstance(n_uavs, (bool, np.bool_)):
        raise ValueError(f"n_uavs: expected a non-negative integer, got {n_uavs!r}")
    n = int(n_uavs)
    if n < 0:
        raise ValueError(f"n_uavs: expected a non-negative integer, got {n}")
    return n


def _float_dtype(dtype: np.dtype) -> np.dtype:
    """float32 and float64 stay; smaller floats become float32; integers float64."""
    if dtype.kind == "f":
        return np.dtype(np.float64) if dtype.itemsize > 4 else np.dtype(np.float32)
    return np.dtype(np.float64)


def _checked_links(pairs, lifetimes, n_uavs):
    """Validated ``(lo, hi, w, n)``: int node ids lo < hi, lifetimes w > 0 (rows with
    lifetime 0, i.e. no link, dropped)."""
    n = _count(n_uavs)
    try:
        p = np.asarray(pairs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"pairs: expected a (K, 2) integer array of node ids ({e})") from None
    if p.size == 0 and p.ndim <= 2 and (p.ndim < 2 or p.shape[1] in (0, 2)):
        p = np.zeros((0, 2), np.int64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"pairs: expected shape (K, 2), got {p.shape}")
    if p.dtype.kind not in "iu":
        raise ValueError(f"pairs: expected integer node ids, got dtype {p.dtype}")
    k = p.shape[0]
    try:
        w = np.asarray(lifetimes)
    except (TypeError, ValueError) as e:
        raise ValueError(f"lifetimes: expected a (K,) array of seconds ({e})") from None
    if w.size == 0 and w.ndim == 1:
        w = w.astype(_float_dtype(w.dtype) if w.dtype.kind in "biuf" else np.float64)
    if w.shape != (k,):
        raise ValueError(f"lifetimes: expected shape ({k},) (one per row of pairs), "
                         f"got {w.shape}")
    if w.dtype.kind not in "biuf":
        raise ValueError(f"lifetimes: expected real numbers (seconds), got dtype {w.dtype}")
    w = w.astype(_float_dtype(w.dtype), copy=False)
    if k:
        if p.min() < 0 or p.max() >= n:
            bad = int(np.flatnonzero(((p < 0) | (p >= n)).any(axis=1))[0])
            raise ValueError(f"pairs: node ids must be in [0, {n}) (n_uavs = {n}); row {bad} "
                             f"is {p[bad].tolist()}")
        it = _index_dtype(n)
        lo, hi = p[:, 0].astype(it), p[:, 1].astype(it)
        swap = lo > hi
        lo[swap], hi[swap] = hi[swap], lo[swap]
        self_links = lo == hi
        if self_links.any():
            bad = int(np.flatnonzero(self_links)[0])
            raise ValueError(f"pairs: row {bad} links node {int(lo[bad])} to itself "
                             "(i == j is not a link)")
        bad_w = ~(w >= 0)
        if bad_w.any():
            bad = int(np.flatnonzero(bad_w)[0])
            raise ValueError(f"lifetimes: must be >= 0 seconds (inf = never breaks) and not "
                             f"NaN; row {bad} is {w[bad]}")
        key = lo.astype(np.uint64)           # one buffer: key = lo * n + hi, sorted in place
        key *= np.uint64(n)
        np.add(key, hi, out=key, casting="unsafe")
        key.sort()
        same = key[1:] == key[:-1]
        if same.any():
            dup = int(key[1:][same][0])
            raise ValueError(f"pairs: link ({dup // n}, {dup % n}) is listed more than once "
                             "(each link once, in either orientation)")
    else:
        lo = hi = np.zeros(0, _index_dtype(n))
    linked = w > 0                   # LLT 0 means no link, as in the dense matrices
    if not linked.all():
        lo, hi, w = lo[linked], hi[linked], w[linked]
    return lo, hi, w, n


# --------------------------------------------------------------------------- forest

def _jump(ptr: np.ndarray) -> np.ndarray:
    """Follow pointers to their roots (pointer doubling; roots point to themselves)."""
    while True:
        nxt = ptr[ptr]
        if np.array_equal(nxt, ptr):
            return ptr
        ptr = nxt


def _index_dtype(*sizes: int) -> type:
    return np.int32 if max(sizes, default=0) < 2**31 else np.int64


def merge_order(w: np.ndarray) -> np.ndarray:
    """Permutation of the links by decreasing lifetime, ties by increasing row.

    An unstable argsort (much faster than a stable one on this many floats), reversed,
    then the runs of equal lifetimes, if any, re-sorted by row with one packed integer
    sort.
    """
    order = np.argsort(w)[::-1]
    ws = w[order]
    tie = np.flatnonzero(ws[1:] == ws[:-1])
    if tie.size:
        member = np.zeros(order.size, bool)
        member[tie] = member[tie + 1] = True
        at = np.flatnonzero(member)
        start = np.r_[True, (at[1:] != at[:-1] + 1) | (ws[at[1:]] != ws[at[:-1]])]
        run = np.cumsum(start)                        # tie run of each member, increasing
        bits = max(1, int(order.size).bit_length())
        key = (run.astype(np.uint64) << np.uint64(bits)) | order[at].astype(np.uint64)
        order[at] = (np.sort(key) & np.uint64((1 << bits) - 1)).astype(order.dtype)
    return order


def maximum_forest(lo, hi, n: int) -> np.ndarray:
    """A maximum spanning forest of links given in merge order (Boruvka, vectorised).

    Links are given by rank: link r is ``(lo[r], hi[r])``, and a lower rank means a
    longer lifetime (see :func:`merge_order`), a strict total order, so the forest is
    unique: Kruskal's. Each round every component takes its lowest-rank link to
    another component; the chosen links form trees of components (two components that
    choose the same link are the only cycles; the lower id becomes the root), which
    pointer doubling contracts, and components are renumbered densely. Links inside a
    component are dropped as soon as they are seen. O(K) work per round and O(log N)
    rounds (each round at least halves the components that still have links).

    Args:
      lo, hi: (K,) int node ids of the links in rank order, ``lo != hi``, no duplicates.
      n: number of nodes.

    Returns:
      (M,) ranks of the forest links, ascending (merge order); M = N - components.
    """
    it = _index_dtype(n, lo.shape[0])
    count = np.arange(max(n, lo.shape[0]), dtype=it)    # 0, 1, 2, ... sliced each round
    rank = count[:lo.shape[0]].copy()
    cu, cv = lo.astype(it), hi.astype(it)    # component ids of the link ends
    c = n                                     # components
    chosen = []
    while True:
        keep = cu != cv
        if not keep.all():
            rank, cu, cv = rank[keep], cu[keep], cv[keep]
        if rank.size == 0:
            break
        first = np.full(c, rank.size, it)     # each component's first link (entry index)
        entry = count[:rank.size]
        np.minimum.at(first, cu, entry)
        np.minimum.at(first, cv, entry)
        has = np.flatnonzero(first < rank.size).astype(it)
        j = first[has]
        other = np.where(cu[j] == has, cv[j], cu[j])
        ptr = count[:c].copy()
        ptr[has] = other
        root = (ptr[other] == has) & (has < other)    # chosen by both: lower id is root
        ptr[has[root]] = has[root]
        chosen.append(rank[j[~root]])
        ptr = _jump(ptr)
        tops = ptr == count[:c]
        dense = (np.cumsum(tops) - 1).astype(it)      # renumber roots 0 .. c' - 1
        c = int(dense[-1]) + 1
        new = dense[ptr]
        cu, cv = new[cu], new[cv]
    return np.sort(np.concatenate(chosen)) if chosen else np.zeros(0, np.int64)


def _list_order(nxt: np.ndarray, heads: np.ndarray) -> np.ndarray:
    """The nodes of linked lists laid end to end, lists in the order of ``heads``.

    List ranking by pointer doubling: ``d[v]`` (hops from v to its list's tail) and
    the tail itself in O(log length) vectorised rounds; then v's position is its
    list's offset plus ``length - 1 - d[v]``.
    """
    n = nxt.shape[0]
    it = _index_dtype(n)
    end = nxt < 0
    ptr = np.where(end, np.arange(n, dtype=it), nxt.astype(it))
    d = (~end).astype(it)
    while True:
        jump = ptr[ptr]
        if np.array_equal(jump, ptr):
            break
        d += d[ptr]
        ptr = jump
    length = d[heads] + 1
    start = np.empty(n, np.int64)                     # per tail: its list's offset
    start[ptr[heads]] = np.cumsum(length) - length
    last = np.empty(n, np.int64)
    last[ptr[heads]] = length - 1
    order = np.empty(n, np.int64)
    order[start[ptr] + last[ptr] - d] = np.arange(n)
    return order


#: Stop the vectorised rounds of :func:`leaf_order` once a round merges fewer than this
#: share of the remaining links (a merge in the Python loop costs ~20x one in a round).
_ROUND_SHARE = 0.05


def leaf_order(a, b, x, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Leaf order of the Kruskal reconstruction tree of a forest, and the gaps.

    Merging the forest links in the given order (decreasing lifetime), each merge
    appends one component's leaf list to the other's (the one with the larger smallest
    id goes second), and the merge lifetime becomes the gap in front of the appended
    list. The lists live in a union-find whose roots are the list heads, i.e. each
    component's smallest id (so only tails are stored).

    Merges run in two stages. First vectorised rounds: a link that comes before every
    other remaining link at both its ends (in merge order) merges two components that
    no earlier link touches, so all such links merge at once (a matching); ~70 % of a
    swarm's forest goes this way in a few rounds. The rest run in merge order in a
    Python loop with path halving, over at most the M <= N - 1 forest links, never the
    K links. Components are laid out by their smallest id (list ranking, vectorised).

    Args:
      a, b: (M,) int node ids of the forest links, in merge order (decreasing lifetime).
      x: (M,) their lifetimes, seconds.
      n: number of nodes.

    Returns:
      ``(order, gap)``: (N,) int64 nodes in leaf order, and (N,) ``gap`` in x's dtype
      with ``B[order[i], order[j]] = min(gap[i+1 .. j])`` for i < j; ``gap[0] = inf``,
      0 where a component starts.
    """
    it = _index_dtype(n)
    parent = np.arange(n, dtype=it)
    tail = np.arange(n, dtype=it)
    nxt = np.full(n, -1, it)                    # next leaf in the merged list
    joined = np.full(n, -1, np.int64)           # the merge (index into x) in front of a head
    u, v = np.minimum(a, b).astype(it), np.maximum(a, b).astype(it)  # roots of the ends
    k = np.arange(u.shape[0], dtype=it)
    while k.size:
        first = np.full(n, k.size, k.dtype)     # first remaining link at each root
        np.minimum.at(first, u, k)
        np.minimum.at(first, v, k)
        now = (first[u] == k) & (first[v] == k)
        if now.sum() < _ROUND_SHARE * k.size:
            break
        hu, hv = u[now], v[now]                 # distinct roots, hu < hv
        nxt[tail[hu]] = hv
        tail[hu] = tail[hv]
        parent[hv] = hu
        joined[hv] = k[now]
        later = ~now
        u, v, k = parent[u[later]], parent[v[later]], k[later]   # roots again: one step
        u, v = np.minimum(u, v), np.maximum(u, v)
    parent, tail, nxt, joined = parent.tolist(), tail.tolist(), nxt.tolist(), joined.tolist()
    for q, p, r in zip(k.tolist(), u.tolist(), v.tolist()):
        while parent[p] != p:
            parent[p] = p = parent[parent[p]]
        while parent[r] != r:
            parent[r] = r = parent[parent[r]]
        if r < p:
            p, r = r, p
        nxt[tail[p]] = r
        tail[p] = tail[r]
        parent[r] = p
        joined[r] = q
    joined = np.asarray(joined, np.int64)
    order = _list_order(np.asarray(nxt, np.int64), np.flatnonzero(joined < 0))
    x = np.asarray(x)
    into = joined[order]
    gap = np.zeros(n, x.dtype)
    linked = into >= 0
    gap[linked] = x[into[linked]]
    if n:
        gap[0] = np.inf
    return order, gap


def spanning_order(lo, hi, w, n: int):
    """Maximum spanning forest of checked links and the leaf order of its merges.

    Args:
      lo, hi: (K,) int node ids, ``lo != hi``, no duplicate links.
      w: (K,) lifetimes, > 0 seconds (+inf allowed).
      n: number of nodes.

    Returns:
      ``(order, gap, tree, tree_lifetime)``: the leaf order and gaps of
      :func:`leaf_order`, and the forest's links (M, 2) int64 with their lifetimes,
      by decreasing lifetime (ties by row).
    """
    rank = merge_order(w)
    lo_r, hi_r = lo[rank], hi[rank]
    tree = maximum_forest(lo_r, hi_r, n)                # ranks, in merge order
    a, b, x = lo_r[tree].astype(np.int64), hi_r[tree].astype(np.int64), w[rank[tree]]
    order, gap = leaf_order(a, b, x, n)
    return order, gap, np.stack([a, b], -1), x


def _sparse_table(gap: np.ndarray) -> np.ndarray:
    """``table[l, k] = min(gap[k : k + 2**l])`` for l < max(1, bit length of N - 1)."""
    n = gap.shape[0]
    levels = max(1, (n - 1).bit_length())
    table = np.empty((levels, n), gap.dtype)
    table[0] = gap
    for lev in range(1, levels):
        s = 1 << (lev - 1)
        table[lev] = table[lev - 1]
        np.minimum(table[lev - 1, :-s], table[lev - 1, s:], out=table[lev, :-s])
    return table


def adjacency_entries(lo, hi, n: int):
    """CSR of links from both ends, rows by node (order within a row unspecified).

    Entry e < K is link e seen from ``lo``, entry K + e the same link from ``hi``; one
    sort of packed (node, entry) keys orders them by node (far faster than an argsort).

    Returns:
      ``(indptr, neighbour, link)``: (N + 1,) int64 row starts, (2K,) the node at the
      other end and (2K,) int64 the link (row of ``lo``/``hi``) of each entry.
    """
    k = lo.shape[0]
    m = 2 * k
    bits = max(1, (m - 1).bit_length())
    if m and n.bit_length() + bits <= 64:
        key = np.empty(m, np.uint64)
        key[:k], key[k:] = lo, hi
        key <<= np.uint64(bits)
        key |= np.arange(m, dtype=np.uint64)
        key.sort()
        key &= np.uint64((1 << bits) - 1)
        entry = key.view(np.int64)
    else:
        entry = np.argsort(np.concatenate([lo, hi]), kind="stable")
    back = entry >= k
    entry[back] -= k                        # now the link of each entry
    neighbour = hi[entry]
    neighbour[back] = lo[entry[back]]
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(lo, minlength=n) + np.bincount(hi, minlength=n), out=indptr[1:])
    return indptr, neighbour, entry


def _adjacency(lo, hi, w, n: int) -> LinkAdjacency:
    """:class:`LinkAdjacency` of links with lifetimes ``w`` (:func:`adjacency_entries`)."""
    indptr, neighbour, link = adjacency_entries(lo, hi, n)
    return LinkAdjacency(indptr, neighbour, w[link])


def route_forest(pairs, lifetimes, n_uavs) -> RouteForest:
    """Maximum spanning forest of a link list, ready for route queries.

    ``B[s, d] = max over routes of the weakest link's lifetime`` is the bottleneck on
    the forest path between s and d. Boruvka (vectorised) builds the forest in
    O(K log N); the Kruskal reconstruction order and a sparse table of its gaps make
    :func:`route_lifetime_between` O(1) per pair and :func:`route_lifetimes_from` O(N).

    Args:
      pairs: (K, 2) integer node ids of the links (as from
        :func:`llt_jax.lifetime_links`; either orientation), ids in [0, n_uavs).
      lifetimes: (K,) link lifetimes, seconds, >= 0; +inf = never breaks; 0 = no link
        (the row is ignored). float32 stays float32; integers become float64.
      n_uavs: number of UAVs N (nodes without links are isolated).

    Returns:
      :class:`RouteForest` (NumPy arrays).

    Raises:
      ValueError: naming ``pairs``, ``lifetimes`` or ``n_uavs``: wrong shape or dtype,
        an id out of range, a self link (i == j), a link listed twice, a NaN or
        negative lifetime, a negative or non-integer ``n_uavs``.
    """
    lo, hi, w, n = _checked_links(pairs, lifetimes, n_uavs)
    order, gap, tree, tree_lifetime = spanning_order(lo, hi, w, n)
    position = np.empty(n, np.int64)
    position[order] = np.arange(n)
    component = np.empty(n, np.int64)
    component[order] = np.cumsum(gap == 0)          # gap 0 exactly where a component starts
    return RouteForest(order, position, gap, component, _sparse_table(gap), tree,
                       tree_lifetime, _adjacency(lo, hi, w, n))


class TreeLifts(NamedTuple):
    """A forest rooted at each component's lowest node id, with binary-lifting tables for
    bottleneck queries (:func:`tree_lifts`, :func:`lifted_lifetime_between`).

    Attributes:
      up: (L, N) int64, the ancestor 2**l links up (a root is its own ancestor).
      low: (L, N) float, the least lifetime on those 2**l links (inf past the root).
      depth: (N,) int64 links from the root; root: (N,) int64 each node's root.
    """

    up: np.ndarray
    low: np.ndarray
    depth: np.ndarray
    root: np.ndarray


def tree_lifts(tree, tree_lifetime, n: int) -> TreeLifts:
    """:class:`TreeLifts` of a forest: rooted by a breadth-first search from every
    component's lowest node (all trees at once, one NumPy step per level), then
    L = bit length of the greatest depth doubling steps.

    Args:
      tree: (M, 2) int node ids of the forest's links (a forest: no cycle).
      tree_lifetime: (M,) their lifetimes, s.
      n: number of nodes.
    """
    from ..connectivity import component_labels

    a = np.asarray(tree[:, 0], np.int64)
    b = np.asarray(tree[:, 1], np.int64)
    x = np.asarray(tree_lifetime)
    root = component_labels(a, b, n)
    indptr, neighbour, link = adjacency_entries(a, b, n)
    parent = np.arange(n, dtype=np.int64)
    low = np.full(n, np.inf, x.dtype)
    depth = np.zeros(n, np.int64)
    seen = root == np.arange(n)
    frontier = np.flatnonzero(seen)
    level = 0
    while frontier.size:
        level += 1
        start = indptr[frontier]
        count = indptr[frontier + 1] - start
        owner = np.repeat(frontier, count)
        entry = np.repeat(start - (np.cumsum(count) - count), count) + np.arange(owner.size)
        nb = neighbour[entry]
        new = ~seen[nb]                      # a tree: one parent per new node
        nb, owner, entry = nb[new], owner[new], entry[new]
        parent[nb], low[nb], depth[nb] = owner, x[link[entry]], level
        seen[nb] = True
        frontier = nb
    levels = max(1, int(depth.max(initial=0)).bit_length())
    up, lows = [parent], [low]
    for _ in range(1, levels):
        up.append(up[-1][up[-1]])
        lows.append(np.minimum(lows[-1], lows[-1][up[-2]]))
    return TreeLifts(np.stack(up), np.stack(lows), depth, root)


def link_lifts(lo, hi, w, n: int) -> TreeLifts:
    """The maximum spanning forest of links (lo, hi) with lifetimes w (0: no link) as
    :func:`route_forest` builds it (ties by row), rooted for bottleneck queries
    (:func:`lifted_lifetime_between`): the route study's batched max-min values."""
    keep = w > 0
    lo, hi, w = lo[keep], hi[keep], w[keep]
    rank = merge_order(w)
    lo, hi = lo[rank], hi[rank]
    tree = maximum_forest(lo, hi, n)
    return tree_lifts(np.stack([lo[tree], hi[tree]], -1), w[rank[tree]], n)


def lifted_lifetime_between(lifts: TreeLifts, src, dst) -> np.ndarray:
    """The bottleneck (least lifetime) on the forest path between src and dst: the
    value :func:`route_lifetime_between` gives on a :class:`RouteForest` of the same
    forest (inf where src == dst, 0 where no path). src, dst: int arrays, one shape."""
    s = np.asarray(src, np.int64)
    d = np.asarray(dst, np.int64)
    deeper = lifts.depth[s] >= lifts.depth[d]
    a, b = np.where(deeper, s, d), np.where(deeper, d, s)
    gap = lifts.depth[a] - lifts.depth[b]
    m = np.full(s.shape, np.inf, lifts.low.dtype)
    for lev in range(lifts.up.shape[0]):          # lift the deeper end to the other's depth
        jump = ((gap >> lev) & 1).astype(bool)
        m = np.where(jump, np.minimum(m, lifts.low[lev][a]), m)
        a = np.where(jump, lifts.up[lev][a], a)
    for lev in range(lifts.up.shape[0] - 1, -1, -1):   # then both to below their meeting
        ua, ub = lifts.up[lev][a], lifts.up[lev][b]
        apart = ua != ub
        m = np.where(apart, np.minimum(m, np.minimum(lifts.low[lev][a], lifts.low[lev][b])), m)
        a, b = np.where(apart, ua, a), np.where(apart, ub, b)
    last = a != b
    m = np.where(last, np.minimum(m, np.minimum(lifts.low[0][a], lifts.low[0][b])), m)
    return np.where(lifts.root[s] == lifts.root[d], m, 0.0).astype(lifts.low.dtype)


# --------------------------------------------------------------------------- queries

def _node_ids(i, n: int, name: str) -> np.ndarray:
    """Integer node ids (any shape) in [0, n), as int64."""
    a = np.asarray(i)
    if a.dtype.kind not in "iu":
        raise ValueError(f"{name}: expected integer node ids in [0, {n}), got dtype {a.dtype}")
    if a.size and (a.min() < 0 or a.max() >= n):
        raise ValueError(f"{name}: node ids must be in [0, {n}); got {a.min()}..{a.max()}")
    return a.astype(np.int64, copy=False)


def _check_forest(forest) -> RouteForest:
    if not isinstance(forest, RouteForest):
        raise ValueError(f"forest: expected a RouteForest from route_forest, got "
                         f"{type(forest).__name__}")
    return forest


def route_lifetime_between(forest: RouteForest, src, dst):
    """Lifetime of the best route between ``src`` and ``dst``: O(1) per pair.

    ``B[s, d] = min(gap[p_s + 1 .. p_d])`` for leaf positions ``p_s < p_d``: the
    minimum of two overlapping power-of-two windows of the sparse table.

    Args:
      forest: from :func:`route_forest`.
      src, dst: integer node ids in [0, N), scalars or arrays (broadcast together).

    Returns:
      Seconds: a float for scalar ids, else an array of the broadcast shape in the
      forest's dtype. inf where ``src == dst``; 0 where no route.

    Raises:
      ValueError: naming ``src`` / ``dst`` for a non-integer or out-of-range id.
    """
    f = _check_forest(forest)
    n = f.order.shape[0]
    scalar = np.ndim(src) == 0 and np.ndim(dst) == 0
    s = _node_ids(src, n, "src")
    d = _node_ids(dst, n, "dst")
    s, d = np.broadcast_arrays(s, d)
    ps, pd = f.position[s], f.position[d]
    first = np.minimum(ps, pd) + 1               # the gaps first .. last, inclusive
    last = np.maximum(ps, pd)
    same = first > last
    first = np.where(same, last, first)          # any valid window; overwritten below
    lev = np.frexp((last - first + 1).astype(np.float64))[1] - 1    # floor(log2(span))
    low = f.table[lev, first]
    high = f.table[lev, last - (np.int64(1) << lev) + 1]
    out = np.where(same, f.gap.dtype.type(np.inf), np.minimum(low, high))
    return float(out) if scalar else out


def route_lifetimes_from(forest: RouteForest, src) -> np.ndarray:
    """Lifetimes of the best routes from ``src`` to every node: O(N).

    Running minima of the gaps outward from ``src``'s leaf position.

    Args:
      forest: from :func:`route_forest`.
      src: integer node id in [0, N).

    Returns:
      (N,) array in the forest's dtype, seconds: inf at ``src``, 0 where no route.
      Equal to row ``src`` of :func:`llt_jax.route_lifetimes` on the dense matrix.

    Raises:
      ValueError: naming ``src`` for a bad node id.
    """
    f = _check_forest(forest)
    n = f.order.shape[0]
    s = check_node(src, n, "src")
    p = int(f.position[s])
    along = np.empty(n, f.gap.dtype)
    along[p] = np.inf
    along[p + 1:] = np.minimum.accumulate(f.gap[p + 1:])
    along[:p] = np.minimum.accumulate(f.gap[p:0:-1])[::-1]
    return along[f.position]


def _bfs(links: LinkAdjacency, src: int, dst: int, t) -> np.ndarray:
    """Predecessors of a breadth-first search from src over links with LLT >= t, until dst.

    Level by level; a node's predecessor is its lowest-id neighbour one hop closer to
    src (a minimum over the new level's entries, ``np.minimum.at``).
    """
    n = links.indptr.shape[0] - 1
    pred = np.full(n, n, np.int64)          # n: not reached
    pred[src] = src
    frontier = np.array([src], np.int64)
    while frontier.size and pred[dst] == n:
        start = links.indptr[frontier]
        count = links.indptr[frontier + 1] - start
        owner = np.repeat(frontier, count)
        entry = np.repeat(start - (np.cumsum(count) - count), count) + np.arange(owner.size)
        nb = links.neighbour[entry]
        ok = (links.lifetime[entry] >= t) & (pred[nb] == n)
        nb, owner = nb[ok], owner[ok]
        np.minimum.at(pred, nb, owner)      # links are distinct: one entry per (owner, nb)
        frontier = nb[pred[nb] == owner]
    return pred


def forest_route(forest: RouteForest, src, dst) -> tuple[np.ndarray, float]:
    """The longest-lived route from ``src`` to ``dst`` over the links, fewest hops among those.

    The optimum ``t = B[src, dst]`` comes from the forest in O(1); the forest path has
    lifetime t but not always the fewest hops, so a breadth-first search over all links
    with ``LLT >= t`` (CSR) finds them. Ties between equal-hop routes go to the lowest
    node ids, hop by hop from ``dst``, as in :func:`llt_jax.widest_route`.

    Args:
      forest: from :func:`route_forest`.
      src, dst: integer node ids in [0, N).

    Returns:
      ``(route, lifetime)``: int64 node ids ``src .. dst`` and the route's lifetime
      (its weakest link), seconds, as a float. No route: an empty array and 0.0;
      ``src == dst``: ``[src]`` and inf.

    Raises:
      ValueError: naming ``src`` / ``dst`` for a bad node id.
    """
    f = _check_forest(forest)
    n = f.order.shape[0]
    s = check_node(src, n, "src")
    d = check_node(dst, n, "dst")
    if s == d:
        return np.array([s], np.int64), math.inf
    t = f.gap.dtype.type(route_lifetime_between(f, s, d))
    if not t > 0:
        return np.zeros(0, np.int64), 0.0
    pred = _bfs(f.links, s, d, t)
    route = [d]
    while route[-1] != s:             # d is reached: t > 0 means a route over links >= t
        route.append(int(pred[route[-1]]))
    return np.array(route[::-1], np.int64), float(t)
