"""Independent float64 reference for UAVs on ellipses, arcs and straights (NumPy/SciPy only).

This module never imports ``llt_jax``. An elliptical orbit is a dict (build one with
:func:`ellipse_uav`) with keys ``center`` (cx, cy), ``a`` >= ``b`` > 0 (semi-axes, m),
``psi`` (major axis, rad CCW from +x), ``direction`` (+1 CCW, -1 CW), ``speed`` (V, m/s,
constant ground speed), ``phase`` (eccentric anomaly E0 at t = 0), ``altitude`` (m at
t = 0) and ``climb`` (m/s). Its track is

    p(E) = c + a cos E u + b sin E v,   u = (cos psi, sin psi), v = (-sin psi, cos psi),

walked by arc length: s(t) = s(E0) + direction V t, E(t) = s^-1(s(t)), with
s(E) = a (E(E - pi/2 | m) + E(m)) (``scipy.special.ellipeinc`` / ``ellipe``,
m = 1 - (b/a)^2), the arc length from the vertex c + a u counter-clockwise. The inverse
is a Newton iteration on ``ellipeinc`` started from a cubic Hermite interpolant of
E(s) (nodes s(E_k) on a fine uniform grid of E, slopes dE/ds = 1/|p'(E)|); the slow
scalar ``brentq`` inverse :func:`ref_anomaly` checks it. No Fourier series anywhere.

Arcs and straights are the report-style dicts of :mod:`reference` (centre/angle form).
The link lifetime is the first crossing of the 3-D distance, found by dense sampling
(the distance moves <= 2 cm between samples) and ``brentq`` refinement.
"""

import functools
import math
from typing import NamedTuple

import numpy as np
from scipy import optimize, special

import reference as ref

SAMPLE_SPACING = 0.02
"""Bound (m) on how far a pair's distance can move between two samples."""

CHUNK = 1 << 16
"""Samples evaluated per NumPy call while sampling a pair's distance."""

TABLE = 4096
"""Intervals of the half-lap table of s(E) behind the Hermite start of the inverse."""


# --------------------------------------------------------------------------- arc length

def ref_arc(a, b, e):
    """Arc length from the vertex (a, 0), CCW, at eccentric anomaly e (any real)."""
    m = 1.0 - (b / a) ** 2
    return a * (special.ellipeinc(e - math.pi / 2, m) + special.ellipe(m))


def ref_perimeter(a, b):
    """Perimeter 4 a E(m), m."""
    return 4.0 * a * special.ellipe(1.0 - (b / a) ** 2)


def ref_anomaly(a, b, s):
    """Eccentric anomaly at arc length s: brentq on ellipeinc over one half lap (slow)."""
    half = ref_perimeter(a, b) / 2
    out = []
    for si in np.atleast_1d(s):
        n = math.floor(si / half)
        rest = si - n * half
        e = optimize.brentq(lambda x: ref_arc(a, b, x) - rest, -1e-9, math.pi + 1e-9,
                            xtol=1e-15, rtol=1e-15)
        out.append(e + n * math.pi)
    return np.array(out)


def ref_positions(o, t):
    """(T, 3) positions of one orbit dict at times t (float64), by :func:`ref_anomaly`."""
    a, b = o["a"], o["b"]
    s = ref_arc(a, b, o["phase"]) + o["direction"] * o["speed"] * np.asarray(t, float)
    e = ref_anomaly(a, b, s)
    u = np.array([math.cos(o["psi"]), math.sin(o["psi"])])
    v = np.array([-u[1], u[0]])
    xy = np.asarray(o["center"]) + np.outer(a * np.cos(e), u) + np.outer(b * np.sin(e), v)
    z = o["altitude"] + o["climb"] * np.asarray(t, float)
    return np.column_stack([xy, np.atleast_1d(z)])


def _speed_along(a, b, e):
    """|dp/dE| = sqrt(a^2 sin^2 E + b^2 cos^2 E), m/rad."""
    return np.hypot(a * np.sin(e), b * np.cos(e))


@functools.lru_cache(maxsize=64)
def _half_lap(a, b):
    """Nodes E_k (uniform on [0, pi]), s(E_k), dE/ds at E_k and the half perimeter."""
    e = np.linspace(0.0, math.pi, TABLE + 1)
    s = ref_arc(a, b, e)
    s[0] = 0.0
    half = ref_perimeter(a, b) / 2
    s[-1] = half
    return e, s, 1.0 / _speed_along(a, b, e), half


def anomaly(a, b, s, newton=2):
    """Eccentric anomaly E(s) at arc lengths s (vectorised).

    A cubic Hermite interpolant of E(s) on the half-lap table (about 1e-11 rad for
    b/a >= 0.3), then ``newton`` Newton steps on s(E) - s with ``ellipeinc``
    (quadratic: 2 steps reach rounding). ``newton=0`` is the fast table inverse used
    for dense sampling.
    """
    a, b = float(a), float(b)
    s = np.asarray(s, dtype=np.float64)
    e_k, s_k, slope, half = _half_lap(a, b)
    turns = np.floor(s / half)
    rest = s - turns * half
    k = np.clip(np.searchsorted(s_k, rest, side="right") - 1, 0, TABLE - 1)
    h = s_k[k + 1] - s_k[k]
    x = (rest - s_k[k]) / h
    x2, x3 = x * x, x * x * x
    m0, m1 = h * slope[k], h * slope[k + 1]
    e = ((2 * x3 - 3 * x2 + 1) * e_k[k] + (x3 - 2 * x2 + x) * m0
         + (3 * x2 - 2 * x3) * e_k[k + 1] + (x3 - x2) * m1)
    for _ in range(newton):
        e = e - (ref_arc(a, b, e) - rest) / _speed_along(a, b, e)
    return e + turns * math.pi


# --------------------------------------------------------------------------- UAVs

def ellipse_uav(center, a, b, psi, direction, speed, phase, altitude=0.0, climb=0.0):
    """A checked elliptical orbit dict (see the module doc)."""
    a, b = float(a), float(b)
    if not (a > 0 and 0 < b <= a):
        raise ValueError(f"expected 0 < b <= a, got a = {a}, b = {b}")
    if direction not in (-1, 1):
        raise ValueError(f"direction must be +1 or -1, got {direction}")
    return dict(center=np.array(center, dtype=np.float64).reshape(2), a=a, b=b,
                psi=float(psi), direction=int(direction), speed=float(speed),
                phase=float(phase), altitude=float(altitude), climb=float(climb))


def is_ellipse(u):
    """True for an orbit dict, False for a :mod:`reference` arc / straight dict."""
    return "a" in u


def ellipse_from_row(position, heading, direction, a, b, psi, speed, climb=0.0):
    """The orbit of a UAV at ``position`` flying along ``heading`` on the ellipse (a, b, psi).

    The unit tangent in the flight direction at E is d (-a sin E, b cos E) / |p'(E)| in
    the ellipse's frame, so (sin E, cos E) is parallel to
    (-d cos(h - psi) / a, d sin(h - psi) / b); the centre is p - a cos E u - b sin E v.
    """
    p = np.asarray(position, dtype=np.float64)
    local = heading - psi
    e0 = math.atan2(-direction * math.cos(local) / a, direction * math.sin(local) / b)
    u = np.array([math.cos(psi), math.sin(psi)])
    v = np.array([-u[1], u[0]])
    c = p[:2] - a * math.cos(e0) * u - b * math.sin(e0) * v
    return ellipse_uav(c, a, b, psi, direction, speed, e0, p[2], climb)


def ellipse_positions(o, t, newton=2):
    """(T, 3) positions of an orbit at times t by the arc-length inverse :func:`anomaly`."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    a, b = o["a"], o["b"]
    s = float(ref_arc(a, b, o["phase"])) + o["direction"] * o["speed"] * t
    e = anomaly(a, b, s, newton)
    ca, sa = math.cos(o["psi"]), math.sin(o["psi"])
    x, y = a * np.cos(e), b * np.sin(e)
    out = np.empty((t.size, 3))
    out[:, 0] = o["center"][0] + ca * x - sa * y
    out[:, 1] = o["center"][1] + sa * x + ca * y
    out[:, 2] = o["altitude"] + o["climb"] * t
    return out


def positions(u, t, newton=2):
    """(T, 3) positions of any UAV (orbit dict or :mod:`reference` dict) at times t."""
    return ellipse_positions(u, t, newton) if is_ellipse(u) else ref.positions(u, t)


def advanced(u, t0):
    """The same UAV described at time t0 (its state then, for a time-shift check)."""
    p = positions(u, [t0])[0]
    if is_ellipse(u):
        s = float(ref_arc(u["a"], u["b"], u["phase"])) + u["direction"] * u["speed"] * t0
        return dict(u, phase=float(anomaly(u["a"], u["b"], s)), altitude=float(p[2]))
    if u["state"] == 0:
        return ref.uav(p, 0, u["speed"], heading=u["heading"], climb_rate=u["climb_rate"])
    return ref.uav(p, u["state"], u["speed"], center=u["center"], radius=u["radius"],
                   climb_rate=u["climb_rate"])


def speed_bound(u):
    """|velocity| of a UAV, m/s: sqrt(V^2 + vz^2) (constant on every track here)."""
    return math.hypot(u["speed"], u["climb"] if is_ellipse(u) else u["climb_rate"])


def distance(a, b, t, newton=2):
    """3-D distance |p_a(t) - p_b(t)|, m."""
    return np.linalg.norm(positions(a, t, newton) - positions(b, t, newton), axis=1)


# --------------------------------------------------------------------------- crossings

class Crossing(NamedTuple):
    """First range crossing of a pair (see :func:`first_crossing`)."""

    time: float    # s: 0 if d(0) >= r, inf if none within the horizon
    rate: float    # d'(time), m/s (central difference; nan unless time is finite > 0)
    peak: float    # largest sampled local maximum of d - r before ``time`` (with d(horizon)
    #                when inf; d(0) - r when 0), m: how near the pair came to an earlier break


def first_crossings(uavs, comm_range, horizon, pairs=None, spacing=SAMPLE_SPACING):
    """First t in [0, horizon] with |p_i(t) - p_j(t)| >= r_ij for pairs of a swarm.

    Dense sampling on one time grid t_k = k dt shared by every pair, with
    max over the pairs of (|v_i| + |v_j|) dt <= ``spacing`` (positions by the fast table
    inverse, ~1e-10 m), then ``brentq`` (xtol 1e-12) on the Newton-exact distance in the
    first sample interval where d - r changes sign. An excursion beyond r is missed only
    if it lasts less than dt (~0.25 ms at 80 m/s), i.e. pokes out by well under 1 mm.

    Args:
      uavs: list of UAV dicts (orbit dicts or :mod:`reference` dicts).
      comm_range: r, m, a scalar or one per UAV (r_ij = min(r_i, r_j)).
      horizon: s.
      pairs: list of (i, j); default every i < j.

    Returns:
      dict (i, j) -> :class:`Crossing`.
    """
    n = len(uavs)
    ranges = np.broadcast_to(np.asarray(comm_range, dtype=np.float64), (n,))
    if pairs is None:
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    out = {}
    active = []
    for i, j in pairs:
        r = min(ranges[i], ranges[j])
        d0 = float(distance(uavs[i], uavs[j], [0.0])[0])
        if d0 >= r:
            out[(i, j)] = Crossing(0.0, math.nan, d0 - r)
        else:
            active.append((i, j))
    if not active:
        return out
    horizon = float(horizon)
    spread = max(speed_bound(uavs[i]) + speed_bound(uavs[j]) for i, j in active)
    steps = max(1, math.ceil(horizon * spread / spacing))
    dt = horizon / steps
    peak = {p: -math.inf for p in active}
    for start in range(0, steps + 1, CHUNK):
        # one sample of overlap on each side, so that every interior sample can be
        # tested for a local maximum
        k = np.arange(max(start - 1, 0), min(start + CHUNK + 1, steps + 1))
        t = k * dt
        used = sorted({u for p in active for u in p})
        pos = {u: positions(uavs[u], t, newton=0) for u in used}
        for i, j in list(active):
            r = min(ranges[i], ranges[j])
            diff = pos[i] - pos[j]
            d = np.sqrt(np.einsum("ij,ij->i", diff, diff)) - r
            hit = np.flatnonzero(d >= 0)
            stop = hit[0] if hit.size else d.size
            inner = np.flatnonzero((d[1:stop - 1] > d[:stop - 2]) & (d[1:stop - 1] >= d[2:stop]))
            if inner.size:
                peak[(i, j)] = max(peak[(i, j)], float(d[1 + inner].max()))
            if hit.size:
                out[(i, j)] = _refine(uavs[i], uavs[j], r, float(t[hit[0]]), dt, peak[(i, j)])
                active.remove((i, j))
            elif k[-1] == steps:
                peak[(i, j)] = max(peak[(i, j)], float(d[-1]))
        if not active:
            break
    for p in active:
        out[p] = Crossing(math.inf, math.nan, peak[p])
    return out


def first_crossing(a, b, comm_range, horizon, spacing=SAMPLE_SPACING):
    """:func:`first_crossings` of the single pair (a, b)."""
    return first_crossings([a, b], comm_range, horizon, spacing=spacing)[(0, 1)]


def _refine(a, b, r, hi, dt, peak):
    """Crossing of d = r in the sample interval [hi - dt, hi] (exact positions)."""
    def gap(t):
        return float(distance(a, b, [t])[0]) - r

    lo = hi - dt
    while lo > 0 and gap(lo) >= 0:   # the fast and the exact inverse disagree at a sample
        lo, hi = max(lo - dt, 0.0), lo
    while gap(hi) < 0:
        lo, hi = hi, hi + dt
    t = float(optimize.brentq(gap, lo, hi, xtol=1e-12, rtol=1e-15))
    h = 1e-4
    return Crossing(t, (gap(t + h) - gap(t - h)) / (2 * h), peak)


def crossing_near(a, b, comm_range, guess, width=1.0):
    """The crossing of d = r in [guess - width, guess + width] (brentq; one sign change
    assumed): a cheap re-solve after a small change of the pair."""
    r = float(comm_range)
    return float(optimize.brentq(lambda t: float(distance(a, b, [t])[0]) - r,
                                 guess - width, guess + width, xtol=1e-13, rtol=1e-15))


def distance_peak(a, b, t_lo, t_hi):
    """(t_p, d(t_p)): the local maximum of the distance in [t_lo, t_hi] (bounded Brent)."""
    res = optimize.minimize_scalar(lambda t: -float(distance(a, b, [t])[0]),
                                   bounds=(t_lo, t_hi), method="bounded",
                                   options={"xatol": 1e-10})
    return float(res.x), -float(res.fun)


# --------------------------------------------------------------------------- grazing pairs

def moved(u, w):
    """UAV ``u`` translated by the 3-D vector ``w``."""
    w = np.asarray(w, dtype=np.float64)
    if is_ellipse(u):
        return dict(u, center=u["center"] + w[:2], altitude=u["altitude"] + w[2])
    center = None if u["center"] is None else u["center"] + w[:2]
    return ref.uav(**{**u, "position": u["position"] + w, "center": center})


class Graze(NamedTuple):
    """A pair that leaves range for a moment (see :func:`grazing_pair`)."""

    a: dict
    b: dict
    entry: float      # s, first time d = r (the link's lifetime)
    peak_time: float  # s, top of the excursion
    exit: float       # s, back in range
    depth: float      # m, d(peak_time) - r
    rate: float       # d'(entry), m/s


def grazing_pair(a, b, comm_range, depth, search=200.0, min_rise=20.0):
    """Move UAV ``b`` (a rigid translation) so that the pair's first local maximum of
    the distance pokes ``depth`` beyond the range.

    The first local maximum t_p of d on a 0.05 s grid over [0, search] with
    d(t_p) > d(0) + ``min_rise`` is refined (bounded Brent); b is translated along the
    separation p_a(t_p) - p_b(t_p) by d(t_p) - (r + depth) and the peak found again,
    until it is at r + depth to 1e-9 m. Since t_p is the first local maximum after 0,
    d < r on [0, entry). Entry and exit come from ``brentq`` on either side of t_p.

    Returns:
      :class:`Graze`.

    Raises:
      ValueError: no such maximum within ``search`` s.
    """
    r = float(comm_range)
    t = np.arange(0.0, search, 0.05)
    d = distance(a, b, t, newton=0)
    tops = np.flatnonzero((d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:]) & (d[1:-1] > d[0] + min_rise))
    if not tops.size:
        raise ValueError("no local maximum of the distance rises far enough")
    t_top = t[1 + tops[0]]
    for _ in range(20):
        t_p, d_p = distance_peak(a, b, t_top - 0.5, t_top + 0.5)
        miss = d_p - (r + depth)
        if abs(miss) < 1e-9:
            break
        sep = positions(a, [t_p])[0] - positions(b, [t_p])[0]
        b = moved(b, sep / np.linalg.norm(sep) * miss)
        t_top = t_p
    else:
        raise ValueError("the peak did not converge")

    def gap(x):
        return float(distance(a, b, [x])[0]) - r

    width = 0.05
    while gap(t_p - width) >= 0 or gap(t_p + width) >= 0:
        width *= 2
    entry = float(optimize.brentq(gap, t_p - width, t_p, xtol=1e-13, rtol=1e-15))
    exit_ = float(optimize.brentq(gap, t_p, t_p + width, xtol=1e-13, rtol=1e-15))
    h = 1e-5
    return Graze(a, b, entry, t_p, exit_, gap(t_p), (gap(entry + h) - gap(entry - h)) / (2 * h))
