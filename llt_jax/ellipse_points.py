"""Points on an ellipse, in NumPy only (no JAX, no other llt_jax module): the nearest
point and the eccentric anomaly of a position that must lie on its ellipse.

The ellipse has centre c, semi-axes a >= b > 0 and major axis along u = (cos psi,
sin psi): p(E) = c + a cos(E) u + b sin(E) v with v = (-sin psi, cos psi). The Hello
fields (:func:`llt_jax.swarm.hello_fields`, run by file readers before JAX is set up)
and :func:`llt_jax.ellipse.ellipse_phase` check positions with the one function here.
"""

from __future__ import annotations

import numpy as np

__all__ = ["nearest_point", "anomaly_on_ellipse", "curvature_at_heading", "ON_ELLIPSE_RTOL"]

#: Relative tolerance (of the semi-major axis) on the distance of a position from its ellipse.
ON_ELLIPSE_RTOL = 1e-6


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


def curvature_at_heading(local_heading, a, b):
    """Unsigned curvature a b / w^3 of the ellipse where its tangent points along
    ``local_heading`` (rad, from the major axis); w = |dp/dE| there, and since the unit
    tangent is (-a sin E, b cos E) / w, 1 / w = |(cos h / a, sin h / b)|."""
    inv_w = np.hypot(np.cos(local_heading) / a, np.sin(local_heading) / b)
    return a * b * inv_w ** 3


def anomaly_on_ellipse(position, center, a, b, psi, rows=None) -> np.ndarray:
    """Eccentric anomaly E0 of positions that must lie on their (valid) ellipses.

    Args:
      position: (N, 2) m. center: (N, 2) m. a, b: (N,) semi-axes, 0 < b <= a, m.
      psi: (N,) major-axis direction, rad. rows: (N,) UAV numbers for the message
        (default 0..N-1).

    Returns:
      (N,) E0 in (-pi, pi] of the nearest point of the ellipse.

    Raises:
      ValueError: a position farther than ``ON_ELLIPSE_RTOL * a`` from its ellipse,
        naming the UAV, the distance and the tolerance.
    """
    d = np.asarray(position, float) - np.asarray(center, float)
    cu, su = np.cos(psi), np.sin(psi)
    xl, yl = cu * d[:, 0] + su * d[:, 1], -su * d[:, 0] + cu * d[:, 1]
    x0, x1, dist = nearest_point(xl, yl, a, b)
    tol = ON_ELLIPSE_RTOL * np.asarray(a, float)
    bad = np.flatnonzero(dist > tol)
    if bad.size:
        k = bad[0]
        row = k if rows is None else rows[k]
        raise ValueError(f"position: UAV {row} is not on its ellipse: distance from the "
                         f"ellipse = {float(dist[k])!r} m but tolerance = "
                         f"{ON_ELLIPSE_RTOL:g} * semi_major = {float(tol[k])!r} m")
    return np.arctan2(x1 / b, x0 / a)
