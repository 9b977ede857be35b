"""Swarm CSV: one row per UAV in the report's Hello fields.

Swarm CSV header: ``id,x,y,z,state,cx,cy,radius,speed,heading_deg,climb_rate``
(``climb_rate`` optional, default 0). Units: m, m/s, degrees for the heading.
``cx,cy,radius`` may be empty for straight rows, ``heading_deg`` for arcs.
Every write is atomic: a temporary file in the target folder, renamed at the end.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from ..swarm import Swarm, parse_state
from .atomic import atomic_write
from .tables import csv_number, csv_table

__all__ = ["read_swarm", "write_swarm", "SWARM_COLUMNS"]

SWARM_COLUMNS = ("id", "x", "y", "z", "state", "cx", "cy", "radius", "speed",
                 "heading_deg", "climb_rate")
_REQUIRED = SWARM_COLUMNS[:-1]


def read_swarm(path) -> Swarm:
    """Read a swarm CSV into a validated :class:`Swarm` (rows in file order).

    Raises:
      ValueError: missing columns, a malformed number, an unknown state, or a
        row the :meth:`Swarm.from_hello` checks reject; the message names the
        file, line and column.
    """
    path = Path(path)
    col, table = csv_table(path, SWARM_COLUMNS, _REQUIRED, "swarm")
    lines = [line_no for line_no, _ in table]
    rows = [row for _, row in table]
    ids = [row[col["id"]].strip() for row in rows]
    if not rows:
        raise ValueError(f"{path}: no UAV rows")
    seen = {}
    for line_no, uid in zip(lines, ids):
        if uid in seen:
            raise ValueError(f"{path}: line {line_no}: column id: duplicate id {uid!r} "
                             f"(first on line {seen[uid]})")
        seen[uid] = line_no

    def number(row, line_no, name, required=True, default=math.nan):
        if name not in col:
            return default
        return csv_number(path, line_no, name, row[col[name]], required, default)

    n = len(rows)
    position, center = np.zeros((n, 3)), np.zeros((n, 2))
    radius, speed, heading, climb = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    state = np.zeros(n, int)
    for k, (row, line_no) in enumerate(zip(rows, lines)):
        try:
            state[k] = parse_state(row[col["state"]])
        except ValueError as e:
            raise ValueError(f"{path}: line {line_no}: column {e}") from None
        arc = state[k] != 0
        position[k] = [number(row, line_no, c) for c in ("x", "y", "z")]
        speed[k] = number(row, line_no, "speed")
        if speed[k] < 0:
            raise ValueError(f"{path}: line {line_no}: column speed: expected >= 0, got {speed[k]}")
        climb[k] = number(row, line_no, "climb_rate", required=False, default=0.0)
        if arc:
            center[k] = [number(row, line_no, "cx"), number(row, line_no, "cy")]
            radius[k] = number(row, line_no, "radius")
            if radius[k] <= 0:
                raise ValueError(f"{path}: line {line_no}: column radius: expected > 0, "
                                 f"got {radius[k]}")
        else:
            heading[k] = math.radians(number(row, line_no, "heading_deg"))
    try:
        return Swarm.from_hello(position, state, center, radius, speed, heading, climb)
    except ValueError as e:   # name the line of the UAV the check refers to
        msg = str(e)
        for k, line_no in enumerate(lines):
            tag = f"UAV {k} "
            if tag in msg or f"UAV {k}:" in msg:
                msg = msg.replace(f"UAV {k}", f"line {line_no} (id {ids[k]})", 1)
                break
        raise ValueError(f"{path}: {msg}") from None


def write_swarm(path, swarm: Swarm, ids=None) -> None:
    """Write a swarm as CSV in the Hello form (centre and radius for arcs), atomically."""
    pos = np.asarray(swarm.position, float)
    head = np.asarray(swarm.heading, float)
    kappa = np.asarray(swarm.curvature, float)
    n = pos.shape[0]
    ids = list(range(n)) if ids is None else list(ids)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(SWARM_COLUMNS)
    for k in range(n):
        if kappa[k] != 0:
            rad = 1.0 / abs(kappa[k])
            cx = pos[k, 0] - math.sin(head[k]) / kappa[k]
            cy = pos[k, 1] + math.cos(head[k]) / kappa[k]
            extra = ["ccw" if kappa[k] > 0 else "cw", _num(cx), _num(cy), _num(rad)]
            hdeg = ""
        else:
            extra = ["straight", "", "", ""]
            hdeg = _num(math.degrees(head[k]))
        w.writerow([ids[k], *map(_num, pos[k]), *extra, _num(swarm.speed[k]), hdeg,
                    _num(swarm.climb_rate[k])])
    atomic_write(path, out.getvalue().encode())


def _num(x) -> str:
    return repr(float(x))
