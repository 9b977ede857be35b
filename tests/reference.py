"""Independent float64 reference for link lifetimes (LLT).

NumPy and SciPy only; this module never imports ``llt_jax``. Motion is written
in the report's centre/angle form, not in the engine's chord form, so that
agreement between the two is a real check.

A UAV is a dict of the report's Hello fields (build one with :func:`uav`):

=============  ==============================================================
``position``   (x, y, z), m
``state``      -1 clockwise, 0 straight, +1 counter-clockwise
``center``     (cx, cy), m; arcs only (``None`` for straight)
``radius``     R, m; arcs only (``None`` for straight)
``speed``      V, m/s, horizontal speed
``heading``    rad CCW from +x; given for straight, derived for arcs (tangent)
``climb_rate`` vz, m/s
=============  ==============================================================

Motion, with theta0 = atan2(y - cy, x - cx)::

    arc:       theta(t) = theta0 + state V t / R,  xy(t) = c + R (cos theta, sin theta)
    straight:  xy(t) = xy0 + V t (cos heading, sin heading)
    both:      z(t) = z0 + vz t

The link lifetime is the first crossing of the full 3-D distance,
``LLT = inf{t >= 0 : |p_a(t) - p_b(t)| >= r}``: 0 when the pair is not linked at
t = 0, ``math.inf`` when no crossing happens within the horizon.
"""

import math

import numpy as np
from scipy.optimize import brentq

SAMPLE_SPACING = 0.02
"""Default bound (m) on how far the pair's distance can move between samples."""

MAX_SAMPLES = 5_000_000
"""Cap on the number of samples :func:`first_break` takes over the horizon."""

CHUNK = 1 << 17
"""Samples evaluated per NumPy call in :func:`first_break`."""

_FIT_TOL = 1e-6


def uav(position, state, speed, center=None, radius=None, heading=None, climb_rate=0.0):
    """Build and check one UAV's Hello fields.

    Args:
      position: (x, y, z), m.
      state: -1 (clockwise), 0 (straight) or +1 (counter-clockwise).
      speed: horizontal speed V >= 0, m/s.
      center: (cx, cy), m; required for arcs, ignored for straight.
      radius: R > 0, m; required for arcs; |xy - center| must equal R
        (to 1e-6 relative).
      heading: rad CCW from +x; required for a moving straight UAV (a hovering
        one defaults to 0). For arcs it may be omitted; if given it must match
        the tangent theta0 + state pi / 2.
      climb_rate: vz, m/s.

    Returns:
      A dict with keys ``position`` (float64 array (3,)), ``state`` (int),
      ``center`` (array (2,) or None), ``radius`` (float or None), ``speed``,
      ``heading`` (wrapped to (-pi, pi]) and ``climb_rate`` (floats).

    Raises:
      ValueError: on a missing or inconsistent field.
    """
    position = np.array(position, dtype=np.float64).reshape(3)
    state = int(state)
    speed = float(speed)
    climb_rate = float(climb_rate)
    if state not in (-1, 0, 1):
        raise ValueError(f"state must be -1, 0 or +1, got {state}")
    if speed < 0:
        raise ValueError(f"speed must be >= 0, got {speed}")
    if state == 0:
        if heading is None:
            if speed != 0:
                raise ValueError("a moving straight UAV needs a heading")
            heading = 0.0
        return dict(position=position, state=0, center=None, radius=None, speed=speed,
                    heading=_wrap(float(heading)), climb_rate=climb_rate)
    if center is None or radius is None:
        raise ValueError("an arc needs a center and a radius")
    center = np.array(center, dtype=np.float64).reshape(2)
    radius = float(radius)
    if radius <= 0:
        raise ValueError(f"radius must be > 0, got {radius}")
    offset = position[:2] - center
    if abs(math.hypot(offset[0], offset[1]) - radius) > _FIT_TOL * max(1.0, radius):
        raise ValueError("position is not on the circle of the given center and radius")
    tangent = math.atan2(offset[1], offset[0]) + state * math.pi / 2
    if heading is not None and abs(_wrap(float(heading) - tangent)) > _FIT_TOL:
        raise ValueError("heading does not match the arc's tangent")
    return dict(position=position, state=state, center=center, radius=radius, speed=speed,
                heading=_wrap(tangent), climb_rate=climb_rate)


def _wrap(angle):
    """Angle wrapped to (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2 * math.pi)


def positions(u, t):
    """Positions of one UAV at times ``t``.

    Args:
      u: UAV fields (a dict as built by :func:`uav`, or its keyword arguments).
      t: times, s, scalar or 1-D.

    Returns:
      float64 array (len(t), 3), m, in the centre/angle form of the module
      docstring.
    """
    u = uav(**u)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    x0, y0, z0 = u["position"]
    out = np.empty((t.size, 3))
    if u["state"] == 0:
        step = u["speed"] * t
        out[:, 0] = x0 + step * math.cos(u["heading"])
        out[:, 1] = y0 + step * math.sin(u["heading"])
    else:
        (cx, cy), radius = u["center"], u["radius"]
        theta = math.atan2(y0 - cy, x0 - cx) + (u["state"] * u["speed"] / radius) * t
        out[:, 0] = cx + radius * np.cos(theta)
        out[:, 1] = cy + radius * np.sin(theta)
    out[:, 2] = z0 + u["climb_rate"] * t
    return out


def distance(a, b, t):
    """3-D distance |p_a(t) - p_b(t)|, m, as a float64 array of len(t)."""
    return np.linalg.norm(positions(a, t) - positions(b, t), axis=1)


def _speed_bound(u):
    """|velocity| of one UAV, m/s: sqrt(V^2 + vz^2)."""
    return math.hypot(u["speed"], u["climb_rate"])


def first_break(a, b, comm_range, horizon=3600.0, dt=None):
    """Link lifetime of one pair by dense sampling plus Brent refinement.

    Samples g(t) = d(t) - r at t_k = k dt, k = 0..n (dt = horizon / n), finds
    the first k with g(t_k) >= 0 and refines the root in [t_{k-1}, t_k] with
    ``scipy.optimize.brentq`` (xtol 1e-12, rtol 1e-15). Chunks of
    :data:`CHUNK` samples keep memory small and stop at the first crossing.

    Resolution: with L = |v_a| + |v_b| the distance moves by at most L dt
    between samples; the default dt makes that :data:`SAMPLE_SPACING` (2 cm),
    capped so that n <= :data:`MAX_SAMPLES`. An excursion is only missed if it
    lasts under dt; between samples d exceeds its linear interpolation by at
    most A dt^2 / 8 with A >= |d''| (A <= |a_a| + |a_b| + L^2 / d), a few
    micrometres for swarms with V <= 40 m/s, R >= 50 m over 3600 s.

    Args:
      a, b: UAV fields (see :func:`uav`).
      comm_range: r, m.
      horizon: end of the search interval, s.
      dt: sample spacing, s; ``None`` picks the default above.

    Returns:
      The first t in [0, horizon] with d(t) >= r as a Python float, 0.0 if
      d(0) >= r, ``math.inf`` if there is none.
    """
    a, b = uav(**a), uav(**b)
    r, horizon = float(comm_range), float(horizon)

    def gap(t):
        return float(distance(a, b, t)[0]) - r

    if gap(0.0) >= 0:
        return 0.0
    if horizon <= 0:
        return math.inf
    if dt is None:
        spread = _speed_bound(a) + _speed_bound(b)
        dt = SAMPLE_SPACING / spread if spread > 0 else horizon
        dt = max(dt, horizon / MAX_SAMPLES)
    n = max(1, math.ceil(horizon / dt))
    dt = horizon / n
    for start in range(0, n + 1, CHUNK):
        k = np.arange(start, min(start + CHUNK, n + 1))
        out = np.flatnonzero(distance(a, b, k * dt) >= r)
        if out.size:
            lo, hi = float((k[out[0]] - 1) * dt), float(k[out[0]] * dt)
            if gap(lo) >= 0:  # only if scalar and vector libm round differently
                return lo
            if gap(hi) < 0:
                return hi
            return float(brentq(gap, lo, hi, xtol=1e-12, rtol=1e-15))
    return math.inf


def straight_pair_break(a, b, comm_range):
    """Closed-form link lifetime of two straight-flying UAVs (no horizon).

    With D0 = p_a(0) - p_b(0) and W = v_a - v_b (3-D, constant), the break is
    the larger root of |D0 + W t|^2 = r^2, i.e. of
    |W|^2 t^2 + 2 (D0 . W) t + |D0|^2 - r^2 = 0, taken in the form without
    cancellation.

    Args:
      a, b: straight UAV fields (state 0), any climb rates.
      comm_range: r, m.

    Returns:
      The break time, s (float): 0.0 if |D0| >= r, ``math.inf`` if W = 0.

    Raises:
      ValueError: if either UAV is on an arc.
    """
    a, b = uav(**a), uav(**b)
    if a["state"] != 0 or b["state"] != 0:
        raise ValueError("straight_pair_break needs two straight UAVs")

    def velocity(u):
        return np.array([u["speed"] * math.cos(u["heading"]),
                         u["speed"] * math.sin(u["heading"]), u["climb_rate"]])

    d0 = a["position"] - b["position"]
    w = velocity(a) - velocity(b)
    qa, qb, qc = float(w @ w), float(d0 @ w), float(d0 @ d0) - float(comm_range) ** 2
    if qc >= 0:
        return 0.0
    if qa == 0:
        return math.inf
    root = math.sqrt(qb * qb - qa * qc)  # qc < 0, so real and > |qb|
    return (root - qb) / qa if qb <= 0 else -qc / (qb + root)


def pair_sample_max_excursion(a, b, comm_range, t0, t1, n):
    """max_k (d(t_k) - r) over n evenly spaced t_k in [t0, t1], m (float).

    Positive values are how deep the pair pokes out of range on that grid.
    """
    return float(np.max(distance(a, b, np.linspace(t0, t1, n)) - float(comm_range)))


def grazing_pair(depth, duration, comm_range=800.0, seed=0, min_radius=50.0):
    """A pair whose distance leaves range briefly, then comes back for long.

    Construction: UAV a circles a centre c (radius R, speed V, random
    direction) at a height h above UAV b, which sits at horizontal distance D
    from c at the peak time t_p. With psi the angle of a about c measured from
    the direction b -> c, the horizontal distance is
    s^2 = D^2 + R^2 + 2 D R cos psi, largest (D + R) at psi = 0. Taking
    D + R = s_max = sqrt((r + depth)^2 - h^2) puts the peak at exactly
    r + depth, and d >= r while 1 - cos psi <= depth (2r + depth) / (2 D R),
    i.e. for |psi| <= psi_h = 2 asin(sqrt(depth (2r + depth) / (4 D R))), a
    time 2 psi_h R / V. V is drawn in 20..40 m/s and R solved (``brentq``) so
    that this time is ``duration``; if that needs R < ``min_radius``, R is
    set to ``min_radius`` and V solved instead. t_p is a random 0.25..0.75 of
    the period 2 pi R / V, so d(0) < r.

    So that the pair stays in range after the excursion, b does not hover but
    creeps towards c at u = 0.2 depth / duration (D(t) = D - u (t - t_p)):
    each later revolution peaks lower by u 2 pi R / V (>> depth), and the pair
    stays linked until b has crossed c and drifted back out, about 2 D / u
    after t_p. The creep changes the peak excess and the duration by about
    0.25 % (a drift u shifts the peak of s(t) ~ s_max - k (t - t_p)^2 by
    u / 2k and raises it by u^2 / 4k, with k = 4 depth / duration^2).

    Args:
      depth: how far the distance peaks above the range, m (e.g. 0.01..0.20).
      duration: time spent at d >= r, s (e.g. under 1 s).
      comm_range: r, m.
      seed: seed of the random placement, height (0..0.1 r), speed and
        direction.
      min_radius: smallest turn radius allowed, m.

    Returns:
      (a, b, t_exit): the two UAVs (dicts from :func:`uav`) and the first exit
      time, s, refined with ``brentq`` on d(t) - r of this module.

    Raises:
      ValueError: if the excursion would span a quarter revolution or more.
    """
    rng = np.random.default_rng(seed)
    r, depth, duration = float(comm_range), float(depth), float(duration)
    height = rng.uniform(0.0, 0.1 * r)
    speed = rng.uniform(20.0, 40.0)
    state = int(rng.choice([-1, 1]))
    bearing = rng.uniform(-math.pi, math.pi)
    hover = np.array([rng.uniform(-1e3, 1e3), rng.uniform(-1e3, 1e3), rng.uniform(100.0, 200.0)])
    s_max = math.sqrt((r + depth) ** 2 - height ** 2)

    def half_angle(radius):
        ratio = depth * (2 * r + depth) / (4 * (s_max - radius) * radius)
        return math.pi if ratio >= 1 else 2 * math.asin(math.sqrt(ratio))

    radius = brentq(lambda rad: 2 * rad * half_angle(rad) / speed - duration,
                    1e-6 * s_max, (1 - 1e-9) * s_max, xtol=1e-12, rtol=1e-15)
    if radius < min_radius:
        radius = float(min_radius)
        speed = 2 * radius * half_angle(radius) / duration
    if half_angle(radius) >= math.pi / 4:
        raise ValueError("excursion spans a quarter revolution or more; lower duration")
    omega = speed / radius
    t_peak = rng.uniform(0.25, 0.75) * 2 * math.pi / omega
    toward = np.array([math.cos(bearing), math.sin(bearing)])
    creep = 0.2 * depth / duration
    center = hover[:2] + (s_max - radius) * toward
    theta0 = bearing - state * omega * t_peak
    a = uav(position=[center[0] + radius * math.cos(theta0), center[1] + radius * math.sin(theta0),
                      hover[2] + height],
            state=state, speed=speed, center=center, radius=radius)
    b = uav(position=[*(hover[:2] - creep * t_peak * toward), hover[2]], state=0, speed=creep,
            heading=bearing)
    t_exit = brentq(lambda t: float(distance(a, b, t)[0]) - r, t_peak - duration, t_peak,
                    xtol=1e-12, rtol=1e-15)
    return a, b, float(t_exit)


def grazing_swarm(n=6, comm_range=800.0, seed=0, spacing=None):
    """Several grazing pairs, far apart, with depths and durations spread out.

    Depths run geometrically over 0.01..0.20 m and durations over 0.05..0.9 s,
    both ascending, so that shallow excursions are the short ones: an
    excursion of depth delta lasting tau needs |d''| ~ 8 delta / tau^2 (32 down
    to 2 m/s^2 here), which turns with V <= 40 m/s and R >= 50 m can give.
    Pair k is shifted by (k * spacing, 0, 0), so UAVs of different pairs are
    out of range of each other (LLT 0).

    Args:
      n: number of pairs.
      comm_range: r, m.
      seed: seed for each pair's :func:`grazing_pair`.
      spacing: shift between pairs, m; default 10 r.

    Returns:
      A list of n dicts with keys ``a``, ``b`` (UAV dicts), ``t_exit`` (s),
      ``depth`` (m) and ``duration`` (s).
    """
    rng = np.random.default_rng(seed)
    spacing = 10.0 * comm_range if spacing is None else float(spacing)
    depths = np.geomspace(0.01, 0.20, n)
    durations = np.geomspace(0.05, 0.9, n)
    swarm = []
    for k, (depth, duration) in enumerate(zip(depths, durations)):
        a, b, t_exit = grazing_pair(depth, duration, comm_range, seed=int(rng.integers(2 ** 31)))
        shift = np.array([k * spacing, 0.0, 0.0])
        swarm.append(dict(a=_shifted(a, shift), b=_shifted(b, shift), t_exit=t_exit,
                          depth=float(depth), duration=float(duration)))
    return swarm


def _shifted(u, shift):
    """UAV ``u`` translated by the 3-D vector ``shift``."""
    center = None if u["center"] is None else u["center"] + shift[:2]
    return uav(**{**u, "position": u["position"] + shift, "center": center})


def to_engine_fields(uavs):
    """Convert UAV dicts to the engine's per-UAV arrays.

    Args:
      uavs: sequence of N UAV dicts.

    Returns:
      dict of float64 arrays: ``position`` (N, 3), ``heading`` (N,) (tangent
      for arcs), ``speed`` (N,), ``curvature`` (N,) = state / R (0 straight),
      ``climb_rate`` (N,).
    """
    uavs = [uav(**u) for u in uavs]
    return dict(
        position=np.array([u["position"] for u in uavs]).reshape(-1, 3),
        heading=np.array([u["heading"] for u in uavs], dtype=np.float64),
        speed=np.array([u["speed"] for u in uavs], dtype=np.float64),
        curvature=np.array([0.0 if u["state"] == 0 else u["state"] / u["radius"] for u in uavs]),
        climb_rate=np.array([u["climb_rate"] for u in uavs], dtype=np.float64),
    )


def from_engine_fields(position, heading, speed, curvature, climb_rate=None):
    """Convert the engine's per-UAV arrays to UAV dicts.

    For an arc (kappa != 0): state = sign kappa, R = 1 / |kappa|, centre =
    p_xy + (1 / kappa) (-sin heading, cos heading).

    Args:
      position: (N, 3), m. heading: (N,), rad. speed: (N,), m/s.
      curvature: (N,), 1/m, signed. climb_rate: (N,), m/s; default 0.

    Returns:
      A list of N UAV dicts (see :func:`uav`).
    """
    position = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    n = position.shape[0]
    heading, speed, curvature = (np.broadcast_to(np.asarray(x, dtype=np.float64), (n,))
                                 for x in (heading, speed, curvature))
    climb_rate = np.zeros(n) if climb_rate is None else np.broadcast_to(
        np.asarray(climb_rate, dtype=np.float64), (n,))
    uavs = []
    for p, h, v, k, vz in zip(position, heading, speed, curvature, climb_rate):
        if k == 0:
            uavs.append(uav(p, 0, v, heading=h, climb_rate=vz))
        else:
            center = p[:2] + np.array([-math.sin(h), math.cos(h)]) / k
            uavs.append(uav(p, int(np.sign(k)), v, center=center, radius=1.0 / abs(k),
                            heading=h, climb_rate=vz))
    return uavs
