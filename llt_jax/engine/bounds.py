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
  on its circle, whose first exit from the allowed arc is a closed-form angle;
* orbits (once per pair, before any step: :func:`orbit_reach`, :func:`orbit_bound`):
  two UAVs each on a closed orbit (circle or ellipse) have horizontal separation
  e + u_i - u_j, e = c_i - c_j and u a point of the orbit about its centre; over all
  pairs of phases its largest norm is exactly max over unit n of
  f(n) = n.e + h_i(n) + h_j(n), h the support function of the filled orbit,
  h(n)^2 = b^2 + (a^2 - b^2) (n.u)^2 (u the major axis; a = b = R on a circle). Taken on
  a grid of angles and certified by a bound on -f'' (the module's one sampled max), it
  proves "never out of range" for pairs whose discs of radius a reach past the range.

A UAV on an ellipse (semi-axes a >= b) has speed V and acceleration at most V^2 a / b^2,
and stays within a of its (fixed) centre: its anchor is the centre and its radius a, so
the second-order, first-order, circle and split bounds hold as written; the same-rate
forms and the arc/disc bound are for circles only and are not used for it.

Outside the range the every-crossing mode needs the mirror, a lower bound
(:func:`lower_bound`): with A >= |a_i - a_j| the relative acceleration bound,
d'' = (|W|^2 - d'^2 + D.a) / d >= -A, so d(t+h) >= d + d' h - A h^2/2, and
d(t+h) >= d - (|v_i| + |v_j|) h; the step keeps both above L = r - tol/2.

The solver calls both on scalar components (:mod:`llt_jax.engine.pair`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..numerics import safe_div
from .pair import Pair, State, circle_anchor, initial_state

__all__ = ["step_bound", "lower_bound", "arc_bound", "quadratic_interval", "anchors",
           "orbit_reach", "orbit_bound", "ORBIT_ANGLES"]

#: Angles of the grid on [0, pi) behind :func:`orbit_reach` (the other half of the
#: circle by the orbits' central symmetry).
ORBIT_ANGLES = 32


def quadratic_interval(c2, c1, c0, xp=jnp):
    """[h_in, h_out] on which the convex quadratic c2 h^2 + 2 c1 h + c0 is <= 0.

    Roots in cancellation-free form (each root from the one of the two formulas
    without a difference of near-equal numbers; one division per root). c2 = 0 must
    come with c1 = 0 (a constant): the interval is everything when c0 <= 0. Empty
    intervals come back as (+inf, -inf). ``xp``: the array module (``numpy`` for host
    arrays: the same roots without a JAX dispatch).
    """
    disc = c1 * c1 - c2 * c0
    sd = xp.sqrt(xp.maximum(disc, 0.0))
    forever = xp.where(c0 <= 0, xp.inf, -xp.inf)
    up, down = c1 > 0, c1 < 0
    h_out = safe_div(xp.where(up, -c0, sd - c1), xp.where(up, c1 + sd, c2), forever, xp)
    h_in = safe_div(xp.where(down, c0, -c1 - sd), xp.where(down, sd - c1, c2), -forever, xp)
    empty = (disc < 0) | (h_out < h_in)
    return xp.where(empty, xp.inf, h_in), xp.where(empty, -xp.inf, h_out)


def _extend(step, interval):
    """[0, step] united with [h_in, h_out] when they touch: the new certified step."""
    h_in, h_out = interval
    return jnp.where(h_in <= step, jnp.maximum(step, h_out), step)


def _angle_ahead(theta, gamma, rising, m):
    """How far an angle theta may turn (increasing when ``rising``) while cos(theta) <= gamma.

    The allowed set is |theta| >= beta = arccos(gamma). Returns (ahead, inside, forever):
    the turn to the first boundary, whether theta is allowed now, and whether every angle
    is (gamma >= 1); ``m`` <= 0 allows nothing.
    """
    beta = jnp.arccos(jnp.clip(gamma, -1.0, 1.0))
    ahead = jnp.where(rising, jnp.where(theta <= -beta, -beta - theta, 2 * jnp.pi - beta - theta),
                      jnp.where(theta >= beta, theta - beta, theta + 2 * jnp.pi - beta))
    return ahead, (jnp.abs(theta) >= beta) & (gamma > -1) & (m > 0), (gamma >= 1) & (m > 0)


def _arc_step(ex, ey, ox, oy, w_me, m):
    """How long a UAV on its circle stays within m of a point e away from its centre.

    Args: e = c_me - c_other (xy), o the vector from the UAV to its centre, w_me its
    turn rate (rad/s), m > 0. With u the unit vector from the centre to the UAV,
    |e + R u|^2 <= m^2 iff cos(angle(e, u)) <= gamma = (m^2 - |e|^2 - R^2) / (2 R |e|);
    the UAV's angle moves at w_me, so the first exit is a closed-form angle over |w_me|.
    """
    r_me = jnp.sqrt(ox * ox + oy * oy)
    rho = jnp.sqrt(ex * ex + ey * ey)
    num = m * m - rho * rho - r_me * r_me
    gamma = jnp.where(rho * r_me > 0, num / jnp.where(rho * r_me > 0, 2 * r_me * rho, 1.0),
                      jnp.where(num >= 0, jnp.inf, -jnp.inf))
    ux, uy = -ox, -oy
    phi = jnp.arctan2(ex * uy - ey * ux, ex * ux + ey * uy)   # angle from e to u
    ahead, inside, forever = _angle_ahead(phi, gamma, w_me > 0, m)
    h = jnp.where(inside, safe_div(ahead, jnp.abs(w_me), jnp.inf), 0.0)
    return jnp.where(forever, jnp.inf, h)


def _ellipse_step(ex, ey, ox, oy, orbit, speed, m):
    """How long a UAV on its ellipse stays within m of a point e away from its centre.

    With p - c = a cos E u + b sin E v, |e + p - c|^2 = |e|^2 + 2 rho cos(E - phi)
    + a^2 cos^2 E + b^2 sin^2 E <= |e|^2 + a^2 + 2 rho cos(E - phi), where
    rho e^(i phi) = a (e.u) + i b (e.v): the UAV stays within m while cos(E - phi) <= gamma
    = (m^2 - |e|^2 - a^2) / (2 rho), and E moves at dE/dt = V / |dp/dE| <= V / b, so it
    needs at least b dE / V seconds to turn dE.
    """
    a, b, ux, uy = orbit.a, orbit.b, orbit.ux, orbit.uy
    cos_e, sin_e = -(ox * ux + oy * uy) / a, -(oy * ux - ox * uy) / b   # p - c = -o
    eu, ev = ex * ux + ey * uy, ey * ux - ex * uy
    rho = jnp.hypot(a * eu, b * ev)
    num = m * m - (ex * ex + ey * ey) - a * a
    gamma = jnp.where(rho > 0, num / jnp.where(rho > 0, 2 * rho, 1.0),
                      jnp.where(num >= 0, jnp.inf, -jnp.inf))
    # E - phi from the two phasors, one atan2
    cr, sr = a * eu, b * ev
    theta = jnp.arctan2(sin_e * cr - cos_e * sr, cos_e * cr + sin_e * sr)
    ahead, inside, forever = _angle_ahead(theta, gamma, orbit.rate > 0, m)
    h = jnp.where(inside, safe_div(b * ahead, speed, jnp.inf), 0.0)
    return jnp.where(forever, jnp.inf, h)


def anchors(s: State, c: Pair):
    """(oix, oiy, ojx, ojy): each UAV's offset to its anchor at the state's time (carried
    by the state with ellipses, else J v / omega from the velocity)."""
    oi = (s.oix, s.oiy) if s.oix is not None else circle_anchor(c.i, s.vix, s.viy)
    oj = (s.ojx, s.ojy) if s.ojx is not None else circle_anchor(c.j, s.vjx, s.vjy)
    return (*oi, *oj)


def _fixed_anchor(u, o):
    """True where the UAV's anchor stands still: it turns (a circle's centre) or flies an
    ellipse (the ellipse's centre)."""
    return (u.turn != 0) if o is None else (u.turn != 0) | (o.on > 0)


def _circles(c: Pair):
    """True where neither UAV is on an ellipse (the circle-only bounds apply)."""
    out = True
    for o in (c.oi, c.oj):
        if o is not None:
            out = out & (o.on == 0)
    return out


def _accel(s: State, c: Pair):
    """(same_rate, |W_xy|, A): A >= |a_i - a_j|, V_i |omega_i| + V_j |omega_j| (an
    ellipse's row holds V^2 a / b^2), or |omega| |W_xy| when two circles turn at one rate
    omega (the relative velocity then rotates rigidly), m/s^2."""
    ci, cj = c.i, c.j
    wx, wy = s.vix - s.vjx, s.viy - s.vjy
    same_rate = (ci.turn == cj.turn) & _circles(c)
    w_xy = jnp.sqrt(wx * wx + wy * wy)
    return same_rate, w_xy, jnp.where(same_rate, jnp.abs(ci.turn) * w_xy, ci.accel + cj.accel)


def lower_bound(s: State, c: Pair, L):
    """Largest h such that a rigorous lower bound keeps |D| > L on [t, t + h] (from d > L).

    Args: as :func:`step_bound`; L, m, the level no step may cross from above
    (r - tol/2). Returns h >= 0, s: the larger of the second-order step
    (d + d' h - A h^2/2 >= L, d' = D.W/d) and the first-order step
    (d - (|v_i| + |v_j|) h >= L); +inf when neither ever reaches L; 0 where d <= L.
    """
    d = jnp.sqrt(s.dx * s.dx + s.dy * s.dy + s.dz * s.dz)
    dw = (s.dx * (s.vix - s.vjx) + s.dy * (s.viy - s.vjy) + s.dz * (c.i.climb - c.j.climb))
    rate = safe_div(dw, d, 0.0)
    # A h^2 - 2 d' h - 2 (d - L) <= 0 on [0, h2]
    h2 = quadratic_interval(_accel(s, c)[2], -rate, -2.0 * (d - L))[1]
    h1 = safe_div(d - L, c.i.speed3 + c.j.speed3, jnp.inf)
    return jnp.where(d > L, jnp.maximum(jnp.maximum(h1, h2), 0.0), 0.0)


def step_bound(s: State, c: Pair, L, arcs: bool = False):
    """Largest h such that a rigorous bound keeps |D| < L on [t, t + h] (module doc).

    Requires |D(t)| < L: the solver steps with it from inside the range only (from
    outside, :func:`lower_bound`); from outside the result means nothing.

    Args:
      s: the pair's state at t. c: its constants (speeds, turn rates, radii).
      L: m, the level no step may cross (r + tol/2).
      arcs: also use the arc/disc bound (two atan2 and two acos more per step): a
        Python bool, or a traced scalar bool (the bound then sits under ``lax.cond``).

    Returns:
      h >= 0, s (+inf when the pair can never reach L).
    """
    ci, cj = c.i, c.j
    wx, wy, wz = s.vix - s.vjx, s.viy - s.vjy, ci.climb - cj.climb     # W = v_i - v_j
    d2 = s.dx * s.dx + s.dy * s.dy + s.dz * s.dz
    d = jnp.sqrt(d2)
    same_rate, w_xy, accel = _accel(s, c)
    # second order (currently inside: its upper root) and first order
    h2 = quadratic_interval(w_xy * w_xy + wz * wz + L * accel,
                            s.dx * wx + s.dy * wy + s.dz * wz, d2 - L * L)[1]
    h1 = safe_div(L - d, ci.speed3 + cj.speed3, jnp.inf)
    step = jnp.maximum(h1, h2)

    # anchors: a = p + o, o = J v / omega (to the centre) for arcs, 0 for straight, c - p
    # for ellipses
    oix, oiy, ojx, ojy = anchors(s, c)
    # same rate: the relative offset straight from W, without cancelling two large offsets
    # (turn radii of 1e12 m in float32)
    orx = jnp.where(same_rate, -wy * ci.inv_turn, oix - ojx)
    ory = jnp.where(same_rate, wx * ci.inv_turn, oiy - ojy)
    a0x, a0y, a0z = s.dx + orx, s.dy + ory, s.dz
    fixed_i, fixed_j = _fixed_anchor(ci, c.oi), _fixed_anchor(cj, c.oj)
    a1x = jnp.where(fixed_i, 0.0, s.vix) - jnp.where(fixed_j, 0.0, s.vjx)
    a1y = jnp.where(fixed_i, 0.0, s.viy) - jnp.where(fixed_j, 0.0, s.vjy)
    a1z = wz
    rho = jnp.where(same_rate, w_xy * jnp.abs(ci.inv_turn), ci.radius + cj.radius)
    m = L - rho
    a11_xy = a1x * a1x + a1y * a1y
    a11 = a11_xy + a1z * a1z
    a00_xy = a0x * a0x + a0y * a0y
    a01_xy = a0x * a1x + a0y * a1y
    step = _extend(step, quadratic_interval(
        a11, a01_xy + a0z * a1z, jnp.where(m > 0, a00_xy + a0z * a0z - m * m, jnp.inf)))
    # split: horizontal anchors and radii, vertical offset exact
    n_a0, n_a1 = jnp.sqrt(a00_xy), jnp.sqrt(a11_xy)
    step = _extend(step, quadratic_interval(
        a11, a01_xy + rho * n_a1 + a0z * a1z, (n_a0 + rho) ** 2 + a0z * a0z - L * L))
    if arcs is False:
        return step
    if arcs is True:
        return jnp.maximum(step, arc_bound(s, c, L))
    # a traced flag (one solve loop for both passes): the arc bound runs only when set;
    # the ellipses' series stay out of the branch's operands (XLA copies them)
    c = c._replace(**{k: None if o is None else o._replace(coefficients=None)
                      for k, o in (("oi", c.oi), ("oj", c.oj))})
    return jnp.maximum(step, jax.lax.cond(arcs, arc_bound, lambda s, c, L: jnp.zeros_like(step),
                                          s, c, L))


def arc_bound(s: State, c: Pair, L):
    """The arc/disc bound alone (0 where it does not apply): each UAV followed exactly on
    its circle (or, a little conservatively, on its ellipse), the other within its disc
    of radius R (a for an ellipse) around its centre (module doc)."""
    ci, cj = c.i, c.j
    oix, oiy, ojx, ojy = anchors(s, c)
    ex, ey = s.dx + oix - ojx, s.dy + oiy - ojy          # e = c_i - c_j
    lxy2 = L * L - s.dz * s.dz
    lxy = jnp.sqrt(jnp.maximum(lxy2, 0.0))
    ri, rj = jnp.sqrt(oix * oix + oiy * oiy), jnp.sqrt(ojx * ojx + ojy * ojy)
    if c.oi is not None:
        ri = jnp.where(c.oi.on > 0, ci.radius, ri)    # the disc of radius a about the centre
    if c.oj is not None:
        rj = jnp.where(c.oj.on > 0, cj.radius, rj)

    def exact(e_x, e_y, ox, oy, u, o, m):   # one UAV on its circle or ellipse, exactly
        h = _arc_step(e_x, e_y, ox, oy, u.turn, m)
        if o is None:
            return h, u.turn != 0
        on = o.on > 0
        return jnp.where(on, _ellipse_step(e_x, e_y, ox, oy, o, u.speed, m), h), \
            (u.turn != 0) | on

    h_i, turn_i = exact(ex, ey, oix, oiy, ci, c.oi, lxy - rj)
    h_j, turn_j = exact(-ex, -ey, ojx, ojy, cj, c.oj, lxy - ri)
    # radii beyond 10 L: the UAV is nearly straight and the angles would lose precision
    both = (turn_i & turn_j & (ci.climb == cj.climb) & (lxy2 > 0) & (ri < 10 * L)
            & (rj < 10 * L))
    return jnp.where(both, jnp.maximum(h_i, h_j), 0.0)


def _orbit_axes(u, o):
    """(a, b, ux, uy, closed): a UAV's orbit about its anchor, its circle (a = b = R, any
    axis) or its ellipse, and whether it flies one (it turns or is on an ellipse)."""
    if o is None:
        return u.radius, u.radius, jnp.ones_like(u.radius), jnp.zeros_like(u.radius), \
            u.turn != 0
    on = o.on > 0
    return (jnp.where(on, o.a, u.radius), jnp.where(on, o.b, u.radius),
            jnp.where(on, o.ux, 1.0), jnp.where(on, o.uy, 0.0), (u.turn != 0) | on)


def orbit_reach(c: Pair, angles: int = ORBIT_ANGLES):
    """Certified upper bound on the horizontal distance of two UAVs on closed orbits,
    whatever their phases, and whether both fly one (module doc).

    With phi_k = k pi / M (M = ``angles``), g_k = |n_k.e| + h_i(n_k) + h_j(n_k) is the
    larger of f(phi_k) and f(phi_k + pi), so max_k g_k is f's largest value on the grid
    of spacing Delta = pi / M over the whole circle. f minus its piecewise linear
    interpolant is at most max(-f'') Delta^2 / 8, and -f'' = n.e + sum (h - rho) with
    rho, the radius of curvature of the orbit at normal n, >= b^2 / a and h <= a, so
    -f'' <= |e| + sum (a - b^2 / a) (0 for circles but |e|). Rounding: 64 eps times
    the magnitudes that enter e and h. Never above the disc bound |e| + a_i + a_j (exact
    for two circles).

    Args: c: the pairs (their constants at t = 0; the anchors as in the step bounds).
      angles: M, static.
    Returns: (reach, m; closed, bool): reach is meaningful only where closed.
    """
    s = initial_state(c)
    oix, oiy, ojx, ojy = anchors(s, c)
    ex, ey = s.dx + oix - ojx, s.dy + oiy - ojy
    ai, bi, uix, uiy, closed_i = _orbit_axes(c.i, c.oi)
    aj, bj, ujx, ujy, closed_j = _orbit_axes(c.j, c.oj)
    phi = np.arange(angles) * (np.pi / angles)
    shape = (angles,) + (1,) * jnp.ndim(ex)
    nx = jnp.asarray(np.cos(phi), ex.dtype).reshape(shape)
    ny = jnp.asarray(np.sin(phi), ex.dtype).reshape(shape)

    def support(a, b, ux, uy):
        nu = nx * ux + ny * uy
        return jnp.sqrt(b * b + (a - b) * (a + b) * nu * nu)

    g = jnp.abs(nx * ex + ny * ey) + support(ai, bi, uix, uiy) + support(aj, bj, ujx, ujy)
    e = jnp.sqrt(ex * ex + ey * ey)
    curve = e + safe_div((ai - bi) * (ai + bi), ai, 0.0) + safe_div((aj - bj) * (aj + bj), aj, 0.0)
    eps = jnp.finfo(ex.dtype).eps
    size = (jnp.sqrt(s.dx * s.dx + s.dy * s.dy) + jnp.sqrt(oix * oix + oiy * oiy)
            + jnp.sqrt(ojx * ojx + ojy * ojy) + ai + aj)
    reach = jnp.max(g, 0) + curve * (np.pi / angles) ** 2 / 8 + 64 * eps * size
    return jnp.minimum(reach, e + ai + aj + 64 * eps * size), closed_i & closed_j


def orbit_bound(c: Pair, L, angles: int = ORBIT_ANGLES):
    """True where the pair's distance provably stays <= L on [0, c.horizon]: both UAVs on
    closed orbits (:func:`orbit_reach`) and reach^2 + max |D_z|^2 <= L^2, D_z linear in
    t (its largest size at 0 or at the horizon). Valid for any pair whose motion on
    [0, horizon] is its table row's (the lifetime solves: a swarm's rows fly their
    circles and ellipses for ever)."""
    reach, closed = orbit_reach(c, angles)
    climb = c.i.climb - c.j.climb
    # one climb: D_z constant (also for an infinite horizon)
    dz_end = jnp.where(climb == 0, c.dz, c.dz + climb * c.horizon)
    dz = jnp.maximum(jnp.abs(c.dz), jnp.abs(dz_end))
    eps = jnp.finfo(reach.dtype).eps
    return closed & (jnp.hypot(reach, dz) * (1 + 8 * eps) <= L)
