"""Loiter patterns as periodic plans: circles, racetracks, figure-eights and ellipses.

Each pattern is a closed cycle of constant-curvature *pieces* (arcs and straights) in a
local frame whose origin is the pattern's centre c and whose x axis points along its
orientation theta. A UAV flies the cycle at constant ground speed V and altitude (climb
0), lap after lap, starting ``phase`` (a fraction of a lap, any real, taken mod 1) past
the pattern's reference point. The result is a :class:`~llt_jax.plans.Plan` with one
segment per piece flown before the horizon, every segment's start state in closed form
(no accumulation over laps), so :func:`llt_jax.plan_positions`,
:func:`llt_jax.plan_state` and :func:`llt_jax.plan_lifetimes` apply as they are.

Pieces for direction d = +1 (counter-clockwise); d = -1 (clockwise) is the mirror image
in the local x axis (y -> -y, heading -> -heading, curvature -> -curvature), which is
the same track flown the other way round. Local positions, headings (rad), curvature:

* **circle** (radius R; lap 2 pi R): one arc from the reference point (R, 0), heading
  pi/2, curvature 1/R.
* **racetrack** (radius R, straight length L >= 0; lap 2 L + 2 pi R): the half circles
  have centres (+-L/2, 0), the straights run along y = -R and y = +R:
  straight from (-L/2, -R) heading 0; half circle about (L/2, 0) from (L/2, -R);
  straight from (L/2, R) heading pi; half circle about (-L/2, 0) from (-L/2, R).
  The reference point is (-L/2, -R), the start of the straight flown along +x (the
  mirror: (-L/2, R)). With L = 0 the straights are dropped (a circle in two halves).
* **figure_eight** (radius R; lap 4 pi R): two circles of radius R with centres (+-R, 0),
  tangent at the centre c, where the track crosses itself. From the reference point c
  heading -pi/2 the UAV flies the full circle about (R, 0) counter-clockwise
  (curvature +1/R), then the full circle about (-R, 0) clockwise (curvature -1/R);
  heading is continuous at c, curvature flips sign there. (``direction`` is the sense
  of the lobe on the +x side.)
* **ellipse** (semi-axes a >= b > 0; lap the perimeter P): one ellipse segment
  (:mod:`llt_jax.ellipse`, constant ground speed) from the reference point, the vertex
  c + a u on the major axis; ``phase`` is a fraction of the perimeter (arc length), as
  for the other patterns a fraction of the lap time.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .ellipse import (Ellipse, ellipse_coefficients, ellipse_perimeter, ellipse_swarm,
                      ellipse_terms, per_uav, sine_series, turn_directions)
from .limits import check_number
from .plans import Plan
from .swarm import Swarm, with_axes

__all__ = ["circle_orbit", "racetrack", "figure_eight", "ellipse_orbit", "loiter_period",
           "join_plans", "PATTERNS"]

PATTERNS = ("circle", "racetrack", "figure_eight", "ellipse")


def _pieces(pattern: str, radius: float, straight: float):
    """Local pieces of one UAV's cycle, CCW: arrays x, y, heading, curvature, length."""
    r, half = radius, straight / 2
    k = 1.0 / r
    if pattern == "circle":
        rows = [(r, 0.0, math.pi / 2, k, 2 * math.pi * r)]
    elif pattern == "racetrack":
        rows = [(-half, -r, 0.0, 0.0, straight), (half, -r, 0.0, k, math.pi * r),
                (half, r, math.pi, 0.0, straight), (-half, r, math.pi, k, math.pi * r)]
        rows = [p for p in rows if p[4] > 0]
    else:
        rows = [(0.0, 0.0, -math.pi / 2, k, 2 * math.pi * r),
                (0.0, 0.0, -math.pi / 2, -k, 2 * math.pi * r)]
    return [np.array(col) for col in zip(*rows)]


def _lap(pattern: str, radius, straight):
    if pattern == "circle":
        return 2 * np.pi * radius
    if pattern == "racetrack":
        return 2 * straight + 2 * np.pi * radius
    return 4 * np.pi * radius


def _inputs(pattern, center, radius, straight, speed, horizon, orientation, direction,
            altitude, phase):
    c = per_uav("center", center, None, (2,))
    n = c.shape[0]
    f = dict(radius=per_uav("radius", radius, n), straight=per_uav("straight", straight, n),
             speed=per_uav("speed", speed, n), orientation=per_uav("orientation", orientation, n),
             direction=turn_directions(direction, n), altitude=per_uav("altitude", altitude, n),
             phase=per_uav("phase", phase, n))
    for name, ok, want in (("radius", f["radius"] > 0, "a radius > 0"),
                           ("straight", f["straight"] >= 0, "a length >= 0"),
                           ("speed", f["speed"] > 0, "a speed > 0 (a loiter moves)")):
        bad = np.flatnonzero(~ok)
        if bad.size:
            raise ValueError(f"{name}: UAV {bad[0]}: expected {want}, got "
                             f"{float(f[name][bad[0]])!r}")
    return c, f, check_number("horizon", horizon, low=0, low_open=True, unit="s")


def _build(pattern, center, radius, straight, speed, horizon, orientation, direction,
           altitude, phase) -> Plan:
    c, f, horizon = _inputs(pattern, center, radius, straight, speed, horizon, orientation,
                            direction, altitude, phase)
    rows = []
    for i in range(c.shape[0]):
        v, d = f["speed"][i], f["direction"][i]
        x, y, h, k, length = _pieces(pattern, f["radius"][i], f["straight"][i])
        lap = float(np.sum(length))
        cum = np.concatenate([[0.0], np.cumsum(length)[:-1]])      # piece starts in a lap
        s0 = (f["phase"][i] % 1.0) * lap
        laps = math.ceil((s0 + v * horizon) / lap) + 1
        arc = (np.arange(laps)[:, None] * lap + cum[None, :]).ravel()   # every piece start
        piece = np.tile(np.arange(length.size), laps)
        first = max(int(np.searchsorted(arc, s0, side="right")) - 1, 0)
        t = (arc - s0) / v
        keep = np.arange(arc.size) >= first
        keep &= (t < horizon) | (np.arange(arc.size) == first)
        idx = np.flatnonzero(keep)
        p = piece[idx]
        start = np.where(idx == first, 0.0, t[idx])
        # the first segment starts delta into its piece: the chord of the motion module
        delta = np.where(idx == first, s0 - arc[first], 0.0)
        chord = delta * np.sinc(k[p] * delta / (2 * np.pi))
        mid = h[p] + k[p] * delta / 2
        lx, ly = x[p] + chord * np.cos(mid), y[p] + chord * np.sin(mid)
        lh, lk = h[p] + k[p] * delta, k[p]
        ly, lh, lk = d * ly, d * lh, d * lk                          # CW: the mirror image
        th = f["orientation"][i]
        ct, st = math.cos(th), math.sin(th)
        px, py = c[i, 0] + ct * lx - st * ly, c[i, 1] + st * lx + ct * ly
        heading = np.angle(np.exp(1j * (lh + th)))
        rows.append((start, px, py, heading, lk, v, f["altitude"][i]))
    s_max = max(len(r[0]) for r in rows)
    dtype = jnp.zeros(()).dtype                      # float64 when x64 is on, else float32
    out = {name: np.empty((len(rows), s_max)) for name in
           ("start", "x", "y", "heading", "curvature", "speed", "z")}
    for i, (start, px, py, heading, lk, v, z) in enumerate(rows):
        m = len(start)
        for name, col in (("x", px), ("y", py), ("heading", heading), ("curvature", lk)):
            out[name][i, :m], out[name][i, m:] = col, col[-1]        # padding repeats the last
        out["start"][i, :m], out["start"][i, m:] = start, np.inf
        out["speed"][i], out["z"][i] = v, z
    position = np.stack([out["x"], out["y"], out["z"]], -1)
    segments = Swarm(*(jnp.asarray(a, dtype) for a in (position, out["heading"], out["speed"],
                                                        out["curvature"],
                                                        np.zeros_like(out["speed"]))))
    return Plan(jnp.asarray(out["start"], dtype), segments, jnp.asarray(horizon, dtype))


def circle_orbit(center, radius, speed, horizon, *, orientation=0.0, direction=1,
                 altitude=0.0, phase=0.0) -> Plan:
    """Circular loiter of N UAVs as a plan over [0, horizon] (one segment per lap).

    Args:
      center: (N, 2) m.
      radius: R > 0, m; speed: V > 0, m/s; scalars or (N,).
      horizon: s, > 0; the plan's end.
      orientation: rad; the reference point is c + R (cos, sin)(orientation).
      direction: +1 / "ccw" or -1 / "cw".
      altitude: m (level flight).
      phase: fraction of a lap past the reference point at t = 0.

    Returns:
      The :class:`Plan` (period 2 pi R / V), rows padded to the same segment count.

    Raises:
      ValueError: naming the argument and the UAV (non-finite, R <= 0, V <= 0, ...).
    """
    return _build("circle", center, radius, 0.0, speed, horizon, orientation, direction,
                  altitude, phase)


def racetrack(center, radius, straight, speed, horizon, *, orientation=0.0, direction=1,
              altitude=0.0, phase=0.0) -> Plan:
    """Racetrack loiter: two half circles of radius R joined by two straights of length L.

    Args:
      center: (N, 2) m, the middle of the pattern.
      radius: R > 0, m; straight: L >= 0, m; speed: V > 0, m/s; scalars or (N,).
      horizon: s, > 0.
      orientation: rad, direction of the straights (the long axis).
      direction: +1 / "ccw" or -1 / "cw".
      altitude: m.
      phase: fraction of a lap past the start of the straight flown along
        +orientation (see the module doc).

    Returns:
      The :class:`Plan` (period (2 L + 2 pi R) / V; four segments a lap).

    Raises:
      ValueError: naming the argument and the UAV.
    """
    return _build("racetrack", center, radius, straight, speed, horizon, orientation,
                  direction, altitude, phase)


def figure_eight(center, radius, speed, horizon, *, orientation=0.0, direction=1,
                 altitude=0.0, phase=0.0) -> Plan:
    """Figure-eight loiter: two circles of radius R tangent at the centre, flown in turn.

    Args:
      center: (N, 2) m, the crossing point.
      radius: R > 0, m; speed: V > 0, m/s; scalars or (N,).
      horizon: s, > 0.
      orientation: rad, the line through both circle centres (c +- R (cos, sin)).
      direction: sense of the lobe on the +orientation side, +1 / "ccw" or -1 / "cw";
        the other lobe is flown the other way.
      altitude: m.
      phase: fraction of a lap past the crossing point (start of the +orientation lobe).

    Returns:
      The :class:`Plan` (period 4 pi R / V; two segments a lap).

    Raises:
      ValueError: naming the argument and the UAV.
    """
    return _build("figure_eight", center, radius, 0.0, speed, horizon, orientation,
                  direction, altitude, phase)


def ellipse_orbit(center, semi_major, semi_minor, speed, horizon, *, orientation=0.0,
                  direction=1, altitude=0.0, phase=0.0) -> Plan:
    """Elliptical loiter of N UAVs at constant ground speed as a plan over [0, horizon].

    Args:
      center: (N, 2) m.
      semi_major: a > 0, m; semi_minor: b, 0 < b <= a, m; speed: V > 0, m/s; scalars
        or (N,).
      horizon: s, > 0; the plan's end.
      orientation: rad, the major axis u = (cos, sin)(orientation); the reference point
        is the vertex c + a u.
      direction: +1 / "ccw" or -1 / "cw".
      altitude: m (level flight).
      phase: fraction of the perimeter (arc length) past the reference point at t = 0.

    Returns:
      The :class:`Plan`: one ellipse segment per UAV (period P / V, P the perimeter),
      its start state on the ellipse (:func:`llt_jax.ellipse_swarm`).

    Raises:
      ValueError: naming the argument and the UAV (non-finite, b > a, V <= 0, ...).
    """
    n = per_uav("center", center, None, (2,)).shape[0]
    a = per_uav("semi_major", semi_major, n)
    bad = np.flatnonzero(~(a > 0))
    if bad.size:
        raise ValueError(f"semi_major: UAV {bad[0]}: expected a semi-major axis > 0 m, got "
                         f"{float(a[bad[0]])!r}")
    c, f, horizon = _inputs("ellipse", center, a, 0.0, speed, horizon, orientation,
                            direction, altitude, phase)
    b = per_uav("semi_minor", semi_minor, n)
    bad = np.flatnonzero(~((b > 0) & (b <= a)))
    if bad.size:
        raise ValueError(f"semi_minor: UAV {bad[0]}: expected 0 < semi_minor <= semi_major = "
                         f"{float(a[bad[0]])!r} m, got {float(b[bad[0]])!r}")
    dtype = jnp.zeros(()).dtype
    zero = np.zeros(n)
    orbit = Ellipse(c, f["altitude"], a, b, f["orientation"], f["direction"], f["speed"], zero,
                    zero)
    # the eccentric anomaly at arc angle sigma = d 2 pi phase: E = sigma + sum c_k sin(2 k sigma)
    series = ellipse_coefficients(orbit, ellipse_terms(orbit, 1e-9 * float(np.max(a))))
    sigma = f["direction"] * 2 * np.pi * (f["phase"] % 1.0)     # CW: the mirror image
    e0 = sigma + np.asarray(sine_series(series.coefficients, 2 * sigma))
    sw = ellipse_swarm(orbit._replace(phase=e0))
    segments = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype)[:, None], sw)
    return Plan(jnp.zeros((n, 1), dtype), segments, jnp.asarray(horizon, dtype))


def loiter_period(pattern: str, radius, speed, straight=0.0, semi_minor=None) -> np.ndarray:
    """Lap time of a pattern, s: lap length (2 pi R, 2 L + 2 pi R, 4 pi R, or the
    perimeter of the ellipse with semi-axes ``radius`` and ``semi_minor``) / V."""
    if pattern not in PATTERNS:
        raise ValueError(f"pattern: expected one of {PATTERNS}, got {pattern!r}")
    radius, speed, straight = (np.asarray(x, float) for x in (radius, speed, straight))
    if pattern == "ellipse":
        if semi_minor is None:
            raise ValueError("semi_minor: the ellipse pattern needs its semi-minor axis, m")
        return np.asarray(ellipse_perimeter(radius, np.asarray(semi_minor, float))) / speed
    return _lap(pattern, radius, straight) / speed


def join_plans(*plans: Plan) -> Plan:
    """One plan of all the UAVs of several plans (rows in order), padded to one segment count.

    The joint plan ends at the earliest end.
    """
    if not plans:
        raise ValueError("plans: expected at least one Plan")
    s_max = max(p.start.shape[1] for p in plans)

    def pad(a, fill=None):
        extra = s_max - a.shape[1]
        if extra == 0:
            return a
        tail = jnp.repeat(a[:, -1:], extra, axis=1) if fill is None else jnp.full(
            (a.shape[0], extra) + a.shape[2:], fill, a.dtype)
        return jnp.concatenate([a, tail], 1)

    if any(p.segments.ellipse is not None for p in plans):   # zero axes: not an ellipse
        plans = [p._replace(segments=with_axes(p.segments)) for p in plans]
    start = jnp.concatenate([pad(p.start, jnp.inf) for p in plans])
    segments = jax.tree_util.tree_map(lambda *xs: jnp.concatenate([pad(x) for x in xs]),
                                      *[p.segments for p in plans])
    end = jnp.min(jnp.stack([jnp.asarray(p.end) for p in plans]))
    return Plan(start, segments, end)
