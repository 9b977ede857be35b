"""Straight-line link expiration time (LET): what routing protocols that assume straight
flight predict.

Su, Lee and Gerla (2001) predict how long a link lasts from the two UAVs' current
positions and velocity vectors, assuming both keep flying straight at constant
velocity. With D = p_i - p_j and W = v_i - v_j the distance is |D + W t|, and the link
expires at the larger root of

    |W|^2 t^2 + 2 (D . W) t + |D|^2 - r^2 = 0,

taken in the form without cancellation (for D . W > 0 the root is
-(|D|^2 - r^2) / (D . W + sqrt(...)), the other form otherwise). Su, Lee and Gerla write
it in the plane; here D and W are the full 3-D vectors (velocity
(V cos psi, V sin psi, vz)), so that on straight flight it is exactly the link lifetime
of :func:`llt_jax.lifetime_matrix`, which also uses the 3-D distance. The LET is 0 for
a pair not in range (|D| >= r), +inf when W = 0, and +inf when it lies beyond
``horizon`` (as the LLT engine reports unbroken links).

Functions here take NumPy or JAX arrays and return NumPy (host-sized, vectorised over
pairs); they never import JAX at module import time.
"""

from __future__ import annotations

import math

import numpy as np

from ..engine.options import host_pairs, host_ranges
from ..limits import check_number

__all__ = ["expiration_time", "straight_velocities", "let_pairs", "let_matrix"]


def expiration_time(d, w, r, horizon=math.inf) -> np.ndarray:
    """Larger root of |d + w t|^2 = r^2: the straight-line link expiration time.

    Args:
      d: (..., 3) relative positions p_i - p_j, m.
      w: (..., 3) relative velocities v_i - v_j, m/s.
      r: range, m (broadcast against the leading shape).
      horizon: s; times beyond it are +inf.

    Returns:
      (...) float64 NumPy array, s: 0 where |d| >= r (not linked), +inf where w = 0 or
      the root lies beyond ``horizon``.
    """
    d = np.asarray(d, np.float64)
    w = np.asarray(w, np.float64)
    r = np.asarray(r, np.float64)
    qa = np.sum(w * w, -1)
    qb = np.sum(d * w, -1)                      # half the linear coefficient
    qc = np.sum(d * d, -1) - r * r
    linked = qc < 0
    moving = qa > 0
    root = np.sqrt(np.maximum(qb * qb - qa * qc, 0.0))   # > |qb| when linked
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(qb <= 0, (root - qb) / np.where(moving, qa, 1.0),
                     -qc / np.where(qb + root > 0, qb + root, 1.0))
    t = np.where(moving, t, np.inf)
    t = np.where(t > horizon, np.inf, t)
    return np.where(linked, t, 0.0)


def straight_velocities(swarm) -> np.ndarray:
    """(N, 3) velocity vectors (V cos psi, V sin psi, vz), m/s, of a swarm's current
    states: the straight-line extrapolation that LET assumes."""
    v = np.asarray(swarm.speed, np.float64)
    psi = np.asarray(swarm.heading, np.float64)
    return np.stack([v * np.cos(psi), v * np.sin(psi),
                     np.asarray(swarm.climb_rate, np.float64)], -1)


def _horizon(horizon) -> float:
    return check_number("horizon", horizon, low=0, low_open=True, allow_inf=True, unit="s")


def _checked(swarm):
    from ..swarm import validate_swarm

    validate_swarm(swarm)
    return np.asarray(swarm.position, np.float64), straight_velocities(swarm)


def let_pairs(swarm, pairs, comm_range, horizon=math.inf) -> np.ndarray:
    """Straight-line expiration times of given pairs of a swarm.

    Args:
      swarm: a :class:`llt_jax.Swarm` (its curvature is ignored: LET assumes straight
        flight along the current heading).
      pairs: (P, 2) integer UAV rows.
      comm_range: m, a scalar or one per UAV (r_ij = min(r_i, r_j)).
      horizon: s; times beyond it are +inf (default: no horizon).

    Returns:
      (P,) float64 NumPy array, s (:func:`expiration_time`); +inf for a pair (i, i).

    Raises:
      ValueError: a bad swarm, pair array, range or horizon, naming it.
    """
    p, v = _checked(swarm)
    n = p.shape[0]
    r = host_ranges(comm_range, n)
    pr = host_pairs(pairs, n)
    i, j = pr[:, 0], pr[:, 1]
    out = expiration_time(p[i] - p[j], v[i] - v[j], np.minimum(r[i], r[j]), _horizon(horizon))
    return np.where(i == j, np.inf, out)


def let_matrix(swarm, comm_range, horizon=math.inf) -> np.ndarray:
    """(N, N) straight-line expiration times of every pair (symmetric, +inf on the
    diagonal, 0 where not linked); arguments as in :func:`let_pairs`. O(N^2) memory:
    for large swarms use :func:`let_pairs` on :func:`llt_jax.linked_pairs`."""
    p, v = _checked(swarm)
    n = p.shape[0]
    r = host_ranges(comm_range, n)
    out = expiration_time(p[:, None] - p[None, :], v[:, None] - v[None, :],
                          np.minimum(r[:, None], r[None, :]), _horizon(horizon))
    np.fill_diagonal(out, np.inf)
    return out
