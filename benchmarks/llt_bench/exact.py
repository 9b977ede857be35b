"""Certified link lifetimes of one pair in mpmath: the benchmark's reference answers.

Independent of the engine (``llt_jax``) and of ``tests/reference.py``: the motion is
evaluated in closed form at ``DPS`` decimal digits and the first crossing is found by
certified stepping on the squared distance, so every answer carries its own proof.

**Motion** (the semantics of ``llt_jax.Swarm`` rows, DESIGN.md). A row is
``(x, y, z, heading, speed, curvature, climb, semi_major, semi_minor, orientation)``,
floats taken as the exact binary numbers they are.

* ``semi_major == 0``: constant-curvature motion, horizontal displacement the chord
  ``(2 / kappa) sin(phi / 2) (cos, sin)(psi + phi / 2)``, ``phi = kappa V t``
  (``V t (cos, sin) psi`` when ``kappa == 0``), velocity ``V (cos, sin)(psi + phi)``.
* ``semi_major = a > 0``: the ellipse ``c + a cos E u + b sin E v`` flown at constant
  ground speed V, counter-clockwise when ``kappa > 0``, clockwise when ``< 0`` (the
  magnitude of kappa is not used). The row's tangent fixes the eccentric anomaly,
  ``E0 = atan2(-d cos(h - o) / a, d sin(h - o) / b)``, and so the centre. The arc length
  ``S(E) = int_0^E w``, ``w = sqrt(a^2 sin^2 E + b^2 cos^2 E)``, is computed by
  Gauss-Legendre on 2 pi / ``ANCHORS`` panels with the error bound of
  :func:`_ellipse_quadrature_bound` (Bernstein ellipse, proven < 1e-25 a, asserted), and
  E(t) solves ``S(E) = S(E0) + d V t`` by Newton to 1e-30 rad.

**Certificate.** With D = p_i - p_j and f = |D|^2: |D'|^2 <= L^2 = (V_i + V_j)^2 +
(vz_i - vz_j)^2 and |D''| <= A = V_i^2 k_i + V_j^2 k_j (k = |kappa|, a / b^2 on an
ellipse, the largest curvature). Hence for s in [0, h]

    f(t + s) <= f + f' s + (L^2 + (|D| + L h) A) s^2         (upper, f'' <= 2L^2 + 2|D|A)
    f(t + s) >= f + f' s - (|D| + L h) A s^2                 (lower, f'' >= -2|D|A)

with L replaced by min(L, |D'(t)| + A h) where that is smaller (UAVs flying together).

From t = 0 the stepper takes the largest step h whose upper bound stays below r^2
(checked in mpmath, never trusted from the float64 step estimate). Near a crossing the
steps converge quadratically onto it; once a step is below ``TINY`` s the bracket
(lo, lo + ``WIDTH``] is closed by one evaluation with f(lo + WIDTH) >= r^2: LLT lies in
it (inf{t : d >= r}, d < r proven on [0, lo]). Reaching the horizon proves "no crossing
within the horizon" and f(0) >= r^2 proves "not linked" (LLT = 0; d = r exactly is not
linked).

**Margins** (what makes the class certain, not just the number). Every answer states:

* ``inf``: ``margin``: d <= r - margin on all of [0, horizon] (the stepper first runs
  against r - ``margin`` and falls back to r, margin 0, only if that fails);
* ``finite``: ``depth``: the excursion that starts in the bracket reaches r + depth
  (a lower-bound stepper proves d >= r from the bracket's end up to a point where
  d >= r + depth), so a method allowed to skip excursions shallower than ``tol`` < depth
  has no excuse for missing it; ``margin`` as for inf on [0, lo] is not claimed;
* ``zero``: ``margin`` = d(0) - r >= 0.

Rounding: every comparison keeps ``SLACK`` m^2 in hand (plus 4 (r + 1) times the proven
ellipse position error); at ``DPS`` = 40 the evaluation error of circles and straights is
below 1e-28 m even 1e8 m from the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mpmath
from mpmath import mpf

DPS = 40
WIDTH = mpf("5e-13")      # s: bracket width of a certified crossing (< 1e-12)
TINY = 1e-13              # s: a step this small means the stepper is on a crossing
SLACK = mpf("1e-20")      # m^2 kept in hand in every comparison (more with ellipses)
ANCHORS = 128             # Gauss-Legendre panels per ellipse lap
NODES = 12                # Gauss-Legendre nodes per panel
LAPS = 1000               # ellipse laps the quadrature bound is asserted for
MAX_STEPS = 400_000       # per case; beyond it the case is not certified (dropped)
ROW = ("x", "y", "z", "heading", "speed", "curvature", "climb", "semi_major",
       "semi_minor", "orientation")


class Uncertified(RuntimeError):
    """The stepper could not settle the case within ``MAX_STEPS`` (a degenerate case)."""


@dataclass(frozen=True)
class Answer:
    """A certified answer.

    Attributes:
      cls: "zero" (not linked), "inf" (no crossing within the horizon) or "finite".
      lo, hi: for "finite", LLT in (lo, hi], s (hi - lo <= 5e-13, hi <= horizon); else
        None.
      margin: m, see the module doc (0 for a finite answer).
      depth: m, depth of the first excursion proven (0 unless finite).
      steps: distance evaluations used.
    """

    cls: str
    lo: mpf | None
    hi: mpf | None
    margin: float
    depth: float
    steps: int

    @property
    def t(self) -> float:
        """The LLT as the nearest float64 (0.0, inf or the bracket's midpoint)."""
        if self.cls == "zero":
            return 0.0
        if self.cls == "inf":
            return math.inf
        return float((self.lo + self.hi) / 2)


def _gauss_legendre(n: int):
    """Nodes and weights on [-1, 1] at the working precision (Newton on P_n)."""
    nodes, weights = [], []
    for k in range(1, n + 1):
        x = mpmath.cos(mpmath.pi * (k - mpf(1) / 4) / (n + mpf(1) / 2))
        for _ in range(100):
            p0, p1 = mpf(1), x
            for m in range(2, n + 1):
                p0, p1 = p1, ((2 * m - 1) * x * p1 - (m - 1) * p0) / m
            dp = n * (x * p1 - p0) / (x * x - 1)
            dx = p1 / dp
            x -= dx
            if abs(dx) < mpf(10) ** (-DPS - 2):
                break
        nodes.append(x)
        weights.append(2 / ((1 - x * x) * dp * dp))
    return nodes, weights


def _ellipse_quadrature_bound(a: float, b: float) -> float:
    """Proven bound, m, on the Gauss-Legendre error of one panel of S(E).

    w^2 = (a^2 + b^2)/2 - (a^2 - b^2)/2 cos 2E has a positive real part for
    |Im E| < tau0 = acosh((a^2 + b^2) / (a^2 - b^2)) / 2, so w is analytic there. On a
    panel of half-width h, take the Bernstein ellipse with semi-minor axis tau = tau0 / 2
    (rho = tau/h + sqrt(1 + (tau/h)^2)); |w| <= sqrt(a^2 + b^2) cosh(tau) =: M on it, and
    the n-point rule errs by at most (64/15) h M rho^(-2n) / (rho^2 - 1) (Trefethen,
    ATAP Thm 19.3, scaled to the panel).
    """
    h = math.pi / ANCHORS
    if a == b:
        return 0.0
    tau = math.acosh((a * a + b * b) / (a * a - b * b)) / 4
    rho = tau / h + math.sqrt(1 + (tau / h) ** 2)
    m = math.sqrt(a * a + b * b) * math.cosh(tau)
    return 64 / 15 * h * m * rho ** (-2 * NODES) / (rho * rho - 1)


class _Track:
    """Closed-form motion of one UAV at ``DPS`` digits; ``at(t)`` gives the horizontal
    displacement from its position at t = 0, the velocity, and z(t)."""

    def __init__(self, row):
        x, y, z, h, v, k, vz, a, b, o = (mpf(float(c)) for c in row)
        self.p0 = (x, y, z)
        self.h, self.v, self.k, self.vz = h, v, k, vz
        self.ellipse = a > 0
        if not self.ellipse:
            self.accel = v * v * abs(k)
            self.error = 0.0
            return
        bound = _ellipse_quadrature_bound(float(a), float(b))
        self.error = bound * ANCHORS * LAPS + 1e-25 * float(a)    # m, position error
        if self.error > 1e-15:
            raise Uncertified(f"ellipse b/a = {float(b) / float(a):.3g} too thin for the "
                              f"quadrature bound ({bound:.3g} m per panel)")
        self.a, self.b = a, b
        self.mean2, self.half2 = (a * a + b * b) / 2, (a * a - b * b) / 2
        self.u = (mpmath.cos(o), mpmath.sin(o))
        self.d = 1 if k > 0 else -1
        hl = h - o
        self.e0 = mpmath.atan2(-self.d * mpmath.cos(hl) / a, self.d * mpmath.sin(hl) / b)
        self.accel = v * v * a / (b * b)
        self.nodes, self.weights = _gl_cache()
        step = 2 * mpmath.pi / ANCHORS
        self.panel = step
        table = [mpf(0)]
        for j in range(ANCHORS):
            table.append(table[-1] + self._integral(j * step, (j + 1) * step))
        self.table = table        # S at the panel ends of one lap; table[-1] = perimeter
        self.s0 = self.arc(self.e0)
        self.last = self.e0

    def _w(self, e):
        """|dp/dE| = sqrt((a^2 + b^2)/2 - (a^2 - b^2)/2 cos 2E), m/rad."""
        return mpmath.sqrt(self.mean2 - self.half2 * mpmath.cos(2 * e))

    def _integral(self, lo, hi):
        half, mid = (hi - lo) / 2, (hi + lo) / 2
        return half * mpmath.fsum(w * self._w(mid + half * x)
                                  for x, w in zip(self.nodes, self.weights))

    def arc(self, e):
        """S(E) = int_0^E w, m (E any real: S(E + 2 pi) = S(E) + perimeter)."""
        laps = mpmath.floor(e / (2 * mpmath.pi))
        rest = e - laps * 2 * mpmath.pi
        j = min(int(rest / self.panel), ANCHORS - 1)
        return (laps * self.table[-1] + self.table[j]
                + self._integral(j * self.panel, rest))

    def anomaly(self, t):
        """E(t): Newton on S(E) = S(E0) + d V t (S' = w > 0), started from a float64
        solve of the same equation (scipy's incomplete elliptic integral) within the lap."""
        target = self.s0 + self.d * self.v * t
        laps = mpmath.floor(target / self.table[-1])
        e = laps * 2 * mpmath.pi + mpf(_anomaly64(float(target - laps * self.table[-1]),
                                                  float(self.a), float(self.b)))
        for _ in range(60):
            de = (self.arc(e) - target) / self._w(e)
            e -= de
            if abs(de) < mpf("1e-22"):      # the next error is below (a/b) de^2
                break
        else:
            raise Uncertified("ellipse anomaly: Newton did not converge")
        self.last = e
        return e

    def at(self, t):
        """(dx, dy, z, vx, vy) at time t (mpf)."""
        if not self.ellipse:
            phi = self.k * self.v * t
            c, s = mpmath.cos_sin(self.h + phi / 2)
            chord = self.v * t if self.k == 0 else 2 * mpmath.sin(phi / 2) / self.k
            cv, sv = mpmath.cos_sin(self.h + phi)
            return chord * c, chord * s, self.p0[2] + self.vz * t, self.v * cv, self.v * sv
        e = self.anomaly(t)
        ce, se = mpmath.cos_sin(e)
        c0, s0 = mpmath.cos_sin(self.e0)
        ux, uy = self.u
        ra, rb = self.a * (ce - c0), self.b * (se - s0)       # along u and v
        ta, tb = -self.a * se, self.b * ce                    # dp/dE along u and v
        scale = self.d * self.v / mpmath.sqrt(ta * ta + tb * tb)
        return (ra * ux - rb * uy, ra * uy + rb * ux, self.p0[2] + self.vz * t,
                scale * (ta * ux - tb * uy), scale * (ta * uy + tb * ux))


_GL = {}


def _anomaly64(s: float, a: float, b: float) -> float:
    """Float64 E in [0, 2 pi] with S(E) = s, S(E) = a (E(E - pi/2 | m) - E(-pi/2 | m)),
    m = 1 - b^2 / a^2 (Newton's starting point only)."""
    from scipy.special import ellipeinc

    m = 1 - (b / a) ** 2
    base = ellipeinc(-math.pi / 2, m)
    e = 2 * math.pi * s / (4 * a * ellipeinc(math.pi / 2, m))
    for _ in range(8):
        w = math.sqrt((a * math.sin(e)) ** 2 + (b * math.cos(e)) ** 2)
        e -= (a * (ellipeinc(e - math.pi / 2, m) - base) - s) / w
    return e


def _gl_cache():
    if NODES not in _GL:
        with mpmath.workdps(DPS + 10):
            nodes, weights = _gauss_legendre(NODES)
        _GL[NODES] = [+x for x in nodes], [+w for w in weights]
    return _GL[NODES]


class _Pair:
    """f = |D|^2 and f' of one pair, counting evaluations."""

    def __init__(self, row_i, row_j):
        self.i, self.j = _Track(row_i), _Track(row_j)
        self.offset = tuple(p - q for p, q in zip(self.i.p0[:2], self.j.p0[:2]))
        vi, vj = self.i.v, self.j.v
        dvz = self.i.vz - self.j.vz
        self.lip = mpmath.sqrt((vi + vj) ** 2 + dvz * dvz)
        self.accel = self.i.accel + self.j.accel
        self.evals = 0
        self.error = self.i.error + self.j.error   # m, position error of D

    def slack(self, level):
        """m^2 kept in hand against level^2: rounding plus the ellipse position error."""
        return SLACK + 4 * (level + 1) * mpf(self.error)

    def __call__(self, t):
        self.evals += 1
        if self.evals > MAX_STEPS:
            raise Uncertified(f"more than {MAX_STEPS} evaluations")
        xi, yi, zi, vxi, vyi = self.i.at(t)
        xj, yj, zj, vxj, vyj = self.j.at(t)
        dx = self.offset[0] + xi - xj
        dy = self.offset[1] + yi - yj
        dz = zi - zj
        wx, wy, wz = vxi - vxj, vyi - vyj, self.i.vz - self.j.vz
        f = dx * dx + dy * dy + dz * dz
        fp = 2 * (dx * wx + dy * wy + dz * wz)
        return f, fp, mpmath.sqrt(wx * wx + wy * wy + wz * wz)


def _largest_step(room) -> float:
    """Float64 estimate of the first h > 0 where ``room(h)`` (> 0 at 0, eventually < 0)
    turns negative: the longest step a bound allows. Only an estimate: the caller
    re-checks the step in mpmath."""
    hi = 1e-6
    while room(hi) > 0 and hi < 1e12:
        hi *= 2
    lo = 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if room(mid) > 0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * hi:
            break
    return lo


def _speed_bound(pair, wn, h):
    """|D'| on [t, t + h]: at most V_i + V_j (with the climb difference), and at most
    |D'(t)| + A h since |D''| <= A (tight for UAVs flying together)."""
    return min(pair.lip, wn + pair.accel * h)


def _bound(pair: _Pair, f, fp, wn, h, sign: int):
    """Upper (sign +1) or lower (-1) bound of f on [t, t + h] from f, f', |D'| at t.

    f'' = 2 |D'|^2 + 2 D . D'' lies in [-2 |D| A, 2 |D'|^2 + 2 |D| A], |D| <= |D(t)| +
    h max|D'|, and a convex (concave) quadratic takes its max (min) on [0, h] at an end.
    """
    lip = _speed_bound(pair, wn, h)
    dn = mpmath.sqrt(f) + lip * h
    if sign > 0:
        return f + max(0, fp * h + (lip * lip + dn * pair.accel) * h * h)
    return f + min(0, fp * h - dn * pair.accel * h * h)


def _step(pair: _Pair, f, fp, wn, level, sign: int, limit) -> tuple:
    """(h, reached): a certified step from a point with values (f, f', |D'|) keeping f
    below level^2 (sign +1) or above it (sign -1) on [t, t + h]; ``reached`` when the
    step covers ``limit`` (None: no limit)."""
    level2, slack = level * level, pair.slack(level)

    def ok(h):
        value = _bound(pair, f, fp, wn, h, sign)
        return value < level2 - slack if sign > 0 else value > level2 + slack

    if limit is not None and ok(limit):
        return limit, True
    f64, fp64, wn64 = float(f), float(fp), float(wn)
    gap = float(level2 - f) if sign > 0 else float(f - level2)
    lip0, acc = float(pair.lip), float(pair.accel)
    dn0 = math.sqrt(f64)

    def room(h):
        lip = min(lip0, wn64 + acc * h)
        dn = dn0 + lip * h
        if sign > 0:
            return gap - fp64 * h - (lip * lip + dn * acc) * h * h
        return gap + fp64 * h - dn * acc * h * h

    h = _largest_step(room) * (1 - 1e-9)
    if limit is not None:
        h = min(h, float(limit))
    h = mpf(h)
    for _ in range(60):
        if ok(h):
            return h, False
        h /= 2
    return mpf(0), False


def _first_crossing(pair: _Pair, level, t, horizon):
    """Certified upper stepping from t (f(t) < level^2): ("inf", None, None) if
    f < level^2 on [t, horizon], else ("finite", lo, hi) with f < level^2 on [t, lo],
    f(hi) >= level^2 and lo < hi <= min(lo + WIDTH, horizon)."""
    level2 = level * level
    f, fp, wn = pair(t)
    if f >= level2:
        raise Uncertified("stepping started out of range")
    while True:
        h, reached = _step(pair, f, fp, wn, level, +1, horizon - t)
        if reached:
            return "inf", None, None
        if h < TINY:
            lo = t + h
            hi = min(lo + WIDTH, horizon)     # a crossing after the horizon is no break
            if pair(hi)[0] >= level2 + pair.slack(level):
                return "finite", lo, hi
            t = lo       # [t, lo] proven; not on a crossing yet (a very close approach)
            f, fp, wn = pair(t)
            continue
        t = t + h
        f, fp, wn = pair(t)


def _excursion_depth(pair: _Pair, level, t, want) -> float:
    """Depth d - level proven for the excursion through t (f(t) >= level^2): lower
    stepping keeps f >= level^2 until d >= level + want (or the excursion ends)."""
    target2 = (level + want) ** 2
    f, fp, wn = pair(t)
    best = mpmath.sqrt(f) - level
    for _ in range(20_000):
        if f >= target2:
            return float(want)
        h, _ = _step(pair, f, fp, wn, level, -1, None)
        if h < TINY:
            break
        t = t + h
        f, fp, wn = pair(t)
        best = max(best, mpmath.sqrt(f) - level)
    return float(best)


def certify(row_i, row_j, comm_range, horizon, *, margin=1e-3, depth=1.0) -> Answer:
    """The certified LLT of one pair (module doc).

    Args:
      row_i, row_j: the two UAV rows (:data:`ROW`), floats.
      comm_range: r, m.
      horizon: H, s.
      margin: m, the inf margin to try to prove (0: only d < r).
      depth: m, the excursion depth to try to prove for a finite answer.

    Returns:
      :class:`Answer`.

    Raises:
      Uncertified: the case needs more than ``MAX_STEPS`` evaluations.
    """
    with mpmath.workdps(DPS):
        pair = _Pair(row_i, row_j)
        r, big_h = mpf(float(comm_range)), mpf(float(horizon))
        f0 = pair(mpf(0))[0]
        if f0 >= r * r:
            return Answer("zero", None, None, float(mpmath.sqrt(f0) - r), 0.0, pair.evals)
        t = mpf(0)
        if margin > 0 and mpmath.sqrt(f0) < r - margin:
            kind, lo, _ = _first_crossing(pair, r - mpf(margin), t, big_h)
            if kind == "inf":
                return Answer("inf", None, None, float(margin), 0.0, pair.evals)
            t = lo      # f < (r - margin)^2 < r^2 on [0, lo]: resume against r from there
        kind, lo, hi = _first_crossing(pair, r, t, big_h)
        if kind == "inf":       # d < r proven, the margin not
            return Answer("inf", None, None, 0.0, 0.0, pair.evals)
        got = _excursion_depth(pair, r, hi, mpf(depth))
        return Answer("finite", lo, hi, 0.0, got, pair.evals)

