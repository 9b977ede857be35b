"""A UAV's constant-curvature state from three consecutive GPS fixes.

Three fixes a, b, c (oldest first) of a UAV on a circle determine it. With
horizontal chords B = b - a, C = c - b, A = c - a and angles measured by
atan2(cross, dot), inscribed angles give everything without the centre:

* the turn angle at b, delta = angle(B -> C), is half the heading change from
  a to c (the arc a -> c spans 2 delta; sign: + CCW, - CW);
* curvature kappa = 2 sin(delta) / |A| (signed; |A| is the chord of 2 delta);
* heading at c: psi_c = dir(C) + angle(B -> A) (a chord's direction is the
  heading at its start plus half the arc it spans);
* speed V = arc(a -> c) / (dt_ab + dt_bc) = |A| / (sinc(delta) (dt_ab + dt_bc));
* climb rate (z_c - z_a) / (dt_ab + dt_bc).

All are smooth through delta = 0 and exact for uneven spacing (the geometry
does not use the times; only the speed does, assuming it is constant). When
b lies within ``collinear_tol`` of the line a-c the UAV is taken as straight:
kappa = 0, heading dir(A). The state returned is at the newest fix c.

**GPS noise.** With independent noise of std sigma per coordinate and chord
l = V dt, first-order propagation gives std(delta) = sqrt(6) sigma / l, so

    std(kappa) ~ sqrt(6) sigma / l^2,  std(psi_c) ~ 2.55 sigma / l,  std(V) ~ sigma / (sqrt(2) dt)

(tested against Monte Carlo). With Hello fixes 1 s apart at 20 m/s (l = 20 m),
sigma = 1 m gives std(kappa) ~ 6e-3 1/m, more than the curvature of any
radius over 170 m: the three-fix estimate needs centimetre-level fixes (RTK)
or wider spacing. Measured on 400 random UAVs (V 10-40 m/s, R 50-600 m,
range 800 m, 3653 linked pairs, ``collinear_tol`` = max(1 mm, 3 sigma)), the
|LLT error| (median / 90th percentile, s) is:

    sigma       fixes 1 s apart      fixes 5 s apart
    0           < 1e-12              < 1e-12
    0.01 m      0.03 / 0.5           0.003 / 0.02
    0.1 m       0.4  / 13            0.02  / 0.3
    1 m         4    / 49            0.2   / 3.3

(tests/test_estimation.py checks the trend and the first-order formulas.)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .swarm import Swarm

__all__ = ["estimate_swarm", "DEFAULT_COLLINEAR_TOL"]

DEFAULT_COLLINEAR_TOL = 1e-3   # m: b this close to the line a-c means straight


def _angle(u, v):
    """Signed angle from 2-D vector u to v, rad in (-pi, pi]."""
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1]
    return jnp.arctan2(cross, dot)


@jax.jit
def _estimate(B, C, A, dz, c, span, collinear_tol):
    chord = jnp.linalg.norm(A, axis=-1)
    safe = jnp.where(chord > 0, chord, 1.0)
    offset = jnp.abs(A[:, 0] * B[:, 1] - A[:, 1] * B[:, 0]) / safe   # b from the line a-c
    straight = offset <= collinear_tol
    delta = jnp.where(straight, 0.0, _angle(B, C))
    kappa = 2.0 * jnp.sin(delta) / safe
    small = jnp.abs(delta) < 1e-4
    sinc = jnp.where(small, 1.0 - delta ** 2 / 6.0, jnp.sin(delta) / jnp.where(small, 1.0, delta))
    speed = chord / (sinc * span)
    dir_a = jnp.arctan2(A[:, 1], A[:, 0])
    heading_arc = jnp.arctan2(C[:, 1], C[:, 0]) + _angle(B, A)
    heading = jnp.where(straight, dir_a, heading_arc)
    heading = jnp.arctan2(jnp.sin(heading), jnp.cos(heading))
    hover = chord == 0
    return Swarm(c, jnp.where(hover, 0.0, heading), jnp.where(hover, 0.0, speed),
                 jnp.where(hover, 0.0, kappa), dz / span)


def _fixes(name, x):
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3), got {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"{name}: UAV {bad[0][0]}: expected finite numbers, got "
                         f"{a[bad[0][0]].tolist()}")
    return a


def _intervals(dt, n):
    parts = dt if isinstance(dt, (tuple, list)) and len(dt) == 2 else (dt, dt)
    out = []
    for k, d in enumerate(parts):
        a = np.asarray(d, dtype=float)
        if a.ndim and a.shape != (n,):
            raise ValueError(f"dt: expected a scalar, one per UAV ({n},), or a pair "
                             f"(dt_ab, dt_bc) of those; got shape {a.shape}")
        a = np.broadcast_to(a, (n,))
        bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)))
        if bad.size:
            which = "dt" if parts[0] is parts[1] else ("dt_ab", "dt_bc")[k]
            raise ValueError(f"{which}: UAV {bad[0]}: expected a finite interval > 0 s, got "
                             f"{a[bad[0]]}")
        out.append(a)
    return out


def estimate_swarm(fix_a, fix_b, fix_c, dt, *, collinear_tol=DEFAULT_COLLINEAR_TOL) -> Swarm:
    """Constant-curvature states of N UAVs from three consecutive GPS fixes each.

    Args:
      fix_a, fix_b, fix_c: (N, 3) positions, m, oldest first.
      dt: s, the time between fixes: a scalar or (N,) for even spacing, or a
        pair (dt_ab, dt_bc) of those for uneven spacing.
      collinear_tol: m; b within this distance of the line a-c means straight.

    Returns:
      The :class:`Swarm` at the time of ``fix_c``: position c, heading psi_c,
      speed, signed curvature kappa and climb rate (formulas in the module
      doc). A UAV whose three fixes coincide is hovering (speed 0, heading 0).
      Dtype float64 when x64 is on, else float32.

    Raises:
      ValueError: bad shapes, non-finite fixes, intervals <= 0, or a UAV whose
        first and last fixes coincide while the middle one differs (a full
        circle between fixes: ambiguous), naming the UAV.
    """
    a, b, c = _fixes("fix_a", fix_a), _fixes("fix_b", fix_b), _fixes("fix_c", fix_c)
    n = a.shape[0]
    if b.shape[0] != n or c.shape[0] != n:
        raise ValueError(f"fix_b, fix_c: expected {n} rows like fix_a, got {b.shape[0]} and "
                         f"{c.shape[0]}")
    dt_ab, dt_bc = _intervals(dt, n)
    if not (np.isfinite(collinear_tol) and collinear_tol >= 0):
        raise ValueError(f"collinear_tol: expected a finite number >= 0 m, got {collinear_tol!r}")
    loop = np.flatnonzero(np.all(a[:, :2] == c[:, :2], -1) & np.any(a[:, :2] != b[:, :2], -1))
    if loop.size:
        raise ValueError(f"fix_a, fix_c: UAV {loop[0]}: the first and last fixes coincide but "
                         "the middle one differs (a full circle between fixes); use fixes "
                         "closer in time")
    dtype = jnp.zeros(()).dtype
    cast = lambda x: jnp.asarray(x, dtype)   # noqa: E731
    # differences in float64 on the host: fixes far from the origin keep their accuracy
    return _estimate(cast((b - a)[:, :2]), cast((c - b)[:, :2]), cast((c - a)[:, :2]),
                     cast(c[:, 2] - a[:, 2]), cast(c), cast(dt_ab + dt_bc), cast(collinear_tol))
