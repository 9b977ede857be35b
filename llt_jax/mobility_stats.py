"""Mobility metrics of a plan: BonnMotion's speed, mobility and dependence metrics.

For a window [t_s, t_e] of length T, N UAVs, P = N (N - 1) / 2 pairs, positions p_i(t)
and velocities v_i(t) (3-D) of the plan:

* ``average_speed`` (m/s) = (1/N) sum_i L_i / T, L_i the 3-D path length of UAV i in the
  window (BonnMotion's *average node speed*);
* ``relative_mobility`` (m/s) = (1/(P T)) sum_pairs integral |d/dt |p_i - p_j|| dt, the
  mean absolute rate of change of the pair distances (Johansson et al. 1999, BonnMotion's
  *relative mobility*);
* ``spatial_dependence`` (1) = time average of RD * SR over the (pair, time) tuples with
  |p_i - p_j| < c r and RD * SR != 0, where RD = cos(angle between v_i and v_j) and SR =
  min(|v_i|, |v_j|) / max(|v_i|, |v_j|) (IMPORTANT, Bai et al. 2003; BonnMotion's
  *avg. degree of spatial dependence*);
* ``relative_speed`` (m/s) = time average of |v_i - v_j| over the (pair, time) tuples
  with |p_i - p_j| < c r and |v_i - v_j| != 0 (BonnMotion's *avg. relative speed*);
* ``temporal_dependence`` (1) = average of RD(v_i(t), v_i(t')) * SR(v_i(t), v_i(t'))
  over the (UAV, t, t') tuples with 0 < t' - t <= c_t (``temporal_window``, default
  100 s, BonnMotion's ``-c``) and a value != 0, with the area measure dt dt' (IMPORTANT;
  BonnMotion's *average degree of temporal dependence*).

The cut ``c r`` (``dependence_factor`` c, default 2: BonnMotion's) keeps far pairs, whose
motions cannot depend on each other, out of the two dependence averages; r is the
transmission range. "!= 0" means above :data:`ZERO_DEPENDENCE` / :data:`ZERO_SPEED`, so
that rounding in headings (cos(pi/2) = 6e-17) does not turn perpendicular or equal
motions into tiny non-zero terms.

**Exact on straight segments.** Every pair's time line is cut at both UAVs' segment
changes; on a piece where both fly straight (every BonnMotion / ns-2 trace, pauses
included) the velocities are constant and the relative position is linear, so the time
with |p_i - p_j| < c r is the root interval of a quadratic, and the total variation of
the distance is |d(b) - d(a)|, or the two legs to the distance minimum when it falls
inside the piece: all closed forms. **Arcs** are cut into sub-steps of at most
``arc_step`` s (default 0.05 s) on which the relative motion is taken as the chord
between the exact end positions and the velocities are the exact ones at the sub-step
middle: O(arc_step^2) error per sub-step, about 1e-4 relative for the defaults. The
temporal dependence is exact on straight segments too (a constant per pair of segments
times the area of their rectangle inside the band 0 < t' - t <= c_t, a closed form); on
arcs the velocity is taken at the middle of sub-steps of at most ``temporal_step`` s
(default 0.5 s).

**Where BonnMotion's code differs from these definitions** (its ``Statistics`` app,
``MobileNode.pairStatistics``, read in the 3.0 source): it averages per piece between
waypoint changes, every piece counting once whatever its length, instead of over time;
it tests the distance cut at the piece start only; its "relative speed" adds up
|displacement_i - displacement_j| per piece (metres, not divided by the piece duration);
its relative mobility sums |change of distance| / piece duration over pieces, divides by
P T twice, and takes the new distance with the old z difference; its interpolation
p_a (1 - w) + p_b w leaves rounding residue in a coordinate that stays constant, so
perpendicular moves (Manhattan grids) enter its spatial dependence count as tiny
non-zero terms; its temporal dependence pairs only waypoint-change times, each pair
once, and only those *more* than c apart (``abs(t - t') > c``, the opposite of the
definition's window); its average node speed divides each node's path by the span of
that node's own waypoints, so a node that stops before the end (its last waypoint
earlier) counts faster than it flew over the window. We follow the definitions:
``average_speed`` equals BonnMotion's when every node's waypoints span the window, the
other four differ from BonnMotion's numbers by construction.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .limits import check_number

__all__ = ["MobilityStatistics", "mobility_statistics", "ZERO_DEPENDENCE", "ZERO_SPEED",
           "DEFAULT_ARC_STEP", "DEFAULT_DEPENDENCE_FACTOR", "DEFAULT_TEMPORAL_WINDOW",
           "DEFAULT_TEMPORAL_STEP", "FIELDS"]

#: |RD * SR| at or below this counts as 0 (rounding of perpendicular headings).
ZERO_DEPENDENCE = 1e-9
#: m/s; a relative speed at or below this counts as 0.
ZERO_SPEED = 1e-9
#: s, the longest sub-step on arcs.
DEFAULT_ARC_STEP = 0.05
#: BonnMotion's distance cut for the dependence averages, in transmission ranges.
DEFAULT_DEPENDENCE_FACTOR = 2.0
#: s, the temporal dependence's window c_t (BonnMotion's default ``-c 100``).
DEFAULT_TEMPORAL_WINDOW = 100.0
#: s, the longest sub-step on arcs for the temporal dependence.
DEFAULT_TEMPORAL_STEP = 0.5


#: The metrics in table order: name -> (unit, BonnMotion Statistics' name, "*": BonnMotion
#: computes it differently (module doc)).
FIELDS = {
    "average_speed": ("m/s", "average node speed", "*"),
    "relative_mobility": ("m/s", "relative mobility", "*"),
    "spatial_dependence": ("1", "avg. degree of spatial dependence", "*"),
    "relative_speed": ("m/s", "avg. relative speed", "*"),
    "temporal_dependence": ("1", "average degree of temporal dependence", "*"),
}


class MobilityStatistics(NamedTuple):
    """Mobility metrics over a window (module doc for the definitions).

    Attributes:
      average_speed: m/s. relative_mobility: m/s. spatial_dependence: dimensionless in
        [-1, 1], NaN when no tuple qualifies. relative_speed: m/s, NaN likewise.
      temporal_dependence: dimensionless in [-1, 1], NaN when no UAV ever moves.
      dependence_time: pair-seconds within the cut with RD * SR != 0 (the denominator
        of ``spatial_dependence``); relative_speed_time: likewise for ``relative_speed``.
    """

    average_speed: float
    relative_mobility: float
    spatial_dependence: float
    relative_speed: float
    temporal_dependence: float
    dependence_time: float
    relative_speed_time: float


class _Segments(NamedTuple):
    start: np.ndarray       # (N, S) s, +inf padding
    position: np.ndarray    # (N, S, 3)
    heading: np.ndarray
    speed: np.ndarray
    curvature: np.ndarray
    climb: np.ndarray


def _segments(plan) -> _Segments:
    s = plan.segments
    return _Segments(*(np.asarray(a, np.float64) for a in
                       (plan.start, s.position, s.heading, s.speed, s.curvature, s.climb_rate)))


def _state(seg: _Segments, uav, k, t):
    """Position (.., 3) and velocity (.., 3) of UAV ``uav`` at t along its segment k
    (the chord formula of :mod:`llt_jax.motion`, in NumPy float64)."""
    dt = t - seg.start[uav, k]
    dt = np.where(np.isfinite(dt), dt, 0.0)
    v, kappa, psi = seg.speed[uav, k], seg.curvature[uav, k], seg.heading[uav, k]
    half = 0.5 * kappa * v * dt
    chord = v * dt * np.sinc(half / np.pi)          # np.sinc(x) = sin(pi x) / (pi x)
    mid, end = psi + half, psi + 2.0 * half
    climb = seg.climb[uav, k]
    p = seg.position[uav, k] + np.stack([chord * np.cos(mid), chord * np.sin(mid),
                                         climb * dt], -1)
    vel = np.stack([v * np.cos(end), v * np.sin(end), climb], -1)
    return p, vel


def _pair_pieces(seg: _Segments, i: int, js: np.ndarray, t_s: float, t_e: float):
    """The pieces of the pairs (i, j) for j in ``js`` between both UAVs' segment changes
    in [t_s, t_e]: (j, a, b, segment of i, segment of j), flat, b > a."""
    m, s = js.shape[0], seg.start.shape[1]
    times = np.concatenate([np.broadcast_to(seg.start[i], (m, s)), seg.start[js],
                            np.full((m, 2), [t_s, t_e])], axis=1)
    origin = np.r_[np.zeros(s, np.int8), np.ones(s, np.int8), 2, 2]
    times = np.clip(times, t_s, t_e)
    order = np.argsort(times, axis=1, kind="stable")
    times = np.take_along_axis(times, order, 1)
    code = origin[order]
    # segment of each UAV on [times[k], times[k+1]): its starts at or before times[k]
    ki = np.maximum(np.cumsum(code == 0, axis=1) - 1, 0)[:, :-1]
    kj = np.maximum(np.cumsum(code == 1, axis=1) - 1, 0)[:, :-1]
    a, b = times[:, :-1], times[:, 1:]
    keep = b > a
    row = np.broadcast_to(np.arange(m)[:, None], a.shape)
    return js[row[keep]], a[keep], b[keep], ki[keep], kj[keep]


def _arc_steps(seg: _Segments, i: int, j, a, b, ki, kj, arc_step: float):
    """Pieces where a UAV turns, cut into sub-steps of at most ``arc_step`` s: (d0, d1, w,
    h, vi, vj) with the exact relative positions at both ends, the chord velocity w
    between them, and both velocities at the sub-step middle."""
    steps = np.maximum(1, np.ceil((b - a) / arc_step)).astype(np.int64)
    rep = np.repeat(np.arange(a.shape[0]), steps)
    q = np.arange(rep.shape[0]) - (np.cumsum(steps) - steps)[rep]
    h = (b - a)[rep] / steps[rep]
    lo = a[rep] + q * h
    hi = np.where(q == steps[rep] - 1, b[rep], lo + h)
    j, ki, kj = j[rep], ki[rep], kj[rep]
    h = hi - lo
    d0 = _state(seg, i, ki, lo)[0] - _state(seg, j, kj, lo)[0]
    d1 = _state(seg, i, ki, hi)[0] - _state(seg, j, kj, hi)[0]
    mid = 0.5 * (lo + hi)
    return d0, d1, (d1 - d0) / h[:, None], h, _state(seg, i, ki, mid)[1], \
        _state(seg, j, kj, mid)[1]


def _quadratic_time(d0, w, h, radius):
    """Measure of {tau in [0, h]: |d0 + w tau| < radius}, rows of (.., 3) d0 and w."""
    aa = np.einsum("...k,...k", w, w)
    bb = np.einsum("...k,...k", d0, w)
    cc = np.einsum("...k,...k", d0, d0) - radius * radius
    disc = bb * bb - aa * cc
    moving = aa > 0
    safe = np.where(moving, aa, 1.0)
    root = np.sqrt(np.maximum(disc, 0.0))
    lo = np.clip((-bb - root) / safe, 0.0, h)
    hi = np.clip((-bb + root) / safe, 0.0, h)
    inside_moving = np.where(disc > 0, hi - lo, 0.0)
    return np.where(moving, inside_moving, np.where(cc < 0, h, 0.0))


def _distance_variation(d0, d1, w, h):
    """Total variation of |d0 + w tau| over tau in [0, h] (convex in tau: at most one
    interior minimum)."""
    r0 = np.linalg.norm(d0, axis=-1)
    r1 = np.linalg.norm(d1, axis=-1)
    aa = np.einsum("...k,...k", w, w)
    tau = -np.einsum("...k,...k", d0, w) / np.where(aa > 0, aa, 1.0)
    interior = (aa > 0) & (tau > 0) & (tau < h)
    rm = np.linalg.norm(d0 + np.where(interior, tau, 0.0)[:, None] * w, axis=-1)
    return np.where(interior, (r0 - rm) + (r1 - rm), np.abs(r1 - r0))


def _band_area(a1, b1, a2, b2, c):
    """Area of {(t, t') in [a1, b1] x [a2, b2]: 0 < t' - t <= c} (broadcast): F(c) - F(0)
    with F(x) = integral over t of the length of {t' <= t + x}, through the
    antiderivative of clip(u, 0, L)."""
    length = b2 - a2

    def antiderivative(u):
        u = np.maximum(u, 0.0)
        return np.where(u <= length, 0.5 * u * u, length * (u - 0.5 * length))

    def below(x):
        return antiderivative(b1 + x - a2) - antiderivative(a1 + x - a2)

    return below(c) - below(0.0)


def _temporal_dependence(seg: _Segments, lo, hi, window: float, step: float, block=512):
    """(sum of D * area, area) of the temporal dependence over every UAV: pieces of
    constant velocity (a straight segment whole, an arc cut into sub-steps of at most
    ``step`` s at their middle velocity), all ordered piece pairs, weighted by the area of
    their rectangle within the band 0 < t' - t <= window."""
    total = weight = 0.0
    for u in range(seg.start.shape[0]):
        k = np.flatnonzero(hi[u] > lo[u])
        a, b = lo[u, k], hi[u, k]
        turning = (seg.curvature[u, k] != 0) & (seg.speed[u, k] > 0)
        steps = np.where(turning, np.maximum(1, np.ceil((b - a) / step)), 1).astype(np.int64)
        rep = np.repeat(np.arange(k.shape[0]), steps)
        q = np.arange(rep.shape[0]) - (np.cumsum(steps) - steps)[rep]
        h = (b - a)[rep] / steps[rep]
        pa = a[rep] + q * h
        pb = np.where(q == steps[rep] - 1, b[rep], pa + h)
        v = _state(seg, u, k[rep], 0.5 * (pa + pb))[1]
        speed = np.linalg.norm(v, axis=-1)
        moving = speed > 0
        v, speed, pa, pb = v[moving], speed[moving], pa[moving], pb[moving]
        for r0 in range(0, pa.shape[0], block):
            r1 = min(pa.shape[0], r0 + block)
            rd = (v[r0:r1] @ v.T) / (speed[r0:r1, None] * speed[None, :])
            sr = np.minimum(speed[r0:r1, None], speed[None, :]) / \
                np.maximum(speed[r0:r1, None], speed[None, :])
            dep = rd * sr
            area = _band_area(pa[r0:r1, None], pb[r0:r1, None], pa[None, :], pb[None, :],
                              window)
            area = np.where(np.abs(dep) > ZERO_DEPENDENCE, area, 0.0)
            total += float(np.sum(dep * area))
            weight += float(np.sum(area))
    return total, weight


def mobility_statistics(plan, comm_range, t_start=None, t_end=None, *,
                        dependence_factor: float | None = DEFAULT_DEPENDENCE_FACTOR,
                        arc_step: float = DEFAULT_ARC_STEP,
                        temporal_window: float = DEFAULT_TEMPORAL_WINDOW,
                        temporal_step: float = DEFAULT_TEMPORAL_STEP) -> MobilityStatistics:
    """BonnMotion's mobility metrics of a plan over a window (module doc).

    Args:
      plan: a :class:`~llt_jax.Plan`.
      comm_range: m, the transmission range r (one number), for the distance cut c r.
      t_start, t_end: s, the window (default: the plan's span,
        :func:`~llt_jax.plans.plan_span`); outside the span a ValueError, as in
        :func:`~llt_jax.link_intervals` (nothing is extrapolated).
      dependence_factor: c; None averages spatial dependence and relative speed over
        every pair, near or far.
      arc_step: s, the longest sub-step on arcs (straight pieces are exact).
      temporal_window: c_t, s: the temporal dependence pairs times at most c_t apart.
      temporal_step: s, the longest sub-step on arcs for the temporal dependence.

    Returns:
      :class:`MobilityStatistics`.

    Raises:
      ValueError: a bad plan, range, window, factor or step, naming it.
    """
    from .plans import check_in_span, check_plan, plan_span

    check_plan(plan)
    def positive(name, value, unit=""):
        return check_number(name, value, low=0.0, low_open=True, unit=unit)

    r = positive("comm_range", comm_range, "m")
    arc_step = positive("arc_step", arc_step, "s")
    temporal_window = positive("temporal_window", temporal_window, "s")
    temporal_step = positive("temporal_step", temporal_step, "s")
    cut = math.inf if dependence_factor is None else \
        r * positive("dependence_factor", dependence_factor)
    seg = _segments(plan)
    n = seg.start.shape[0]
    first, end = plan_span(plan)
    t_s = first if t_start is None else check_number("t_start", t_start, unit="s")
    t_e = end if t_end is None else check_number("t_end", t_end, unit="s")
    check_in_span("t_start", t_s, plan)   # the window rule of link_intervals: no extrapolation
    check_in_span("t_end", t_e, plan)
    if not t_s < t_e:
        raise ValueError(f"t_start, t_end: expected t_start < t_end, got {t_s} and {t_e}")
    big_t = t_e - t_s

    # path length: 3-D speed is constant on a segment, arcs included
    ends = np.concatenate([seg.start[:, 1:], np.full((n, 1), np.inf)], axis=1)
    lo = np.minimum(np.maximum(seg.start, t_s), t_e)   # padding (+inf) and later: empty
    hi = np.maximum(np.minimum(ends, t_e), lo)
    speed3 = np.hypot(seg.speed, seg.climb)
    average_speed = float(np.sum(speed3 * (hi - lo)) / (n * big_t))
    temporal_sum, temporal_area = _temporal_dependence(seg, lo, hi, temporal_window,
                                                       temporal_step)

    variation = dep_sum = dep_time = rs_sum = rs_time = 0.0
    # a straight segment's velocity, constant: positions on it need no trigonometry
    velocity = np.stack([seg.speed * np.cos(seg.heading), seg.speed * np.sin(seg.heading),
                         seg.climb], -1)
    for i in range(n - 1):
        j, a, b, ki, kj = _pair_pieces(seg, i, np.arange(i + 1, n), t_s, t_e)
        turning = ((seg.curvature[i, ki] != 0) & (seg.speed[i, ki] > 0)) | \
                  ((seg.curvature[j, kj] != 0) & (seg.speed[j, kj] > 0))
        line = ~turning
        li, lj, la = ki[line], kj[line], a[line]
        vi, vj = velocity[i, li], velocity[j[line], lj]
        d0 = (seg.position[i, li] + (la - seg.start[i, li])[:, None] * vi
              - seg.position[j[line], lj] - (la - seg.start[j[line], lj])[:, None] * vj)
        w = vi - vj
        h = (b - a)[line]
        d1 = d0 + h[:, None] * w
        if turning.any():
            arcs = _arc_steps(seg, i, j[turning], a[turning], b[turning], ki[turning],
                              kj[turning], arc_step)
            d0, d1, w, h, vi, vj = (np.concatenate([x, y]) for x, y in
                                    zip((d0, d1, w, h, vi, vj), arcs))
        variation += float(np.sum(_distance_variation(d0, d1, w, h)))
        near = h if math.isinf(cut) else _quadratic_time(d0, w, h, cut)
        si, sj = np.linalg.norm(vi, axis=-1), np.linalg.norm(vj, axis=-1)
        both = (si > 0) & (sj > 0)
        rd = np.einsum("...k,...k", vi, vj) / np.where(both, si * sj, 1.0)
        sr = np.minimum(si, sj) / np.where(both, np.maximum(si, sj), 1.0)
        dep = np.where(both, rd * sr, 0.0)
        counted = np.abs(dep) > ZERO_DEPENDENCE
        dep_sum += float(np.sum(np.where(counted, dep * near, 0.0)))
        dep_time += float(np.sum(np.where(counted, near, 0.0)))
        rs = np.linalg.norm(vi - vj, axis=-1)
        counted = rs > ZERO_SPEED
        rs_sum += float(np.sum(np.where(counted, rs * near, 0.0)))
        rs_time += float(np.sum(np.where(counted, near, 0.0)))
    pairs = n * (n - 1) / 2
    return MobilityStatistics(
        average_speed=average_speed,
        relative_mobility=variation / (pairs * big_t) if pairs else math.nan,
        spatial_dependence=dep_sum / dep_time if dep_time > 0 else math.nan,
        relative_speed=rs_sum / rs_time if rs_time > 0 else math.nan,
        temporal_dependence=temporal_sum / temporal_area if temporal_area > 0 else math.nan,
        dependence_time=dep_time, relative_speed_time=rs_time)
