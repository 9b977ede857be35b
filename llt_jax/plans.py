"""Plans: piecewise trajectories of N UAVs (arcs, straights, ellipses) and their evaluation.

A :class:`Plan` holds S padded segments per UAV; segment k of UAV i is the engine's
constant-curvature motion (:mod:`llt_jax.motion`), or an elliptical orbit
(:mod:`llt_jax.ellipse`), from its start time until the next segment's.
:func:`segment_states` is the one evaluator (the state of given UAVs on given segments
at given times) that positions, states, link intervals, ground truth, the route study
and recomputation share. The smooth-turn model (:mod:`llt_jax.mobility`), ground truth
(:mod:`llt_jax.ground_truth`), recomputation and traces all share this one form.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .batching import bucket, padded
from .ellipse import series_rows, swarm_terms
from .limits import check_number, is_traced
from .motion import advance_swarm, swarm_series
from .swarm import AXES, FIELDS, EllipseAxes, Swarm, axes_problem

__all__ = ["Plan", "plan_positions", "plan_state", "segment_counts", "segment_index",
           "take_segments", "positions_at", "states_at", "segment_states", "plan_terms",
           "segment_series", "segment_orbit_rows",
           "check_plan", "plan_span", "check_in_span"]


class Plan(NamedTuple):
    """Piecewise trajectories of N UAVs, S segments each (a pytree): arcs, straights and
    elliptical orbits.

    Attributes:
      start: (N, S) segment start times, s, ascending per row; ``start[:, 0]``
        is the plan's first time; unused (padding) entries are +inf.
      segments: a :class:`Swarm` whose leaves have shape (N, S) (position
        (N, S, 3)): each segment's state at its start time. Padding repeats the
        last segment. With ``segments.ellipse`` (:class:`~llt_jax.EllipseAxes` of
        (N, S) leaves) a segment with semi_major > 0 flies its ellipse at constant
        ground speed (:mod:`llt_jax.ellipse`; centre and phase from its position,
        heading and curvature sign), the others their constant-curvature motion.
      end: () s; the plan was generated up to this time.

    Segment k of UAV i holds on [start[i, k], start[i, k+1]). The plan covers
    [first start, end] (:func:`plan_span`): every public function taking times on a plan
    (:func:`plan_positions`, :func:`plan_state`, :func:`llt_jax.link_intervals`,
    :func:`llt_jax.plan_lifetimes`) raises a ValueError for a time or window outside it;
    nothing is extrapolated. :func:`check_plan` validates every field.
    """

    start: jnp.ndarray
    segments: Swarm
    end: jnp.ndarray



# --------------------------------------------------------------------------- checks

_SEGMENT_UNITS = {"position": "m", "heading": "rad", "speed": "m/s", "curvature": "1/m",
                  "climb_rate": "m/s", "semi_major": "m", "semi_minor": "m",
                  "orientation": "rad"}


def _fields(plan) -> list[str]:
    """The segment fields a plan has (the ellipse axes as ``ellipse.NAME``)."""
    out = list(FIELDS)
    if plan.segments.ellipse is not None:
        out += [f"ellipse.{k}" for k in AXES]
    return out


def _field(segments, field: str):
    if field.startswith("ellipse."):
        return getattr(segments.ellipse, field.split(".", 1)[1])
    return getattr(segments, field)


def check_plan(plan, name: str = "plan") -> None:
    """Validate every field of a :class:`Plan`; ValueError names the field, UAV, segment.

    Shapes always; values when concrete (skipped for traced plans): ``start`` finite in
    column 0, each row non-decreasing real start times followed only by +inf padding (no
    NaN, no -inf, no time after a padding entry); every real segment's fields finite,
    speed >= 0; ``end`` finite and >= every UAV's first start; magnitudes within
    :func:`llt_jax.limits.max_magnitude` of the plan's dtype (times, coordinates, speeds,
    curvatures, headings, axes); ellipse segments (``segments.ellipse``, as in
    :class:`~llt_jax.Swarm`): a >= 0, and 0 < b <= a with a non-zero curvature where
    a > 0.
    """
    from .limits import check_magnitude, is_traced

    if not isinstance(plan, Plan):
        raise ValueError(f"{name}: expected a llt_jax.Plan, got {type(plan).__name__}")
    shape = np.shape(plan.start)
    if len(shape) != 2 or shape[0] == 0 or shape[1] == 0:
        raise ValueError(f"{name}.start: expected shape (N, S) with N, S >= 1, got {shape}")
    if not isinstance(plan.segments, Swarm):
        raise ValueError(f"{name}.segments: expected a llt_jax.Swarm, got "
                         f"{type(plan.segments).__name__}")
    for field in _fields(plan):
        want = shape + ((3,) if field == "position" else ())
        got = np.shape(_field(plan.segments, field))
        if got != want:
            raise ValueError(f"{name}.segments.{field}: expected shape {want} (like "
                             f"{name}.start), got {got}")
    if np.shape(plan.end) != ():
        raise ValueError(f"{name}.end: expected a scalar time, got shape {np.shape(plan.end)}")
    if is_traced(plan):
        return
    dtype = np.asarray(plan.start).dtype
    start = np.asarray(plan.start, dtype=np.float64)
    first = start[:, 0]
    bad = np.flatnonzero(~np.isfinite(first))
    if bad.size:
        raise ValueError(f"{name}.start: UAV {bad[0]} segment 0: expected a finite first "
                         f"start time, got {first[bad[0]]}")
    pad = start == np.inf
    bad = np.argwhere(np.isnan(start) | (start == -np.inf)
                      | ((np.cumsum(pad, axis=1) > 0) & ~pad))
    if bad.size:
        u, k = (int(x) for x in bad[0])
        raise ValueError(f"{name}.start: UAV {u} segment {k}: expected a finite start time "
                         f"(or +inf padding after the last real segment), got {start[u, k]}")
    real = ~pad
    with np.errstate(invalid="ignore"):
        back = np.argwhere((np.diff(start, axis=1) < 0) & real[:, 1:])
    if back.size:
        u, k = (int(x) for x in back[0])
        raise ValueError(f"{name}.start: UAV {u} segment {k + 1}: expected start times in "
                         f"non-decreasing order, got {start[u, k + 1]} after {start[u, k]}")
    check_magnitude(f"{name}.start", np.where(real, start, 0.0), dtype, unit="s",
                    columns="segment", hint="shift the time origin")
    for field in _fields(plan):
        unit = _SEGMENT_UNITS[field.split(".")[-1]]
        a = np.asarray(_field(plan.segments, field), dtype=np.float64)
        ok = np.isfinite(a) if a.ndim == 2 else np.all(np.isfinite(a), -1)
        bad = np.argwhere(real & ~ok)
        if bad.size:
            u, k = (int(x) for x in bad[0])
            raise ValueError(f"{name}.segments.{field}: UAV {u} segment {k}: expected finite "
                             f"numbers, got {a[u, k].tolist()}")
        mask = real if a.ndim == 2 else real[..., None]
        check_magnitude(f"{name}.segments.{field}", np.where(mask, a, 0.0), dtype, unit=unit,
                        columns="segment",
                        hint="shift the origin" if field == "position" else None)
    speed = np.asarray(plan.segments.speed, dtype=np.float64)
    bad = np.argwhere(real & (speed < 0))
    if bad.size:
        u, k = (int(x) for x in bad[0])
        raise ValueError(f"{name}.segments.speed: UAV {u} segment {k}: expected a speed >= 0 "
                         f"m/s, got {speed[u, k]}")
    if plan.segments.ellipse is not None:
        a, b = (np.where(real, np.asarray(x, dtype=np.float64), 0.0)
                for x in plan.segments.ellipse[:2])
        problem = axes_problem(a, b, np.asarray(plan.segments.curvature, dtype=np.float64))
        if problem is not None:
            (u, k), field, want, got = problem
            field = field if field == "curvature" else f"ellipse.{field}"
            raise ValueError(f"{name}.segments.{field}: UAV {u} segment {k}: expected {want}, "
                             f"got {got}")
    end = float(plan.end)
    if not np.isfinite(end):
        raise ValueError(f"{name}.end: expected a finite time, got {end}")
    check_magnitude(f"{name}.end", end, dtype, unit="s")
    late = np.flatnonzero(first > end)
    if late.size:
        raise ValueError(f"{name}.end: expected end >= every UAV's first start time, got "
                         f"end = {end} before UAV {late[0]}'s first start {first[late[0]]}")


def plan_span(plan: Plan) -> tuple[float, float]:
    """(first, end), s: the times a plan covers. ``first`` is the latest first segment
    start of its UAVs (from then on every UAV has a segment; plans built here start all
    UAVs together) and ``end`` is ``plan.end``. Nothing is extrapolated outside it."""
    return float(np.max(np.asarray(plan.start)[:, 0])), float(plan.end)


def check_in_span(name: str, t, plan: Plan) -> None:
    """ValueError unless every (concrete, finite) time in ``t`` lies in
    :func:`plan_span` (no time on a plan is extrapolated: before its start the first
    segment would run backwards, after its end the last one would go on)."""
    first, end = plan_span(plan)
    a = np.asarray(t, dtype=np.float64).reshape(-1)
    with np.errstate(invalid="ignore"):
        bad = np.flatnonzero(~((a >= first) & (a <= end)))
    if bad.size:
        where = f" (entry {bad[0]})" if np.ndim(t) else ""
        raise ValueError(f"{name}: {float(a[bad[0]])!r} s{where} lies outside the plan's span "
                         f"[{first!r}, {end!r}] s; a plan is not extrapolated, expected "
                         f"{first!r} <= {name} <= {end!r}")


def take_segments(plan: Plan, uav, seg) -> Swarm:
    return jax.tree_util.tree_map(lambda a: a[uav, seg], plan.segments)


def plan_terms(plan: Plan) -> int | None:
    """Fourier terms K of the plan's ellipse segments (:func:`llt_jax.swarm_terms` over
    its real segments; static), None for a plan of arcs and straights. ValueError for
    traced axes (under ``jit``: pass ``ellipse_terms``)."""
    if plan.segments.ellipse is None:
        return None
    hit = _TERMS.get(id(plan.segments))
    if hit is not None and hit[0] is plan.segments and hit[1] is plan.start:
        return hit[2]
    if is_traced(plan.start, plan.segments.ellipse):
        raise ValueError("plan_terms: the plan's ellipse axes are traced (under jit), so the "
                         "number of Fourier terms cannot be chosen from them: pass "
                         "ellipse_terms=K (K = llt_jax.plans.plan_terms(plan) outside jit)")
    real = np.isfinite(np.asarray(plan.start))
    axes = EllipseAxes(*(np.asarray(a)[real] for a in plan.segments.ellipse))
    m = axes.semi_major.shape[0]
    terms = swarm_terms(Swarm(np.zeros((m, 3)), *([np.zeros(m)] * 4), ellipse=axes))
    _remember(_TERMS, id(plan.segments), (plan.segments, plan.start, terms))
    return terms


def _remember(cache: dict, key, value, size: int = 8) -> None:
    """Keep a plan's derived data (by identity: a plan's arrays never change) for the
    last few plans."""
    if len(cache) >= size and key not in cache:
        cache.pop(next(iter(cache)))
    cache[key] = value


_TERMS: dict = {}    # id(plan.segments) -> (segments, start, K)


def _terms(plan: Plan, ellipse_terms):
    return plan_terms(plan) if ellipse_terms is None else int(ellipse_terms)


@jax.jit
def segment_index(start, t):
    """Index of the segment holding at t, per UAV row of ``start`` (0 before the plan)."""
    idx = jax.vmap(lambda row, tt: jnp.searchsorted(row, tt, side="right"))(start, t)
    return jnp.maximum(idx - 1, 0)


@functools.partial(jax.jit, static_argnames=("terms",))
def _segment_series(segments: Swarm, terms: int):
    return swarm_series(segments, terms)


_SERIES: dict = {}   # id(plan.segments) -> (segments, terms, series): a plan is immutable


def segment_series(plan: Plan, terms: int | None = None):
    """The :class:`~llt_jax.EllipseSeries` of every segment at its start ((N, S) leaves;
    None for a plan of arcs and straights), ``terms`` Fourier terms (default
    :func:`plan_terms`). The series costs K x grid work per segment, the evaluation only
    K: it is computed once per plan (kept for the last few plans, by identity: a plan's
    arrays never change) and every evaluation reuses it."""
    if plan.segments.ellipse is None:
        return None
    terms = _terms(plan, terms)
    if is_traced(plan):
        return swarm_series(plan.segments, terms)
    key = id(plan.segments)
    hit = _SERIES.get(key)
    if hit is not None and hit[0] is plan.segments and hit[1] == terms:
        return hit[2]
    series = _segment_series(plan.segments, terms)
    _remember(_SERIES, key, (plan.segments, terms, series))
    return series


@jax.jit
def _segment_states(plan: Plan, series, uav, seg, t) -> Swarm:
    sub = None if series is None else jax.tree_util.tree_map(lambda a: a[uav, seg], series)
    return advance_swarm(take_segments(plan, uav, seg), t - plan.start[uav, seg], series=sub)


def segment_states(plan: Plan, uav, seg, t, terms=None) -> Swarm:
    """The state of UAV ``uav`` at time t along its segment ``seg`` (any shape; also
    outside the segment's own span, e.g. its left limit at the next change): the one plan
    evaluator every module uses. ``terms``: :func:`plan_terms` (static; default from the
    plan's axes, which must then be concrete). Ellipse segments reuse the plan's
    :func:`segment_series`."""
    return _segment_states(plan, segment_series(plan, terms), uav, seg, t)


def segment_orbit_rows(plan: Plan, uav, seg, t, terms=None):
    """The solver's ellipse rows (:func:`llt_jax.ellipse.orbit_rows`: (9 + K, M)) of UAV
    ``uav`` on segment ``seg`` at time t, from the plan's :func:`segment_series` (no new
    series); None for a plan of arcs and straights."""
    series = segment_series(plan, terms)
    if series is None:
        return None
    return _orbit_rows_at(plan, series, uav, seg, t)


@jax.jit
def _orbit_rows_at(plan: Plan, series, uav, seg, t):
    sub = jax.tree_util.tree_map(lambda a: a[uav, seg], series)
    dt = t - plan.start[uav, seg]
    position = _segment_states(plan, series, uav, seg, t).position
    return series_rows(sub._replace(sigma0=sub.sigma0 + sub.rate * dt),
                       position, plan.segments.ellipse.semi_major[uav, seg] > 0)


def positions_at(plan: Plan, t, *, ellipse_terms=None):
    """(T, N, 3) positions of every UAV at the (T,) times t (no span check)."""
    n = plan.start.shape[0]
    tt = jnp.broadcast_to(jnp.asarray(t)[:, None], (t.shape[0], n)).T   # (N, T)
    k = segment_index(plan.start, tt)
    seg = segment_states(plan, jnp.arange(n)[:, None], k, tt, _terms(plan, ellipse_terms))
    return jnp.swapaxes(seg.position, 0, 1)


def states_at(plan: Plan, uav, t, *, ellipse_terms=None) -> Swarm:
    """The states of UAVs ``uav`` (M,) at times t (M,) along the segments holding then
    (no span check)."""
    k = segment_index(plan.start[uav], jnp.asarray(t)[:, None])[:, 0]
    return segment_states(plan, uav, k, t, _terms(plan, ellipse_terms))


def plan_positions(plan: Plan, t) -> jnp.ndarray:
    """Positions of every UAV of a plan at time(s) t.

    Args:
      plan: the plan.
      t: s, a scalar or a 1-D array of times.

    Returns:
      (N, 3) for a scalar t, else (T, N, 3) positions, m: in the segment k with
      start[k] <= t < start[k+1], p_k + (t - start[k]) * (mean velocity), the
      chord formula of :mod:`llt_jax.motion`.

    Raises:
      ValueError: a bad plan (:func:`check_plan`), or a time outside the plan's span
        (:func:`plan_span`; nothing is extrapolated). Under ``jit`` (times traced) such
        times give NaN positions instead.
    """
    check_plan(plan)
    dtype = plan.start.dtype
    t = jnp.asarray(t, dtype)
    if t.ndim > 1:
        raise ValueError(f"t: expected a scalar or a 1-D array of times, got shape {t.shape}")
    _check_span_if_concrete("t", t, plan)
    tt = jnp.atleast_1d(t)
    out = jnp.where(_in_span(plan, tt)[:, None, None], positions_at(plan, tt), jnp.nan)
    return out[0] if t.ndim == 0 else out


def _in_span(plan: Plan, t):
    """Traceable mask of the times inside :func:`plan_span`."""
    return (t >= jnp.max(plan.start[:, 0])) & (t <= plan.end)


def _check_span_if_concrete(name: str, t, plan: Plan) -> None:
    from .status import concrete

    c = concrete(t)
    if c is not None:
        check_in_span(name, c, plan)


def plan_state(plan: Plan, t, uavs=None) -> Swarm:
    """The swarm state a plan gives at time t: what each UAV would broadcast then.

    Args:
      plan: the plan.
      t: s, a scalar, or one time per row of ``uavs``.
      uavs: optional (M,) integer UAV indices (default: all N UAVs, in order).

    Returns:
      A :class:`Swarm` with one row per requested UAV: position and heading at
      t along the active segment (a change at exactly t counts as made), and
      that segment's speed, curvature and climb rate.

    Raises:
      ValueError: a bad plan or ``uavs``, or a time outside the plan's span (nothing is
        extrapolated; under ``jit`` such rows come back NaN).
    """
    check_plan(plan)
    n = plan.start.shape[0]
    uav = jnp.arange(n) if uavs is None else jnp.asarray(uavs)
    if uav.ndim != 1 or not jnp.issubdtype(uav.dtype, jnp.integer):
        raise ValueError(f"uavs: expected a 1-D integer array, got shape {uav.shape} "
                         f"dtype {uav.dtype}")
    if uav.size and (int(uav.min()) < 0 or int(uav.max()) >= n):
        raise ValueError(f"uavs: indices must lie in [0, {n}), got [{int(uav.min())}, "
                         f"{int(uav.max())}]")
    t = jnp.asarray(t, plan.start.dtype)
    if t.ndim > 1 or (t.ndim == 1 and t.shape[0] != uav.shape[0]):
        raise ValueError(f"t: expected a scalar or one time per UAV ({uav.shape[0]},), "
                         f"got shape {t.shape}")
    _check_span_if_concrete("t", t, plan)
    t = jnp.broadcast_to(t, uav.shape)
    inside = _in_span(plan, t)
    return jax.tree_util.tree_map(
        lambda a: jnp.where(inside.reshape((-1,) + (1,) * (a.ndim - 1)), a, jnp.nan),
        states_at(plan, uav, t))


def segment_counts(plan: Plan) -> np.ndarray:
    """(N,) number of real (unpadded) segments of every UAV."""
    return np.sum(np.isfinite(np.asarray(plan.start)), axis=1)


# --------------------------------------------------------------------------- building plans

def _finite(name: str, value, tail: tuple = (), item: str = "entry",
            nonempty: bool = False) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != 1 + len(tail) or a.shape[1:] != tail or (nonempty and a.shape[0] == 0):
        raise ValueError(f"{name}: expected {'a non-empty array of ' if nonempty else ''}"
                         f"shape (K{''.join(f', {s}' for s in tail)}), got {a.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(a.reshape(len(a), -1)), axis=1))
    if bad.size:
        raise ValueError(f"{name}: {item} {bad[0]}: expected finite numbers, got "
                         f"{a[bad[0]].tolist()}")
    return a


def plan_from_segments(uav, start, segments: Swarm, end, *, n: int | None = None) -> Plan:
    """A :class:`Plan` from a flat list of segments, each tagged with its UAV row.

    Args:
      uav: (M,) integer row of every segment, non-decreasing (segments grouped by UAV).
      start: (M,) s, segment start times, non-decreasing within each UAV.
      segments: a :class:`Swarm` of (M,) leaves (position (M, 3)): each segment's
        state at its start time; with ``ellipse`` (:class:`~llt_jax.EllipseAxes`) the
        segments with semi_major > 0 fly that ellipse (centre and phase from the
        position, heading and curvature sign, as in a swarm).
      end: s, the plan's end time.
      n: number of UAVs (default ``max(uav) + 1``); every row needs a segment.

    Returns:
      The plan, padded to the most segments of any UAV (start +inf, padding
      repeats the last segment), dtype float64 when x64 is on, else float32.

    Raises:
      ValueError: bad shapes, non-finite values, a negative speed, rows out of
        order or without a segment, start times going backwards, bad axes, or any
        other :func:`check_plan` failure.
    """
    uav = np.asarray(uav)
    if uav.ndim != 1 or not (np.issubdtype(uav.dtype, np.integer) or uav.size == 0):
        raise ValueError(f"uav: expected a 1-D integer array, got shape {uav.shape} dtype "
                         f"{uav.dtype}")
    uav = uav.astype(np.int64)
    m = uav.shape[0]
    start = _finite("start", start)
    fields = {"position": _finite("segments.position", segments.position, (3,))}
    for name in ("heading", "speed", "curvature", "climb_rate"):
        fields[name] = _finite(f"segments.{name}", getattr(segments, name))
    axes = getattr(segments, "ellipse", None)
    if axes is not None:
        for name, a in zip(AXES, axes):
            fields[f"ellipse.{name}"] = _finite(f"segments.ellipse.{name}", a)
    for name, a in [("start", start)] + list(fields.items()):
        if a.shape[0] != m:
            raise ValueError(f"{name}: expected {m} entries (one per segment), got {a.shape[0]}")
    bad = np.flatnonzero(fields["speed"] < 0)
    if bad.size:
        raise ValueError(f"segments.speed: entry {bad[0]}: expected >= 0, got "
                         f"{fields['speed'][bad[0]]}")
    n = int(uav.max()) + 1 if n is None and m else (0 if n is None else int(n))
    if m and (uav[0] < 0 or np.any(np.diff(uav) < 0) or uav[-1] >= n):
        raise ValueError(f"uav: expected rows in [0, {n}) in non-decreasing order")
    counts = np.bincount(uav, minlength=n) if m else np.zeros(n, np.int64)
    empty = np.flatnonzero(counts == 0)
    if n == 0 or empty.size:
        raise ValueError(f"uav: UAV {empty[0] if empty.size else 0} has no segment")
    back = np.flatnonzero((np.diff(start) < 0) & (np.diff(uav) == 0))
    if back.size:
        raise ValueError(f"start: UAV {uav[back[0]]}: segment start times go backwards "
                         f"({start[back[0]]} then {start[back[0] + 1]})")
    end = float(end)
    if not np.isfinite(end):
        raise ValueError(f"end: expected a finite time, got {end}")

    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    s = int(counts.max())
    # padding repeats each row's last segment: gather index per (row, column)
    gather = first[:, None] + np.minimum(np.arange(s)[None, :], counts[:, None] - 1)
    real = np.arange(s)[None, :] < counts[:, None]
    dtype = jnp.result_type(float)
    padded_start = np.where(real, start[gather], np.inf)
    seg = Swarm(*(jnp.asarray(fields[k][gather], dtype) for k in FIELDS),
                ellipse=None if axes is None else
                EllipseAxes(*(jnp.asarray(fields[f"ellipse.{k}"][gather], dtype) for k in AXES)))
    plan = Plan(jnp.asarray(padded_start, dtype), seg, jnp.asarray(end, dtype))
    check_plan(plan)
    return plan


def _ragged(name: str, rows, tail: tuple) -> list:
    return [_finite(f"{name}: UAV {i}", r, tail, "waypoint", nonempty=True)
            for i, r in enumerate(rows)]


def _checked_waypoints(times, positions):
    """Per-UAV waypoint arrays, each check in turn: the first problem raises, naming the
    UAV (and waypoint)."""
    times = _ragged("times", times, ())
    positions = _ragged("positions", positions, (3,))
    if len(times) != len(positions) or not times:
        raise ValueError(f"times, positions: expected one array per UAV each (N >= 1), got "
                         f"{len(times)} and {len(positions)}")
    for i, (t, p) in enumerate(zip(times, positions)):
        if t.shape[0] != p.shape[0]:
            raise ValueError(f"positions: UAV {i}: expected {t.shape[0]} waypoints like "
                             f"times, got {p.shape[0]}")
        back = np.flatnonzero(np.diff(t) < 0)
        if back.size:
            raise ValueError(f"times: UAV {i}: waypoint {back[0] + 1} at t = {t[back[0] + 1]} "
                             f"comes before waypoint {back[0]} at t = {t[back[0]]}")
    return times, positions


def _waypoint_arrays(times, positions):
    """(t (K,), p (K, 3), counts (N,)): every UAV's waypoints, concatenated, after the
    checks of :func:`_checked_waypoints` made on the whole at once; where any fails
    (or an input is not an array of numbers) the UAVs are checked again one by one, so
    that the first problem in UAV order is the one named."""
    try:
        ts = [np.asarray(x, dtype=float) for x in times]
        ps = [np.asarray(x, dtype=float) for x in positions]
    except (TypeError, ValueError):    # ragged or not numbers: the checks below name it
        ts = ps = None
    fine = (ts is not None and len(ts) == len(ps) and len(ts) > 0
            and all(x.ndim == 1 and x.shape[0] > 0 for x in ts)
            and all(x.ndim == 2 and x.shape[1] == 3 for x in ps))
    if fine:
        counts = np.array([x.shape[0] for x in ts])
        fine = bool(np.array_equal(counts, [x.shape[0] for x in ps]))
    if fine:
        t, p = np.concatenate(ts), np.concatenate(ps)
        inner = np.ones(t.shape[0] - 1, bool)          # waypoints k, k + 1 of one UAV
        inner[(np.cumsum(counts) - 1)[:-1]] = False
        fine = bool(np.all(np.isfinite(t)) and np.all(np.isfinite(p))
                    and not np.any(inner & (np.diff(t) < 0)))
    if not fine:
        ts, ps = _checked_waypoints(times, positions)
        counts = np.array([x.shape[0] for x in ts])
        t, p = np.concatenate(ts), np.concatenate(ps)
    return t, p, counts


def plan_from_waypoints(times, positions, end, *, start=None) -> Plan:
    """Piecewise-linear :class:`Plan` through per-UAV waypoints (BonnMotion semantics).

    Between waypoints k and k+1 of a UAV the segment is straight with climb:
    heading atan2(dy, dx), horizontal speed |dxy| / dt, climb dz / dt, curvature 0,
    so ``plan_positions`` is the linear interpolation of the waypoints. Two
    waypoints at one position are a pause (speed 0). Two waypoints at one time
    are a jump: the UAV is at the later one from that time on (of several at one
    time, the last counts). Before its first waypoint a UAV holds the first
    position (from ``start``), after its last it holds the last.

    Args:
      times: N 1-D arrays (K_i,) of waypoint times, s, non-decreasing.
      positions: N arrays (K_i, 3) of waypoint positions, m.
      end: s, the plan's end time (>= start).
      start: s, the plan's first time (default: the earliest first waypoint);
        at most every UAV's first waypoint time.

    Returns:
      The plan (one segment per waypoint interval, plus a hold before the first
      waypoint where it comes after ``start``).

    Raises:
      ValueError: ragged or mismatched shapes, non-finite values, times going
        backwards, or a first waypoint before ``start``, naming the UAV.
    """
    t, p, counts = _waypoint_arrays(list(times), list(positions))
    first = t[np.cumsum(counts) - counts]
    t0 = float(first.min()) if start is None else float(start)
    if not np.isfinite(t0):
        raise ValueError(f"start: expected a finite time, got {start!r}")
    early = np.flatnonzero(first < t0)
    if early.size:
        raise ValueError(f"times: UAV {early[0]} starts at t = {first[early[0]]}, before "
                         f"start = {t0}")
    end = float(end)
    if not (np.isfinite(end) and end >= t0):
        raise ValueError(f"end: expected a finite time >= start = {t0}, got {end}")

    row = np.repeat(np.arange(counts.shape[0]), counts)
    last = np.cumsum(counts) - 1
    is_last = np.zeros(t.shape[0], bool)
    is_last[last] = True
    nxt = np.minimum(np.arange(t.shape[0]) + 1, t.shape[0] - 1)
    dt = np.where(is_last, 1.0, t[nxt] - t)
    keep = is_last | (dt > 0)            # a zero dt is a jump: the later waypoint starts
    d = np.where(is_last[:, None], 0.0, p[nxt] - p) / np.where(dt > 0, dt, 1.0)[:, None]
    # a hold from start to the first waypoint where a UAV starts late
    hold = first > t0
    first_idx = last - counts + 1
    seg_row = np.concatenate([row[keep], np.flatnonzero(hold)])
    seg_start = np.concatenate([t[keep], np.full(int(hold.sum()), t0)])
    seg_pos = np.concatenate([p[keep], p[first_idx[hold]]])
    seg_vel = np.concatenate([d[keep], np.zeros((int(hold.sum()), 3))])
    order = np.lexsort((seg_start, seg_row))
    seg_vel = seg_vel[order]
    zeros = np.zeros(order.shape[0])
    segments = Swarm(seg_pos[order], np.arctan2(seg_vel[:, 1], seg_vel[:, 0]),
                     np.hypot(seg_vel[:, 0], seg_vel[:, 1]), zeros, seg_vel[:, 2])
    return plan_from_segments(seg_row[order], seg_start[order], segments, end, n=counts.shape[0])


# --------------------------------------------------------------------------- plans as waypoints

from .limits import DEFAULT_CHORD_ERROR  # noqa: E402  (JAX-free: the trace readers use it)


def _pieces(theta, kappa, budget):
    """Fewest equal pieces of an arc of total turn ``theta`` whose sagitta stays <= budget.

    The sagitta of a piece of angle a on radius R = 1/|kappa| is R (1 - cos(a/2)) =
    2 sin^2(a/4) / |kappa|; pieces are capped at a half turn.
    """
    arc = theta > 0
    ratio = np.sqrt(np.minimum(1.0, budget * kappa / 2.0))
    a_max = np.minimum(np.pi, 4.0 * np.arcsin(ratio))
    n = np.where(arc, np.ceil(theta / np.where(arc, a_max, 1.0)), 1.0)
    n = np.maximum(n, 1.0)
    for _ in range(4):   # rounding in ceil/arcsin: bump until the bound holds as computed
        a = theta / n
        sag = np.where(arc, 2.0 * np.sin(a / 4.0) ** 2 / np.where(arc, kappa, 1.0), 0.0)
        n = np.where(sag > budget, n + 1.0, n)
    return n.astype(np.int64)


def plan_waypoints(plan: Plan, *, max_chord_error: float = DEFAULT_CHORD_ERROR,
                   max_waypoints: int = 10_000_000):
    """Waypoints of every UAV whose linear interpolation follows a plan within a bound.

    The window is [t0, end] with t0 = min(start[:, 0]) and end = ``plan.end``.
    Straight segments (with climb) give their end points only; an arc of turn
    angle Theta = |kappa| V dt is cut into n equal pieces in time, an ellipse segment
    into the fewest equal pieces of h seconds with h^2 V^2 (a / b^2) / 8 <= the bound
    (V^2 a / b^2 bounds its acceleration; the linear interpolation error over a piece). Between two
    waypoints the interpolation runs along the chord at constant speed, so at
    equal times it is off the arc by at most the piece's sagitta
    R (1 - cos(theta/2)) = 2 sin^2(theta/4) / |kappa| (theta = Theta / n, at the
    middle of the piece; the altitude, linear in time, is exact); n is the
    fewest pieces with sagitta <= the bound (pieces at most a half turn).

    A plan may jump (a segment starting away from where the previous one ends,
    e.g. an ns-2 ``set X_``). A gap g >= max_chord_error / 2 is kept as a jump:
    two waypoints at one time (before and after). A smaller gap is closed by
    ending the previous segment's last piece at the next segment's start; that
    segment's pieces then keep their sagitta below max_chord_error - g. So, for
    every t in [t0, end] except jump instants, the interpolated waypoints are
    within ``max_chord_error`` of :func:`plan_positions` (up to float rounding).

    Args:
      plan: the plan.
      max_chord_error: m, > 0.
      max_waypoints: refuse to make more waypoints than this in all.

    Returns:
      (times, positions): N float64 arrays (K_i,) and (K_i, 3); each UAV's first
      waypoint is at t0 and its last at end; a jump is two waypoints at one time.

    Raises:
      ValueError: a bad bound, a non-finite end or end < t0, too many waypoints,
        or a non-finite position.
    """
    check_plan(plan)
    e = check_number("max_chord_error", max_chord_error, low=0, low_open=True, unit="m")
    start = np.asarray(plan.start, dtype=float)
    n, s = start.shape
    t0, t_end = float(np.min(start[:, 0])), float(plan.end)
    if not (np.isfinite(t0) and np.isfinite(t_end) and t_end >= t0):
        raise ValueError(f"plan: expected finite times with end >= first start, got start "
                         f"{t0} and end {t_end}")
    nxt = np.concatenate([start[:, 1:], np.full((n, 1), np.inf)], axis=1)
    a = np.where(np.arange(s)[None, :] == 0, t0, start)
    b = np.minimum(nxt, t_end)
    rows, cols = np.nonzero(np.isfinite(start) & (a < b))
    a, b = a[rows, cols], b[rows, cols]
    seg = jax.tree_util.tree_map(lambda x: np.asarray(x)[rows, cols], plan.segments)
    seg_start = start[rows, cols]
    terms = plan_terms(plan)
    dtype = np.asarray(plan.start).dtype

    def at(idx, t):   # padded to a bucket size: one compile serves similar sizes
        size = bucket(idx.shape[0])
        states = segment_states(plan, padded(rows[idx], size, 0), padded(cols[idx], size, 0),
                                padded(t, size, seg_start[idx[0]]).astype(dtype), terms)
        return np.asarray(states.position, dtype=float)[:idx.shape[0]]

    m = rows.shape[0]
    if m:
        ends, begins = at(np.arange(m), b), at(np.arange(m), a)
    else:
        ends = begins = np.zeros((0, 3))
    same = np.concatenate([[False], rows[1:] == rows[:-1]])            # j continues j-1
    gap = np.where(same, np.linalg.norm(begins - np.roll(ends, 1, axis=0), axis=-1), 0.0)
    jump = gap >= e / 2
    closed_next = np.concatenate([np.where(same[1:] & ~jump[1:], gap[1:], 0.0), [0.0]])
    kappa = np.abs(np.asarray(seg.curvature, dtype=float))
    speed = np.asarray(seg.speed, dtype=float)
    theta = kappa * speed * (b - a)
    pieces = _pieces(theta, kappa, e - closed_next)
    if seg.ellipse is not None:
        # an ellipse at speed V has |p''| = V^2 kappa <= V^2 a / b^2, and linear
        # interpolation over a piece of h seconds is off by at most h^2 max|p''| / 8
        ea, eb = (np.asarray(x, dtype=float) for x in seg.ellipse[:2])
        on = ea > 0
        accel = speed ** 2 * np.where(on, ea, 0.0) / np.where(on, eb, 1.0) ** 2
        need = np.ceil((b - a) * np.sqrt(accel / (8.0 * (e - closed_next))))
        pieces = np.where(on, np.maximum(need, 1).astype(np.int64), pieces)
    total = int(pieces.sum()) + int(jump.sum()) + n
    if total > max_waypoints:
        raise ValueError(f"max_chord_error: {e} m needs {total} waypoints, more than "
                         f"max_waypoints = {max_waypoints}; allow a larger error")

    rep = np.repeat(np.arange(m), pieces)
    k = np.arange(rep.shape[0]) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    t_samples = a[rep] + k * ((b - a) / pieces)[rep]
    p_samples = at(rep, t_samples) if m else np.zeros((0, 3))
    j_jump = np.flatnonzero(jump)
    last = np.flatnonzero(np.concatenate([rows[1:] != rows[:-1], [True]])) if m else rows
    row_key = np.concatenate([rows[rep], rows[j_jump], rows[last]])
    seg_key = np.concatenate([rep, j_jump, last])
    sub_key = np.concatenate([k + 1, np.zeros(j_jump.size, np.int64),
                              np.full(last.size, np.iinfo(np.int64).max)])
    times = np.concatenate([t_samples, a[j_jump], np.full(last.size, t_end)])
    points = np.concatenate([p_samples, ends[j_jump - 1], ends[last]])
    order = np.lexsort((sub_key, seg_key))
    row_key, times, points = row_key[order], times[order], points[order]
    bad = np.flatnonzero(~np.all(np.isfinite(points), axis=1))
    if bad.size:
        raise ValueError(f"plan: UAV {row_key[bad[0]]}: position at t = {times[bad[0]]} s is "
                         f"not finite ({points[bad[0]].tolist()}); expected finite segments")
    counts = np.bincount(row_key, minlength=n)
    bounds = np.concatenate([[0], np.cumsum(counts)])
    if np.any(counts == 0):                # end == t0: one waypoint at t0
        alone = np.asarray(plan_positions(plan, t0), dtype=float)
    out_t, out_p = [], []
    for i in range(n):
        if counts[i]:
            out_t.append(times[bounds[i]:bounds[i + 1]])
            out_p.append(points[bounds[i]:bounds[i + 1]])
        else:
            out_t.append(np.array([t0]))
            out_p.append(alone[i][None, :])
    return out_t, out_p


__all__ += ["plan_from_segments", "plan_from_waypoints", "plan_waypoints",
            "DEFAULT_CHORD_ERROR"]
