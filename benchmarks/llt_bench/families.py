"""Hard-case families of the link-lifetime benchmark: each a seeded function rng -> case.

A case is a dict: ``family``, ``params`` (the family's knobs as drawn), ``a`` and ``b``
(UAV rows in :data:`llt_bench.exact.ROW` order: x, y, z m; heading rad CCW from +x;
speed m/s; signed curvature 1/m; climb m/s; ellipse semi-major, semi-minor m and
orientation rad, 0 0 0 for arcs and straights), ``range`` m and ``horizon`` s.

The families only *construct* cases, in float64 (dense sampling of the distance); the
answer of every case comes afterwards from :func:`llt_bench.exact.certify` on the stored
numbers, so nothing here needs to be exact. A family returns None when a draw does not
give the case it wants (the generator draws again).

Most ranges come from one device: sample d(t) densely, take the running maximum up to a
target time T and set r = max_{t <= T} d + eps; the first crossing then lies after T,
where d first climbs eps above everything before it (or never, within the horizon).
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2 * math.pi


# --------------------------------------------------------------------------- rows

def line_row(x, y, z, heading, speed, climb=0.0):
    """A straight-flying UAV."""
    return [x, y, z, heading, speed, 0.0, climb, 0.0, 0.0, 0.0]


def circle_row(cx, cy, z, radius, theta, direction, speed, climb=0.0):
    """A UAV on the circle of centre (cx, cy), at angle theta about it, turning CCW
    (direction +1) or CW (-1)."""
    return [cx + radius * math.cos(theta), cy + radius * math.sin(theta), z,
            math.remainder(theta + direction * math.pi / 2, TWO_PI), speed,
            direction / radius, climb, 0.0, 0.0, 0.0]


def ellipse_row(cx, cy, z, a, b, orientation, anomaly, direction, speed, climb=0.0):
    """A UAV on the ellipse c + a cos E u + b sin E v at eccentric anomaly E: heading the
    tangent in the flight direction, curvature d a b / w^3 (the engine's row form)."""
    u = (math.cos(orientation), math.sin(orientation))
    v = (-u[1], u[0])
    ce, se = math.cos(anomaly), math.sin(anomaly)
    px = cx + a * ce * u[0] + b * se * v[0]
    py = cy + a * ce * u[1] + b * se * v[1]
    tx = -a * se * u[0] + b * ce * v[0]
    ty = -a * se * u[1] + b * ce * v[1]
    w = math.hypot(tx, ty)
    return [px, py, z, math.atan2(direction * ty, direction * tx), speed,
            direction * a * b / w ** 3, climb, a, b, orientation]


def random_row(rng, kind, x=0.0, y=0.0, z=200.0, speed=(10.0, 40.0),
               radius=(50.0, 600.0)):
    """A UAV at (x, y, z): ``kind`` "arc", "straight" or "ellipse", random heading."""
    v = rng.uniform(*speed)
    heading = rng.uniform(-math.pi, math.pi)
    if kind == "straight":
        return line_row(x, y, z, heading, v)
    direction = rng.choice([-1.0, 1.0])
    r = rng.uniform(*radius)
    if kind == "arc":
        theta = heading - direction * math.pi / 2
        return circle_row(x - r * math.cos(theta), y - r * math.sin(theta), z, r, theta,
                          direction, v)
    ratio = rng.uniform(0.3, 0.9)
    e = rng.uniform(0, TWO_PI)
    row = ellipse_row(0.0, 0.0, z, r, r * ratio, rng.uniform(-math.pi, math.pi), e,
                      direction, v)
    row[0] += x - row[0]
    row[1] += y - row[1]
    return row


def scaled(row, s):
    """The same path flown s times as fast (speed and climb times s)."""
    out = list(row)
    out[4] *= s
    out[6] *= s
    return out


# --------------------------------------------------------------------------- float64 motion

def track(row, t):
    """(len(t), 3) positions of a row at times t (float64; ellipses by scipy's
    incomplete elliptic integral and Newton), relative to its own start."""
    from scipy.special import ellipeinc

    x, y, z, h, v, k, vz, a, b, o = (float(c) for c in row)
    t = np.asarray(t, float)
    if a > 0:
        d = 1.0 if k > 0 else -1.0
        hl = h - o
        e0 = math.atan2(-d * math.cos(hl) / a, d * math.sin(hl) / b)
        m = 1 - (b / a) ** 2
        base = ellipeinc(-math.pi / 2, m)

        def arc(e):
            return a * (ellipeinc(e - math.pi / 2, m) - base)

        target = arc(e0) + d * v * t
        perimeter = 4 * a * ellipeinc(math.pi / 2, m)
        e = TWO_PI * target / perimeter
        for _ in range(8):
            w = np.sqrt((a * np.sin(e)) ** 2 + (b * np.cos(e)) ** 2)
            e = e - (arc(e) - target) / w
        u = np.array([math.cos(o), math.sin(o)])
        vv = np.array([-u[1], u[0]])
        dx = (a * (np.cos(e) - math.cos(e0)))[:, None] * u + \
            (b * (np.sin(e) - math.sin(e0)))[:, None] * vv
        return np.c_[dx, z + vz * t]
    phi = k * v * t
    chord = v * t * np.sinc(phi / (2 * math.pi))      # np.sinc(x) = sin(pi x)/(pi x)
    ang = h + phi / 2
    return np.c_[chord * np.cos(ang), chord * np.sin(ang), z + vz * t]


def distances(a, b, t):
    """|p_a(t) - p_b(t)| at the times t (float64)."""
    gap = track(a, t) - track(b, t)
    gap[:, 0] += a[0] - b[0]
    gap[:, 1] += a[1] - b[1]
    return np.sqrt(np.einsum("ij,ij->i", gap, gap))


def first_crossing(a, b, r, horizon, dt):
    """Float64 first time with d >= r (dense samples then bisection), or None."""
    t = np.arange(0.0, horizon + dt, dt)
    d = distances(a, b, t)
    out = np.flatnonzero(d >= r)
    if out.size == 0 or out[0] == 0:
        return None
    lo, hi = t[out[0] - 1], t[out[0]]
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if distances(a, b, [mid])[0] >= r:
            hi = mid
        else:
            lo = mid
    return hi


def record_range(t, d, target, eps):
    """r = max_{t <= target} d + eps (the first crossing lies after ``target``)."""
    return float(d[t <= target].max() + eps)


def local_peak(t, d, i):
    """(t_m, d_m, |d''|) of the sampled local maximum at index i (parabola fit)."""
    dt = t[1] - t[0]
    y0, y1, y2 = d[i - 1], d[i], d[i + 1]
    curv = (y0 - 2 * y1 + y2) / dt ** 2
    shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) if curv != 0 else 0.0
    return t[i] + shift * dt, y1 - 0.25 * (y0 - y2) * shift, abs(curv)


def log_uniform(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def case(family, a, b, r, horizon, **params):
    return dict(family=family, params=params, a=[float(c) for c in a],
                b=[float(c) for c in b], range=float(r), horizon=float(horizon))


def _pair_near(rng, kinds, spread=(100.0, 600.0), **kw):
    """Two random UAVs (``kinds``), the second a random distance in ``spread`` away."""
    a = random_row(rng, kinds[0], **kw)
    rho, ang = rng.uniform(*spread), rng.uniform(0, TWO_PI)
    b = random_row(rng, kinds[1], rho * math.cos(ang), rho * math.sin(ang),
                   200.0 + rng.uniform(-50, 50), **kw)
    return a, b


def _kinds(rng, options=("arc", "straight")):
    return [str(rng.choice(options)) for _ in range(2)]


# --------------------------------------------------------------------------- families

def background(rng):
    """Easy background: a random pair of the library's standard random swarm
    (``llt_jax.standard_swarm``, 60 UAVs, range 800 m), 90 % linked."""
    import llt_jax

    seed = int(rng.integers(2 ** 31))
    s = llt_jax.standard_swarm(60, key=seed)
    p = np.asarray(s.position)
    rows = np.c_[p, np.asarray(s.heading), np.asarray(s.speed), np.asarray(s.curvature),
                 np.asarray(s.climb_rate), np.zeros((60, 3))]
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    linked = rng.uniform() < 0.9
    i, j = np.nonzero(np.triu((d < 800.0) == linked, 1))
    if i.size == 0:
        return None
    k = rng.integers(i.size)
    return case("background", rows[i[k]], rows[j[k]], 800.0, 600.0, swarm_seed=seed,
                linked=bool(linked))


def grazing(rng):
    """A short excursion out of range: d has a record peak d_m, r = d_m - depth, and the
    speeds are scaled so the excursion (above r) lasts about ``duration`` s."""
    depth = log_uniform(rng, 0.03, 1.0)
    duration = log_uniform(rng, 0.05, 2.0)
    a, b = _pair_near(rng, ["arc", str(rng.choice(["arc", "straight"]))],
                      radius=(50.0, 400.0), speed=(15.0, 40.0))
    t = np.arange(0.0, 300.0, 0.01)
    d = distances(a, b, t)
    peaks = np.flatnonzero((d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:])) + 1
    peaks = [i for i in peaks if t[i] > 1.0 and d[i] > d[:i].max()]
    if not peaks:
        return None
    i = peaks[rng.integers(min(3, len(peaks)))]
    tm, dm, curv = local_peak(t, d, i)
    natural = 2 * math.sqrt(2 * depth / curv)
    s = natural / duration
    r = dm - depth
    if not (0.3 <= s <= 3.0) or d[0] >= r - 1.0 or d[t < tm - 2 * natural].max() >= r - 0.01:
        return None
    if max(a[4], b[4]) * s > 120 or r < 10:
        return None
    return case("grazing", scaled(a, s), scaled(b, s), r, 300.0 / s, depth=depth,
                duration=duration, peak_time=tm / s)


def tangent(rng):
    """A tangential touch: the global peak d_m of d over the horizon, r = d_m -+ depth
    (crossing by ``depth`` or staying ``depth`` inside), depth 3-10 cm."""
    depth = rng.uniform(0.03, 0.10)
    inside = bool(rng.uniform() < 0.5)
    a, b = _pair_near(rng, _kinds(rng, ("arc", "arc", "straight")))
    horizon = 300.0
    t = np.arange(0.0, horizon, 0.01)
    d = distances(a, b, t)
    i = int(d.argmax())
    if i < 100 or i >= t.size - 1:
        return None
    tm, dm, _ = local_peak(t, d, i)
    r = dm + depth if inside else dm - depth
    if d[0] >= r - 1.0:
        return None
    return case("tangent", a, b, r, horizon, depth=depth, inside=inside, peak_time=tm)


def near_horizon(rng):
    """A crossing ``gap`` s after the horizon (answer inf) or before it (finite)."""
    gap = log_uniform(rng, 1e-9, 1.0)
    before = bool(rng.uniform() < 0.5)
    a, b = _pair_near(rng, _kinds(rng))
    t = np.arange(0.0, 600.0, 0.05)
    d = distances(a, b, t)
    target = rng.uniform(10.0, 400.0)
    r = record_range(t, d, target, log_uniform(rng, 0.05, 5.0))
    cross = first_crossing(a, b, r, 600.0, 0.05)
    if cross is None or cross < 5.0:
        return None
    horizon = cross + gap if before else cross - gap
    return case("near_horizon", a, b, r, horizon, gap=gap, crossing_before=before,
                crossing=cross)


def concentric(rng):
    """Two UAVs on concentric (or near-concentric, centres up to 50 m apart) circles,
    small and fast (radius 20-400 m, 15-50 m/s), one climbing slowly (1-50 cm/s)."""
    offset = 0.0 if rng.uniform() < 0.5 else log_uniform(rng, 0.01, 50.0)
    ang = rng.uniform(0, TWO_PI)
    cx, cy = rng.uniform(-1e3, 1e3, 2)
    rows = []
    for k in range(2):
        c = (cx + k * offset * math.cos(ang), cy + k * offset * math.sin(ang))
        rows.append(circle_row(c[0], c[1], 200.0 + k * rng.uniform(-100, 100),
                               rng.uniform(20.0, 400.0), rng.uniform(0, TWO_PI),
                               float(rng.choice([-1.0, 1.0])), rng.uniform(15.0, 50.0)))
    climb = log_uniform(rng, 0.01, 0.5) * rng.choice([-1.0, 1.0])
    rows[1][6] = climb
    horizon = 1800.0
    t = np.arange(0.0, horizon, 0.02)
    d = distances(rows[0], rows[1], t)
    r = record_range(t, d, rng.uniform(0.1, 1.3) * horizon, log_uniform(rng, 0.01, 1.0))
    return case("concentric", rows[0], rows[1], r, horizon, offset=offset, climb=climb)


def first_turn(rng):
    """Arc / straight pairs whose break comes as the arc completes its first turn
    (turned angle phi in [pi/2, 5 pi/2] at the target), where 12-term Taylor fails."""
    a, b = _pair_near(rng, ["arc", "straight"], spread=(50.0, 400.0))
    phi = rng.uniform(math.pi / 2, 2.5 * math.pi)
    target = phi / abs(a[5] * a[4])
    horizon = max(600.0, 2 * target)
    t = np.arange(0.0, horizon, 0.02)
    d = distances(a, b, t)
    r = record_range(t, d, target, log_uniform(rng, 0.05, 5.0))
    return case("first_turn", a, b, r, horizon, turned=phi)


def ellipse(rng):
    """Ellipse / ellipse, ellipse / arc and ellipse / straight pairs (b/a 0.3-0.9)."""
    other = str(rng.choice(["ellipse", "arc", "straight"]))
    a, b = _pair_near(rng, ["ellipse", other], radius=(100.0, 500.0))
    horizon = 300.0
    t = np.arange(0.0, horizon, 0.05)
    d = distances(a, b, t)
    r = record_range(t, d, rng.uniform(5.0, 400.0), log_uniform(rng, 0.05, 5.0))
    return case("ellipse", a, b, r, horizon, other=other, axis_ratio=a[8] / a[7])


def long_horizon(rng):
    """Horizons of 5,000-30,000 s: co-rotating circles with nearly equal angular speeds
    and a slow climb, or straights with nearly equal velocities."""
    horizon = log_uniform(rng, 5e3, 3e4)
    if rng.uniform() < 0.6:
        radius = rng.uniform(100.0, 400.0)
        direction = float(rng.choice([-1.0, 1.0]))
        v = rng.uniform(10.0, 40.0)
        ratio = 1 + log_uniform(rng, 1e-3, 1e-2) * rng.choice([-1.0, 1.0])
        shift = rng.uniform(0, 300.0, 2)
        a = circle_row(0.0, 0.0, 200.0, radius, rng.uniform(0, TWO_PI), direction, v)
        b = circle_row(shift[0], shift[1], 200.0, radius * rng.uniform(0.8, 1.2),
                       rng.uniform(0, TWO_PI), direction, v * ratio,
                       log_uniform(rng, 1e-3, 2e-2) * rng.choice([-1.0, 1.0]))
        kind = "circles"
    else:
        heading, v = rng.uniform(-math.pi, math.pi), rng.uniform(10.0, 40.0)
        a = line_row(0.0, 0.0, 200.0, heading, v)
        dv = log_uniform(rng, 5e-3, 0.1)
        dh = rng.uniform(-1e-3, 1e-3)
        rho, ang = rng.uniform(10, 300), rng.uniform(0, TWO_PI)
        b = line_row(rho * math.cos(ang), rho * math.sin(ang), 210.0, heading + dh,
                     v + dv * rng.choice([-1.0, 1.0]))
        kind = "straights"
    t = np.linspace(0.0, horizon, 200_001)
    d = distances(a, b, t)
    r = record_range(t, d, rng.uniform(0.2, 1.2) * horizon, log_uniform(rng, 0.05, 5.0))
    return case("long_horizon", a, b, r, horizon, kind=kind)


def far_origin(rng):
    """A random pair 1e6-1e8 m from the origin (float64 spacing there: 1e-10-1e-8 m)."""
    a, b = _pair_near(rng, _kinds(rng))
    horizon = 600.0
    t = np.arange(0.0, horizon, 0.05)
    d = distances(a, b, t)
    r = record_range(t, d, rng.uniform(5.0, 700.0), log_uniform(rng, 0.05, 5.0))
    dist, ang = log_uniform(rng, 1e6, 1e8), rng.uniform(0, TWO_PI)
    ox, oy = dist * math.cos(ang), dist * math.sin(ang)
    for row in (a, b):
        row[0] += ox
        row[1] += oy
    return case("far_origin", a, b, r, horizon, distance_from_origin=dist)


def near_coincident(rng):
    """UAVs 0-1 m apart (10 % exactly together, 15 % flying in formation: the same
    motion shifted), ranges 1-500 m."""
    mode = rng.uniform()
    sep = 0.0 if mode < 0.1 else log_uniform(rng, 1e-6, 1.0)
    ang = rng.uniform(0, TWO_PI)
    a = random_row(rng, str(rng.choice(["arc", "straight"])), speed=(5.0, 40.0))
    if 0.1 <= mode < 0.25:
        b = list(a)
        formation = True
    else:
        b = random_row(rng, str(rng.choice(["arc", "straight"])), speed=(5.0, 40.0))
        b[2] = a[2]
        formation = False
    b[0] = a[0] + sep * math.cos(ang)     # the row is the state: b's circle moves with it
    b[1] = a[1] + sep * math.sin(ang)
    r = log_uniform(rng, 1.0, 500.0)
    return case("near_coincident", a, b, r, 600.0, separation=sep, formation=formation)


_TRIPLES = ((3, 4, 0, 5), (5, 12, 0, 13), (8, 15, 0, 17), (1, 2, 2, 3), (2, 3, 6, 7),
            (1, 4, 8, 9), (4, 4, 7, 9), (2, 6, 9, 11))


def boundary(rng):
    """d(0) at the range: exactly r (integer Pythagorean offsets, answer 0), a hair
    above r (0), or 1e-6-1e-2 m inside it (a break within microseconds, or later)."""
    mode = str(rng.choice(["equal", "outside", "inside"]))
    dx, dy, dz, n = _TRIPLES[rng.integers(len(_TRIPLES))]
    scale = 2.0 ** int(rng.integers(0, 8))
    base = np.round(rng.uniform(-1e4, 1e4, 2))
    kinds = _kinds(rng)
    a = random_row(rng, kinds[0], base[0], base[1], 200.0)
    b = random_row(rng, kinds[1], base[0] + dx * scale, base[1] + dy * scale,
                   200.0 + dz * scale)
    a[0], a[1] = float(base[0]), float(base[1])     # exact integers: d(0) = n scale
    b[0], b[1], b[2] = base[0] + dx * scale, base[1] + dy * scale, 200.0 + dz * scale
    d0 = n * scale
    if mode == "equal":
        r, eps = d0, 0.0
    elif mode == "outside":
        eps = log_uniform(rng, 1e-9, 1e-3) * d0
        r = d0 - eps
    else:
        eps = log_uniform(rng, 1e-6, 1e-2)
        r = d0 + eps
    return case("boundary", a, b, r, 600.0, mode=mode, eps=eps)


def straight(rng):
    """Straight / straight pairs with climbs (the distance's square is a quadratic:
    straight-line LET is exact here); 10 % parallel with equal velocities."""
    a = random_row(rng, "straight")
    a[6] = rng.uniform(-3, 3)
    rho, ang = rng.uniform(50, 700), rng.uniform(0, TWO_PI)
    if rng.uniform() < 0.1:
        b = list(a)
        b[0] += rho * math.cos(ang)
        b[1] += rho * math.sin(ang)
        return case("straight", a, b, rho + rng.uniform(1, 100), 600.0, parallel=True)
    b = random_row(rng, "straight", rho * math.cos(ang), rho * math.sin(ang), 200.0)
    b[6] = rng.uniform(-3, 3)
    t = np.arange(0.0, 600.0, 0.1)
    d = distances(a, b, t)
    r = record_range(t, d, rng.uniform(0.0, 700.0), log_uniform(rng, 0.05, 50.0))
    return case("straight", a, b, r, 600.0, parallel=False)


#: family name -> (constructor, cases committed, inf margin the certificate must prove)
FAMILIES = {
    "background": (background, 300, 1e-3),
    "grazing": (grazing, 250, 1e-3),
    "tangent": (tangent, 250, 1e-3),
    "near_horizon": (near_horizon, 200, 0.0),
    "concentric": (concentric, 200, 1e-3),
    "first_turn": (first_turn, 200, 1e-3),
    "ellipse": (ellipse, 150, 1e-3),
    "long_horizon": (long_horizon, 100, 1e-3),
    "far_origin": (far_origin, 200, 1e-3),
    "near_coincident": (near_coincident, 200, 1e-3),
    "boundary": (boundary, 150, 1e-3),
    "straight": (straight, 200, 1e-3),
}

#: the depth every finite answer must prove for its first excursion, m (2x the engine's
#: default tol of 1 cm, so a certified solver may not skip it)
MIN_DEPTH = 0.02
