"""Max-min routes between given UAVs: one pair, one source, and a route's lifetime.

Fewest hops need more than the spanning tree: the tree path has the best lifetime but
not always the fewest hops. ``widest_route`` runs a breadth-first search over the
links with ``LLT >= B[src, dst]``. The single-source form cannot be one predecessor
tree: destinations have different thresholds, and the fewest-hop route to ``y`` may
pass through ``x`` along a route that is not ``x``'s own best one (see
:func:`widest_routes_from`), so it returns one predecessor row per destination, from
a hop-layered (max, min) Bellman-Ford and exact backtracking.

Units: seconds for lifetimes; node ids are row indices of the LLT matrix.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .checks import as_float_matrix, check_node, validate_llt
from .dense import argmax_first

__all__ = ["widest_route", "fewest_hop_route", "widest_routes_from", "SourceRoutes",
           "route_from_predecessors", "route_lifetime"]


@jax.jit
def _pair_bottleneck(x, src, dst):
    """max-min value from src to dst: Prim from src, stopped when dst joins.

    The running minimum of the keys taken so far is B[src, v] for the node v just
    added. Stops early (value 0) once no node outside the tree has a link into it.
    """
    n = x.shape[0]
    dt = x.dtype
    key0 = jnp.zeros(n, dt).at[src].set(jnp.inf)

    def cond(c):
        _, _, done = c
        return ~done

    def body(c):
        key, best, _ = c
        v, w = argmax_first(key)
        best = jnp.minimum(best, w)
        r = lax.dynamic_index_in_dim(x, v, 0, keepdims=False)
        key = jnp.where(key < 0, key, jnp.maximum(key, r)).at[v].set(-1)
        return key, best, (v == dst) | (w <= 0)

    _, best, _ = lax.while_loop(cond, body, (key0, jnp.array(jnp.inf, dt), jnp.zeros((), bool)))
    return best


@jax.jit
def _bfs_at_threshold(x, src, dst, t):
    """Breadth-first search over links with t <= LLT (and LLT > 0), until dst is found.

    Nodes are expanded in (hops, index) order, one O(N) row per step, so each node's
    predecessor is its lowest-index neighbour one hop closer to src. Returns the
    predecessor array (-1 where not reached).
    """
    n = x.shape[0]
    big = jnp.int32(n + 1)
    ids = lax.iota(jnp.int32, n)
    dist0 = jnp.full(n, big).at[src].set(0)
    pred0 = jnp.full(n, -1, jnp.int32)
    open0 = jnp.zeros(n, bool).at[src].set(True)

    def cond(c):
        dist, _, opened = c
        return (dist[dst] == big) & jnp.any(opened)

    def body(c):
        dist, pred, opened = c
        dmin = jnp.min(jnp.where(opened, dist, big))
        u = jnp.min(jnp.where(opened & (dist == dmin), ids, n))
        r = lax.dynamic_index_in_dim(x, u, 0, keepdims=False)
        new = (r >= t) & (r > 0) & (dist == big)
        dist = jnp.where(new, dmin + 1, dist)
        pred = jnp.where(new, u, pred)
        opened = (opened | new).at[u].set(False)
        return dist, pred, opened

    _, pred, _ = lax.while_loop(cond, body, (dist0, pred0, open0))
    return pred


def widest_route(llt, src, dst) -> tuple[np.ndarray, float]:
    """The longest-lived route from ``src`` to ``dst``, and among those the fewest hops.

    Two O(N^2) passes: Prim from ``src`` gives the optimum ``t = B[src, dst]``; a
    breadth-first search over the links with ``LLT >= t`` gives the fewest hops (the
    spanning-tree path has lifetime ``t`` but not always the fewest hops). Ties
    between equal-hop routes go to the lowest node ids, hop by hop from ``dst``.

    Args:
      llt: (N, N) symmetric link lifetimes, seconds (see :func:`route_lifetimes`).
      src: source node id, integer in [0, N).
      dst: destination node id, integer in [0, N).

    Returns:
      ``(route, lifetime)``: ``route`` an int64 NumPy array of node ids ``src .. dst``
      and ``lifetime = min`` of LLT along it, seconds, as a float. No route: an empty
      array and 0.0. ``src == dst``: ``[src]`` and inf.

    Raises:
      ValueError: naming the argument, for a bad matrix or a node id out of range.
    """
    x = validate_llt(llt)
    n = x.shape[0]
    src = check_node(src, n, "src")
    dst = check_node(dst, n, "dst")
    if src == dst:
        return np.array([src], np.int64), math.inf
    t = _pair_bottleneck(x, src, dst)
    if not float(t) > 0:
        return np.zeros(0, np.int64), 0.0
    pred = np.asarray(_bfs_at_threshold(x, src, dst, t))
    return route_from_predecessors(pred, src, dst), float(t)


def fewest_hop_route(llt, src, dst) -> np.ndarray:
    """The route with the fewest hops over any links (LLT > 0), ignoring lifetimes: the
    shortest-hop routing the report improves on. Empty when ``dst`` is not reachable."""
    x = validate_llt(llt)
    n = x.shape[0]
    src = check_node(src, n, "src")
    dst = check_node(dst, n, "dst")
    pred = np.asarray(_bfs_at_threshold(x, src, dst, jnp.zeros((), x.dtype)))
    return route_from_predecessors(pred, src, dst)


# --------------------------------------------------------------------------- one source

class SourceRoutes(NamedTuple):
    """Best routes from one source to every destination (NumPy arrays).

    Attributes:
      lifetime: (N,) float, ``B[src, d]``, seconds; inf at ``src``; 0 where unreachable.
      hops: (N,) int32, links on the fewest-hop best route; 0 at ``src``; -1 where
        unreachable.
      pred: (N, N) int32, one predecessor row per destination: ``pred[d, v]`` is the
        node before ``v`` on the route to ``d`` (-1 off that route, and at ``src``).
        Rebuild with :func:`route_from_predecessors` ``(pred, src, d)``.
    """

    lifetime: np.ndarray
    hops: np.ndarray
    pred: np.ndarray


def _relax(beta, nbr, wn):
    """One (max, min) Bellman-Ford layer over the neighbour table."""
    return jnp.maximum(beta, jnp.max(jnp.minimum(beta[nbr], wn), axis=1))


@jax.jit
def _hop_layers(nbr, wn, src):
    """Iterate beta_{h+1} = max(beta_h, max_u min(beta_h[u], LLT[u, .])) to its fixed point.

    beta_h(v) is the best bottleneck over routes of at most h hops, so the hop count
    of v's fewest-hop best route is the last h at which beta(v) rose.
    """
    n = nbr.shape[0]
    dt = wn.dtype
    beta0 = jnp.zeros(n, dt).at[src].set(jnp.inf)
    hops0 = jnp.full(n, -1, jnp.int32).at[src].set(0)

    def cond(c):
        _, _, h, changed = c
        return changed & (h < n)

    def body(c):
        beta, hops, h, _ = c
        nxt = _relax(beta, nbr, wn)
        rose = nxt > beta
        return nxt, jnp.where(rose, h + 1, hops), h + 1, jnp.any(rose)

    beta, hops, _, _ = lax.while_loop(cond, body, (beta0, hops0, jnp.int32(0), jnp.ones((), bool)))
    return beta, hops


@partial(jax.jit, static_argnames="layers")
def _backtrack(nbr, wn, src, beta, hops, top, layers: int):
    """Per-destination predecessor rows by exact backtracking through the hop layers.

    For destination d with threshold t = beta[d] and node c at hop j of its route,
    the previous node is the lowest-index neighbour u with LLT[c, u] >= t and
    beta_{j-1}(u) >= t (u reaches src in j - 1 hops over links >= t). All
    destinations step back together, one hop per iteration.
    """
    n = nbr.shape[0]
    dt = wn.dtype
    beta0 = jnp.zeros(n, dt).at[src].set(jnp.inf)

    def layer(b, _):
        return _relax(b, nbr, wn), b

    _, table = lax.scan(layer, beta0, None, length=layers)    # table[h] = beta_h
    ids = lax.iota(jnp.int32, n)
    t = beta[:, None]

    def step(i, c):
        pred, cur = c
        j = top - i                        # hop position of cur
        active = hops >= j
        cand = nbr[cur]                    # (N, K)
        ok = (wn[cur] >= t) & (table[j - 1][cand] >= t)
        u = jnp.min(jnp.where(ok, cand, n), axis=1)
        rows = jnp.where(active, ids, n)   # out of range -> dropped
        pred = pred.at[rows, cur].set(u.astype(jnp.int32), mode="drop")
        return pred, jnp.where(active, u, cur)

    pred0 = jnp.full((n, n), -1, jnp.int32)
    pred, _ = lax.fori_loop(0, top, step, (pred0, ids))
    return pred


def widest_routes_from(llt, src) -> SourceRoutes:
    """Best route from ``src`` to every destination: max-min lifetime, then fewest hops.

    A single predecessor tree cannot hold these routes: with links s-x (1 s),
    s-a, a-b, b-x (10 s each) and x-y (1 s), the best route to x is s-a-b-x but the
    best (fewest-hop) route to y is s-x-y. So this returns one predecessor row per
    destination. Method: a hop-layered (max, min) Bellman-Ford over a neighbour table
    (``beta_h(v)`` = best bottleneck within h hops; its fixed point is the lifetime,
    and the last h at which it rose is the hop count), then exact backtracking of all
    destinations at once. Cost O(N^2) to build the neighbour table plus O(H N K), with
    H the largest hop count and K the largest node degree.

    Args:
      llt: (N, N) symmetric link lifetimes, seconds (see :func:`route_lifetimes`).
      src: source node id, integer in [0, N).

    Returns:
      :class:`SourceRoutes` ``(lifetime, hops, pred)`` as NumPy arrays. Routes agree
      with :func:`widest_route` (same tie-break: lowest node ids, hop by hop from the
      destination).

    Raises:
      ValueError: naming the argument, for a bad matrix or ``src`` out of range.
    """
    x = validate_llt(llt)
    n = x.shape[0]
    src = check_node(src, n, "src")
    ids = jnp.arange(n)
    xo = jnp.where(ids[:, None] == ids[None, :], jnp.zeros((), x.dtype), x)  # no self links
    degree = max(1, int(jnp.max(jnp.sum(xo > 0, axis=1))))
    k = min(n, 1 << (degree - 1).bit_length())   # a power of 2 bounds recompiles
    wn, nbr = lax.top_k(xo, k)          # (N, K): neighbours by row, 0-weight padding
    beta, hops = _hop_layers(nbr, wn, src)
    top = int(jnp.max(hops))
    layers = 1 << max(1, top).bit_length()      # > top: a power of 2 bounds recompiles
    pred = _backtrack(nbr, wn, src, beta, hops, jnp.int32(top), layers)
    return SourceRoutes(np.asarray(beta), np.asarray(hops), np.asarray(pred))


def route_from_predecessors(pred, src, dst) -> np.ndarray:
    """Rebuild the route ``src .. dst`` from predecessors.

    Args:
      pred: (N,) predecessor array (``pred[v]`` = node before v, -1 for none), or the
        (N, N) per-destination rows of :attr:`SourceRoutes.pred` (row ``dst`` is used).
      src: source node id.
      dst: destination node id.

    Returns:
      int64 NumPy array of node ids from ``src`` to ``dst``; ``[src]`` when equal;
      empty when ``dst`` is not reached.

    Raises:
      ValueError: for a bad shape, a node id out of range, or a predecessor cycle.
    """
    p = np.asarray(pred)
    if p.ndim not in (1, 2) or (p.ndim == 2 and p.shape[0] != p.shape[1]):
        raise ValueError(f"pred: expected shape (N,) or (N, N), got {p.shape}")
    n = p.shape[-1]
    src = check_node(src, n, "src")
    dst = check_node(dst, n, "dst")
    if p.ndim == 2:
        p = p[dst]
    route = [dst]
    node = dst
    while node != src:
        node = int(p[node])
        if node < 0:
            return np.zeros(0, np.int64)
        if node >= n or len(route) > n:
            raise ValueError("pred: not a predecessor array (id out of range or a cycle)")
        route.append(node)
    return np.array(route[::-1], np.int64)


# --------------------------------------------------------------------------- one route

def route_lifetime(route, llt) -> float:
    """Remaining lifetime of a given route under a (new) LLT matrix.

    ``min over consecutive links (r_i, r_{i+1}) of LLT[r_i, r_{i+1}]``: the report's
    recomputation when a UAV changes trajectory. Only the route's entries are read
    and checked (O(len(route))), so this is cheap to call after every update.

    Args:
      route: sequence of node ids (e.g. from :func:`widest_route`).
      llt: (N, N) link lifetimes, seconds, at the current time.

    Returns:
      Seconds, as a float: 0.0 if a link on the route is missing (LLT 0) or the
      route is empty; inf for a single-node route. A repeated node (``r_i ==
      r_{i+1}``) is a zero-length step and does not limit the lifetime.

    Raises:
      ValueError: naming the argument, for a non-square matrix, a node id out of
        range, or a NaN/negative LLT on the route.
    """
    x = as_float_matrix(llt)
    n = x.shape[0]
    r = np.asarray(route)
    if r.ndim != 1:
        raise ValueError(f"route: expected a 1-D sequence of node ids, got shape {r.shape}")
    if r.size == 0:
        return 0.0
    if not (np.issubdtype(r.dtype, np.integer) and not np.issubdtype(r.dtype, np.bool_)):
        raise ValueError(f"route: expected integer node ids, got dtype {r.dtype}")
    if r.min() < 0 or r.max() >= n:
        raise ValueError(f"route: node ids must be in [0, {n}); got {r.min()}..{r.max()}")
    if r.size == 1:
        return math.inf
    a, b = r[:-1], r[1:]
    w = np.asarray(x[a, b])
    if not np.all(w >= 0):
        raise ValueError("llt: LLT values on the route must be >= 0 seconds and not NaN")
    w = np.where(a == b, np.inf, w)
    return float(w.min())
