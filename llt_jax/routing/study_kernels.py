"""Route kernels of the route study: max-min routes (fewest hops among equals) for many
flows on many graphs at once.

Graphs come as *neighbour tables*: ``nbr[u, s]`` is the s-th neighbour of node u (the
sentinel N pads a row), with integer *ranks* as weights (``w[u, s] >= 1``; the host
ranks the float64 lifetimes, so the kernels compare exactly in any precision and a
route depends only on the order of the lifetimes, as max-min routes do). The route is
the one :func:`llt_jax.widest_route` gives: the max-min value B, then breadth-first
search over the links with weight >= B, each node's predecessor the lowest-id
neighbour one hop closer to the source.

* :func:`tick_routes` (one graph per Hello tick, every flow): Prim's maximum spanning
  forest in node order gives B for every pair as a range minimum of the Prim keys;
  the flows then share one breadth-first search, one bit per flow: a link serves the
  flows whose threshold it meets, which (flows sorted by threshold) is a prefix of
  them, so its mask is a few words.
* :func:`query_routes` (one graph and time per query): the graph's slots carry a
  validity window, so one table serves every query time in a Hello interval; Prim
  from the source stops when the destination joins, then a breadth-first search on
  per-query adjacency bits.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import lax

from .dense import argmax_first

__all__ = ["tick_routes", "graph_tables", "oracle_values", "threshold_routes",
           "TICK_GROUP"]

_BITS = 32
_ALL = 0xFFFFFFFF


def _bit_words(count, words: int):
    """uint32 words whose lowest ``count`` bits are set (count: any integer array)."""
    j = jnp.arange(words, dtype=jnp.int32)
    bits = jnp.clip(count[..., None] - _BITS * j, 0, _BITS).astype(jnp.uint32)
    low = jnp.left_shift(jnp.uint32(1), jnp.minimum(bits, _BITS - 1)) - jnp.uint32(1)
    return jnp.where(bits >= _BITS, jnp.uint32(_ALL), low)


def _or_reduce(x, axis):
    return lax.reduce(x, jnp.uint32(0), lax.bitwise_or, (axis,))


def _flow_bits(rank, f: int):
    """(F,) word index and bit of each flow's position in the sorted order."""
    return rank // _BITS, jnp.left_shift(jnp.uint32(1), (rank % _BITS).astype(jnp.uint32))


def _prim_keys(nbr, w):
    """Prim order and keys of the maximum spanning forest from node 0 (neighbour table).

    Returns (pos (N,) Prim position of each node, keys (N,) the key each position joined
    at: the largest weight into the tree then, 0 where a new component starts; the
    first is the largest int32)."""
    n = nbr.shape[0]
    top = jnp.iinfo(jnp.int32).max

    def step(i, c):
        key, tree, order, keys = c
        v, kv = argmax_first(jnp.where(tree, -1, key))
        key = key.at[nbr[v]].max(w[v], mode="drop")
        return key, tree.at[v].set(True), order.at[i].set(v), keys.at[i].set(kv)

    key0 = jnp.zeros(n, jnp.int32).at[0].set(top)
    _, _, order, keys = lax.fori_loop(0, n, step, (key0, jnp.zeros(n, bool),
                                                   jnp.zeros(n, jnp.int32),
                                                   jnp.zeros(n, jnp.int32)))
    pos = jnp.zeros(n, jnp.int32).at[order].set(jnp.arange(n, dtype=jnp.int32))
    return pos, keys


def _pair_values(pos, keys, src, dst):
    """B[src, dst] = min(keys[p+1 .. q]) for Prim positions p < q (+inf rank for src == dst)."""
    p = jnp.minimum(pos[src], pos[dst])
    q = jnp.maximum(pos[src], pos[dst])
    idx = jnp.arange(keys.shape[0], dtype=jnp.int32)
    inside = (idx[None, :] > p[:, None]) & (idx[None, :] <= q[:, None])
    top = jnp.iinfo(jnp.int32).max
    b = jnp.min(jnp.where(inside, keys[None, :], top), axis=1)
    return jnp.where(src == dst, top, b)


def _tick_setup(nbr, w, src, dst):
    """Per tick: max-min ranks of the flows, their bit positions (flows sorted by
    threshold) and how many of the sorted flows each slot serves."""
    n = nbr.shape[0]
    f = src.shape[0]
    pos, keys = _prim_keys(nbr, w)
    b = _pair_values(pos, keys, src, dst)
    has = (b > 0) & (src != dst)
    thr = jnp.where(has, b, jnp.iinfo(jnp.int32).max)
    perm = jnp.argsort(thr)
    rank = jnp.zeros(f, jnp.int32).at[perm].set(jnp.arange(f, dtype=jnp.int32))
    # a link serves the flows whose threshold it meets: a prefix of the sorted flows
    served = jnp.where(nbr < n, jnp.searchsorted(thr[perm], w, side="right"), 0)
    return b, has, thr, rank, served.astype(jnp.int32)


def _tick_group(nbr, w, down, ivs, reup, t_next, src, dst, hmax: int):
    """Routes of every flow on G graphs at once (module doc). The loops carry an explicit
    graph axis and one shared level, so the kept level bits (``lv[:, level]``: the nodes
    first reached at that level) are written in place; the backtrack tests a neighbour's
    level with one bit."""
    g, n, k = nbr.shape
    f = src.shape[0]
    words = -(-f // _BITS)
    b, has, thr, rank, served = jax.vmap(_tick_setup, in_axes=(0, 0, None, None))(
        nbr, w, src, dst)
    word, bit = _flow_bits(rank, f)                                   # (G, F)
    gi = jnp.arange(g)[:, None]
    seed = jnp.zeros((g, n + 1, words), jnp.uint32).at[gi, src[None, :], word].add(
        jnp.where(has, bit, jnp.uint32(0)))
    lv0 = jnp.zeros((g, hmax + 1, n + 1, words), jnp.uint32).at[:, 0].set(seed)
    rows = nbr + (n + 1) * jnp.arange(g)[:, None, None]                # into (G (N+1)) rows

    def cond(c):
        _, front, _, hops, level = c
        return jnp.any(has & (hops < 0)) & jnp.any(front != 0) & (level < hmax)

    def body(c):
        reached, front, lv, hops, level = c
        gathered = front.reshape(g * (n + 1), words)[rows]                # (G, N, K, words)
        cand = _or_reduce(gathered & _bit_words(served, words), 2)
        front = jnp.concatenate([cand & ~reached[:, :n], jnp.zeros((g, 1, words), jnp.uint32)],
                                axis=1)
        level = level + 1
        got = (front[gi, dst[None, :], word] & bit) != 0
        return (reached | front, front, lax.dynamic_update_index_in_dim(lv, front, level, 1),
                jnp.where(got & (hops < 0), level, hops), level)

    hops0 = jnp.where(has, -1, -2).astype(jnp.int32)
    _, _, lv, hops, _ = lax.while_loop(cond, body, (seed, seed, lv0, hops0, jnp.int32(0)))
    cut = jnp.any(has & (hops < 0), axis=1)      # deeper than hmax: the host asks again
    hops = jnp.where(has & (hops >= 0), hops, -1)
    route, first, slow = _backtrack(nbr, w, lv, down, ivs, reup, t_next, hops, thr, word, bit,
                                    dst, hmax)
    return route, hops, first, slow, b, cut


def _backtrack(nbr, w, lv, down, ivs, reup, t_next, hops, thr, word, bit, dst, hmax: int):
    """Each flow's route from its destination back, hop by hop: the lowest-id neighbour
    one level closer to the source over a link that meets the flow's threshold. Also the
    interval of the route's link that ends first (its true death from the tick) and
    whether a link that ends before the next tick comes back within it (slow path).
    Arrays carry the graph axis G first; flows are (G, F)."""
    g, n, _ = nbr.shape
    f = hops.shape[1]
    gi = jnp.arange(g)[:, None]
    fl = jnp.arange(f)[None, :]
    route = jnp.full((g, f, hmax + 1), -1, jnp.int32)
    route = route.at[gi, fl, jnp.clip(hops, 0, hmax)].set(jnp.where(hops >= 0, dst[None, :], -1))
    top = jnp.iinfo(jnp.int32).max
    cur0 = jnp.broadcast_to(dst[None, :], (g, f))

    def cond(c):
        return c[0] < jnp.max(hops)

    def step(c):
        i, route, cur, first, death, slow = c
        j = hops - 1 - i
        active = j >= 0
        jj = jnp.clip(j, 0, hmax)
        cand = nbr[gi, cur]                                               # (G, F, K)
        level_bit = lv[gi[..., None], jj[..., None], cand, word[..., None]] & bit[..., None]
        ok = (cand < n) & (level_bit != 0) & (w[gi, cur] >= thr[..., None])
        s = jnp.argmin(jnp.where(ok, cand, n), axis=2)
        u = jnp.take_along_axis(cand, s[..., None], 2)[..., 0]
        d = down[gi, cur, s]
        sooner = active & (d < death)
        first = jnp.where(sooner, ivs[gi, cur, s], first)
        death = jnp.where(sooner, d, death)
        slow = slow | (active & (d < t_next[:, None]) & (reup[gi, cur, s] < t_next[:, None]))
        route = route.at[gi, fl, jj].set(jnp.where(active, u, route[gi, fl, jj]))
        return i + 1, route, jnp.where(active, u, cur), first, death, slow

    _, route, _, first, _, slow = lax.while_loop(
        cond, step, (jnp.int32(0), route, cur0, jnp.full((g, f), -1, jnp.int32),
                     jnp.full((g, f), top, jnp.int32), jnp.zeros((g, f), bool)))
    return route, first, slow


#: Ticks searched together; groups run one after another, each to its own depth.
TICK_GROUP = 16


@functools.partial(jax.jit, static_argnames=("hmax",))
def tick_routes(nbr, w, down, ivs, reup, t_next, src, dst, *, hmax: int):
    """Routes of every flow on each of T graphs (one Hello tick each).

    Args:
      nbr: (T, N, K) int32 neighbour tables (sentinel N pads a row); symmetric. T is a
        multiple of :data:`TICK_GROUP`.
      w: (T, N, K) int32 weight ranks >= 1 (0 on padding).
      down: (T, N, K) int32 time rank of the true end of each link's interval.
      ivs: (T, N, K) int32 the interval of each slot.
      reup: (T, N, K) int32 time rank of the start of the pair's next interval.
      t_next: (T,) int32 time rank of the next tick.
      src, dst: (F,) int32 flows.
      hmax: static cap on hops.

    Returns:
      (route (T, F, hmax + 1) int32 node ids from the source, -1 after the destination;
      hops (T, F) int32, -1 where no route; first (T, F) int32 the interval of the route's
      link that ends first; slow (T, F) bool, some link of the route ends before
      ``t_next`` and its pair comes back before it; value (T, F) int32 the route's
      max-min rank (0: no route); cut (T,) bool, some route has more than ``hmax`` hops
      (ask again with a larger ``hmax``)).
    """
    t = nbr.shape[0]
    g = min(TICK_GROUP, t)

    def group(x):
        return x.reshape((t // g, g) + x.shape[1:])

    out = lax.map(lambda a: _tick_group(*a, src, dst, hmax),
                  tuple(group(x) for x in (nbr, w, down, ivs, reup, t_next)))
    return tuple(x.reshape((t,) + x.shape[2:]) for x in out)


# --------------------------------------------------------------------------- per query

def _sparse_table(keys):
    """Range-minimum table: ``table[l, i] = min(keys[i .. i + 2^l - 1])`` (clipped at N)."""
    n = keys.shape[0]
    levels = max(1, (n - 1).bit_length())
    rows = [keys]
    for lvl in range(1, levels + 1):
        prev = rows[-1]
        step = 1 << (lvl - 1)
        shifted = jnp.concatenate([prev[step:], jnp.full(step, jnp.iinfo(jnp.int32).max,
                                                         jnp.int32)])
        rows.append(jnp.minimum(prev, shifted))
    return jnp.stack(rows)


def _range_min(table, pos, x, y):
    """Max-min rank B(x, y) of the graph whose Prim positions and key table these are:
    min(keys[p+1 .. q]) for p < q the positions (the largest int32 where x == y)."""
    p = jnp.minimum(pos[x], pos[y])
    q = jnp.maximum(pos[x], pos[y])
    length = jnp.maximum(q - p, 1)
    lvl = (31 - lax.clz(length.astype(jnp.int32))).astype(jnp.int32)      # floor(log2)
    lo = table[lvl, jnp.minimum(p + 1, table.shape[1] - 1)]
    hi = table[lvl, jnp.maximum(q - (1 << lvl) + 1, 0)]
    return jnp.where(x == y, jnp.iinfo(jnp.int32).max, jnp.minimum(lo, hi))


@jax.jit
def graph_tables(nbr, w):
    """Prim positions (G, N) and range-minimum key tables (G, L, N) of G graphs: the
    max-min rank between any two nodes of graph g is then
    :func:`_range_min` ``(table[g], pos[g], x, y)``."""
    pos, keys = jax.vmap(_prim_keys)(nbr, w)
    return pos, jax.vmap(_sparse_table)(keys)


def _small_widest(table, pos, ua, ub, uw, use, src, dst):
    """Max-min rank from src to dst on a base graph (given by its Prim tables) plus extra
    links (ua, ub, uw) where ``use``: widest path on the small complete graph of src,
    dst and the extra links' ends, whose weights are the base graph's max-min ranks
    (every path splits into base-graph stretches between extra links)."""
    x = jnp.concatenate([jnp.stack([src, dst]), ua, ub])               # (M,)
    m = x.shape[0]
    base = _range_min(table, pos, x[:, None], x[None, :])              # (M, M)
    e = ua.shape[0]
    ia, ib = 2 + jnp.arange(e), 2 + e + jnp.arange(e)
    extra = jnp.where(use, uw, 0)
    wgt = base.at[ia, ib].max(extra).at[ib, ia].max(extra)
    top = jnp.iinfo(jnp.int32).max

    def body(c):
        key, best, _ = c
        v, kv = argmax_first(key)
        best = jnp.minimum(best, kv)
        key = jnp.where(key < 0, key, jnp.maximum(key, wgt[v])).at[v].set(-1)
        return key, best, (v == 1) | (kv <= 0)

    key0 = jnp.zeros(m, jnp.int32).at[0].set(top)
    _, b, _ = lax.while_loop(lambda c: ~c[2], body, (key0, jnp.int32(top), src == dst))
    return jnp.where(src == dst, top, jnp.maximum(b, 0))


@jax.jit
def oracle_values(pos, table, ua, ub, uw, uvf, graph, src, dst, a):
    """Max-min ranks of Q queries on growing graphs: graph g's base links (its Prim
    tables) plus its extra links with ``uvf <= a`` (those up by the query's time rank a).

    Args:
      pos: (G, N), table: (G, L, N) from :func:`graph_tables`.
      ua, ub, uw, uvf: (G, E) int32 extra links: ends, weight rank, start rank (padding:
        weight 0).
      graph, src, dst, a: (Q,) int32.

    Returns:
      (Q,) int32 max-min ranks (0 where src and dst are not connected).
    """
    def one(g, s, d, aa):
        use = uvf[g] <= aa
        return _small_widest(table[g], pos[g], ua[g], ub[g], uw[g], use, s, d)

    return jax.vmap(one)(graph, src, dst, a)


def _threshold_route(nbr, w, vf, down, ivs, src, dst, a, b, hmax: int):
    """Fewest-hop route over the slots with ``vf <= a`` and weight rank ``>= b`` (> 0),
    ties to the lowest ids hop by hop from dst, as :func:`llt_jax.widest_route`; and the
    interval of its link that ends first."""
    n, k = nbr.shape
    words = -(-n // _BITS)
    use = (nbr < n) & (vf <= a) & (w >= b) & (w > 0)
    rows = jnp.broadcast_to(jnp.arange(n)[:, None], nbr.shape)
    # at most one usable slot per neighbour (a pair's intervals are disjoint in time and
    # only the one up at the query time can carry a weight >= b > t): adding is OR here
    adj = jnp.zeros((n, words + 1), jnp.uint32).at[rows, jnp.where(use, nbr // _BITS, words)].add(
        jnp.where(use, jnp.left_shift(jnp.uint32(1), (nbr % _BITS).astype(jnp.uint32)),
                  jnp.uint32(0)))[:, :words]
    ids = jnp.arange(n, dtype=jnp.int32)

    def unpack(x):
        return ((x[ids // _BITS] >> (ids % _BITS).astype(jnp.uint32)) & 1) != 0

    seed = jnp.zeros(words, jnp.uint32).at[src // _BITS].set(
        jnp.left_shift(jnp.uint32(1), (src % _BITS).astype(jnp.uint32)))
    dist0 = jnp.full(n + 1, -1, jnp.int16).at[src].set(0)
    go = (b > 0) & (src != dst)

    def bcond(c):
        _, front, dist, level = c
        return go & (dist[dst] < 0) & jnp.any(front != 0) & (level < n)

    def bbody(c):
        reached, front, dist, level = c
        cand = _or_reduce(jnp.where(unpack(front)[:, None], adj, jnp.uint32(0)), 0)
        new = cand & ~reached
        level = level + 1
        dist = dist.at[:n].set(jnp.where(unpack(new), level.astype(jnp.int16), dist[:n]))
        return reached | new, new, dist, level

    _, _, dist, _ = lax.while_loop(bcond, bbody, (seed, seed, dist0, jnp.int32(0)))
    hops = jnp.where(go, dist[dst].astype(jnp.int32), -1)
    route = jnp.full(hmax + 1, -1, jnp.int32)
    route = route.at[jnp.clip(hops, 0, hmax)].set(jnp.where(hops >= 0, dst, -1))
    top = jnp.iinfo(jnp.int32).max

    def step(i, c):
        route, cur, first, death = c
        j = hops - 1 - i
        active = (j >= 0) & (hops <= hmax)
        cand = nbr[cur]
        ok = (cand < n) & use[cur] & (dist[cand] == j)
        s = jnp.argmin(jnp.where(ok, cand, n))
        u = cand[s]
        sooner = active & (down[cur, s] < death)
        first = jnp.where(sooner, ivs[cur, s], first)
        death = jnp.where(sooner, down[cur, s], death)
        route = route.at[jnp.clip(j, 0, hmax)].set(
            jnp.where(active, u, route[jnp.clip(j, 0, hmax)]))
        return route, jnp.where(active, u, cur), first, death

    route, _, first, _ = lax.fori_loop(0, hmax, step, (route, dst, jnp.int32(-1),
                                                       jnp.int32(top)))
    return route, hops, first


@functools.partial(jax.jit, static_argnames=("hmax",))
def threshold_routes(nbr, w, vf, down, ivs, graph, src, dst, a, b, *, hmax: int):
    """Routes of Q queries: on graph g, the fewest-hop route over the slots valid by time
    rank a (``vf <= a``) with weight rank >= b (the query's max-min rank, from
    :func:`oracle_values` or :func:`tick_routes`).

    Args:
      nbr: (G, N, K) int32 (sentinel N); w, vf, down: (G, N, K) int32 ranks of the
        weight, the validity start and the true interval end; ivs: (G, N, K) int32 the
        interval of each slot.
      graph, src, dst, a, b: (Q,) int32.
      hmax: static cap on hops.

    Returns:
      (route (Q, hmax + 1) int32, hops (Q,) int32 (-1: none; > hmax: ask again with a
      larger ``hmax``), first (Q,) int32 the interval of the route's link that ends first).
    """
    def one(g, s, d, aa, bb):
        return _threshold_route(nbr[g], w[g], vf[g], down[g], ivs[g], s, d, aa, bb, hmax)

    return jax.vmap(one)(graph, src, dst, a, b)
