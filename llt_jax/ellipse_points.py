"""Points on an ellipse, in NumPy (no JAX): field checks, the nearest point and the
eccentric anomaly of a position that must lie on its ellipse.

The ellipse has centre c, semi-axes a >= b > 0 and major axis along u = (cos psi,
sin psi): p(E) = c + a cos(E) u + b sin(E) v, v = (-sin psi, cos psi). File readers and
:func:`llt_jax.swarm.hello_fields` use these checks before JAX is set up; the motion
along the ellipse is :mod:`llt_jax.ellipse`.
"""

from __future__ import annotations

import numpy as np

from .swarm import check_finite, parse_state

__all__ = ["per_uav", "turn_directions", "validate_ellipse", "nearest_point", "ellipse_phase",
           "ON_ELLIPSE_RTOL", "ELLIPSE_FIELDS"]

#: Relative tolerance (of the semi-major axis) on the distance of a position from its ellipse.
ON_ELLIPSE_RTOL = 1e-6

ELLIPSE_FIELDS = ("center", "altitude", "semi_major", "semi_minor", "orientation",
                  "direction", "speed", "climb_rate", "phase")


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
    get = fields._asdict() if hasattr(fields, "_asdict") else fields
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


def nearest_point(x, y, a, b, steps: int = 160):
    """Nearest point of (x/a)^2 + (y/b)^2 = 1 (a >= b > 0) to (x, y) and its distance (NumPy).

    Eberly's method: in the first quadrant the nearest point is
    (r y0 / (s + r), y1 / (s + 1)) with r = (a/b)^2, z = (y0/a, y1/b), s the root of
    (r z0 / (s + r))^2 + (z1 / (s + 1))^2 = 1, found by bisection; points on an axis
    are closed form.
    """
    sx = np.where(x < 0, -1.0, 1.0)
    sy = np.where(y < 0, -1.0, 1.0)
    y0, y1 = np.abs(x), np.abs(y)
    z0, z1 = y0 / a, y1 / b
    r = (a / b) ** 2
    g = z0 * z0 + z1 * z1 - 1.0
    lo = z1 - 1.0
    hi = np.where(g < 0, 0.0, np.hypot(r * z0, z1) - 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):   # axis points: replaced below
        for _ in range(steps):
            s = 0.5 * (lo + hi)
            f = (r * z0 / (s + r)) ** 2 + (z1 / (s + 1.0)) ** 2 - 1.0
            lo = np.where(f > 0, s, lo)
            hi = np.where(f < 0, s, hi)
        s = 0.5 * (lo + hi)
        x0 = r * y0 / (s + r)
        x1 = y1 / (s + 1.0)
    # on the major axis (y1 = 0): inside the evolute the nearest point is off the axis
    numer, denom = a * y0, (a - b) * (a + b)
    inside = numer < denom
    xde = np.where(inside, numer / np.where(denom > 0, denom, 1.0), 1.0)
    ax0 = np.where(inside, a * xde, a)
    ax1 = np.where(inside, b * np.sqrt(np.maximum(1.0 - xde * xde, 0.0)), 0.0)
    on_major = y1 == 0
    on_minor = (y0 == 0) & ~on_major
    x0 = np.where(on_major, ax0, np.where(on_minor, 0.0, x0))
    x1 = np.where(on_major, ax1, np.where(on_minor, b, x1))
    exact = (g == 0) & ~on_major & ~on_minor
    x0, x1 = np.where(exact, y0, x0), np.where(exact, y1, x1)
    return sx * x0, sy * x1, np.hypot(x0 - y0, x1 - y1)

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
    d = p - c
    cu, su = np.cos(psi), np.sin(psi)
    xl, yl = cu * d[:, 0] + su * d[:, 1], -su * d[:, 0] + cu * d[:, 1]
    x0, x1, dist = nearest_point(xl, yl, a, b)
    tol = ON_ELLIPSE_RTOL * a
    bad = np.flatnonzero(dist > tol)
    if bad.size:
        k = bad[0]
        raise ValueError(f"position: UAV {k} is not on its ellipse: distance from the "
                         f"ellipse = {float(dist[k])!r} m but tolerance = "
                         f"{ON_ELLIPSE_RTOL:g} * semi_major = {float(tol[k])!r} m")
    return np.arctan2(x1 / b, x0 / a)
