"""Link intervals along a plan: every [up, down] on which a pair is within range.

``link_intervals(plan, r)`` lists, for every pair, each maximal time interval in the
window [t_start, t_end] on which |p_i(t) - p_j(t)| < r_ij, across all segment changes of
both UAVs, not only the first break (:func:`llt_jax.plan_lifetimes`).

**Method.**

1. *Prefilter.* The window is cut into time windows of fixed length w (default
   r / v_max, which minimises (r + v w)^2 / w, the candidate work per unit time). Per
   window and UAV, a bounding sphere: centre c = p(window middle), radius the largest
   distance from c over the window, bounded piece by piece between segment changes:
   max(|p(a) - c|, |p(b) - c|) on a straight piece [a, b] (distance to a point moving on
   a line is convex), (|p(a) - c| + |p(b) - c| + |v| (b - a)) / 2 on an arc. A strip
   sweep (:func:`llt_jax.engine.candidates.candidates`) lists the pairs whose spheres
   are within r_ij of each other; only those (pair, window) combinations are solved, so
   the work grows with the pairs that come near each other, not with N^2.
2. *Epochs.* A (pair, window) is cut at the segment changes of both UAVs into epochs
   of one motion each: the non-empty intersections of the two UAVs' pieces.
3. *Pieces.* Straight/straight epochs (waypoint traces, pauses included): the
   quadratic |D0 + W t|^2 < r^2, closed form, vectorised. Epochs with an arc: the
   certified crossing finder of :mod:`llt_jax.engine.crossings` (no excursion into or
   out of range deeper than ``tol`` is missed).
4. *Merge.* Pieces of one pair that touch (one ends where the next begins: a window
   edge or a segment change) are one interval. An interval that begins at the window
   start was up there (``up_censored``); one that ends at the window end was still up
   (``down_censored``).

**Exactness.** On straight segments the endpoints are the roots of the quadratic in
float64, exact to rounding (about 1e-12 s on a 1 h trace); on arcs they are range
crossings to 1e-10 s relative, certified to ``tol``.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .batching import bucket, padded
from .engine.candidates import candidates, count_candidates
from .engine.crossings import DEFAULT_MAX_STEPS, arc_pieces, straight_pieces
from .lifetimes import DEFAULT_TOL, uav_ranges
from .motion import advance_swarm, kinematics
from .plans import Plan, positions_at, take_segments
from .status import ON_FAILURE, SolveError, Status

__all__ = ["LinkIntervals", "link_intervals", "DEFAULT_MAX_STEPS"]


class LinkIntervals(NamedTuple):
    """Every link interval of a plan within a window (NumPy, host-sized).

    Attributes:
      i, j: (L,) int64 UAV rows, i < j.
      up, down: (L,) s, the interval [up, down] on which d_ij < r_ij; sorted by
        (i, j, up).
      up_censored: (L,) bool, up == t_start: the link was already up at the window start.
      down_censored: (L,) bool, down == t_end: still up at the window end.
      t_start, t_end: the window, s.
      failed: (F, 2) int64 pairs whose solve failed on some epoch (step limit); their
        intervals are left out. Empty when every pair succeeded.
      failed_status: (F,) int8 :class:`~llt_jax.status.Status` of each failed pair.
    """

    i: np.ndarray
    j: np.ndarray
    up: np.ndarray
    down: np.ndarray
    up_censored: np.ndarray
    down_censored: np.ndarray
    t_start: float
    t_end: float
    failed: np.ndarray
    failed_status: np.ndarray


# --------------------------------------------------------------------------- checks

def _time(name, value, default) -> float:
    if value is None:
        return float(default)
    try:
        t = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a time in s, got {value!r}") from None
    if not math.isfinite(t):
        raise ValueError(f"{name}: expected a finite time in s, got {value!r}")
    return t


def _positive(name, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
    return x


def _check_plan(plan) -> None:
    if not isinstance(plan, Plan):
        raise ValueError(f"plan: expected a llt_jax.Plan, got {type(plan).__name__}")
    start = np.asarray(plan.start)
    if start.ndim != 2 or start.shape[0] == 0 or start.shape[1] == 0:
        raise ValueError(f"plan.start: expected shape (N, S) with N, S >= 1, got {start.shape}")
    real = np.isfinite(start)
    if not real[:, 0].all():
        bad = int(np.flatnonzero(~real[:, 0])[0])
        raise ValueError(f"plan.start: UAV {bad}: first segment start {start[bad, 0]} is not "
                         "finite")
    for name in ("position", "heading", "speed", "curvature", "climb_rate"):
        a = np.asarray(getattr(plan.segments, name))
        ok = np.isfinite(a) if a.ndim == 2 else np.all(np.isfinite(a), -1)
        bad = np.argwhere(real & ~ok)
        if bad.size:
            u, k = (int(x) for x in bad[0])
            raise ValueError(f"plan.segments.{name}: UAV {u} segment {k}: expected finite "
                             f"numbers, got {a[u, k].tolist()}")
    speed = np.asarray(plan.segments.speed)
    bad = np.argwhere(real & (speed < 0))
    if bad.size:
        u, k = (int(x) for x in bad[0])
        raise ValueError(f"plan.segments.speed: UAV {u} segment {k}: expected >= 0, got "
                         f"{speed[u, k]}")
    if not np.isfinite(float(plan.end)):
        raise ValueError(f"plan.end: expected a finite time, got {float(plan.end)}")


# --------------------------------------------------------------------------- kernels

@jax.jit
def _segment_states(plan: Plan, uav, seg, t):
    """State of UAV ``uav`` at time t along its segment ``seg`` (also outside the
    segment's own span: the left limit at the next change, for example)."""
    return advance_swarm(take_segments(plan, uav, seg), t - plan.start[uav, seg])


def _states_at(plan: Plan, uav, seg, t):
    """:func:`_segment_states` on host arrays, bucket-padded (one compile per size class)."""
    m = uav.shape[0]
    size = bucket(max(m, 1))
    out = _segment_states(plan, padded(uav, size, 0), padded(seg, size, 0),
                          padded(t, size, float(plan.start[0, 0])))
    return jax.tree_util.tree_map(lambda a: np.asarray(a)[:m], out)


@jax.jit
def _count_window_pairs(centers, width):
    valid = jnp.ones(centers.shape[1], bool)
    return jax.vmap(lambda c, w: count_candidates(c, w, valid))(centers, width)


def _window_pairs_kernel(centers, radii, ranges, width, slack, size):
    valid = jnp.ones(centers.shape[1], bool)
    ci, cj, count = jax.vmap(lambda c, w: candidates(c, w, valid, size))(centers, width)
    k = jnp.arange(centers.shape[0])[:, None]
    d = centers[k, ci] - centers[k, cj]
    reach = jnp.minimum(ranges[ci], ranges[cj]) + radii[k, ci] + radii[k, cj] + slack
    near = (jnp.sum(d * d, -1) < reach * reach) & (jnp.arange(size) < count[:, None])
    return ci, cj, near & (ci != cj)


_window_pairs = jax.jit(_window_pairs_kernel, static_argnames=("size",))


@jax.jit
def _straight_kernel(pos, vel, seg_start, gi, gj, t0, t1, r):
    """Closed-form in-range pieces of straight/straight epochs (absolute times)."""
    def at(g):
        return pos[g] + vel[g] * (t0 - seg_start[g])[:, None]
    length = t1 - t0
    a, b, has = straight_pieces(at(gi) - at(gj), vel[gi] - vel[gj], r, length)
    return a, b, has, a == 0, b == length


def _straight_epochs(table, gi, gj, t0, t1, r):
    m = gi.shape[0]
    size = bucket(max(m, 1))
    a, b, has, at_start, at_end = (np.asarray(x)[:m] for x in _straight_kernel(
        *table, padded(gi, size, 0), padded(gj, size, 0), padded(t0, size, 0.0),
        padded(t1, size, 1.0), padded(r, size, 1.0)))
    # the epoch's own (float64) ends where the piece touches them: pieces that meet at a
    # change or a window edge then share that number exactly
    return np.where(at_start, t0, t0 + a), np.where(at_end, t1, t0 + b), has


# --------------------------------------------------------------------------- steps

class _Pieces(NamedTuple):
    """Per UAV, the window cut at its segment changes: flat, sorted by (uav, time)."""

    uav: np.ndarray
    seg: np.ndarray
    a: np.ndarray
    b: np.ndarray
    window: np.ndarray
    first: np.ndarray      # (N, K) index of the first piece of each (UAV, window)
    count: np.ndarray      # (N, K) number of pieces of each (UAV, window)


def _uav_pieces(start: np.ndarray, edges: np.ndarray) -> _Pieces:
    n, s = start.shape
    k = edges.shape[0] - 1
    t_s, t_e = edges[0], edges[-1]
    change = (np.arange(s)[None, :] >= 1) & (start > t_s) & (start < t_e)
    cu, cs = np.nonzero(change)
    eu = np.repeat(np.arange(n), k + 1)
    uav = np.concatenate([eu, cu])
    t = np.concatenate([np.tile(edges, n), start[cu, cs]])
    tag = np.concatenate([np.zeros(eu.shape[0], np.int8), np.ones(cu.shape[0], np.int8)])
    order = np.lexsort((tag, t, uav))
    uav, t, tag = uav[order], t[order], tag[order]
    # segment at each point: the one holding at t_s, plus the changes passed so far
    sizes = k + 1 + np.bincount(cu, minlength=n)
    block = np.cumsum(sizes) - sizes
    passed = np.cumsum(tag)
    before = np.where(block > 0, passed[np.maximum(block - 1, 0)], 0)
    seg = np.maximum(np.sum(start <= t_s, axis=1) - 1, 0)[uav] + passed - before[uav]
    window = np.where(tag == 0, np.searchsorted(edges, t, side="left"),
                      np.searchsorted(edges, t, side="right") - 1)
    keep = np.r_[uav[1:] == uav[:-1], False]          # every point but each UAV's t_e edge
    nxt = np.minimum(np.arange(t.shape[0]) + 1, t.shape[0] - 1)
    pu, pseg, pa, pb, pw = uav[keep], seg[keep], t[keep], t[nxt][keep], window[keep]
    count = np.bincount(pu * k + pw, minlength=n * k).reshape(n, k)
    first = (np.cumsum(count.ravel()) - count.ravel()).reshape(n, k)
    return _Pieces(pu, pseg, pa, pb, pw, first, count)


def _spheres(plan: Plan, pieces: _Pieces, edges: np.ndarray, fields: dict):
    """(K, N, 3) centres and (K, N) radii of each UAV's bounding sphere per window."""
    mids = 0.5 * (edges[:-1] + edges[1:])
    centers = np.asarray(positions_at(plan, jnp.asarray(mids, plan.start.dtype)))  # (K, N, 3)
    pa = _states_at(plan, pieces.uav, pieces.seg, pieces.a).position
    pb = _states_at(plan, pieces.uav, pieces.seg, pieces.b).position
    c = centers[pieces.window, pieces.uav]
    da = np.linalg.norm(pa - c, axis=-1)
    db = np.linalg.norm(pb - c, axis=-1)
    curved = fields["curved"][pieces.uav, pieces.seg]
    v = fields["vmag"][pieces.uav, pieces.seg]
    bound = np.where(curved, 0.5 * (da + db + v * (pieces.b - pieces.a)), np.maximum(da, db))
    radii = np.maximum.reduceat(bound, pieces.first.ravel()).reshape(pieces.count.shape)
    return centers, np.ascontiguousarray(radii.T)


def _window_candidates(centers, radii, ranges, slack):
    """(window, i, j) of every pair whose spheres come within range, i < j."""
    dtype = centers.dtype
    width = np.max(ranges) + 2.0 * np.max(radii, axis=1) + slack
    c, w = jnp.asarray(centers, dtype), jnp.asarray(width, dtype)
    size = bucket(max(1, int(np.max(np.asarray(_count_window_pairs(c, w))))))
    ci, cj, near = (np.asarray(x) for x in _window_pairs(
        c, jnp.asarray(radii, dtype), jnp.asarray(ranges, dtype), w,
        jnp.asarray(slack, dtype), size))
    kk, q = np.nonzero(near)
    a, b = ci[kk, q].astype(np.int64), cj[kk, q].astype(np.int64)
    return kk.astype(np.int64), np.minimum(a, b), np.maximum(a, b)


def _epochs(kk, pi, pj, pieces: _Pieces):
    """Epochs of the candidate (window, pair)s: intersections of the two UAVs' pieces."""
    fa, na = pieces.first[pi, kk], pieces.count[pi, kk]
    fb, nb = pieces.first[pj, kk], pieces.count[pj, kk]
    combos = na * nb
    owner = np.repeat(np.arange(kk.shape[0]), combos)
    local = np.arange(owner.shape[0]) - np.repeat(np.cumsum(combos) - combos, combos)
    nbo = nb[owner]
    a = fa[owner] + local // nbo
    b = fb[owner] + local % nbo
    t0 = np.maximum(pieces.a[a], pieces.a[b])
    t1 = np.minimum(pieces.b[a], pieces.b[b])
    keep = t0 < t1
    owner, a, b, t0, t1 = owner[keep], a[keep], b[keep], t0[keep], t1[keep]
    return pi[owner], pj[owner], pieces.seg[a], pieces.seg[b], t0, t1


def _merge(key, up, down):
    """Pieces (sorted by key then up) that touch, as intervals: (key, up, down)."""
    if key.size == 0:
        return key, up, down
    new = np.ones(key.shape[0], bool)
    new[1:] = (key[1:] != key[:-1]) | (up[1:] != down[:-1])
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:] - 1, key.shape[0] - 1]
    return key[starts], up[starts], down[ends]


def _default_window(ranges, fields, length) -> float:
    v = float(np.max(fields["vmag"][fields["real"]], initial=0.0))
    w = float(np.max(ranges)) / v if v > 0 else length
    return float(min(max(w, 1.0), 600.0, length))


def _segment_fields(plan: Plan) -> dict:
    seg = plan.segments
    start = np.asarray(plan.start)
    speed = np.asarray(seg.speed)
    heading = np.asarray(seg.heading)
    climb = np.asarray(seg.climb_rate)
    curvature = np.asarray(seg.curvature)
    vel = np.stack([speed * np.cos(heading), speed * np.sin(heading), climb], -1)
    return dict(real=np.isfinite(start), curved=(curvature != 0) & (speed > 0),
                vmag=np.hypot(speed, climb), vel=vel, position=np.asarray(seg.position),
                start=start)


# --------------------------------------------------------------------------- public API

def link_intervals(plan: Plan, comm_range, t_start=None, t_end=None, *, tol=DEFAULT_TOL,
                   window=None, max_steps: int = DEFAULT_MAX_STEPS,
                   on_failure: str = "raise") -> LinkIntervals:
    """Every interval on which a pair of UAVs of a plan is within range (module doc).

    Args:
      plan: the :class:`~llt_jax.Plan` (positions as :func:`llt_jax.plan_positions`).
      comm_range: m, a scalar or one per UAV (r_ij = min(r_i, r_j)).
      t_start, t_end: s, the window (default: the plan's, from its first segment
        start to ``plan.end``); t_start < t_end.
      tol: m; on arcs no excursion into or out of range deeper than ``tol`` is missed
        (straight segments are exact).
      window: s, the prefilter's time-window length (tuning, not semantics; default
        r / v_max, within [1, 600] s).
      max_steps: distance evaluations per arc epoch before its pair is declared failed.
      on_failure: "raise" (default), "warn" or "ignore" when a pair fails.

    Returns:
      :class:`LinkIntervals`, sorted by (i, j, up); a link up at ``t_start`` starts
      there and one still up at ``t_end`` ends there, both flagged.

    Raises:
      ValueError: a bad plan, range, window or option, naming it.
      SolveError: some pairs failed (``on_failure="raise"``); their intervals would be
        incomplete.
    """
    _check_plan(plan)
    if on_failure not in ON_FAILURE:
        raise ValueError(f"on_failure: expected one of {ON_FAILURE}, got {on_failure!r}")
    if isinstance(max_steps, (bool, np.bool_)) or not isinstance(max_steps, (int, np.integer)) \
            or max_steps < 1:
        raise ValueError(f"max_steps: expected an integer >= 1, got {max_steps!r}")
    tol = _positive("tol", tol)
    start = np.asarray(plan.start)
    n = start.shape[0]
    dtype = start.dtype
    ranges = np.asarray(uav_ranges(comm_range, n, dtype))
    t_s = _time("t_start", t_start, np.min(start[:, 0]))
    t_e = _time("t_end", t_end, float(plan.end))
    if not t_s < t_e:
        raise ValueError(f"t_start, t_end: expected t_start < t_end, got {t_s} and {t_e}")
    fields = _segment_fields(plan)
    w = _default_window(ranges, fields, t_e - t_s) if window is None else \
        _positive("window", window)
    k = max(1, int(math.ceil((t_e - t_s) / w)))
    edges = t_s + w * np.arange(k + 1, dtype=np.float64)
    edges[-1] = t_e
    edges = np.unique(edges)
    empty = np.zeros(0, np.int64)
    if n < 2:
        return LinkIntervals(empty, empty, np.zeros(0), np.zeros(0), np.zeros(0, bool),
                             np.zeros(0, bool), t_s, t_e, np.zeros((0, 2), np.int64),
                             np.zeros(0, np.int8))

    pieces = _uav_pieces(start.astype(np.float64), edges)
    centers, radii = _spheres(plan, pieces, edges, fields)
    scale = float(np.max(np.abs(centers)) + np.max(radii))
    slack = tol + 64 * float(np.finfo(dtype).eps) * scale
    kk, pi, pj = _window_candidates(centers, radii, ranges, slack)
    ei, ej, si, sj, t0, t1 = _epochs(kk, pi, pj, pieces)
    r = np.minimum(ranges[ei], ranges[ej])
    s = start.shape[1]
    curved = fields["curved"][ei, si] | fields["curved"][ej, sj]

    line = np.flatnonzero(~curved)
    table = tuple(jnp.asarray(fields[f].reshape((n * s,) + fields[f].shape[2:]), dtype)
                  for f in ("position", "vel", "start"))
    up, down, has = _straight_epochs(table, ei[line] * s + si[line], ej[line] * s + sj[line],
                                     t0[line], t1[line], r[line])
    keys = [(ei[line] * n + ej[line])[has]]
    ups, downs = [up[has]], [down[has]]

    arc = np.flatnonzero(curved)
    failed_keys = np.zeros(0, np.int64)
    if arc.size:
        si_ = _states_at(plan, ei[arc], si[arc], t0[arc])
        sj_ = _states_at(plan, ej[arc], sj[arc], t0[arc])
        ki, kj = kinematics(si_), kinematics(sj_)
        length = t1[arc] - t0[arc]
        res = arc_pieces(ki, kj, r[arc], length, tol=tol, max_steps=max_steps)
        e = res.epoch
        ups.append(np.where(res.a == 0, t0[arc][e], t0[arc][e] + res.a))
        downs.append(np.where(res.b == length[e], t1[arc][e], t0[arc][e] + res.b))
        keys.append(ei[arc][e] * n + ej[arc][e])
        bad = res.status != Status.OK
        failed_keys = np.unique(ei[arc][bad] * n + ej[arc][bad])

    key = np.concatenate(keys)
    up = np.concatenate(ups).astype(np.float64)
    down = np.concatenate(downs).astype(np.float64)
    if failed_keys.size:
        ok = ~np.isin(key, failed_keys)
        key, up, down = key[ok], up[ok], down[ok]
    order = np.lexsort((up, key))
    key, up, down = _merge(key[order], up[order], down[order])
    failed = np.stack([failed_keys // n, failed_keys % n], -1).astype(np.int64)
    if failed_keys.size and on_failure != "ignore":
        msg = (f"link_intervals: {failed_keys.size} pair(s) hit the step limit "
               f"max_steps={max_steps} on some epoch; raise max_steps. Their intervals are "
               "left out (LinkIntervals.failed lists them)")
        if on_failure == "raise":
            counts = np.zeros(len(Status), np.int64)
            counts[Status.MAX_STEPS] = failed_keys.size
            raise SolveError(msg + ". Pass on_failure='warn' to get the others anyway.",
                             counts)
        warnings.warn(msg + ".", RuntimeWarning, stacklevel=2)
    return LinkIntervals(key // n, key % n, up, down, up == t_s, down == t_e, t_s, t_e,
                         failed, np.full(failed.shape[0], Status.MAX_STEPS, np.int8))
