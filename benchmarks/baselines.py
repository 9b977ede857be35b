"""Link-lifetime methods in use today, in plain NumPy: the benchmarks' yardsticks.

* :func:`time_stepping_lifetimes`: move every UAV forward in steps of dt and
  report the first step time at which each pair is out of range.
* :func:`report_taylor_lifetime` / :func:`report_taylor_lifetimes`: the
  report's method: 12-term Taylor series of the arc's cos/sin, the polynomial
  |D(t)|^2 - r^2, its roots by ``numpy.roots``, the smallest positive real one.

Per-UAV fields are in the engine's form (float64 arrays over N UAVs):
``position`` (N, 3) m, ``heading`` (N,) rad CCW from +x (the direction of
motion, for arcs the tangent), ``speed`` (N,) m/s horizontal, ``curvature``
(N,) 1/m signed (+1/R CCW, -1/R CW, 0 straight), ``climb_rate`` (N,) m/s.
An arc's centre is p_xy + (1/kappa) (-sin heading, cos heading) and its angle
about the centre is theta(t) = theta0 + kappa V t.
"""

import math

import numpy as np
from numpy.polynomial import Polynomial

ELEMENT_BUDGET = 1 << 21
"""Pair-steps (or UAV-steps, if more) per NumPy call in :func:`time_stepping_lifetimes`."""


def _tracks(position, heading, speed, curvature, climb_rate):
    """Closed-form motion of N UAVs: a function t (B,) -> positions (B, N, 3)."""
    position = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    n = position.shape[0]
    heading, speed, curvature, climb_rate = (
        np.broadcast_to(np.asarray(x, dtype=np.float64), (n,))
        for x in (heading, speed, curvature, climb_rate))
    arc = curvature != 0
    inverse = np.where(arc, 1.0 / np.where(arc, curvature, 1.0), 0.0)
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=-1)
    center = position[:, :2] + inverse[:, None] * normal
    radius = np.abs(inverse)
    theta0 = np.arctan2(position[:, 1] - center[:, 1], position[:, 0] - center[:, 0])
    omega = curvature * speed

    def at(t):
        t = np.asarray(t, dtype=np.float64)[:, None]
        theta = theta0 + omega * t
        on_arc = center + radius[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=-1)
        on_line = position[:, :2] + (speed * t)[..., None] * direction
        xy = np.where(arc[:, None], on_arc, on_line)
        z = position[:, 2] + climb_rate * t
        return np.concatenate([xy, z[..., None]], axis=-1)

    return at


def _pair_range(comm_range, i, j):
    """r_ij = min(r_i, r_j) for per-UAV ranges, or the scalar range."""
    comm_range = np.asarray(comm_range, dtype=np.float64)
    if comm_range.ndim == 0:
        return np.full(i.shape, float(comm_range))
    return np.minimum(comm_range[i], comm_range[j])


def time_stepping_lifetimes(position, heading, speed, curvature, climb_rate, pairs,
                            comm_range, dt, horizon):
    """Link lifetimes by uniform time stepping, as a naive user computes them.

    At each step t_k = k dt (k = 0, 1, ..., t_k <= horizon) all N positions are
    computed once in closed form, then the distances of the pairs still alive;
    a pair's LLT is the first t_k with d(t_k) >= r (the step time, not a
    refined root, so it lies up to dt late and misses excursions shorter than
    dt). Steps are evaluated in blocks of about :data:`ELEMENT_BUDGET`
    pair-steps (or UAV-steps) per NumPy call; the loop stops once no pair is alive.

    Args:
      position, heading, speed, curvature, climb_rate: per-UAV fields (module
        docstring).
      pairs: (P, 2) int array of UAV indices.
      comm_range: r, m, scalar or (N,) per UAV (a pair uses the min of its two).
      dt: step, s.
      horizon: last time considered, s.

    Returns:
      float64 array (P,): the step time of the first break; 0 where d(0) >= r;
      inf where no step up to the horizon is out of range.
    """
    at = _tracks(position, heading, speed, curvature, climb_rate)
    n = np.shape(position)[0]
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    r2 = _pair_range(comm_range, pairs[:, 0], pairs[:, 1]) ** 2
    lifetimes = np.full(pairs.shape[0], np.inf)
    alive = np.arange(pairs.shape[0])
    last = int(math.floor(horizon / dt + 1e-9))
    k = 0
    while k <= last and alive.size:
        block = int(min(last + 1 - k, max(1, ELEMENT_BUDGET // max(alive.size, n))))
        t = (k + np.arange(block)) * dt
        p = at(t)
        gap = p[:, pairs[alive, 0]] - p[:, pairs[alive, 1]]
        out = np.einsum("bpi,bpi->bp", gap, gap) >= r2[alive]
        broke = out.any(axis=0)
        lifetimes[alive[broke]] = t[out[:, broke].argmax(axis=0)]
        alive = alive[~broke]
        k += block
    return lifetimes


def _taylor_track(position, heading, speed, curvature, climb_rate, terms):
    """(X, Y, Z) of one UAV as Polynomials in t.

    Straight motion is exact (degree 1). On an arc, cos/sin(theta0 + omega t)
    are replaced by their Taylor series about t = 0 truncated to ``terms``
    terms: sum_k omega^k t^k / k! * cos/sin(theta0 + k pi / 2), k < terms.
    """
    x0, y0, z0 = (float(c) for c in position)
    heading, speed, curvature = float(heading), float(speed), float(curvature)
    z = Polynomial([z0, float(climb_rate)])
    if curvature == 0:
        return (Polynomial([x0, speed * math.cos(heading)]),
                Polynomial([y0, speed * math.sin(heading)]), z)
    radius = 1.0 / abs(curvature)
    cx = x0 - math.sin(heading) / curvature
    cy = y0 + math.cos(heading) / curvature
    theta0 = math.atan2(y0 - cy, x0 - cx)
    omega = curvature * speed
    k = np.arange(terms)
    scale = np.cumprod(np.concatenate([[1.0], omega / k[1:]]))  # omega^k / k!
    phase = theta0 + k * math.pi / 2
    x = Polynomial(radius * scale * np.cos(phase)) + cx
    y = Polynomial(radius * scale * np.sin(phase)) + cy
    return x, y, z


def report_taylor_lifetime(a, b, comm_range, terms=12, include_z=False):
    """The report's LLT of one pair: truncated Taylor series and polynomial roots.

    Builds f(t) = Dx(t)^2 + Dy(t)^2 [+ Dz(t)^2] - r^2 from the Taylor tracks of
    both UAVs (exact for straight ones), takes ``numpy.roots`` of f and returns
    the smallest real positive root (|Im| < 1e-6 |root|), the report's "root
    which best approximates" the break.

    Args:
      a, b: mappings with keys ``position`` (3,), ``heading``, ``speed``,
        ``curvature`` and optionally ``climb_rate`` (engine form, module
        docstring).
      comm_range: r, m.
      terms: Taylor terms per cos/sin (the report uses 12).
      include_z: include the altitude difference; the report drops it (False).

    Returns:
      The LLT, s (float): 0.0 if f(0) >= 0, ``math.inf`` if f has no real
      positive root.
    """
    tracks = [_taylor_track(u["position"], u["heading"], u["speed"], u["curvature"],
                            u.get("climb_rate", 0.0), terms) for u in (a, b)]
    axes = 3 if include_z else 2
    f = sum((tracks[0][i] - tracks[1][i]) ** 2 for i in range(axes)) - float(comm_range) ** 2
    if f.coef[0] >= 0:
        return 0.0
    roots = np.roots(f.coef[::-1])
    real = roots.real[(np.abs(roots.imag) < 1e-6 * np.abs(roots)) & (roots.real > 0)]
    return float(real.min()) if real.size else math.inf


def report_taylor_lifetimes(position, heading, speed, curvature, climb_rate, pairs,
                            comm_range, terms=12, include_z=False):
    """:func:`report_taylor_lifetime` for each pair in ``pairs`` (a Python loop).

    Args:
      position, heading, speed, curvature, climb_rate: per-UAV fields.
      pairs: (P, 2) int array of UAV indices.
      comm_range: r, m, scalar or (N,) per UAV (a pair uses the min of its two).
      terms, include_z: as in :func:`report_taylor_lifetime`.

    Returns:
      float64 array (P,) of lifetimes, s.
    """
    position = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    n = position.shape[0]
    fields = dict(position=position, **{
        name: np.broadcast_to(np.asarray(x, dtype=np.float64), (n,))
        for name, x in (("heading", heading), ("speed", speed), ("curvature", curvature),
                        ("climb_rate", climb_rate))})
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    ranges = _pair_range(comm_range, pairs[:, 0], pairs[:, 1])

    def one(i):
        return {name: x[i] for name, x in fields.items()}

    return np.array([report_taylor_lifetime(one(i), one(j), r, terms, include_z)
                     for (i, j), r in zip(pairs, ranges)], dtype=np.float64)
