"""What the trace writers share: the waypoints they put in a file, the area they state, the
ids they keep, and the notes they give when a file cannot hold everything.

**Waypoints.** One per segment boundary: each segment's start, and the plan's end only
where a node still moves there or the plan has a segment starting at the end (a
waypoint of the file it was read from). A final pause (a node standing still from its
last waypoint to the end) needs no waypoint, since every format holds a node at its
last one; CSV, which has no duration, keeps those end waypoints when no node's
waypoints reach the end. So a waypoint trace of K waypoints reads as K segments and
writes as K waypoints again. A waypoint at the end is the position stored in the plan,
not the previous segment advanced to it, so an exact 0 is written as 0.

**Area.** BonnMotion's ``x=``/``y=``/``z=`` and ns-2's ``set val(x)``/... are the
simulation area when one is given (``area``; ``llt-jax convert`` passes a BonnMotion
input's own); otherwise the waypoints' extent from the origin, and the side file says
so (``llt_jax_area=extent`` / a ``# area:`` comment).

**Notes** are facts (what was not written); :func:`note_text` words them with the
caller's option names (Python arguments or CLI flags), so a CLI user never reads
``two_d=False``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np


if TYPE_CHECKING:     # the readers import this module and must not import JAX
    from ..plans import Plan

__all__ = ["WrittenTrace", "written_waypoints", "resolve_area", "native_ids", "note_text",
           "PYTHON_NAMES", "CLI_NAMES", "varying_altitude"]

#: How notes and errors name the options, for Python callers and for ``llt-jax convert``.
PYTHON_NAMES = {"two_d": "two_d=True", "three_d": "two_d=False", "area": "area=",
                "altitude": "read_trace(..., altitude=Z)", "ns2": "format='ns2'"}
CLI_NAMES = {"two_d": "--two-d", "three_d": "--three-d", "area": "--area",
             "altitude": "read_trace(..., altitude=Z) in Python",
             "ns2": "an .ns_movements output"}


class WrittenTrace(NamedTuple):
    """What :func:`~llt_jax.write_trace` wrote.

    Attributes:
      files: the paths written, the trace first, then its side files.
      format: "bonnmotion", "ns2" or "csv".
      dims: 2 or 3, the coordinates per position in the file.
      waypoints: how many waypoints the file holds, all nodes together.
      ids_file: the ids sidecar (:mod:`llt_jax.io.sidecars`), or None when the
        format's own node numbers are the ids.
      area: m, the ``x, y[, z]`` written to the side file (None for CSV).
      area_given: whether ``area`` was given (else it is the waypoints' extent).
      notes: facts about what the file does not hold, as (kind, details) tuples;
        :func:`note_text` words them (write_trace also warns with them).
    """

    files: tuple
    format: str
    dims: int
    waypoints: int
    ids_file: Path | None
    area: tuple | None
    area_given: bool
    notes: tuple


def written_waypoints(plan: Plan, fmt_name: str, max_chord_error: float, *,
                      jumps: bool = False, from_zero: bool = False,
                      keep_window: bool = False, names=PYTHON_NAMES):
    """The waypoints a writer puts in its file (module doc).

    Args:
      plan: the plan.
      fmt_name: the format, for messages.
      max_chord_error: m.
      jumps: whether the format can say that a node jumps.
      from_zero: whether the format's times start at 0.
      keep_window: keep final pauses when no node's waypoints would reach the plan's
        end otherwise (CSV: the end is the latest fix).
      names: how messages name the options (:data:`PYTHON_NAMES`).

    Returns:
      (times, positions) per UAV, float64.

    Raises:
      ValueError: a plan starting before 0 where times start at 0, or a jump (also one
        at the plan's very end) in a format without jumps.
    """
    from ..plans import plan_waypoints   # JAX: only when writing

    times, positions = plan_waypoints(plan, max_chord_error=max_chord_error)
    if from_zero and times[0][0] < 0:
        raise ValueError(f"plan: starts at t = {times[0][0]} s; {fmt_name} times start at 0: "
                         "shift the plan's times first")

    def no_jump(i, gap, t):
        return ValueError(f"plan: UAV {i} jumps {gap:.6g} m at t = {t} s; {fmt_name} "
                          f"waypoints cannot hold a jump (ns-2 can: {names['ns2']})")
    start = np.asarray(plan.start, dtype=float)
    stored = np.asarray(plan.segments.position, dtype=float)
    end = float(plan.end)
    out_t, out_p, pauses = [], [], []
    for i, (t, p) in enumerate(zip(times, positions)):
        t, p = np.array(t, dtype=float), np.array(p, dtype=float)
        same = np.flatnonzero(np.diff(t) == 0)
        if same.size and not jumps:
            k = same[0]
            raise no_jump(i, float(np.linalg.norm(p[k + 1] - p[k])), t[k])
        at_end = np.flatnonzero(start[i] == end)
        if at_end.size and t[-1] == end:
            q = stored[i, at_end[-1]]      # plan_positions(end): the last segment at end
            gap = float(np.linalg.norm(q - p[-1]))
            if gap < max_chord_error / 2 or t.shape[0] == 1:
                p[-1] = q
            elif jumps:
                t, p = np.append(t, end), np.vstack([p, q])
            else:
                raise no_jump(i, gap, end)
        elif t.shape[0] >= 2 and t[-2] < t[-1] and np.array_equal(p[-1], p[-2]):
            pauses.append(i)
        out_t.append(t)
        out_p.append(p)
    paused = set(pauses)
    reach = max(t[-2] if k in paused else t[-1] for k, t in enumerate(out_t))
    if not (keep_window and reach < end):
        for i in pauses:
            out_t[i], out_p[i] = out_t[i][:-1], out_p[i][:-1]
    return out_t, out_p


def varying_altitude(positions) -> list[tuple[int, float, float]]:
    """(row, lowest z, highest z) of every UAV whose altitude is not constant."""
    out = []
    for i, p in enumerate(positions):
        lo, hi = float(p[:, 2].min()), float(p[:, 2].max())
        if lo != hi:
            out.append((i, lo, hi))
    return out


def resolve_area(area, positions, dims: int, names=PYTHON_NAMES) -> tuple[tuple, bool]:
    """The ``x, y[, z]`` to write (m) and whether they were given.

    Args:
      area: None (the waypoints' extent from the origin, at least 0) or 2 or 3 finite
        numbers >= 0, m; a missing z of a 3-D file is the extent's.
      positions: the waypoints, per UAV.
      dims: 2 or 3.
      names: how messages name the ``area`` option.

    Raises:
      ValueError: naming the option: not 2 or 3 finite numbers >= 0.
    """
    top = np.maximum(np.concatenate(positions).max(axis=0), 0.0)
    if area is None:
        return tuple(float(v) for v in top[:dims]), False
    try:
        values = [float(v) for v in area]
    except (TypeError, ValueError):
        raise ValueError(f"{names['area']}: expected 2 or 3 numbers (x, y[, z] in m), got "
                         f"{area!r}") from None
    if len(values) not in (2, 3) or not all(math.isfinite(v) and v >= 0 for v in values):
        raise ValueError(f"{names['area']}: expected 2 or 3 finite numbers >= 0 (x, y[, z] "
                         f"in m), got {area!r}")
    if dims == 3 and len(values) == 2:
        values.append(float(top[2]))
    return tuple(values[:dims]), True


def native_ids(ids, n: int, fmt_name: str):
    """The node numbers a format writes and the ids to put in a sidecar (or None).

    BonnMotion numbers nodes 0..N-1 by line; ns-2 takes distinct non-negative integers
    written as such (``"007"`` is not ``7``); anything else gets 0..N-1 and a sidecar.

    Returns:
      (node numbers (N,) list of int, ids for the sidecar or None).
    """
    from .sidecars import check_text_ids

    if ids is None:
        return list(range(n)), None
    text = check_text_ids(ids, n)
    plain = [str(k) for k in range(n)]
    if fmt_name == "ns2" and all(s.isascii() and s.isdigit() and str(int(s)) == s
                                 for s in text):
        return [int(s) for s in text], None
    if list(text) == plain:
        return list(range(n)), None
    return list(range(n)), text


def note_text(note, names=PYTHON_NAMES, ids=None) -> str:
    """One sentence for a writer's note (:attr:`WrittenTrace.notes`).

    Args:
      note: (kind, details).
      names: how to name the options (:data:`PYTHON_NAMES`, :data:`CLI_NAMES`).
      ids: node labels by row, for messages (default the row numbers).
    """
    kind, info = note
    label = (lambda i: f"UAV {i}") if ids is None else (lambda i: f"UAV {ids[i]!r}")  # noqa: E731
    if kind == "ns2_3d":
        return ("3-D setdest lines (setdest x y z speed): ns-3's Ns2MobilityHelper ignores "
                "them, so its nodes would not move; the default 2-D form is what ns-3 reads")
    if kind == "altitude_lost":
        i, lo, hi = info[0]
        more = f" and {len(info) - 1} more" if len(info) > 1 else ""
        return (f"2-D setdest keeps each node at its first altitude: the altitude changes of "
                f"{label(i)} ({lo:g} to {hi:g} m){more} are lost; {names['three_d']} writes "
                "3-D setdest (which ns-3 ignores), and BonnMotion output (.movements.gz) "
                "keeps them")
    if kind == "z_not_stored":
        return (f"a 2-D BonnMotion file has no z: the common altitude z = {info:g} m is not "
                f"in it (reads back at z = 0; {names['altitude']} restores it); drop "
                f"{names['two_d']} to keep it")
    raise ValueError(f"unknown note {kind!r}")
