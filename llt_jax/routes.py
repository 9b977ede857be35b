"""Max-min routes: the longest-lived route between UAVs, from an LLT matrix.

A route R from ``s`` to ``d`` lives as long as its weakest link, so the report
selects ``R* = argmax_R min_{l in R} LLT_l`` (the widest, or bottleneck, path).
A link exists where ``LLT > 0``. Among routes with the same lifetime we return
the one with the fewest hops.

The engine rests on one fact about Prim's algorithm for the *maximum* spanning
tree. Let Prim add the nodes in the order ``v_0, v_1, ...`` and let ``w_k`` be
the key (best link into the tree) at which ``v_k`` joined. Then for ``i < j``

    B[v_i, v_j] = min(w_{i+1}, ..., w_j),

(an out-cut argument gives ``<=``; every key taken between a node's parent and
the node is at least the node's own key, which gives ``>=``). So the all-pairs
matrix is a range-minimum table of the Prim keys, permuted to node order. Dense
Prim is N dependent steps of O(N) work; the fill writes each row once, a block
of 64 Prim positions at a time (a range minimum splits into an in-block suffix,
whole blocks, and an in-block prefix), with no transpose of the N x N matrix. A
key of 0 means no link into the tree: the node starts a new component and the
minimum across it is 0.

Fewest hops need more than the tree: the tree path has the best lifetime but
not always the fewest hops. ``widest_route`` runs a breadth-first search over
the links with ``LLT >= B[src, dst]``. The single-source form cannot be one
predecessor tree: destinations have different thresholds, and the fewest-hop
route to ``y`` may pass through ``x`` along a route that is not ``x``'s own best
one (see :func:`widest_routes_from`), so it returns one predecessor row per
destination, from a hop-layered (max, min) Bellman-Ford and exact backtracking.

Units: seconds for lifetimes; node ids are row indices of the LLT matrix.
Precision follows the input dtype (float64 needs ``jax_enable_x64``).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = ["route_lifetimes", "widest_route", "fewest_hop_route", "widest_routes_from",
           "SourceRoutes",
           "route_from_predecessors", "route_lifetime", "validate_llt",
           "SYMMETRY_RTOL", "SYMMETRY_ATOL"]

#: Relative tolerance of the symmetry check ``|LLT_ij - LLT_ji| <= atol + rtol min(...)``.
SYMMETRY_RTOL = 1e-5
#: Absolute tolerance of the symmetry check, seconds.
SYMMETRY_ATOL = 1e-6

_TILE = 128   # tile side of the blocked symmetry check


# --------------------------------------------------------------------------- validation

def _is_tracer(x) -> bool:
    return isinstance(x, jax.core.Tracer)


def _as_float_matrix(llt, name: str = "llt") -> jax.Array:
    """Shape and dtype checks (no value checks): a square 2-D real float jax array."""
    if not isinstance(llt, jax.Array):
        try:
            llt = np.asarray(llt)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{name}: expected a square 2-D numeric array ({e})") from None
    shape, dtype = tuple(llt.shape), np.dtype(llt.dtype)
    if len(shape) != 2 or shape[0] != shape[1]:
        raise ValueError(f"{name}: expected a square 2-D array (N, N), got shape {shape}")
    if dtype.kind in "biu":
        dtype = np.dtype(jnp.zeros((), float).dtype)   # default float (float64 under x64)
    elif dtype.kind == "f":
        if dtype.itemsize < 4:
            dtype = np.dtype(np.float32)
    else:
        raise ValueError(f"{name}: expected real numbers (LLT in seconds), got dtype {dtype}")
    return jnp.asarray(llt, dtype=dtype) if llt.dtype != dtype else jnp.asarray(llt)


def _asymmetric(a, b):
    """True where a != b beyond the tolerance (inf == inf is symmetric; inf vs finite is not)."""
    tol = SYMMETRY_ATOL + SYMMETRY_RTOL * jnp.minimum(jnp.abs(a), jnp.abs(b))
    return (a != b) & ~(jnp.abs(a - b) <= tol)


def _symmetry_flag(x):
    """Blocked check of ``x == x.T`` within tolerance: reads tile pairs (I, J), J >= I.

    XLA's CPU transpose of a whole large matrix is slow and cache-hostile; tiles of
    128 x 128 keep both reads in cache. The last tile start is clamped to N - b, so
    tiles overlap instead of needing padding.
    """
    n = x.shape[0]
    b = min(_TILE, n)
    nb = -(-n // b)

    def start(i):
        return jnp.minimum(i * b, n - b)

    def outer(i, flag):
        def inner(j, flag):
            si, sj = start(i), start(j)
            t1 = lax.dynamic_slice(x, (si, sj), (b, b))
            t2 = lax.dynamic_slice(x, (sj, si), (b, b))
            return flag | jnp.any(_asymmetric(t1, t2.T))
        return lax.fori_loop(i, nb, inner, flag)

    return lax.fori_loop(0, nb, outer, jnp.zeros((), bool))


def _bad_value_flag(x):
    return jnp.any(~(x >= 0))    # NaN or negative


@jax.jit
def _value_flags(x):
    return _bad_value_flag(x), _symmetry_flag(x)


def _raise_for_flags(bad, asym, name: str) -> None:
    if bool(bad):
        raise ValueError(f"{name}: LLT values must be >= 0 seconds (0 = no link, inf = never "
                         "breaks) and not NaN; found a negative or NaN entry")
    if bool(asym):
        raise ValueError(f"{name}: LLT matrix must be symmetric (LLT_ij == LLT_ji within "
                         f"rtol={SYMMETRY_RTOL:g}, atol={SYMMETRY_ATOL:g} s); it is not")


def validate_llt(llt, name: str = "llt") -> jax.Array:
    """Check an LLT matrix and return it as a float jax array.

    Args:
      llt: (N, N) link lifetimes, seconds: 0 where no link, +inf where the link never
        breaks. Integer or boolean input is converted to the default float dtype.
      name: argument name used in error messages.

    Returns:
      The matrix as a jax array (float32, or float64 when the input is float64 and
      ``jax_enable_x64`` is on).

    Raises:
      ValueError: naming ``name``, when the array is not square 2-D, not real, has a
        NaN or negative entry, or is not symmetric within ``SYMMETRY_RTOL`` /
        ``SYMMETRY_ATOL``. The diagonal is checked for NaN/negatives but otherwise
        ignored (a node's link to itself is +inf by convention).
    """
    x = _as_float_matrix(llt, name)
    if x.shape[0] and not _is_tracer(x):
        _raise_for_flags(*_value_flags(x), name)
    return x


def _check_node(i, n: int, name: str) -> int:
    """An integer node id in [0, n)."""
    if isinstance(i, (bool, np.bool_)):
        raise ValueError(f"{name}: expected an integer node id in [0, {n}), got {i!r}")
    if isinstance(i, (np.ndarray, jax.Array)) and i.ndim == 0:
        if not np.issubdtype(i.dtype, np.integer):
            raise ValueError(f"{name}: expected an integer node id in [0, {n}), got {i!r}")
        i = int(i)
    if not isinstance(i, (int, np.integer)):
        raise ValueError(f"{name}: expected an integer node id in [0, {n}), got {i!r}")
    i = int(i)
    if not 0 <= i < n:
        raise ValueError(f"{name}: node {i} out of range; expected 0 <= {name} < {n}")
    return i


# --------------------------------------------------------------------------- Prim

def _argmax_first(key):
    """(index, value) of the first maximum of a 1-D array.

    Called once per step of N dependent steps, so its cost on CPU matters: for
    float32, ``lax.top_k(key, 1)`` is one kernel and keeps the lowest index among
    ties; for float64 XLA's top_k is slow, and a max followed by the smallest index
    attaining it (two vectorised reductions) is used. Both beat ``jnp.argmax``,
    whose variadic reduce is scalar code.
    """
    if key.dtype == jnp.float32:
        value, index = lax.top_k(key, 1)
        return index[0].astype(jnp.int32), value[0]
    m = jnp.max(key)
    return jnp.min(jnp.where(key == m, lax.iota(jnp.int32, key.shape[0]), key.shape[0])), m


def _prim_order(x):
    """Dense Prim for the maximum spanning forest, from node 0.

    Returns ``order`` (N,) int32, the nodes in the order they join, and ``w`` (N,),
    the key each joined at (its best link into the tree so far; ``w[0] = inf``,
    0 where a node starts a new component). Keys of tree nodes are held at -1;
    LLT >= 0, so a key of 0 means no link into the tree.
    """
    n = x.shape[0]
    dt = x.dtype
    ids = lax.iota(jnp.int32, n)
    neg = jnp.array(-1, dt)

    def step(k, c):
        key, order, w = c
        v, wv = _argmax_first(key)
        r = lax.dynamic_index_in_dim(x, v, 0, keepdims=False)
        key = jnp.where((key < 0) | (ids == v), neg, jnp.maximum(key, r))
        return key, order.at[k].set(v), w.at[k].set(wv)

    key0 = jnp.zeros(n, dt).at[0].set(jnp.inf)
    _, order, w = lax.fori_loop(0, n, step, (key0, jnp.zeros(n, jnp.int32), jnp.zeros(n, dt)))
    return order, w


_FILL_BLOCK = 64   # rows per block of the bottleneck fill


def _fill(buf, order, w):
    """All-pairs bottleneck matrix from the Prim order: ``B[v_i, v_j] = min(w_{i+1..j})``.

    Rows are produced ``b`` Prim positions at a time and scattered to their node rows
    (every row of ``buf`` is overwritten, so its content does not matter). With the
    positions cut into blocks of ``b``, a range minimum splits into a suffix inside
    the first block, whole blocks in between, and a prefix inside the last, so each
    block of rows is a few (b, N) elementwise ops on vectors precomputed once, plus a
    (b, b) range-minimum table for the pairs inside the block.
    """
    n = order.shape[0]
    dt = w.dtype
    inf = jnp.array(jnp.inf, dt)
    b = min(_FILL_BLOCK, n)
    nb = -(-n // b)
    pad = nb * b - n
    # Padded positions never fall inside a range between two real positions.
    wp = jnp.concatenate([w, jnp.zeros(pad, dt)]).reshape(nb, b)
    pre = lax.cummin(wp, axis=1)                          # min w[block start .. t]
    suf = lax.cummin(wp, axis=1, reverse=True)            # min w[t .. block end]
    sufex = jnp.concatenate([suf[:, 1:], jnp.full((nb, 1), inf)], axis=1)  # w[t+1 .. end]
    ib = lax.iota(jnp.int32, nb)
    between = lax.cummin(jnp.where(ib[None, :] > ib[:, None], suf[:, 0][None, :], inf), axis=1)
    mid = jnp.concatenate([jnp.full((nb, 1), inf), between[:, :-1]], axis=1)
    # mid[c, d] = min of the block minima strictly between blocks c < d (inf if none)

    ids = lax.iota(jnp.int32, n)
    pos = jnp.zeros(n, jnp.int32).at[order].set(ids)      # Prim position of each node
    blk, t_of = pos // b, pos % b
    sufex_n, pre_n = sufex[blk, t_of], pre[blk, t_of]     # per node (column)
    rows_of = jnp.concatenate([order, jnp.full(pad, n, jnp.int32)]).reshape(nb, b)
    tb = lax.iota(jnp.int32, b)

    def block(beta, out):
        early = blk < beta
        # per column: the part of the range outside this block (in-block columns are
        # overwritten below); per row: the part inside it, on the column's side
        col = jnp.where(early, jnp.minimum(sufex_n, mid[:, beta][blk]),
                        jnp.minimum(pre_n, mid[beta][blk]))
        rows = jnp.minimum(col[None, :], jnp.where(early[None, :], pre[beta][:, None],
                                                    sufex[beta][:, None]))
        inner = lax.cummin(jnp.where(tb[None, :] > tb[:, None], wp[beta][None, :], inf), axis=1)
        inner = jnp.minimum(inner, inner.T)               # inf on the diagonal
        node = rows_of[beta]
        rows = rows.at[:, node].set(inner, mode="drop")   # padded ids (n) are dropped
        return out.at[node].set(rows, mode="drop")

    return lax.fori_loop(0, nb, block, buf)


def _bottleneck(x):
    """Traceable all-pairs bottleneck matrix (one computation, no threads)."""
    return _fill(jnp.zeros_like(x), *_prim_order(x))


_prim_order_jit = jax.jit(_prim_order)
_fill_jit = jax.jit(_fill, donate_argnums=0)
_touched_like_jit = jax.jit(jnp.zeros_like)
_POOL: ThreadPoolExecutor | None = None


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(1, thread_name_prefix="llt_jax-routes")
    return _POOL


def _on_side_thread(fn, *args):
    """Run ``fn(*args)`` on the helper thread under the caller's x64 setting (thread-local)."""
    x64 = bool(jax.config.jax_enable_x64)

    def call():
        with jax.enable_x64(x64):
            return jax.block_until_ready(fn(*args))

    return _pool().submit(call)


def route_lifetimes(llt, *, validate: bool = True) -> jax.Array:
    """Lifetime of the best route between every pair of UAVs.

    ``B[i, j] = max over routes R from i to j of min_{l in R} LLT_l``, the max-min
    (bottleneck) value. Dense Prim builds a maximum spanning forest in N steps of
    O(N); in Prim order the bottleneck is a range minimum of the keys,
    ``B[v_i, v_j] = min(w_{i+1}, ..., w_j)``, which fills the matrix in O(N^2) with
    row writes only. A key of 0 (no link into the tree) starts a new component, and
    the minimum across it is 0.

    Eager calls run the input checks and the touching of the fresh output buffer (page
    faults, a large share of the time for big N) on a helper thread while Prim runs;
    under ``jax.jit`` the whole computation traces into the caller's program (checks
    skipped). Either way the result is the same.

    Args:
      llt: (N, N) symmetric link lifetimes, seconds; a link exists where LLT > 0;
        +inf allowed (a link that never breaks). The diagonal is ignored.
      validate: check for NaN, negatives and asymmetry (see :func:`validate_llt`).

    Returns:
      (N, N) jax array in the input's float precision: seconds; +inf on the
      diagonal; 0 between UAVs with no route. Symmetric.

    Raises:
      ValueError: naming ``llt``, for a non-square, non-real, NaN, negative or
        asymmetric matrix.
    """
    x = _as_float_matrix(llt)
    n = x.shape[0]
    if n == 0:
        return jnp.zeros((0, 0), x.dtype)
    if _is_tracer(x):
        return _bottleneck(x)
    buf = _on_side_thread(_touched_like_jit, x)
    flags = _on_side_thread(_value_flags, x) if validate else None
    order, w = _prim_order_jit(x)
    out = _fill_jit(buf.result(), order, w)
    if flags is not None:
        _raise_for_flags(*flags.result(), "llt")
    return out


# --------------------------------------------------------------------------- one pair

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
        v, w = _argmax_first(key)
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
    src = _check_node(src, n, "src")
    dst = _check_node(dst, n, "dst")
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
    src = _check_node(src, n, "src")
    dst = _check_node(dst, n, "dst")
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
    src = _check_node(src, n, "src")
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
    src = _check_node(src, n, "src")
    dst = _check_node(dst, n, "dst")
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
    x = _as_float_matrix(llt)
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
