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
from .pair import distance_rate, pair_of, state_at
from .queue import solve_queue

__all__ = ["queue_lifetimes"]


@functools.partial(jax.custom_jvp, nondiff_argnums=(6, 7))
def queue_lifetimes(table, qi, qj, count, horizon, tol, lanes, max_steps):
    """:func:`~llt_jax.engine.queue.solve_queue` with the implicit-function JVP.

    Returns (lifetime, status, evaluations), each (P,).
    """
    return solve_queue(table, qi, qj, count, horizon, tol, lanes=lanes, max_steps=max_steps)


@queue_lifetimes.defjvp
def _queue_lifetimes_jvp(lanes, max_steps, primals, tangents):
    table, qi, qj, count, horizon, tol = primals
    llt, status, evals = queue_lifetimes(table, qi, qj, count, horizon, tol, lanes, max_steps)
    solved = (status == Status.OK) & jnp.isfinite(llt) & (llt > 0)
    t = jnp.where(solved, llt, 0.0)

    def gap(table):   # g = |D(t*)| - r_ij, and dg/dt
        c = pair_of(table, qi, qj, 0.0)
        s = state_at(c, t)
        d2 = s.dx * s.dx + s.dy * s.dy + s.dz * s.dz
        # double where: unsolved pairs sit at t = 0, where coincident UAVs have D = 0 and
        # the norm's derivative would turn zero cotangents into NaN in reverse mode
        pos = solved & (d2 > 0)
        s = s._replace(dx=jnp.where(pos, s.dx, 1.0), dy=jnp.where(pos, s.dy, 0.0),
                       dz=jnp.where(pos, s.dz, 0.0))
        d, rate = distance_rate(s, c)
        return jnp.where(pos, d, 0.0) - c.r, jnp.where(pos, rate, 0.0)

    (_, rate), (dg, _) = jax.jvp(gap, (table,), (tangents[0],))
    ok = solved & (rate > 0)
    d_llt = jnp.where(ok, -dg / jnp.where(ok, rate, 1.0), 0.0)
    no_tangent = functools.partial(np.zeros, dtype=jax.dtypes.float0)
    return (llt, status, evals), (d_llt, no_tangent(status.shape), no_tangent(evals.shape))
