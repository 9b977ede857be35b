"""The solver's UAV table built from a :class:`~llt_jax.swarm.Swarm`: the in-graph input
check of every row, the neutral stand-in for a row that fails it, the ellipse series
(how many Fourier terms, which rows) and the (F, N) table itself
(:func:`llt_jax.engine.pair.uav_table`, the ellipse rows of
:func:`llt_jax.ellipse.orbit_rows` included).

Shared by every solve entry point (:mod:`llt_jax.engine.solve`, the multi-device and
multi-process forms).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import bucket, padded
from ..ellipse import check_terms, orbit_rows, swarm_terms
from ..motion import kinematics
from ..status import concrete
from ..swarm import Swarm
from .options import positive_int
from .pair import uav_table

__all__ = ["uav_ok", "neutral", "solver_table", "ellipse_terms_of"]


def uav_ok(swarm: Swarm, ranges):
    """(N,) in-graph input check: finite fields, speed >= 0, finite range > 0, and on an
    ellipse 0 < b <= a and a non-zero curvature (its sign is the direction)."""
    finite = jnp.all(jnp.isfinite(swarm.position), -1)
    for f in swarm[1:5]:
        finite = finite & jnp.isfinite(f)
    ok = finite & (swarm.speed >= 0) & jnp.isfinite(ranges) & (ranges > 0)
    if swarm.ellipse is None:
        return ok
    a, b, psi = swarm.ellipse
    on = a > 0
    axes = (jnp.isfinite(a) & jnp.isfinite(b) & jnp.isfinite(psi) & (a >= 0)
            & (~on | ((b > 0) & (b <= a) & (swarm.curvature != 0))))
    return ok & axes


def neutral(swarm: Swarm, ranges, ok):
    """The swarm and ranges with the rows that fail :func:`uav_ok` replaced by a still,
    straight UAV at the origin with range 1 m (finite, no ellipse): the first ``where`` of
    the double-``where`` guard. Their pairs are masked out anyway (NaN, BAD_INPUT), but
    the solver's table is built from every row, and a NaN or a negative semi-minor axis
    there has NaN partial derivatives that would turn the zero cotangents of those pairs
    into NaN gradients under ``jit``; behind the ``where`` they get exactly 0."""
    def clean(a):
        return jnp.where(ok.reshape((-1,) + (1,) * (a.ndim - 1)), a, jnp.zeros((), a.dtype))
    return jax.tree_util.tree_map(clean, swarm), jnp.where(ok, ranges, 1.0)


def solver_table(swarm: Swarm, ranges, terms, rows=None):
    """The solver's (F, N) UAV table, with the ellipse rows when the swarm has ellipses
    (their series computed for ``rows`` alone when given)."""
    orbits = None if swarm.ellipse is None else orbit_rows(swarm, terms, rows)
    return uav_table(kinematics(swarm), ranges, orbits)


def ellipse_terms_of(swarm: Swarm, terms, tol=None):
    """(K, rows) for the swarm's ellipses, (None, None) without: K static, ``terms`` when
    given (an int >= 1, checked against the proven series error when the axes are
    concrete), else chosen from the axes (:func:`llt_jax.ellipse.swarm_terms`) for the
    solver tolerance ``tol``; ``rows`` the indices of the UAVs on ellipses padded to a
    bucket size when the axes are concrete (so only their series are computed), else
    None."""
    if swarm.ellipse is None:
        return None, None
    if terms is None:
        terms = swarm_terms(swarm, tol)
    else:
        terms = positive_int("ellipse_terms", terms)
        check_terms(swarm, terms, tol)
    a = concrete(swarm.ellipse.semi_major)
    if a is None:
        return terms, None
    rows = np.flatnonzero(np.asarray(a) > 0)
    n = np.shape(a)[0]
    if rows.size == 0:
        return terms, np.zeros(1, np.int32)
    if bucket(rows.size) >= n:   # no saving: every row's series
        return terms, None
    return terms, padded(rows.astype(np.int32), bucket(rows.size), rows[0])
