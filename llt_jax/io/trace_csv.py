"""Timestamped positions CSV (flight logs): ``id,t,x,y,z`` (s, m); each UAV's rows in
time order (rows of different UAVs may interleave), as BonnMotion and ns-2 demand.

**Window.** The plan covers [t_first, end]: t_first is the earliest fix of any UAV,
end the latest (or ``end``). A UAV whose fixes start later holds its first fix
before them and one whose fixes end earlier holds its last fix after them (as
BonnMotion does outside a node's waypoints); :attr:`TraceFile.spans` gives every
UAV's own [first, last] fix times so callers can mask those stretches.

**Between fixes**, by default, straight lines with climb: positions are the linear
interpolation of the fixes. With ``arcs=True`` each interval between consecutive
fixes b -> c is an arc (constant curvature, speed and climb) of the circle through
a, b, c, where a is the fix before b (for a UAV's first interval, whose b has no fix
before it, the circle through its first three fixes); the circle comes from
:func:`llt_jax.estimate_swarm` (a, b, c): its heading psi_c at c, or a straight line
when b lies within ``collinear_tol`` of the line a-c. The interval's arc turns by
phi = 2 wrap(psi_c - dir(c - b)) (the chord's direction is the heading at b plus
phi / 2), so it starts at b with heading dir(c - b) - phi / 2, curvature
2 sin(phi/2) / |c - b|, speed |c - b| / (dt sinc(phi/2)) and climb dz / dt: it
ends exactly at c at c's time, so the positions pass through every fix (to
rounding) and the plan is continuous; heading and speed may change at a fix. A
UAV with two fixes flies straight; with one it hovers.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

# three_fix_state: estimate_swarm's NumPy core (estimate_swarm itself returns JAX arrays)
from ..estimation import DEFAULT_COLLINEAR_TOL, three_fix_state
from ..limits import check_number
from .atomic import atomic_write
from .sidecars import check_text_ids
from .tables import MAX_MAGNITUDE, csv_number, csv_table
from .trace_common import (DEFAULT_CHORD_ERROR, ParsedTrace, TraceFile, check_speeds, fmt_rows,
                           resolve_end, trace_file)
from .trace_write import PYTHON_NAMES, WrittenTrace, written_waypoints

if TYPE_CHECKING:
    from ..plans import Plan

__all__ = ["read_trace_csv", "parse_trace_csv", "write_trace_csv", "TRACE_COLUMNS"]

TRACE_COLUMNS = ("id", "t", "x", "y", "z")


def _fixes(path):
    """ids (first appearance), per id (t (K,), xyz (K, 3), lines (K,)) in time order."""
    col, table = csv_table(path, TRACE_COLUMNS, TRACE_COLUMNS, "trace")
    rows: dict[str, list] = {}
    for line, row in table:
        uid = row[col["id"]].strip()
        if not uid:
            raise ValueError(f"{path}: line {line}: column id: empty; expected a UAV id")
        values = [csv_number(path, line, name, row[col[name]]) for name in TRACE_COLUMNS[1:]]
        fixes = rows.setdefault(uid, [])
        if fixes and values[0] <= fixes[-1][0]:
            t, before = fixes[-1][0], fixes[-1][4]
            if values[0] == t:
                raise ValueError(f"{path}: line {line}: column t: id {uid!r} has two fixes "
                                 f"at t = {t!r} (also line {before})")
            raise ValueError(f"{path}: line {line}: column t: id {uid!r}: t = {values[0]!r} "
                             f"comes before its fix at t = {t!r} on line {before}; expected "
                             "each UAV's rows in time order")
        fixes.append((*values, line))
    if not rows:
        raise ValueError(f"{path}: no fixes; expected rows id,t,x,y,z after the header")
    out = {}
    for uid, fixes in rows.items():
        a = np.array(fixes)
        lines = a[:, 4].astype(int)
        check_speeds(a[:, 0], a[:, 1:4], lambda k, lines=lines, uid=uid:
                     f"{path}: line {lines[k]}: id {uid!r}")
        out[uid] = (a[:, 0], a[:, 1:4], lines)
    return list(rows), out


def _wrap(x):
    return np.arctan2(np.sin(x), np.cos(x))


def _arc_from(chord, dt, psi_end, straight):
    """Heading, speed, curvature of the arc from b to b + chord in dt, heading psi_end at
    the end (straight where flagged or the chord is 0)."""
    length = np.hypot(chord[:, 0], chord[:, 1])
    direction = np.arctan2(chord[:, 1], chord[:, 0])
    half = np.where(straight | (length == 0), 0.0, _wrap(psi_end - direction))
    heading = np.where(length == 0, psi_end, direction - half)
    speed = length / (dt * np.sinc(half / np.pi))
    curvature = np.where(length > 0, 2.0 * np.sin(half) / np.where(length > 0, length, 1.0),
                         0.0)
    return heading, speed, curvature


def _arc_segments(path, ids, fixes, t0, collinear_tol) -> tuple:
    t = np.concatenate([fixes[u][0] for u in ids])
    p = np.concatenate([fixes[u][1] for u in ids])
    lines = np.concatenate([fixes[u][2] for u in ids])
    counts = np.array([fixes[u][0].shape[0] for u in ids])
    row = np.repeat(np.arange(len(ids)), counts)
    first = np.cumsum(counts) - counts
    pos = np.arange(t.shape[0]) - first[row]              # index of the fix in its UAV
    j = np.flatnonzero(pos < counts[row] - 1)               # interval j: fix j -> j + 1
    chord, dt = p[j + 1] - p[j], t[j + 1] - t[j]
    mid = j[pos[j] >= 1]                                    # intervals with a fix before
    a, b, c = p[mid - 1], p[mid], p[mid + 1]
    loop = np.flatnonzero(np.all(a[:, :2] == c[:, :2], -1) & np.any(a[:, :2] != b[:, :2], -1))
    if loop.size:
        k = mid[loop[0]]
        raise ValueError(f"{path}: lines {lines[k - 1]}, {lines[k]}, {lines[k + 1]}: id "
                         f"{ids[row[k]]!r}: the first and last of three fixes coincide but the "
                         "middle one differs (a full circle between fixes); arcs=True needs "
                         "fixes closer in time")
    psi_end = np.zeros(j.shape[0])
    straight = np.ones(j.shape[0], bool)
    if mid.size:
        est = three_fix_state(a, b, c, t[mid + 1] - t[mid - 1], collinear_tol)
        at = np.searchsorted(j, mid)
        psi_end[at] = np.asarray(est["heading"], dtype=float)
        straight[at] = np.asarray(est["curvature"]) == 0
    heading, speed, curvature = _arc_from(chord, dt, psi_end, straight)
    # a first interval followed by another ends where that one starts: same circle
    lead = np.flatnonzero((pos[j] == 0) & (counts[row[j]] >= 3))
    psi_end[lead], straight[lead] = heading[lead + 1], straight[lead + 1]
    h, v, k = _arc_from(chord[lead], dt[lead], psi_end[lead], straight[lead])
    heading[lead], speed[lead], curvature[lead] = h, v, k
    bad = np.flatnonzero(~(np.abs(speed) <= MAX_MAGNITUDE))
    if bad.size:    # only a turn of a whole circle between two fixes gets here
        k = j[bad[0]]
        raise ValueError(f"{path}: lines {lines[k]}, {lines[k + 1]}: id {ids[row[k]]!r}: no "
                         "finite arc through these fixes and their neighbour; arcs=True "
                         "needs fixes closer in time")
    # holds: before a late first fix, and after every last fix
    late = np.flatnonzero(t[first] > t0)
    last = first + counts - 1
    seg_row = np.concatenate([row[j], late, np.arange(len(ids))])
    seg_t = np.concatenate([t[j], np.full(late.size, t0), t[last]])
    seg_p = np.concatenate([p[j], p[first[late]], p[last]])
    zeros = np.zeros(late.size + len(ids))
    climb = chord[:, 2] / dt
    fields = [np.concatenate([x, zeros]) for x in (heading, speed, curvature, climb)]
    order = np.lexsort((seg_t, seg_row))
    return (seg_row[order], seg_t[order], seg_p[order], *(f[order] for f in fields))


def read_trace_csv(path, *, end=None, arcs=False,
                   collinear_tol=DEFAULT_COLLINEAR_TOL) -> TraceFile:
    """Read a timestamped positions CSV (semantics in the module doc):
    :func:`parse_trace_csv` and its plan (imports JAX)."""
    return trace_file(parse_trace_csv(path, end=end, arcs=arcs, collinear_tol=collinear_tol))


def parse_trace_csv(path, *, end=None, arcs=False,
                    collinear_tol=DEFAULT_COLLINEAR_TOL) -> ParsedTrace:
    """Read and check a timestamped positions CSV with NumPy alone (no JAX import).

    Args:
      path: the CSV file, header ``id,t,x,y,z``.
      end: s, the plan's end (default: the latest fix).
      arcs: arcs through consecutive fixes instead of straight lines.
      collinear_tol: m, with ``arcs``: three fixes this close to a line fly straight.

    Returns:
      A :class:`~llt_jax.io.trace_common.ParsedTrace`: ids as strings in order of
      first appearance, no params, spans every UAV's first and last fix times.

    Raises:
      ValueError: naming the file, line and column: a missing or unknown column
        (with the closest name), an empty id, a non-numeric, non-finite or too
        large (> :data:`~llt_jax.io.tables.MAX_MAGNITUDE`) number, a UAV's rows out
        of time order or two at one time, a speed above that bound between fixes,
        no fixes, or (``arcs``) a full circle between three fixes.
    """
    ids, fixes = _fixes(path)
    spans = np.array([(fixes[u][0][0], fixes[u][0][-1]) for u in ids])
    t0 = float(spans[:, 0].min())
    t_end = resolve_end(end, float(spans[:, 1].max()), t0)
    if arcs:
        check_number("collinear_tol", collinear_tol, low=0, unit="m")
        return ParsedTrace(tuple(ids), "csv", {}, spans, t0, t_end,
                           segments=_arc_segments(path, ids, fixes, t0, collinear_tol))
    return ParsedTrace(tuple(ids), "csv", {}, spans, t0, t_end,
                       tuple(fixes[u][0] for u in ids), tuple(fixes[u][1] for u in ids))


def write_trace_csv(plan: Plan, path, *, ids=None, max_chord_error=DEFAULT_CHORD_ERROR,
                    names=PYTHON_NAMES) -> WrittenTrace:
    """Write a plan as ``id,t,x,y,z`` rows (UAV by UAV, in time order), atomically.

    The rows are :func:`~llt_jax.io.trace_write.written_waypoints` (arcs within
    ``max_chord_error`` m); read back without ``arcs`` they give the same positions. A
    plan that jumps cannot be written (two fixes at one time).

    Args:
      plan: the plan.
      path: the CSV file.
      ids: UAV ids (distinct, non-empty, no surrounding white space; default 0..N-1).
      max_chord_error: m.
      names: how messages name the options.

    Returns:
      A :class:`~llt_jax.io.trace_write.WrittenTrace` (3-D, no side files).
    """
    n = plan.start.shape[0]
    names_ = [str(k) for k in range(n)] if ids is None else check_text_ids(ids, n)
    times, positions = written_waypoints(plan, "CSV", max_chord_error, keep_window=True,
                                         names=names)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(TRACE_COLUMNS)
    for name, t, p in zip(names_, times, positions):
        w.writerows([name, *r] for r in fmt_rows(np.column_stack([t, p])))
    atomic_write(path, out.getvalue().encode())
    return WrittenTrace((Path(path),), "csv", 3, sum(len(t) for t in times), None, None,
                        False, ())
