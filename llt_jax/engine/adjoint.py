"""Derivatives of the solve by the implicit function theorem.

Bisection and certified steps have zero derivative, so the solve carries a custom JVP:
at the crossing g(t*, theta) = |p_i(t*) - p_j(t*)| - r_ij = 0,

    dt*/dtheta = -(dg/dtheta) / (dg/dt),    dg/dt = D.W / |D| at t*.

Only pairs with Status.OK and 0 < t* < inf get a tangent; pairs at 0 or +inf (locally
constant), failed pairs (NaN) and tangential crossings (dg/dt <= 0) get exactly 0,
never NaN (double ``where`` guards at coincident UAVs).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..status import Status
from .queue import solve_queue
from .step import relative_state

__all__ = ["queue_lifetimes"]


def _take(tree, idx):
    return jax.tree_util.tree_map(lambda a: a[idx], tree)


@functools.partial(jax.custom_jvp, nondiff_argnums=(7, 8))
def queue_lifetimes(kin, ranges, qi, qj, count, horizon, tol, lanes, max_steps):
    """:func:`~llt_jax.engine.queue.solve_queue` with the implicit-function JVP.

    Returns (lifetime, status, evaluations), each (P,).
    """
    return solve_queue(kin, ranges, qi, qj, count, horizon, tol, lanes=lanes,
                       max_steps=max_steps)


@queue_lifetimes.defjvp
def _queue_lifetimes_jvp(lanes, max_steps, primals, tangents):
    kin, ranges, qi, qj, count, horizon, tol = primals
    llt, status, evals = queue_lifetimes(kin, ranges, qi, qj, count, horizon, tol, lanes,
                                         max_steps)
    solved = (status == Status.OK) & jnp.isfinite(llt) & (llt > 0)
    t = jnp.where(solved, llt, 0.0)

    def gap(kin, ranges):   # g = |D(t*)| - r_ij, and dg/dt
        D, vi, vj = jax.vmap(relative_state)(_take(kin, qi), _take(kin, qj), t)
        d2 = jnp.sum(D * D, -1)
        # double where: unsolved pairs sit at t = 0, where coincident UAVs have D = 0 and
        # the norm's derivative would turn zero cotangents into NaN in reverse mode
        pos = solved & (d2 > 0)
        d = jnp.where(pos, jnp.sqrt(jnp.where(pos, d2, 1.0)), 0.0)
        rate = jnp.sum(D * (vi - vj), -1) / jnp.where(pos, d, 1.0)
        return d - jnp.minimum(ranges[qi], ranges[qj]), rate

    (_, rate), (dg, _) = jax.jvp(gap, (kin, ranges), (tangents[0], tangents[1]))
    ok = solved & (rate > 0)
    d_llt = jnp.where(ok, -dg / jnp.where(ok, rate, 1.0), 0.0)
    no_tangent = functools.partial(np.zeros, dtype=jax.dtypes.float0)
    return (llt, status, evals), (d_llt, no_tangent(status.shape), no_tangent(evals.shape))
