"""Motion on an ellipse at constant ground speed: the inverse arc length as a Fourier series.

**Geometry.** A UAV flies the ellipse with centre c, semi-axes a >= b > 0 and major axis
along u = (cos psi, sin psi) (v = (-sin psi, cos psi), the minor axis):

    p(E) = c + a cos(E) u + b sin(E) v,        E the eccentric anomaly (increasing CCW).

The phase of a UAV is E0, its eccentric anomaly at t = 0. Arc length s is measured from
the vertex c + a u, counter-clockwise positive; P is the perimeter and
sigma = 2 pi s / P the *arc angle* (sigma = E on a circle). At ground speed V in direction
d (+1 CCW, -1 CW) the arc angle is affine in time,

    sigma(t) = sigma(E0) + d (2 pi V / P) t,        z(t) = z0 + vz t.

**Inverse arc length.** E(sigma) = sigma + f(sigma) with f odd and pi-periodic (the
ellipse's two mirror symmetries), so

    f(sigma) = sum_{k>=1} c_k sin(2 k sigma),   c_k = 1/(pi k) int_0^pi cos(2 k sigma(E)) dE

(integrate (2/pi) int f sin(2 k sigma) dsigma by parts and substitute E for sigma). The
forward map is explicit: the speed along E is w(E) = sqrt(a^2 sin^2 E + b^2 cos^2 E)
= ((a + b)/2) |1 - q e^(2iE)| with q = (a - b)/(a + b), and sigma(E) = (1/wbar) int_0^E w,
wbar = P / (2 pi).

**Error bound (proof sketch).** W(E), the continuation of w, is analytic for
|Im E| < lambda = artanh(b/a) = ln(1/q)/2, where it vanishes (E = i lambda) and
Re W > 0. The integrand e^(2ik sigma(E)) is pi-periodic, so the contour of c_k may be
moved to Im E = lambda: |c_k| <= e^(-2 k eta) / k with eta = inf_u Im sigma(u + i lambda).
Writing Im sigma(u + i tau) = (1/wbar) int_0^tau Re W(u + iv) dv and using
Re W >= sqrt(Re W^2) >= sqrt(b^2 cosh^2 v - a^2 sinh^2 v) (Re W^2 is smallest at u = 0):

    eta >= (1/wbar) int_0^lambda sqrt(b^2 cosh^2 v - a^2 sinh^2 v) dv      (sharp: u = 0),

computed as a right Riemann sum of the decreasing integrand (a lower bound). Hence

    |E_K(sigma) - E(sigma)| <= e^(-2(K+1) eta) / ((K+1)(1 - e^(-2 eta)))      (truncation)

and the horizontal position error is at most a times the error in E (|dp/dE| <= a).
The coefficients are computed from an M-point grid in E (M = ``grid``): sigma on the
grid by spectral integration of the sampled w (the Fourier coefficients of
|1 - q e^(i theta)| are at most q^n / (1 - q^2), so aliasing and truncation leave a grid
error delta <= q^(M/2) (q/(1 - q^M) + 1/M) / ((1 - q)(1 - q^2)), which moves each c_k by
at most 2 delta), and c_k by the trapezoidal rule, exact up to aliasing
<= (2/k) q^(M/2 - k) / (1 - q^(M/2)) (shift the contour to |Im E| = -+lambda/2, where
|sigma'| <= 2 because wbar >= (a + b)/2). sigma(E0) comes from the same forward series
(error delta; |dp/dsigma| = wbar <= a). :func:`ellipse_error_bound` adds it up:

    |p_K(t) - p(t)| <= a [trunc + 2 (1 + ln K) q^(M/2 - K) / (1 - q^(M/2)) + (2K + 1) delta],

and :func:`ellipse_terms` picks the smallest K meeting a position tolerance (M = 4K or
more). The bound is for exact arithmetic; float64 rounding measured below 2e-15 a.

eta ~ (pi^2/8)(b/a)^2 for thin ellipses, so K ~ (4/pi^2)(a/b)^2 ln(a/tol): a position
error of 1e-6 m on a = 1 km takes K = 31 terms at b/a = 0.5, 187 at 0.2, 732 at 0.1 and
2904 at 0.05. This is intrinsic to any Fourier series in time: the position itself is
singular at the complex arc angle i eta (the vertex turn, radius b^2/a, lasts a fraction
~(b/a)^2 of a lap). Ellipses needing more than ``max_terms`` are rejected by
:func:`ellipse_terms`; a thin ellipse needs a piecewise or Newton inverse instead.

**Differentiation.** Everything is jittable and differentiable (``jax.grad`` through
the FFT, the AGM and the series, w.r.t. a, b, V, psi, E0, c and t). At a == b the
derivative of c_1 w.r.t. the axes is not 0: use K >= 1 there when differentiating w.r.t.
a or b (:func:`ellipse_terms` returns K = 0 for circles, exact for positions only).

**Cost per evaluation** (:func:`ellipse_position_velocity`): one sin and one cos of
2 sigma, K Clenshaw steps (one multiply, two adds each), one sin and one cos of E, one
sqrt and one division (the unit tangent). The velocity is V times the exact unit tangent
at the computed E, so |v| = V to rounding.

**Bounds for certification.** |v| = V and |acceleration| = V^2 kappa(E) <= V^2 a / b^2
(:func:`ellipse_max_curvature`); the series positions differ from the exact ellipse by at
most :func:`ellipse_error_bound`.

**In a swarm.** A :class:`~llt_jax.swarm.Swarm` row with :class:`~llt_jax.swarm.EllipseAxes`
is a UAV on its ellipse (:func:`swarm_orbits` recovers centre and phase from its position
and heading, :func:`ellipse_swarm` goes the other way); the lifetime engine evaluates it
with :func:`orbit_point` on the per-UAV rows of :func:`orbit_rows`, K from
:func:`swarm_terms` (a position error of at most min(1e-8 m, tol / 8)).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .ellipse_points import ON_ELLIPSE_RTOL, anomaly_on_ellipse
from .limits import check_number
from .numerics import TWO_PI, wrap_angle
from .status import concrete
from .swarm import EllipseAxes, Swarm, check_finite, parse_state
from .trig import sincos

__all__ = ["Ellipse", "EllipseSeries", "ellipse_phase", "validate_ellipse",
           "ellipse_coefficients", "ellipse_terms", "ellipse_error_bound", "default_grid",
           "ellipse_position_velocity", "ellipse_positions", "ellipse_state",
           "ellipse_perimeter", "ellipse_max_curvature", "per_uav", "turn_directions",
           "sine_series", "orbit_point", "ellipse_swarm", "swarm_orbits", "swarm_terms",
           "orbit_rows", "series_rows", "ORBIT_ROWS", "SWARM_POSITION_TOL", "position_tol",
           "check_terms", "ON_ELLIPSE_RTOL",
           "DEFAULT_MAX_TERMS", "ELLIPSE_FIELDS"]

#: Largest number of Fourier terms :func:`ellipse_terms` accepts by default.
DEFAULT_MAX_TERMS = 1024

ELLIPSE_FIELDS = ("center", "altitude", "semi_major", "semi_minor", "orientation",
                  "direction", "speed", "climb_rate", "phase")

_AGM_STEPS = 10      # quadratic convergence: exact to rounding for b/a >= 1e-12
_RIEMANN = 4096      # intervals of the lower Riemann sum for eta


class Ellipse(NamedTuple):
    """Elliptical orbits of N UAVs (a pytree; row k is UAV k).

    Attributes:
      center: (N, 2) centre, m.
      altitude: (N,) altitude at t = 0, m.
      semi_major: (N,) a, m.
      semi_minor: (N,) b, m, 0 < b <= a.
      orientation: (N,) psi, direction of the major axis, rad CCW from +x.
      direction: (N,) +1 counter-clockwise, -1 clockwise.
      speed: (N,) ground speed V >= 0, m/s (constant along the ellipse).
      climb_rate: (N,) m/s.
      phase: (N,) eccentric anomaly E0 at t = 0, rad: the UAV is at
        c + a cos(E0) u + b sin(E0) v (see the module doc).
    """

    center: jnp.ndarray
    altitude: jnp.ndarray
    semi_major: jnp.ndarray
    semi_minor: jnp.ndarray
    orientation: jnp.ndarray
    direction: jnp.ndarray
    speed: jnp.ndarray
    climb_rate: jnp.ndarray
    phase: jnp.ndarray

    @classmethod
    def create(cls, center, semi_major, semi_minor, orientation, direction, speed, phase,
               altitude=0.0, climb_rate=0.0) -> "Ellipse":
        """Validated orbits; every argument but ``center`` (N, 2) may be a scalar (shared).

        ``direction`` takes +1 / -1 or "ccw" / "cw".

        Raises:
          ValueError: naming the argument and the UAV (see :func:`validate_ellipse`).
        """
        center = per_uav("center", center, None, (2,))
        n = center.shape[0]
        fields = dict(center=center, altitude=altitude, semi_major=semi_major,
                      semi_minor=semi_minor, orientation=orientation,
                      direction=turn_directions(direction, n), speed=speed,
                      climb_rate=climb_rate, phase=phase)
        fields = {k: per_uav(k, v, n) if k != "center" else v for k, v in fields.items()}
        validate_ellipse(fields)
        return cls(**{k: jnp.asarray(fields[k]) for k in ELLIPSE_FIELDS})

    @classmethod
    def from_position(cls, position, center, semi_major, semi_minor, orientation, direction,
                      speed, climb_rate=0.0) -> "Ellipse":
        """Orbits from the UAVs' current positions, which must lie on their ellipses.

        Args:
          position: (N, 3) current positions, m (z is the altitude).
          center ... climb_rate: as in :meth:`create`.

        Raises:
          ValueError: as :meth:`create`, or a position farther than
            ``ON_ELLIPSE_RTOL * semi_major`` from its ellipse (naming the UAV, the
            distance and the tolerance).
        """
        position = per_uav("position", position, None, (3,))
        n = position.shape[0]
        base = cls.create(per_uav("center", center, n, (2,)), semi_major, semi_minor,
                          orientation, direction, speed, 0.0, position[:, 2], climb_rate)
        phase = ellipse_phase(position[:, :2], base.center, base.semi_major, base.semi_minor,
                              base.orientation)
        return base._replace(phase=jnp.asarray(phase))


class EllipseSeries(NamedTuple):
    """Per-UAV constants of the elliptical motion in the form the kernels use (a pytree).

    Leaves have the UAVs' leading shape (...,) (``center``, ``major`` (..., 2);
    ``coefficients`` (..., K)). Built by :func:`ellipse_coefficients`.
    """

    center: jnp.ndarray        # (..., 2) m
    altitude: jnp.ndarray      # (...,) m at t = 0
    major: jnp.ndarray         # (..., 2) unit major axis (cos psi, sin psi)
    semi_major: jnp.ndarray    # (...,) a, m
    semi_minor: jnp.ndarray    # (...,) b, m
    direction: jnp.ndarray     # (...,) +1 CCW, -1 CW
    speed: jnp.ndarray         # (...,) V, m/s
    climb_rate: jnp.ndarray    # (...,) m/s
    sigma0: jnp.ndarray        # (...,) arc angle at t = 0, rad
    rate: jnp.ndarray          # (...,) d sigma / dt = direction 2 pi V / P, rad/s
    perimeter: jnp.ndarray     # (...,) P, m
    max_curvature: jnp.ndarray  # (...,) a / b^2, 1/m
    coefficients: jnp.ndarray  # (..., K) c_k of E(sigma) = sigma + sum c_k sin(2 k sigma)


# --------------------------------------------------------------------------- validation

def per_uav(name: str, value, n: int | None, tail: tuple = ()) -> np.ndarray:
    """``value`` as a float64 NumPy array of shape (n, *tail), finite (scalars broadcast).

    With ``n`` None the leading size is taken from ``value`` (no broadcasting).

    Raises:
      ValueError: naming ``name`` (and the UAV) for booleans, non-numbers, a wrong shape
        or a non-finite entry.
    """
    if isinstance(value, (bool, np.bool_)) or (isinstance(value, np.ndarray)
                                               and value.dtype == bool):
        raise ValueError(f"{name}: expected numbers, got booleans")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {value!r}") from None
    if n is None:
        if arr.ndim != 1 + len(tail) or arr.shape[1:] != tuple(tail):
            raise ValueError(f"{name}: expected shape (N, {', '.join(map(str, tail))}), "
                             f"got {arr.shape}")
    else:
        want = (n, *tail)
        if arr.ndim == 0 and not tail:
            arr = np.full(want, float(arr))
        elif arr.shape != want:
            raise ValueError(f"{name}: expected a scalar or shape {want}, got {arr.shape}")
    check_finite(name, arr)
    return arr


def turn_directions(direction, n: int) -> np.ndarray:
    """(n,) float +1 / -1 from +1 / -1 / "ccw" / "cw" (a scalar is shared); ValueError else."""
    values = np.asarray(direction, dtype=object)
    values = np.full(n, values.item(), dtype=object) if values.ndim == 0 else values
    if values.shape != (n,):
        raise ValueError(f"direction: expected a scalar or shape ({n},), got {values.shape}")
    out = np.array([parse_state(v, row=k) for k, v in enumerate(values)], dtype=float)
    bad = np.flatnonzero(out == 0)
    if bad.size:
        raise ValueError(f"direction: UAV {bad[0]}: an orbit turns: expected +1 / 'ccw' or "
                         f"-1 / 'cw', got {values[bad[0]]!r}")
    return out


def validate_ellipse(fields) -> None:
    """Check shapes and values of orbit fields; ValueError names the field and the UAV.

    Accepts an :class:`Ellipse` or a dict of its fields (concrete values): finite
    numbers, 0 < semi_minor <= semi_major, direction +1 or -1, speed >= 0.
    """
    get = fields._asdict() if isinstance(fields, Ellipse) else fields
    center = per_uav("center", get["center"], None, (2,))
    n = center.shape[0]
    f = {k: per_uav(k, get[k], n) for k in ELLIPSE_FIELDS if k != "center"}
    a, b = f["semi_major"], f["semi_minor"]
    for k in range(n):
        if not a[k] > 0:
            raise ValueError(f"semi_major: UAV {k}: expected a > 0, got {float(a[k])!r}")
        if not b[k] > 0:
            raise ValueError(f"semi_minor: UAV {k}: expected b > 0, got {float(b[k])!r}")
        if b[k] > a[k]:
            raise ValueError(f"semi_minor: UAV {k}: expected b <= semi_major a = "
                             f"{float(a[k])!r}, got b = {float(b[k])!r} (swap the axes and "
                             "turn orientation by pi/2)")
    bad = np.flatnonzero(np.abs(f["direction"]) != 1)
    if bad.size:
        raise ValueError(f"direction: UAV {bad[0]}: expected +1 (CCW) or -1 (CW), got "
                         f"{float(f['direction'][bad[0]])!r}")
    bad = np.flatnonzero(f["speed"] < 0)
    if bad.size:
        raise ValueError(f"speed: UAV {bad[0]}: expected a speed >= 0, got "
                         f"{float(f['speed'][bad[0]])!r}")


def _concrete(tree) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tree))


# --------------------------------------------------------------------------- geometry

def ellipse_perimeter(semi_major, semi_minor):
    """Perimeter P of the ellipse, m, by the arithmetic-geometric mean (jittable).

    P = 2 pi (a^2 - sum_n 2^(n-1) c_n^2) / AGM(a, b), c_0^2 = a^2 - b^2,
    c_(n+1) = (a_n - b_n)/2 (Gauss-Legendre; quadratic convergence, a fixed 10 steps).
    """
    a = jnp.asarray(semi_major)
    b = jnp.asarray(semi_minor)
    total = 0.5 * (a - b) * (a + b)          # 2^-1 c_0^2, without the sqrt of 0 at a = b
    an, bn, scale = a, b, 0.5
    for _ in range(_AGM_STEPS):
        c = 0.5 * (an - bn)
        an, bn = 0.5 * (an + bn), jnp.sqrt(an * bn)
        scale = 2.0 * scale
        total = total + scale * c * c
    return TWO_PI * (a * a - total) / an


def ellipse_max_curvature(semi_major, semi_minor):
    """Largest curvature of the ellipse, a / b^2 (1/m), at the ends of the major axis.

    Curvature at E is a b / (a^2 sin^2 E + b^2 cos^2 E)^(3/2), so at ground speed V
    the acceleration is at most V^2 a / b^2.
    """
    b = jnp.asarray(semi_minor)
    return jnp.asarray(semi_major) / (b * b)


def ellipse_phase(position, center, semi_major, semi_minor, orientation) -> np.ndarray:
    """Eccentric anomaly E0 of positions that must lie on their ellipses (NumPy, validated).

    Args:
      position: (N, 2) (or (N, 3); z is ignored) positions, m.
      center: (N, 2) m; semi_major, semi_minor: (N,) m, 0 < b <= a; orientation: (N,) rad.

    Returns:
      (N,) E0 in (-pi, pi] of the nearest point of the ellipse (the position itself to
      rounding).

    Raises:
      ValueError: a position farther than ``ON_ELLIPSE_RTOL * semi_major`` from its
        ellipse, naming the UAV, the distance and the tolerance; bad axes as in
        :func:`validate_ellipse`.
    """
    p = np.asarray(position, float)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"position: expected shape (N, 2) or (N, 3), got {p.shape}")
    n = p.shape[0]
    p = per_uav("position", p[:, :2], n, (2,))
    c = per_uav("center", center, n, (2,))
    a, b = per_uav("semi_major", semi_major, n), per_uav("semi_minor", semi_minor, n)
    psi = per_uav("orientation", orientation, n)
    validate_ellipse(dict(center=c, altitude=0.0, semi_major=a, semi_minor=b,
                          orientation=psi, direction=1.0, speed=0.0, climb_rate=0.0,
                          phase=0.0))
    return anomaly_on_ellipse(p, c, a, b, psi)


# --------------------------------------------------------------------------- the series

def sine_series(coefficients, x, axis: int = -1, unrolled: bool = False):
    """sum_{k=1}^{K} coefficients[k-1] sin(k x) by Clenshaw's recurrence.

    One sin and one cos of x and K steps b_k = c_k + 2 cos(x) b_(k+1) - b_(k+2); the sum
    is b_1 sin x. The terms run along ``axis`` of ``coefficients`` (the last by default:
    (..., K); the solver's lanes hold them as (K, lanes), ``axis=0``); the rest
    broadcasts against ``x``. ``unrolled``: the recurrence written out (one elementwise
    expression XLA fuses into a single loop: the solver's lanes) instead of a ``scan``
    (compiles fast, also in reverse mode).
    """
    x = jnp.asarray(x)
    coefficients = jnp.moveaxis(coefficients, axis, 0)
    k_terms = coefficients.shape[0]
    shape = jnp.broadcast_shapes(x.shape, coefficients.shape[1:])
    zero = jnp.zeros(shape, jnp.result_type(x, coefficients))
    if k_terms == 0:
        return zero
    sin_x, cos_x = sincos(x)
    two_cos = 2.0 * cos_x
    if unrolled:
        b1, b2 = zero, zero
        for k in range(k_terms - 1, -1, -1):
            b1, b2 = coefficients[k] + two_cos * b1 - b2, b1
        return b1 * sin_x

    def step(carry, ck):
        b1, b2 = carry
        return (ck + two_cos * b1 - b2, b1), None

    (b1, _), _ = jax.lax.scan(step, (zero, zero), coefficients[::-1], unroll=8)
    return b1 * sin_x


#: Grid rows per block of :func:`_cos_means`: the recurrence's arrays then stay in a
#: core's cache (one block of all rows measured 1.5x slower for 512 ellipses).
_BLOCK = 16


def _cos_means(sigma, terms: int, grid: int):
    """mean_j cos(2 k sigma_j) over the M = ``grid`` points E_j = pi j / M, k = 1..K,
    (..., K): the trapezoidal rule for k c_k, from the interior half ``sigma`` (...,
    M/2 - 1) = sigma(E_j), j = 1..M/2 - 1. sigma(pi - E) = pi - sigma(E) makes points j and
    M - j equal, and j = 0, M/2 give 1 and (-1)^k; cos(2 k sigma) by the Chebyshev
    recurrence cos(2(k+1) s) = 2 cos(2 s) cos(2 k s) - cos(2(k-1) s) (one cos per point
    instead of K; rounding grows like k eps)."""
    lead, half = sigma.shape[:-1], sigma.shape[-1]
    flat = sigma.reshape(-1, half)
    rows = flat.shape[0]
    block = min(_BLOCK, max(rows, 1))
    blocks = jnp.pad(flat, ((0, -rows % block), (0, 0))).reshape(-1, block, half)

    def sums(s):
        two_cos = 2.0 * jnp.cos(2.0 * s)

        def step(carry, _):
            prev, cur = carry
            return (cur, two_cos * cur - prev), jnp.sum(cur, axis=-1)

        start = (jnp.ones_like(s), 0.5 * two_cos)
        return jax.lax.scan(step, start, None, length=terms, unroll=min(terms, 8))[1].T

    total = jax.lax.map(sums, blocks).reshape(-1, terms)[:rows]
    ends = 1.0 + (-1.0) ** jnp.arange(1, terms + 1, dtype=sigma.dtype)
    return ((2.0 * total + ends) / grid).reshape(lead + (terms,))


def default_grid(terms: int) -> int:
    """Grid size M used for K = ``terms`` coefficients: a power of two >= max(256, 4 K)."""
    return max(256, 1 << max(0, math.ceil(math.log2(max(4 * terms, 1)))))


@functools.partial(jax.jit, static_argnames=("terms", "grid"))
def _series(e: Ellipse, terms: int, grid: int) -> EllipseSeries:
    a = jnp.asarray(e.semi_major)
    b = jnp.asarray(e.semi_minor)
    dtype = jnp.result_type(a, b, float)
    a, b = a.astype(dtype), b.astype(dtype)
    perimeter = ellipse_perimeter(a, b)
    wbar = perimeter / TWO_PI
    ee = jnp.pi * jnp.arange(grid, dtype=dtype) / grid                 # E_j, one half lap
    w = jnp.hypot(a[..., None] * jnp.sin(ee), b[..., None] * jnp.cos(ee))
    spec = jnp.fft.rfft(w, axis=-1).real / grid                       # w = wbar + 2 sum F_n cos
    n = jnp.arange(1, grid // 2, dtype=dtype)
    forward = spec[..., 1:grid // 2] / (n * wbar[..., None])          # sigma = E + sum d_n sin 2nE
    pad = jnp.zeros(forward.shape[:-1] + (1,), dtype)
    half = jnp.concatenate([pad, -0.5j * grid * forward, pad], -1)    # irfft: sum d_n sin 2nE
    sigma = ee + jnp.fft.irfft(half, n=grid, axis=-1)                 # sigma(E_j)

    if terms:
        ks = jnp.arange(1, terms + 1, dtype=dtype)
        coeffs = _cos_means(sigma[..., 1:grid // 2], terms, grid) / ks
    else:
        coeffs = jnp.zeros(a.shape + (0,), dtype)
    phase = jnp.asarray(e.phase, dtype)
    sigma0 = phase + sine_series(forward, 2.0 * phase)
    psi = jnp.asarray(e.orientation, dtype)
    speed = jnp.asarray(e.speed, dtype)
    direction = jnp.asarray(e.direction, dtype)
    return EllipseSeries(
        center=jnp.asarray(e.center, dtype), altitude=jnp.asarray(e.altitude, dtype),
        major=jnp.stack([jnp.cos(psi), jnp.sin(psi)], -1), semi_major=a, semi_minor=b,
        direction=direction, speed=speed, climb_rate=jnp.asarray(e.climb_rate, dtype),
        sigma0=sigma0, rate=direction * TWO_PI * speed / perimeter, perimeter=perimeter,
        max_curvature=ellipse_max_curvature(a, b), coefficients=coeffs)


def ellipse_coefficients(ellipse: Ellipse, terms: int, *, grid: int | None = None
                         ) -> EllipseSeries:
    """Precompute the per-UAV series form of elliptical orbits (jittable; once per UAV).

    Args:
      ellipse: the orbits (any leading shape; values are validated when concrete).
      terms: K, the number of Fourier terms (static); :func:`ellipse_terms` gives the
        smallest K for a position tolerance.
      grid: M, points of the half-lap grid in E (static, a power of two > 2 K; default
        :func:`default_grid`).

    Returns:
      The :class:`EllipseSeries`: arc angle at t = 0, its rate, the perimeter (AGM),
      the curvature bound a / b^2 and the coefficients c_1..c_K.

    Raises:
      ValueError: bad orbit fields (concrete values only), or ``grid`` <= 2 ``terms``.
    """
    terms = int(terms)
    grid = default_grid(terms) if grid is None else int(grid)
    if terms < 0:
        raise ValueError(f"terms: expected an integer >= 0, got {terms}")
    if grid <= 2 * terms or grid % 2:
        raise ValueError(f"grid: expected an even number > 2 terms = {2 * terms}, got {grid}")
    if not isinstance(ellipse, Ellipse):
        raise ValueError(f"ellipse: expected a llt_jax.Ellipse, got {type(ellipse).__name__}")
    if _concrete(ellipse) and np.ndim(ellipse.semi_major) == 1:
        validate_ellipse(ellipse)
    return _series(ellipse, terms, grid)


def _eta_and_q(a: np.ndarray, b: np.ndarray):
    """Lower bound on the strip half-width eta of E(sigma), and q = (a - b)/(a + b)."""
    q = (a - b) / (a + b)
    lam = np.where(b < a, np.arctanh(np.minimum(b / a, 1.0 - 1e-16)), 0.0)
    v = lam[:, None] * np.arange(1, _RIEMANN + 1) / _RIEMANN           # right end points
    sh = np.sinh(v)
    g = np.sqrt(np.maximum(b[:, None] ** 2 - ((a - b) * (a + b))[:, None] * sh * sh, 0.0))
    with jax.ensure_compile_time_eval():   # host numbers, also while a jit is tracing
        wbar = np.asarray(ellipse_perimeter(a, b), float) / TWO_PI
    eta = np.where(b < a, g.sum(1) * lam / _RIEMANN / wbar, np.inf)
    return eta, q


def _bound(a, eta, q, terms: int, grid: int) -> np.ndarray:
    """a (truncation + coefficient aliasing + sigma grid error), the module doc's bound."""
    finite = np.isfinite(eta)
    safe_eta = np.where(finite, eta, 1.0)
    k1 = terms + 1
    with np.errstate(over="ignore", under="ignore"):
        trunc = np.where(finite, np.exp(-2.0 * k1 * safe_eta) / (k1 * -np.expm1(-2.0 * safe_eta)),
                         0.0)
        qm = q ** (grid / 2)
        delta = qm * (q / (1.0 - q ** grid) + 1.0 / grid) / ((1.0 - q) * (1.0 - q * q))
        alias = (2.0 * (1.0 + math.log(terms)) * q ** (grid / 2 - terms) / (1.0 - qm)
                 if terms else 0.0)
    return a * np.where(q > 0, trunc + alias + (2.0 * terms + 1.0) * delta, 0.0)


def ellipse_error_bound(ellipse: Ellipse, terms: int, *, grid: int | None = None) -> np.ndarray:
    """Proven bound on the horizontal position error of the K-term series, per UAV (m).

    a (truncation + aliasing of the coefficients + grid error of sigma), see the module
    doc; valid for exact arithmetic (float64 rounding measured below 2e-15 a).

    Returns:
      (N,) NumPy float64 bounds, m; +inf where ``grid`` <= 2 ``terms``.
    """
    validate_ellipse(ellipse)
    terms = int(terms)
    grid = default_grid(terms) if grid is None else int(grid)
    a = np.asarray(ellipse.semi_major, float)
    if grid <= 2 * terms:
        return np.full(a.shape, np.inf)
    eta, q = _eta_and_q(a, np.asarray(ellipse.semi_minor, float))
    return _bound(a, eta, q, terms, grid)


def _terms_estimate(a, b, tol):
    """(eta, q, eta made finite, upper): ``upper`` the K the truncation alone needs (without
    its 1/(K+1)), an upper estimate of the K each orbit needs for position error tol."""
    eta, q = _eta_and_q(a, b)
    finite = np.isfinite(eta)
    safe = np.where(finite, eta, 1.0)
    upper = np.where(finite, np.log(a / (tol * -np.expm1(-2.0 * safe))) / (2.0 * safe), 0.0)
    return eta, q, safe, upper


def ellipse_terms(ellipse: Ellipse, tol: float = 1e-6, *,
                  max_terms: int = DEFAULT_MAX_TERMS) -> int:
    """Smallest K whose proven position error bound is <= ``tol`` for every UAV.

    Args:
      ellipse: the orbits (concrete).
      tol: m, > 0, the position error allowed (well below the solver's 1 cm).
      max_terms: the largest K accepted.

    Returns:
      K (0 when every orbit is a circle), for the grid :func:`default_grid` (K).

    Raises:
      ValueError: bad orbits or ``tol``, or an orbit too eccentric for ``max_terms``
        terms (naming the UAV, b/a and about how many terms it needs).
    """
    validate_ellipse(ellipse)
    tol = check_number("tol", tol, low=0, low_open=True, unit="m")
    a = np.asarray(ellipse.semi_major, float)
    b = np.asarray(ellipse.semi_minor, float)
    if a.size == 0:
        return 0
    eta, q, safe, upper = _terms_estimate(a, b, tol)
    worst = int(np.argmax(upper))
    if upper[worst] - 1 > max_terms:
        raise ValueError(
            f"semi_minor: UAV {worst}: b/a = {b[worst] / a[worst]:.4g} needs about "
            f"{int(upper[worst])} Fourier terms for a position error <= {tol:g} m (about "
            f"(4/pi^2) (a/b)^2 ln(a/tol)); max_terms = {max_terms}: use a rounder ellipse, "
            "a larger tol or a larger max_terms")
    lower = np.maximum(upper - np.log1p(upper) / (2.0 * safe) - 2, 0)   # with the 1/(K+1)
    k = int(np.max(lower))
    while k <= max_terms:
        if np.all(_bound(a, eta, q, k, default_grid(k)) <= tol):
            return k
        k += 1
    raise ValueError(f"semi_minor: no K <= max_terms = {max_terms} meets tol = {tol:g} m "
                     f"for every UAV (the most eccentric has b/a = "
                     f"{float(np.min(b / a)):.4g})")


# --------------------------------------------------------------------------- the kernel

def orbit_point(sigma, coefficients, a, b, ux, uy, axis: int = -1, unrolled: bool = False):
    """Where on its ellipse a UAV is at arc angle ``sigma``, relative to the centre.

    Args (elementwise, broadcast): sigma, rad; coefficients, the series c_k along
    ``axis`` (see :func:`sine_series`, also for ``unrolled``: the solver's lanes, where
    the sum is also kept to one evaluation per lane); a > 0, b, m; (ux, uy) the unit
    major axis.

    Returns:
      (rx, ry, tx, ty, w): p - c, m; dp/dE (tx, ty), m/rad, counter-clockwise;
      w = |dp/dE|. E = sigma + sum c_k sin(2 k sigma), evaluated on the half lap
      |sigma - n pi| <= pi/2 where the series converges fastest.
    """
    turns = jnp.round(sigma / jnp.pi)                   # E = e + turns pi, |e| <~ pi/2
    r = sigma - turns * jnp.pi
    e = r + sine_series(coefficients, 2.0 * r, axis, unrolled)
    if unrolled:
        # XLA copies cheap producers into each consumer's loop, so the K-term sum and the
        # sincos (both mere multiply-adds) ran once per output of the lane's step (7x);
        # a division is not copied, and one by a traced 1 (a > 0) is exact: one sum each
        one = jnp.maximum(jnp.sign(a), 1.0)
        e = e / one
    sign = 1.0 - 2.0 * jnp.remainder(turns, 2.0)
    se, ce = sincos(e)
    if unrolled:
        se, ce = se / one, ce / one
    ce, se = sign * ce, sign * se
    lx, ly = a * ce, b * se                             # local position
    tx, ty = -a * se, b * ce                            # dp/dE, local
    return (ux * lx - uy * ly, uy * lx + ux * ly, ux * tx - uy * ty, uy * tx + ux * ty,
            jnp.hypot(tx, ty))


@jax.jit
def _evaluate(s: EllipseSeries, t):
    """Position (..., 3), unit tangent in the flight direction (..., 2) and w(E) at t."""
    rx, ry, tx, ty, w = orbit_point(s.sigma0 + s.rate * t, s.coefficients, s.semi_major,
                                    s.semi_minor, s.major[..., 0], s.major[..., 1])
    px, py = s.center[..., 0] + rx, s.center[..., 1] + ry
    pz = s.altitude + s.climb_rate * t
    gain = s.direction / w
    dx, dy = gain * tx, gain * ty
    px, py, pz, dx, dy, w = jnp.broadcast_arrays(px, py, pz, dx, dy, w)
    return jnp.stack([px, py, pz], -1), jnp.stack([dx, dy], -1), w


def ellipse_position_velocity(series: EllipseSeries, t):
    """Position and velocity on the ellipse at time(s) t.

    Args:
      series: from :func:`ellipse_coefficients`, leaves of leading shape B.
      t: s, broadcastable against B (e.g. a scalar, (N,), or (T, 1) for (T, N)).

    Returns:
      (position, velocity), each (*broadcast(t, B), 3), m and m/s:
      p = c + a cos E u + b sin E v + (0, 0, z0 + vz t) with E = E(sigma(t)) from the
      series, and v = d V (-a sin E u + b cos E v) / w(E) + (0, 0, vz): V times the exact
      unit tangent at the computed E.
    """
    pos, tangent, _ = _evaluate(series, jnp.asarray(t))
    v = jnp.broadcast_to(series.speed, pos.shape[:-1])[..., None] * tangent
    vz = jnp.broadcast_to(series.climb_rate, pos.shape[:-1])[..., None]
    return pos, jnp.concatenate([v, vz], -1)


def ellipse_state(series: EllipseSeries, t) -> Swarm:
    """The osculating constant-curvature state at t (what the UAV would broadcast then).

    Returns:
      A :class:`Swarm` (leaves of shape broadcast(t, B)): position, heading (the tangent
      in the flight direction, also when V = 0), speed V, signed curvature
      d a b / w(E)^3 and climb rate.
    """
    s = series
    pos, tangent, w = _evaluate(s, jnp.asarray(t))
    shape = pos.shape[:-1]
    kappa = s.direction * s.semi_major * s.semi_minor / (w * w * w)
    return Swarm(pos, wrap_angle(jnp.arctan2(tangent[..., 1], tangent[..., 0])),
                 jnp.broadcast_to(s.speed, shape), jnp.broadcast_to(kappa, shape),
                 jnp.broadcast_to(s.climb_rate, shape))


def ellipse_positions(ellipse: Ellipse, t, *, tol: float = 1e-6,
                      max_terms: int = DEFAULT_MAX_TERMS):
    """Positions of every orbiting UAV at time(s) t, with K chosen for ``tol`` (convenience).

    Args:
      ellipse: (N,) orbits.
      t: s, scalar or array (broadcast against the UAV axis as ``t[..., None]``).
      tol: m, position error bound (see :func:`ellipse_terms`).

    Returns:
      (..., N, 3) positions, m.
    """
    series = ellipse_coefficients(ellipse, ellipse_terms(ellipse, tol, max_terms=max_terms))
    return ellipse_position_velocity(series, jnp.asarray(t)[..., None])[0]


# --------------------------------------------------------------------------- swarms

#: Position error (m) the series of a swarm's ellipses is chosen for in float64: far below
#: the solver's 1 cm, and a time error of at most 2e-8 m / d'(t*) at a crossing.
SWARM_POSITION_TOL = 1e-8


def ellipse_swarm(ellipse: Ellipse) -> Swarm:
    """The swarm rows of elliptical orbits: each UAV's state now and its axes (jittable).

    Returns:
      A :class:`Swarm` with ``ellipse`` set: position c + a cos E0 u + b sin E0 v (z the
      altitude), heading the tangent in the flight direction, speed V, curvature
      d a b / w^3 (the ellipse's at E0, w = |dp/dE|), climb rate, and the axes.
    """
    e = ellipse
    a, b = jnp.asarray(e.semi_major), jnp.asarray(e.semi_minor)
    psi = jnp.asarray(e.orientation)
    d = jnp.asarray(e.direction)
    rx, ry, tx, ty, w = orbit_point(jnp.asarray(e.phase), jnp.zeros(a.shape + (0,), a.dtype),
                                    a, b, jnp.cos(psi), jnp.sin(psi))
    c = jnp.asarray(e.center)
    position = jnp.stack([c[..., 0] + rx, c[..., 1] + ry,
                          jnp.broadcast_to(jnp.asarray(e.altitude), rx.shape)], -1)
    return Swarm(position, wrap_angle(jnp.arctan2(d * ty, d * tx)), jnp.asarray(e.speed),
                 d * a * b / (w * w * w), jnp.asarray(e.climb_rate),
                 ellipse=EllipseAxes(a, b, psi))


def swarm_orbits(swarm: Swarm) -> Ellipse:
    """The orbits of a swarm's ellipse rows in centre / phase form (jittable).

    From the row's position p, heading h and direction d = sign(curvature): the tangent
    d (-a sin E, b cos E) / w is (cos, sin)(h - psi), so E0 = atan2(-d cos(h - psi) / a,
    d sin(h - psi) / b) and c = p - a cos E0 u - b sin E0 v. Rows that fly arcs and
    straights (semi_major = 0) get a unit circle in their place (never used).
    """
    ax = swarm.ellipse
    on = ax.semi_major > 0
    a = jnp.where(on, ax.semi_major, 1.0)
    b = jnp.where(on, ax.semi_minor, 1.0)
    psi = ax.orientation
    d = jnp.where(swarm.curvature < 0, -1.0, 1.0).astype(a.dtype)
    hl = swarm.heading - psi
    e0 = jnp.arctan2(-d * jnp.cos(hl) / a, d * jnp.sin(hl) / b)
    rx, ry, _, _, _ = orbit_point(e0, jnp.zeros(a.shape + (0,), a.dtype), a, b, jnp.cos(psi),
                                  jnp.sin(psi))
    p = swarm.position
    return Ellipse(jnp.stack([p[:, 0] - rx, p[:, 1] - ry], -1), p[:, 2], a, b, psi, d,
                   swarm.speed, swarm.climb_rate, e0)


def _swarm_axes(swarm: Swarm, what: str):
    """(rows, orbits): the indices of the ellipse rows and their axes as an (R,)
    :class:`Ellipse` (the rest of its fields placeholders); ValueError for traced axes."""
    ax = swarm.ellipse
    a, b = (concrete(x) for x in (ax.semi_major, ax.semi_minor))
    if a is None or b is None:
        raise ValueError(f"{what}: the swarm's ellipse axes are traced (under jit), so the "
                         "number of Fourier terms cannot be chosen from them: pass "
                         "ellipse_terms=K (K = llt_jax.swarm_terms(swarm) outside jit)")
    a, b = np.asarray(a, float), np.asarray(b, float)
    rows = np.flatnonzero(a > 0)
    r = rows.size
    return rows, Ellipse(np.zeros((r, 2)), np.zeros(r), a[rows], b[rows], np.zeros(r),
                         np.ones(r), np.zeros(r), np.zeros(r), np.zeros(r))


def position_tol(swarm: Swarm, tol=None) -> float:
    """The series' position error allowed, m: :data:`SWARM_POSITION_TOL`, at least 16 ulps
    of the largest semi-major axis (float32), at most ``tol`` / 8 (the solver's tolerance
    keeps half of tol for the step bounds; the series may use a quarter of that half)."""
    a = concrete(swarm.ellipse.semi_major)
    top = 0.0 if a is None or np.size(a) == 0 else float(np.max(a))
    eps = float(jnp.finfo(jnp.asarray(swarm.ellipse.semi_major).dtype).eps)
    out = max(SWARM_POSITION_TOL, 16 * eps * top)
    t = None if tol is None else concrete(tol)
    return out if t is None else min(out, float(t) / 8)


def swarm_terms(swarm: Swarm, tol: float | None = None, *,
                max_terms: int = DEFAULT_MAX_TERMS) -> int:
    """Fourier terms K for a swarm's ellipses (static; concrete axes needed).

    The smallest K whose proven position error is <= :func:`position_tol` (the solver
    tolerance ``tol``, m, when given) on every ellipse row, rounded up to a multiple of 8
    (fewer compiled kernels), and at least 1 (the derivative w.r.t. the axes needs c_1
    even on a circle). Pass it as ``ellipse_terms`` under ``jit``.

    Raises:
      ValueError: traced axes, or an ellipse too eccentric for ``max_terms`` (naming the
        UAV and its b/a).
    """
    rows, orbits = _swarm_axes(swarm, "swarm_terms")
    if rows.size == 0:
        return 1
    allowed = position_tol(swarm, tol)
    a, b = np.asarray(orbits.semi_major, float), np.asarray(orbits.semi_minor, float)
    upper = _terms_estimate(a, b, allowed)[3]
    worst = int(np.argmax(upper))
    if upper[worst] - 1 > max_terms:
        raise ValueError(_too_thin(int(rows[worst]), a[worst], b[worst], allowed,
                                   int(upper[worst]), max_terms))
    return max(1, -(-ellipse_terms(orbits, allowed, max_terms=max_terms) // 8) * 8)


def _too_thin(row: int, a: float, b: float, error: float, needed: int, max_terms: int) -> str:
    """The message for an ellipse whose series needs more than ``max_terms`` terms: what
    helps is a thicker ellipse (the b/a that fits, from K ~ (4/pi^2) (a/b)^2 ln(a/error)),
    more terms given explicitly, or arcs; the solver's tol does not (the series' own error
    is capped at SWARM_POSITION_TOL)."""
    limit = math.sqrt(4.0 / math.pi ** 2 * math.log(a / error) / max_terms)
    return (f"ellipse.semi_minor: UAV {row}: b/a = {b / a:.4g} needs about {needed} Fourier "
            f"terms for a series position error <= {error:g} m, more than max_terms = "
            f"{max_terms}; the solver's tol does not change this (the series error is capped "
            f"at {SWARM_POSITION_TOL:g} m): use a thicker ellipse (b/a >= about {limit:.3g} "
            f"fits {max_terms} terms), pass ellipse_terms=K with K >= {needed} (compile time "
            "and memory grow with K), or fly the orbit as arcs and straights (a Plan, "
            "llt_jax.loiter)")


def check_terms(swarm: Swarm, terms: int, tol=None) -> None:
    """ValueError when ``terms`` Fourier terms do not meet :func:`position_tol` on every
    ellipse row (concrete axes; under ``jit`` the caller owns K)."""
    try:
        rows, orbits = _swarm_axes(swarm, "ellipse_terms")
    except ValueError:
        return
    if rows.size == 0:
        return
    bound = ellipse_error_bound(orbits, terms)
    allowed = position_tol(swarm, tol)
    worst = int(np.argmax(bound))
    if bound[worst] > allowed:
        raise ValueError(
            f"ellipse_terms: K = {terms} terms leave a proven position error of "
            f"{float(bound[worst]):.3g} m on UAV {rows[worst]} (b/a = "
            f"{float(orbits.semi_minor[worst] / orbits.semi_major[worst]):.3g}), more than "
            f"{allowed:.3g} m; K >= {swarm_terms(swarm, tol)} (llt_jax.swarm_terms) is enough")


#: Rows of :func:`orbit_rows` before the coefficients.
ORBIT_ROWS = 9


def orbit_rows(swarm: Swarm, terms: int, rows=None):
    """(9 + K, N) per-UAV constants of the solver's ellipse motion (jittable).

    Rows: on (1 on an ellipse, 0 else), the offset c - p from the UAV to its centre
    (x, y), the unit major axis (x, y), a, b, the arc angle at t = 0 and its rate
    d 2 pi V / P; then the K coefficients c_k. Motion relative to t = 0 needs no absolute
    coordinate: p(t) - p(0) = (c - p(0)) + (p(t) - c).

    ``rows``: (R,) int indices of the UAVs on ellipses (repeats allowed), when known: the
    series (K x grid work per UAV) is computed for them alone; the other columns hold a
    unit circle (on = 0, never used, but finite with finite derivatives, so that the
    selects in the solver pass no NaN cotangent).
    """
    if rows is not None:
        n = swarm.position.shape[0]
        sub = orbit_rows(jax.tree_util.tree_map(lambda f: f[rows], swarm), terms)
        unit = jnp.zeros(sub.shape[0], sub.dtype).at[jnp.array([3, 5, 6])].set(1.0)
        return jnp.broadcast_to(unit[:, None], (sub.shape[0], n)).at[:, rows].set(sub)
    s = ellipse_coefficients(swarm_orbits(swarm), terms)
    return series_rows(s, swarm.position, swarm.ellipse.semi_major > 0)


def series_rows(s: EllipseSeries, position, on):
    """The (9 + K, M) rows of :func:`orbit_rows` from a series (M,) whose ``sigma0`` is
    the arc angle now, the UAVs' (M, 3) positions now and (M,) ``on`` (on an ellipse)."""
    p = position
    head = jnp.stack([on.astype(s.rate.dtype), s.center[:, 0] - p[:, 0],
                      s.center[:, 1] - p[:, 1], s.major[:, 0], s.major[:, 1], s.semi_major,
                      s.semi_minor, s.sigma0, s.rate])
    return jnp.concatenate([head, s.coefficients.T])
