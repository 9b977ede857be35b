"""File formats: swarm CSV (the report's Hello fields) and arrays (.npy / .csv).

Swarm CSV header: ``id,x,y,z,state,cx,cy,radius,speed,heading_deg,climb_rate``
(``climb_rate`` optional, default 0). Units: m, m/s, degrees for the heading.
``cx,cy,radius`` may be empty for straight rows, ``heading_deg`` for arcs.
Every write is atomic: a temporary file in the target folder, renamed at the end.
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .swarm import Swarm, parse_state

__all__ = ["read_swarm", "write_swarm", "save_array", "load_array", "atomic_write", "csv_table",
           "csv_number",
           "SWARM_COLUMNS"]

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


def csv_table(path, columns, required, kind: str):
    """Header map and non-blank rows of a CSV file, with errors that name the line.

    Args:
      path: the file.
      columns: known column names (optional ones are mapped when present).
      required: the columns that must be in the header.
      kind: what the file holds, for messages ("swarm", "fixes").

    Returns:
      ({column: index}, [(line number, fields)]).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ValueError(f"{path}: cannot read {kind} file ({e.strerror})") from None
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ValueError(f"{path}: empty file; expected header {','.join(columns)}") from None
    missing = [c for c in required if c not in header]
    if missing:
        raise ValueError(f"{path}: line 1: missing column(s) {', '.join(missing)}; expected "
                         f"header {','.join(columns)}")
    col = {name: header.index(name) for name in columns if name in header}
    rows = []
    for line_no, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ValueError(f"{path}: line {line_no}: expected {len(header)} fields, "
                             f"got {len(row)}")
        rows.append((line_no, row))
    return col, rows


def csv_number(path, line_no: int, name: str, cell: str, required: bool = True,
               default: float = math.nan) -> float:
    """A finite number from a CSV cell; an empty cell gives ``default`` unless required.

    Raises:
      ValueError: naming the file, line and column.
    """
    cell = cell.strip()
    if not cell:
        if required:
            raise ValueError(f"{path}: line {line_no}: column {name}: empty, expected a number")
        return default
    try:
        value = float(cell)
    except ValueError:
        raise ValueError(f"{path}: line {line_no}: column {name}: {cell!r} is not a "
                         "number") from None
    if not math.isfinite(value):
        raise ValueError(f"{path}: line {line_no}: column {name}: expected a finite "
                         f"number, got {cell!r}")
    return value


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


def atomic_write(path, data: bytes) -> None:
    """Write bytes to ``path`` via a temporary file and an atomic rename."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"{path}: folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_array(path, array) -> None:
    """Save an array atomically: ``.csv`` as text (inf written as ``inf``), else ``.npy``."""
    path = Path(path)
    arr = np.asarray(array)
    buf = io.BytesIO()
    if path.suffix.lower() == ".csv":
        np.savetxt(buf, np.atleast_2d(arr) if arr.ndim < 2 else arr, delimiter=",", fmt="%.17g")
    elif path.suffix.lower() == ".npy":
        np.save(buf, arr)
    else:
        raise ValueError(f"{path}: unknown output suffix {path.suffix!r}; expected .npy or .csv")
    atomic_write(path, buf.getvalue())


def load_array(path) -> np.ndarray:
    """Load a ``.npy`` or numeric ``.csv`` array; ValueError names the file on failure."""
    path = Path(path)
    try:
        if path.suffix.lower() == ".npy":
            return np.load(path, allow_pickle=False)
        if path.suffix.lower() == ".csv":
            return np.loadtxt(path, delimiter=",", ndmin=2)
    except (OSError, ValueError, EOFError) as e:
        raise ValueError(f"{path}: cannot read array ({e})") from None
    raise ValueError(f"{path}: unknown suffix {path.suffix!r}; expected .npy or .csv")
