"""Max-min routes: the longest-lived route between UAVs, from an LLT matrix.

A route R from ``s`` to ``d`` lives as long as its weakest link, so the report
selects ``R* = argmax_R min_{l in R} LLT_l`` (the widest, or bottleneck, path).
A link exists where ``LLT > 0``. Among routes with the same lifetime we return
the one with the fewest hops.

The all-pairs matrix is a range-minimum table over an order of the nodes. Two
orders have the property: Prim's order for the *maximum* spanning tree, with
``w_k`` the key (best link into the tree) at which ``v_k`` joined, and the leaf
order of the Kruskal reconstruction tree of the maximum spanning forest, with
``w_k`` the merge lifetime between consecutive leaves
(:mod:`llt_jax.routing.forest`). In either, for ``i < j``

    B[v_i, v_j] = min(w_{i+1}, ..., w_j)

(for Prim, an out-cut argument gives ``<=``; every key taken between a node's
parent and the node is at least the node's own key, which gives ``>=``; for
Kruskal, every component of the links with ``LLT >= t`` is a contiguous run of
leaves). A swarm's LLT graph has ~5N links, not N^2, so from ``FOREST_MIN_N``
UAVs the sparse route is the default: one pass over the matrix lists the links
(and checks them), Boruvka and the Kruskal order take O(K log N) and ~O(N);
dense Prim (N dependent steps of O(N)) remains for small N, dense graphs and
under ``jax.jit``. The fill writes each row
once, a block of 64 positions at a time (a range minimum splits into an
in-block suffix, whole blocks, and an in-block prefix), with no transpose of the
N x N matrix. A key of 0 means no link into the tree: the node starts a new
component and the minimum across it is 0.

Units: seconds for lifetimes; node ids are row indices of the LLT matrix.
Precision follows the input dtype (float64 needs ``jax_enable_x64``).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .checks import (SYMMETRY_ATOL, SYMMETRY_RTOL, as_float_matrix, is_tracer, raise_for_flags,
                     value_flags)
from .forest import spanning_order

__all__ = ["route_lifetimes", "bottleneck_matrix", "argmax_first", "matrix_links"]


def argmax_first(key):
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
        v, wv = argmax_first(key)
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


def bottleneck_matrix(x):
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


#: Below this N dense Prim is faster than listing links (fixed costs of the forest).
FOREST_MIN_N = 1024
#: Dense Prim when more than this share of the N^2 / 8 eight-entry words of the matrix
#: hold a link (measured crossover: ~N / 40 links per row in a random-order swarm).
PRIM_WORD_SHARE = 0.2


def matrix_links(x: np.ndarray, validate: bool = True, max_words: float = np.inf):
    """The links ``(i, j, LLT)``, i < j, of an LLT matrix in one pass, with its checks.

    The nonzero mask is read 8 entries (one 64-bit word) at a time, so the scan costs
    little more than the comparison. Every NaN, negative or asymmetric entry is
    nonzero on at least one side, so checking the listed entries against their
    transposes is the whole of :func:`llt_jax.validate_llt` (same messages, same
    tolerance).

    Args:
      x: (N, N) float NumPy array.
      validate: raise for NaN, negative or asymmetric entries.
      max_words: give up (return None, nothing checked) above this many nonzero words.

    Returns:
      ``(lo, hi, w)`` NumPy arrays (row-major order; ``w`` from the upper triangle), or
      None.

    Raises:
      ValueError: naming ``llt``, as :func:`llt_jax.validate_llt`.
    """
    n = x.shape[0]
    flat = (x != 0).reshape(-1)
    m = flat.size // 8 * 8
    hot = np.flatnonzero(flat[:m].view(np.uint64))
    if hot.size > max_words:
        return None
    r, c = np.nonzero(flat[:m].reshape(-1, 8)[hot])
    idx = np.concatenate([hot[r] * 8 + c, np.flatnonzero(flat[m:]) + m])
    i, j = np.divmod(idx, n)
    v = x.reshape(-1)[idx]
    if validate:
        off = i != j
        a, b = v[off], x[j[off], i[off]]
        # the tolerance of llt_jax.routing.checks (inf == inf; inf vs finite differs)
        with np.errstate(invalid="ignore"):
            tol = SYMMETRY_ATOL + SYMMETRY_RTOL * np.minimum(np.abs(a), np.abs(b))
            asym = (a != b) & ~(np.abs(a - b) <= tol)
        raise_for_flags(np.any(~(v >= 0)), np.any(asym), "llt")
    keep = (i < j) & (v > 0)
    return i[keep], j[keep], v[keep]


def route_lifetimes(llt, *, validate: bool = True) -> jax.Array:
    """Lifetime of the best route between every pair of UAVs.

    ``B[i, j] = max over routes R from i to j of min_{l in R} LLT_l``, the max-min
    (bottleneck) value. In the leaf order of the maximum spanning forest's Kruskal
    reconstruction tree (or in Prim's order) the bottleneck is a range minimum,
    ``B[v_i, v_j] = min(w_{i+1}, ..., w_j)``, which fills the matrix in O(N^2) with
    row writes only; a ``w`` of 0 starts a new component, and the minimum across it
    is 0.

    Eager calls list the K links in one pass over the matrix (checking it on the way)
    and build the forest from them (:func:`llt_jax.route_forest`'s algorithm,
    O(K log N)) while a helper thread touches the fresh output buffer (page faults, a
    large share of the time for big N). Where dense Prim (N steps of O(N)) is faster,
    below ``FOREST_MIN_N`` UAVs or with more than about N / 40 links per row
    (``PRIM_WORD_SHARE``), Prim runs, with the checks on the helper thread. Under
    ``jax.jit`` the Prim computation traces into the caller's program (checks
    skipped). Every way gives the same matrix.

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
    x = as_float_matrix(llt)
    n = x.shape[0]
    if n == 0:
        return jnp.zeros((0, 0), x.dtype)
    if is_tracer(x):
        return bottleneck_matrix(x)
    buf = _on_side_thread(_touched_like_jit, x)
    links = None
    if n >= FOREST_MIN_N:
        try:
            links = matrix_links(np.asarray(x), validate, PRIM_WORD_SHARE * n * n / 8)
        except ValueError:
            buf.result()
            raise
    if links is None:                                   # small or dense graph: Prim
        flags = _on_side_thread(value_flags, x) if validate else None
        order, w = _prim_order_jit(x)
        out = _fill_jit(buf.result(), order, w)
        if flags is not None:
            raise_for_flags(*flags.result(), "llt")
        return out
    order, w, _, _ = spanning_order(*links, n)
    return _fill_jit(buf.result(), jnp.asarray(order, jnp.int32), jnp.asarray(w, x.dtype))

