"""Swarm CSV: one row per UAV in the report's Hello fields, with its id and range.

Header ``id,x,y,z,state,cx,cy,radius,speed,heading_deg[,climb_rate][,range]
[,semi_minor][,orientation_deg]``, columns in any order. Units: m, m/s, degrees for the
heading. ``cx,cy,radius`` may be empty on straight rows, ``heading_deg`` on arcs;
``climb_rate`` (m/s) is optional (default 0); ``range`` (m), when present, is every UAV's
own transmission range (a pair's range is the smaller of the two). Ellipses: a turning
row with ``semi_minor`` (m) below ``radius`` flies the ellipse of semi-major axis
``radius`` and semi-minor axis ``semi_minor`` about ``cx,cy`` at constant ground speed,
its major axis ``orientation_deg`` degrees CCW from +x (default 0); its position must lie
on that ellipse. ``semi_minor`` empty or equal to ``radius`` is the circle. Ids are
free text, unique. Any other column is an error that names it and the closest known name
(a misspelt ``climb_rte`` must not quietly become a climb rate of 0).

Reading is two steps so the command line can reject a bad file before it imports JAX:
:func:`parse_swarm_csv` (NumPy only, every check) and :func:`read_swarm_file` (that plus
the JAX :class:`Swarm`). Every write is atomic.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..swarm import FIELDS, Swarm, hello_fields, parse_state, validate_swarm
from .atomic import atomic_write
from .tables import csv_number, csv_table

__all__ = ["SwarmFile", "parse_swarm_csv", "as_jax", "read_swarm_file", "read_swarm",
           "write_swarm", "is_swarm_csv", "check_ids", "SWARM_COLUMNS"]

SWARM_COLUMNS = ("id", "x", "y", "z", "state", "cx", "cy", "radius", "speed",
                 "heading_deg", "climb_rate", "range", "semi_minor", "orientation_deg")
_REQUIRED = SWARM_COLUMNS[:10]


class SwarmFile(NamedTuple):
    """A swarm file's contents, rows in file order.

    Attributes:
      swarm: the :class:`Swarm` (JAX arrays from :func:`read_swarm_file`; NumPy arrays,
        already validated, from :func:`parse_swarm_csv`).
      ids: (N,) tuple of str, the ``id`` column.
      comm_range: (N,) NumPy float per-UAV ranges, m, from the ``range`` column, or None
        when the file has none.
    """

    swarm: Swarm
    ids: tuple
    comm_range: np.ndarray | None


def parse_swarm_csv(path) -> SwarmFile:
    """Read and check a swarm CSV with NumPy alone (no JAX import).

    Returns:
      A :class:`SwarmFile` whose ``swarm`` holds validated NumPy float64 fields in
      engine form (heading rad, curvature = dir / R).

    Raises:
      ValueError: unknown, missing or repeated columns, a malformed number, an unknown
        state, an empty or repeated id, a range <= 0, or a row the
        :func:`llt_jax.swarm.hello_fields` checks reject; the message names the file,
        line and column (and id).
    """
    path = Path(path)
    col, table = csv_table(path, SWARM_COLUMNS, _REQUIRED, "swarm")
    if not table:
        raise ValueError(f"{path}: no UAV rows")
    lines = [line_no for line_no, _ in table]
    ids = []
    seen = {}
    for line_no, row in table:
        uid = row[col["id"]].strip()
        if not uid:
            raise ValueError(f"{path}: line {line_no}: column id: empty")
        if uid in seen:
            raise ValueError(f"{path}: line {line_no}: column id: duplicate id {uid!r} "
                             f"(first on line {seen[uid]})")
        seen[uid] = line_no
        ids.append(uid)

    def number(row, line_no, name, required=True, default=math.nan):
        if name not in col:
            return default
        return csv_number(path, line_no, name, row[col[name]], required, default)

    def positive(row, line_no, name):
        value = number(row, line_no, name)
        if value <= 0:
            raise ValueError(f"{path}: line {line_no}: column {name}: expected > 0, got "
                             f"{value:g}")
        return value

    n = len(table)
    position, center = np.zeros((n, 3)), np.full((n, 2), np.nan)
    radius, heading = np.full(n, np.nan), np.full(n, np.nan)
    speed, climb, ranges = np.zeros(n), np.zeros(n), np.zeros(n)
    minor, axis = np.full(n, np.nan), np.zeros(n)
    state = np.zeros(n, int)
    for k, (line_no, row) in enumerate(table):
        try:
            state[k] = parse_state(row[col["state"]])
        except ValueError as e:
            raise ValueError(f"{path}: line {line_no}: column {e}") from None
        position[k] = [number(row, line_no, c) for c in ("x", "y", "z")]
        speed[k] = number(row, line_no, "speed")
        if speed[k] < 0:
            raise ValueError(f"{path}: line {line_no}: column speed: expected >= 0, got "
                             f"{speed[k]:g}")
        climb[k] = number(row, line_no, "climb_rate", required=False, default=0.0)
        if "range" in col:
            ranges[k] = positive(row, line_no, "range")
        if state[k] != 0:
            center[k] = [number(row, line_no, "cx"), number(row, line_no, "cy")]
            radius[k] = positive(row, line_no, "radius")
            minor[k] = number(row, line_no, "semi_minor", required=False)
            if not math.isnan(minor[k]) and not 0 < minor[k] <= radius[k]:
                raise ValueError(f"{path}: line {line_no}: column semi_minor: expected "
                                 f"0 < semi_minor <= radius = {radius[k]:g} m (empty: a "
                                 f"circle), got {minor[k]:g}")
            axis[k] = math.radians(number(row, line_no, "orientation_deg", required=False,
                                          default=0.0))
        else:
            heading[k] = math.radians(number(row, line_no, "heading_deg"))
    try:
        fields = hello_fields(position, state, center, radius, speed, heading, climb,
                              semi_minor=minor if "semi_minor" in col else None,
                              orientation=axis)
    except ValueError as e:   # name the line and id of the UAV the check refers to
        msg = str(e)
        for k, line_no in enumerate(lines):
            if f"UAV {k} " in msg or f"UAV {k}:" in msg:
                msg = msg.replace(f"UAV {k}", f"line {line_no} (id {ids[k]})", 1)
                break
        raise ValueError(f"{path}: {msg}") from None
    return SwarmFile(Swarm(**fields), tuple(ids), ranges if "range" in col else None)


def as_jax(parsed: SwarmFile) -> SwarmFile:
    """The same file with its swarm as JAX arrays (JAX's default float; imports JAX)."""
    return parsed._replace(swarm=Swarm.create(**parsed.swarm._asdict()))


def read_swarm_file(path) -> SwarmFile:
    """Read a swarm CSV: the validated :class:`Swarm` (JAX arrays, JAX's default float),
    its ids and its per-UAV ranges (see :class:`SwarmFile`). Errors as
    :func:`parse_swarm_csv`."""
    return as_jax(parse_swarm_csv(path))


def is_swarm_csv(path) -> bool:
    """True when the file's first line is a swarm CSV header (it names x, state and
    speed); False for anything else, including an unreadable file."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            header = next(csv.reader([f.readline()]), [])
    except (OSError, UnicodeDecodeError):
        return False
    return {"x", "state", "speed"} <= {h.strip() for h in header}


def read_swarm(path) -> Swarm:
    """Read a swarm CSV into a validated :class:`Swarm` (rows in file order); the ids and
    ranges come with :func:`read_swarm_file`."""
    return read_swarm_file(path).swarm


def check_ids(ids, n: int, name: str = "ids") -> tuple:
    """``ids`` as a tuple of ``n`` unique, non-empty strings; ValueError otherwise."""
    out = tuple(str(i).strip() for i in ids)
    if len(out) != n:
        raise ValueError(f"{name}: expected {n} ids (one per UAV), got {len(out)}")
    seen = {}
    for k, uid in enumerate(out):
        if not uid:
            raise ValueError(f"{name}: UAV {k}: empty id")
        if uid in seen:
            raise ValueError(f"{name}: UAV {k}: duplicate id {uid!r} (also UAV {seen[uid]})")
        seen[uid] = k
    return out


def write_swarm(swarm: Swarm, path, *, ids=None, comm_range=None) -> None:
    """Write a swarm as CSV in the Hello form (centre and radius for arcs), atomically.

    UAVs on ellipses get their centre, ``radius`` = the semi-major axis, ``semi_minor``
    and ``orientation_deg`` (columns written only when the swarm has ellipses).

    Args:
      swarm: the :class:`Swarm` (JAX or NumPy fields).
      path: the output file.
      ids: one id per UAV (default ``0 .. N-1``).
      comm_range: m, a scalar or one per UAV: written as the ``range`` column (no such
        column when None).

    Raises:
      ValueError: a swarm that fails :func:`llt_jax.swarm.validate_swarm`, ids that are
        not N unique non-empty strings, a range that is not finite > 0, or a missing
        folder.
    """
    fields = {name: np.asarray(value, float) for name, value in zip(FIELDS, swarm)}
    axes = None if swarm.ellipse is None else tuple(np.asarray(a, float) for a in swarm.ellipse)
    validate_swarm(dict(fields, ellipse=axes))
    pos, head, kappa = fields["position"], fields["heading"], fields["curvature"]
    n = pos.shape[0]
    ids = check_ids(range(n) if ids is None else ids, n)
    columns = SWARM_COLUMNS[:11] + (("range",) if comm_range is not None else ())
    on = np.zeros(n, bool)
    if axes is not None:
        on = axes[0] > 0
        columns += ("semi_minor", "orientation_deg")
        centers = _ellipse_centers(swarm)
    if comm_range is not None:
        ranges = np.broadcast_to(np.asarray(comm_range, float), (n,))
        bad = np.flatnonzero(~(np.isfinite(ranges) & (ranges > 0)))
        if bad.size:
            raise ValueError(f"comm_range: UAV {bad[0]}: expected a finite range > 0 m, got "
                             f"{ranges[bad[0]]:g}")
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(columns)
    for k in range(n):
        extra = []
        if on[k]:
            arc = ["ccw" if kappa[k] > 0 else "cw", _num(centers[k, 0]), _num(centers[k, 1]),
                   _num(axes[0][k])]
            hdeg = ""
            extra = [_num(axes[1][k]), _num(math.degrees(axes[2][k]))]
        elif kappa[k] != 0:
            cx = pos[k, 0] - math.sin(head[k]) / kappa[k]
            cy = pos[k, 1] + math.cos(head[k]) / kappa[k]
            arc = ["ccw" if kappa[k] > 0 else "cw", _num(cx), _num(cy), _num(1 / abs(kappa[k]))]
            hdeg = ""
        else:
            arc = ["straight", "", "", ""]
            hdeg = _num(math.degrees(head[k]))
        row = [ids[k], *map(_num, pos[k]), *arc, _num(fields["speed"][k]), hdeg,
               _num(fields["climb_rate"][k])]
        row += [_num(ranges[k])] if comm_range is not None else []
        if axes is not None:
            row += extra or ["", ""]
        w.writerow(row)
    atomic_write(path, out.getvalue().encode())


def _ellipse_centers(swarm) -> np.ndarray:
    """(N, 2) centres of the ellipse rows (imports JAX: only swarms with ellipses)."""
    from ..ellipse import swarm_orbits

    return np.asarray(swarm_orbits(swarm).center, float)


def _num(x) -> str:
    return repr(float(x))
