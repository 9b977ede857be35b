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
    if terms is not None:
        terms = positive_int("ellipse_terms", terms)
    terms = _checked_terms(swarm, terms, tol)
    a = concrete(swarm.ellipse.semi_major)
    if a is None:
        return terms, None
    rows = np.flatnonzero(np.asarray(a) > 0)
    n = np.shape(a)[0]
    if rows.size == 0:
        return terms, np.zeros(1, np.int32)
    size = _rows_bucket(rows.size)
    if size >= n:   # no saving: every row's series
        return terms, None
    return terms, padded(rows.astype(np.int32), size, rows[0])


def _rows_bucket(count: int) -> int:
    """Padded number of ellipse rows: a multiple of a quarter of :func:`bucket` (four
    compiled sizes per octave; the series costs K x grid work per row, and a power of two
    wasted 35 % of it for a third of 1000 UAVs)."""
    step = max(1, bucket(count) // 4)
    return -(-count // step) * step


#: The last few (axes, tol, K asked) -> K of :func:`_checked_terms`: the proven series
#: bound costs a Riemann sum of 4096 points per ellipse (0.2-0.4 s for 333 ellipses, more
#: than the solve), and a swarm keeps its axes while it flies, so a sequence of calls
#: over its states asks the same question again.
_TERMS_SEEN: dict = {}
_TERMS_KEEP = 16


def _checked_terms(swarm: Swarm, terms, tol):
    """:func:`~llt_jax.ellipse.swarm_terms` (``terms`` None) or ``terms`` checked by
    :func:`~llt_jax.ellipse.check_terms`, remembered for concrete axes and tol."""
    ax = swarm.ellipse
    a, b = concrete(ax.semi_major), concrete(ax.semi_minor)
    t = None if tol is None else concrete(tol)
    key = None
    if a is not None and b is not None and (tol is None or t is not None):
        a, b = np.asarray(a), np.asarray(b)
        key = (a.dtype.str, a.shape, a.tobytes(), b.tobytes(),
               None if t is None else float(t), terms)
        if key in _TERMS_SEEN:
            return _TERMS_SEEN[key]
    if terms is None:
        terms = swarm_terms(swarm, tol)
    else:
        check_terms(swarm, terms, tol)
    if key is not None:
        if len(_TERMS_SEEN) >= _TERMS_KEEP:
            _TERMS_SEEN.pop(next(iter(_TERMS_SEEN)))
        _TERMS_SEEN[key] = terms
    return terms
