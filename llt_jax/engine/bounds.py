"""Certified steps: how long a pair can fly on before its distance could reach L.

From a time t with relative position D = p_i - p_j and relative velocity W = v_i - v_j,
each bound below is a closed-form upper bound U(h) >= |D(t + h)|, and the certified
step is the largest h such that U <= L on [0, h]; several bounds are combined by the
union of their intervals. With L = r + tol/2 no step can jump over a time where the
distance reaches r + tol/2.

* second order: |D(t+h)| <= |D + W h| + A h^2/2, with A the bound on the relative
  acceleration (V_i^2 |k_i| + V_j^2 |k_j|, or |omega| |W_xy| when both turn at the same
  rate omega); squared with the h^4 term dropped this is the quadratic
  (|W|^2 + L A) h^2 + 2 D.W h <= L^2 - d^2: exact for two straight UAVs and
  Newton-fast near a transversal crossing;
* first order: d + (|v_i| + |v_j|) h <= L;
* circles (3-D): an arc keeps its UAV at horizontal distance R from its centre, so
  |D(t+h)| <= |a(t+h)| + rho with anchors a (the centre, or the UAV itself when
  straight) moving linearly and rho = R_i + R_j (the relative radius when both turn at
  one rate): a quadratic in h, giving +inf at once for pairs circling within range;
* circles, split: the same anchors horizontally but the vertical offset exactly,
  |D|^2 <= (|A_xy(h)| + rho)^2 + D_z(h)^2 <= |A_xy(h)|^2 + 2 rho (|A_xy| + |A'_xy| h)
  + rho^2 + D_z(h)^2: a pair whose horizontal distance is capped by its circles needs
  only its (linear) vertical separation to reach sqrt(L^2 - cap^2), one step however
  fast it circles;
* arc/disc (the slow pass only): |D_xy| <= |p_i - c_j| + R_j with p_i followed exactly
  on its circle, whose first exit from the allowed arc is a closed-form angle.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..motion import Kinematics
from ..numerics import safe_div

__all__ = ["certified_step", "quadratic_interval"]


def quadratic_interval(c2, c1, c0):
    """[h_in, h_out] on which the convex quadratic c2 h^2 + 2 c1 h + c0 is <= 0.

    Roots in cancellation-free form (each root from the one of the two formulas
    without a difference of near-equal numbers). c2 = 0 must come with c1 = 0 (a
    constant): the interval is everything when c0 <= 0. Empty intervals come back as
    (+inf, -inf).
    """
    disc = c1 * c1 - c2 * c0
    sd = jnp.sqrt(jnp.maximum(disc, 0.0))
    forever = jnp.where(c0 <= 0, jnp.inf, -jnp.inf)
    h_out = jnp.where(c1 > 0, safe_div(-c0, c1 + sd, forever), safe_div(sd - c1, c2, forever))
    h_in = jnp.where(c1 < 0, safe_div(c0, sd - c1, -forever), safe_div(-c1 - sd, c2, -forever))
    empty = (disc < 0) | (h_out < h_in)
    return jnp.where(empty, jnp.inf, h_in), jnp.where(empty, -jnp.inf, h_out)


def _extend(step, interval):
    """[0, step] united with [h_in, h_out] when they touch: the new certified step."""
    h_in, h_out = interval
    return jnp.where(h_in <= step, jnp.maximum(step, h_out), step)


def _arc_step(e, o_me, w_me, m):
    """How long a UAV on its circle stays within m of a point e away from its centre.

    Args: e = c_me - c_other (xy), o_me the vector from the UAV to its centre, w_me its
    turn rate (rad/s), m > 0. With u the unit vector from the centre to the UAV,
    |e + R u|^2 <= m^2 iff cos(angle(e, u)) <= gamma = (m^2 - |e|^2 - R^2) / (2 R |e|);
    the UAV's angle moves at w_me, so the first exit is a closed-form angle over |w_me|.
    """
    r_me = jnp.sqrt(o_me @ o_me)
    rho = jnp.sqrt(e @ e)
    num = m * m - rho * rho - r_me * r_me
    gamma = jnp.where(rho * r_me > 0, num / jnp.where(rho * r_me > 0, 2 * r_me * rho, 1.0),
                      jnp.where(num >= 0, jnp.inf, -jnp.inf))
    beta = jnp.arccos(jnp.clip(gamma, -1.0, 1.0))
    ux, uy = -o_me[0], -o_me[1]
    phi = jnp.arctan2(e[0] * uy - e[1] * ux, e[0] * ux + e[1] * uy)   # angle from e to u
    ahead = jnp.where(w_me > 0, jnp.where(phi <= -beta, -beta - phi, 2 * jnp.pi - beta - phi),
                      jnp.where(phi >= beta, phi - beta, phi + 2 * jnp.pi - beta))
    inside = (jnp.abs(phi) >= beta) & (gamma > -1) & (m > 0)
    h = jnp.where(inside, safe_div(ahead, jnp.abs(w_me), jnp.inf), 0.0)
    return jnp.where((gamma >= 1) & (m > 0), jnp.inf, h)


def certified_step(D, vi, vj, ki: Kinematics, kj: Kinematics, L, arcs: bool = False):
    """Largest h such that a rigorous bound keeps |D| < L on [t, t + h] (module doc).

    Args:
      D: (3,) relative position p_i - p_j at t, m. vi, vj: (3,) velocities at t, m/s.
      ki, kj: the two UAVs' motion constants (speed, curvature, climb are used).
      L: m, the level no step may cross (r + tol/2).
      arcs: also use the arc/disc bound (two atan2 and two acos more per step).

    Returns:
      h >= 0, s (+inf when the pair can never reach L).
    """
    W = vi - vj
    d2 = D @ D
    d = jnp.sqrt(d2)
    wi, wj = ki.curvature * ki.speed, kj.curvature * kj.speed   # turn rates, rad/s
    same_rate = wi == wj
    w_xy = jnp.sqrt(W[0] ** 2 + W[1] ** 2)
    accel = jnp.where(same_rate, jnp.abs(wi) * w_xy,
                      ki.speed ** 2 * jnp.abs(ki.curvature) + kj.speed ** 2 * jnp.abs(kj.curvature))
    # second order (currently inside: its upper root) and first order
    h2 = quadratic_interval(W @ W + L * accel, D @ W, d2 - L * L)[1]
    h1 = safe_div(L - d, jnp.linalg.norm(vi) + jnp.linalg.norm(vj), jnp.inf)
    step = jnp.maximum(h1, h2)

    # anchors: a = p + J v / omega (the centre) for arcs, a = p for straight
    def offset(v, w):
        return jnp.stack([safe_div(-v[1], w, 0.0), safe_div(v[0], w, 0.0), jnp.zeros_like(w)])
    oi, oj = offset(vi, wi), offset(vj, wj)
    # same rate: the relative offset straight from W, without cancelling two large offsets
    # (turn radii of 1e12 m in float32)
    o_rel = jnp.where(same_rate, offset(W, wi), oi - oj)
    a0 = D + o_rel
    vertical = jnp.array([0, 0, 1], D.dtype)
    a1 = jnp.where(wi != 0, vi * vertical, vi) - jnp.where(wj != 0, vj * vertical, vj)
    rho = jnp.where(same_rate, jnp.linalg.norm(o_rel),
                    jnp.linalg.norm(oi) + jnp.linalg.norm(oj))
    m = L - rho
    step = _extend(step, quadratic_interval(a1 @ a1, a0 @ a1,
                                            jnp.where(m > 0, a0 @ a0 - m * m, jnp.inf)))
    # split: horizontal anchors and radii, vertical offset exact
    A0, A1 = a0[:2], a1[:2]
    nA0, nA1 = jnp.sqrt(A0 @ A0), jnp.sqrt(A1 @ A1)
    step = _extend(step, quadratic_interval(
        a1 @ a1, A0 @ A1 + rho * nA1 + a0[2] * a1[2], (nA0 + rho) ** 2 + a0[2] ** 2 - L * L))
    if not arcs:
        return step
    lxy2 = L * L - D[2] * D[2]
    lxy = jnp.sqrt(jnp.maximum(lxy2, 0.0))
    e = a0[:2]                                   # c_i - c_j
    ri, rj = jnp.sqrt(oi[:2] @ oi[:2]), jnp.sqrt(oj[:2] @ oj[:2])
    h_arc = jnp.maximum(_arc_step(e, oi[:2], wi, lxy - rj), _arc_step(-e, oj[:2], wj, lxy - ri))
    # radii beyond 10 L: the UAV is nearly straight and the angles would lose precision
    both = ((wi != 0) & (wj != 0) & (ki.climb_rate == kj.climb_rate) & (lxy2 > 0)
            & (ri < 10 * L) & (rj < 10 * L))
    return jnp.where(both, jnp.maximum(step, h_arc), step)
