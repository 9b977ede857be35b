"""Differentiable max-min route lifetimes: gradients through the bottleneck links.

A route lives as long as its weakest link, and the max-min route
lifetime B_sd = max_R min_{l in R} LLT_l (:mod:`llt_jax.routing.dense`) is piecewise
equal to one link's lifetime: its gradient is that of the bottleneck link of
a best route. Where that link is unique (generic) this is the derivative.
Where best routes with different bottleneck links tie exactly (e.g. a relay
placed symmetrically, or at a max-min optimum) B is not differentiable; a
fixed order on links picks one best route (:func:`bottleneck_links`) and the
gradient of its weakest link is returned: a one-sided derivative along the
directions that keep that route best, i.e. a subgradient (one active piece).

Units: seconds; gradients are those of the LLT entries they pass through.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .checks import validate_llt
from .dense import route_lifetimes

__all__ = ["bottleneck_links", "differentiable_route_lifetimes", "differentiable_route_lifetime"]


@jax.jit
def _link_ranks(x):
    """Ranks 1..K of the K links (x > 0, each counted once as k < l) in the total order
    (lifetime, then flat index k * n + l), as a symmetric float matrix (0 = no link);
    also the sorted flat indices and the number of non-links ahead of the first link."""
    n = x.shape[0]
    rows = jax.lax.broadcasted_iota(jnp.int32, (n, n), 0)
    cols = jax.lax.broadcasted_iota(jnp.int32, (n, n), 1)
    flat = jnp.where((rows < cols) & (x > 0), x, -1.0).reshape(-1)
    order = jnp.argsort(flat, stable=True).astype(jnp.int32)
    skip = jnp.sum(flat < 0, dtype=jnp.int32)
    pos = jnp.zeros(flat.shape, jnp.int32).at[order].set(jnp.arange(flat.shape[0],
                                                                    dtype=jnp.int32))
    rank = jnp.where(flat >= 0, pos - skip + 1, 0).astype(jnp.result_type(float))
    rank = rank.reshape(n, n)
    return rank + rank.T, order, skip


@jax.jit
def _decode_links(x, best_rank, order, skip):
    n = x.shape[0]
    eye = jnp.eye(n, dtype=bool)
    r = best_rank.astype(jnp.int32)
    c = order[jnp.clip(r - 1 + skip, 0, order.shape[0] - 1)]
    k, l = c // n, c % n
    valid = ~eye & (best_rank > 0) & jnp.isfinite(x[k, l])
    links = jnp.stack([jnp.where(valid, k, -1), jnp.where(valid, l, -1)], -1)
    return links, eye | (best_rank > 0)


def _bottleneck_of(llt):
    """(links (N, N, 2), connected (N, N) bool) for the concrete or traced matrix."""
    x = validate_llt(jax.lax.stop_gradient(jnp.asarray(llt)))
    if x.shape[0] == 0:
        return jnp.zeros((0, 0, 2), jnp.int32), jnp.zeros((0, 0), bool)
    rank, order, skip = _link_ranks(x)
    return _decode_links(x, route_lifetimes(rank, validate=False), order, skip)


def bottleneck_links(llt) -> jax.Array:
    """The weakest link of a best (max-min) route between every pair of UAVs.

    Ties are broken by a strict total order on links, (lifetime, then index
    k * N + l): the max-min routes under that order (from
    :func:`llt_jax.route_lifetimes` run on the links' ranks) are best
    routes for the lifetimes too (max-min commutes with increasing maps, and
    the refinement only splits ties), and each has one weakest link. So the
    link returned is exactly the bottleneck of a best simple route, ties
    included; with distinct lifetimes it is the unique one.

    Args:
      llt: (N, N) symmetric link lifetimes, s (LLT > 0 is a link). Checked
        with :func:`llt_jax.validate_llt` when not traced.

    Returns:
      (N, N, 2) int32 (k, l), k < l; -1 on the diagonal, where there is no
      route and where the route lifetime is +inf. Not differentiable
      (integers). Ranks are exact in float32 up to 2^24 links.
    """
    return _bottleneck_of(llt)[0]


def differentiable_route_lifetimes(llt) -> jax.Array:
    """All-pairs max-min route lifetimes with gradients through the bottleneck links.

    Same values as :func:`llt_jax.route_lifetimes` (B_ij = max_R
    min_{l in R} LLT_l, +inf on the diagonal, 0 without a route), written as
    B_ij = LLT[bottleneck link of (i, j)] so that ``jax.grad`` / ``jax.jvp`` /
    ``jax.jit`` see dB_ij = dLLT_kl. At ties between bottleneck links of
    equal lifetime this is a subgradient (see the module docstring).

    Args:
      llt: (N, N) symmetric link lifetimes, s, e.g. from ``lifetime_matrix``
        (differentiable with respect to the swarm).

    Returns:
      (N, N) route lifetimes, s.
    """
    x = jnp.asarray(llt)
    links, connected = _bottleneck_of(x)
    k, l = links[..., 0], links[..., 1]
    ok = k >= 0
    picked = x[jnp.where(ok, k, 0), jnp.where(ok, l, 0)]
    # no bottleneck link: +inf (diagonal, or a route of links that never break), or 0
    return jnp.where(ok, picked, jnp.where(connected, jnp.inf, 0.0).astype(x.dtype))


def differentiable_route_lifetime(route, llt) -> jax.Array:
    """Lifetime of a given route, min over its links of LLT, differentiable.

    The differentiable counterpart of :func:`llt_jax.route_lifetime`
    for a fixed route, e.g. the one :func:`llt_jax.widest_route`
    returns: d min_l LLT_l = dLLT of the weakest link (links tied at the
    minimum share the gradient equally, a subgradient).

    Args:
      route: sequence of node ids (static integers).
      llt: (N, N) link lifetimes, s.

    Returns:
      Scalar, s: 0 for an empty route, +inf for a single node; a repeated
      node (r_k == r_{k+1}) does not limit the lifetime.
    """
    x = jnp.asarray(llt)
    r = np.asarray(route, dtype=np.int64).reshape(-1)
    if r.size == 0:
        return jnp.zeros((), x.dtype)
    if r.size == 1:
        return jnp.full((), jnp.inf, x.dtype)
    a, b = r[:-1], r[1:]
    return jnp.min(jnp.where(jnp.asarray(a == b), jnp.inf, x[a, b]))
