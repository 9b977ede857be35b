"""BonnMotion's native trace: ``NAME.movements[.gz]`` with ``NAME.params`` beside it.

**Movements.** One line per node (node id = index among the non-comment lines,
from 0; lines starting with ``#`` are skipped), a flat list of waypoints
``t x y`` (2-D) or ``t x y z`` (3-D). The node is at (x, y[, z]) at time t and
moves linearly between waypoints; a pause is two waypoints at one position;
two waypoints at one time must be at one position (as BonnMotion's own reader
demands). Before its first waypoint a node is at the first one, after its last
at the last one (BonnMotion's ``positionAt``).

**Params.** ``key=value`` lines: ``duration`` (s, required: the plan covers
[0, duration]), ``nn`` (node count, checked when given), ``x``, ``y``, ``z``
(area, m), ``J`` (``2D`` / ``3D``), ``model``, ... A trace is 3-D when the
movements start with a ``#3D`` line, ``J=3D``, or ``z`` is given without ``J``
(BonnMotion's rule); otherwise 2-D, and every z is ``altitude``.
"""

from __future__ import annotations

import gzip
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .atomic import atomic_write
from .sidecars import check_side_files, claim_ids_sidecar
from .tables import MAX_MAGNITUDE
from .trace_common import (DEFAULT_CHORD_ERROR, ParsedTrace, TraceFile, check_altitude,
                           check_speeds, fmt, fmt_rows, number, read_text, resolve_end,
                           trace_file)
from .trace_write import PYTHON_NAMES, WrittenTrace, native_ids, resolve_area, written_waypoints

if TYPE_CHECKING:
    from ..plans import Plan

__all__ = ["read_bonnmotion", "parse_bonnmotion", "write_bonnmotion", "bonnmotion_paths"]

_SUFFIXES = (".movements.gz", ".movements")


def bonnmotion_paths(path, *, reading: bool = True) -> tuple[Path, Path]:
    """(movements file, params file) for ``NAME.movements[.gz]`` or a bare ``NAME``.

    A bare name means ``NAME.movements.gz`` (or, when reading and only it exists,
    ``NAME.movements``).
    """
    name = str(path)
    for suffix in _SUFFIXES:
        if name.endswith(suffix):
            base = name[: -len(suffix)]
            return Path(name), Path(base + ".params")
    movements = Path(name + ".movements.gz")
    if reading and not movements.exists() and Path(name + ".movements").exists():
        movements = Path(name + ".movements")
    return movements, Path(name + ".params")


def _read_params(path: Path) -> tuple[dict, dict]:
    """key -> value and key -> line of a ``.params`` file."""
    if not path.exists():
        raise ValueError(f"{path}: missing; a BonnMotion movements file needs its .params "
                         "file beside it (duration=, nn=, ...)")
    values, lines = {}, {}
    for line_no, raw in enumerate(read_text(path, "BonnMotion .params").splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{path}: line {line_no}: expected key=value, got {raw!r}")
        values[key.strip()] = value.strip()
        lines[key.strip()] = line_no
    return values, lines


def _dimension(params: dict, param_lines: dict, params_path: Path, header_3d: bool,
               movements: Path) -> int:
    j = params.get("J")
    if j is not None and j not in ("2D", "2d", "3D", "3d"):
        raise ValueError(f"{params_path}: line {param_lines['J']}: J: expected 2D or 3D, got "
                         f"{j!r}")
    said_3d = (j in ("3D", "3d")) or (j is None and "z" in params)
    if header_3d and j in ("2D", "2d"):
        raise ValueError(f"{movements}: starts with #3D but {params_path} line "
                         f"{param_lines['J']} says J={j}")
    return 3 if (header_3d or said_3d) else 2


def _fields(width: int) -> str:
    return "t x y z" if width == 4 else "t x y"


def _node_waypoints(movements: Path, line_no: int, node: int, raw: str, width: int,
                    altitude: float):
    """(t, xyz) of one node's line, checked one by one: the messages name the file, line,
    node, waypoint and field of the first problem."""
    what = _fields(width)
    tokens = raw.split()
    if not tokens or len(tokens) % width:
        raise ValueError(f"{movements}: line {line_no}: node {node}: {len(tokens)} numbers; "
                         f"expected whole waypoints '{what}' ({width} numbers each)")
    try:
        values = np.array(tokens, dtype=float)
        bad = np.flatnonzero(~(np.abs(values) <= MAX_MAGNITUDE))    # NaN compares False
    except ValueError:
        bad = None
    if bad is None or bad.size:
        # the first bad token, named; if every token passes (NumPy's parser refused one
        # that Python's accepts), the values are Python's
        values = np.array([number(movements, line_no, f"node {node}: waypoint {k // width} "
                                  f"field {what.split()[k % width]}", tok)
                           for k, tok in enumerate(tokens)])
    w = values.reshape(-1, width)
    t = w[:, 0]
    xyz = w[:, 1:] if width == 4 else np.column_stack([w[:, 1:], np.full(len(w), altitude)])
    neg = np.flatnonzero(t < 0)
    if neg.size:
        raise ValueError(f"{movements}: line {line_no}: node {node}: waypoint {neg[0]}: "
                         f"t = {t[neg[0]]}; expected t >= 0 s")
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = back[0] + 1
        raise ValueError(f"{movements}: line {line_no}: node {node}: waypoint {k}: time "
                         f"goes backwards (t = {t[k]} after t = {t[k - 1]}); expected "
                         "non-decreasing times")
    clash = np.flatnonzero((np.diff(t) == 0) & np.any(np.diff(xyz, axis=0) != 0, axis=1))
    if clash.size:
        k = clash[0] + 1
        raise ValueError(f"{movements}: line {line_no}: node {node}: waypoints {k - 1} and "
                         f"{k} are both at t = {t[k]} but in different places; expected "
                         "one position per time")
    check_speeds(t, xyz, lambda k: f"{movements}: line {line_no}: node {node}: waypoint {k}")
    return t, xyz


def _all_waypoints(movements: Path, nodes, width: int, altitude: float):
    """(times, positions) per node line ``(line number, text)``: every line's numbers
    parsed and checked at once (one parse, whole-file array checks); on any problem the
    lines are read again one by one (:func:`_node_waypoints`) so that the first problem
    in file order is the one named."""
    if not nodes:
        return [], []
    split = [raw.split() for _, raw in nodes]
    counts = np.array([len(tokens) for tokens in split], np.int64)
    try:
        values = np.array([tok for tokens in split for tok in tokens], dtype=float)
        fine = bool(np.all(counts > 0) and np.all(counts % width == 0)
                    and np.all(np.abs(values) <= MAX_MAGNITUDE))
    except ValueError:
        fine = False
    if fine:
        w = values.reshape(-1, width)
        t = w[:, 0]
        xyz = w[:, 1:] if width == 4 else np.column_stack([w[:, 1:], np.full(len(w), altitude)])
        ends = np.cumsum(counts // width)
        inner = np.ones(max(t.shape[0] - 1, 0), bool)    # waypoints k, k + 1 of one node
        inner[ends[:-1] - 1] = False
        dt, step = np.diff(t), np.diff(xyz, axis=0)
        dist = np.linalg.norm(step, axis=1)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            speed = np.where(dt > 0, dist / np.where(dt > 0, dt, 1.0), 0.0)
        problem = inner & ((dt < 0) | ((dt == 0) & np.any(step != 0, axis=1))
                           | ~(speed <= MAX_MAGNITUDE))
        fine = not (np.any(t < 0) or np.any(problem))
    if not fine:
        out = [_node_waypoints(movements, line_no, node, raw, width, altitude)
               for node, (line_no, raw) in enumerate(nodes)]
        return [t for t, _ in out], [p for _, p in out]
    bounds = list(zip(np.r_[0, ends[:-1]].tolist(), ends.tolist()))
    return [t[a:b] for a, b in bounds], [xyz[a:b] for a, b in bounds]


def read_bonnmotion(path, *, end=None, altitude=0.0) -> TraceFile:
    """Read a BonnMotion trace (see the module doc for the format): :func:`parse_bonnmotion`
    and its plan (imports JAX)."""
    return trace_file(parse_bonnmotion(path, end=end, altitude=altitude))


def parse_bonnmotion(path, *, end=None, altitude=0.0) -> ParsedTrace:
    """Read and check a BonnMotion trace with NumPy alone (no JAX import).

    Args:
      path: ``NAME.movements.gz``, ``NAME.movements`` or ``NAME``; ``NAME.params``
        must lie beside it.
      end: s, the plan's end (default: ``duration`` from the params).
      altitude: m, the z of every node of a 2-D trace.

    Returns:
      A :class:`~llt_jax.io.trace_common.ParsedTrace`: ids 0..N-1, params as read,
      spans the first and last waypoint times.

    Raises:
      ValueError: naming the file and line: a missing movements file, a missing
        ``.params`` or ``duration``, a truncated gzip, a non-numeric, non-finite or
        too large (> :data:`~llt_jax.io.tables.MAX_MAGNITUDE`) number, a
        count of numbers that is not whole waypoints, a negative time, time
        going backwards, two waypoints at one time in different places, ``nn``
        not matching the node lines, or no nodes.
    """
    altitude = check_altitude(altitude)
    movements, params_path = bonnmotion_paths(path)
    if not movements.exists() and not str(path).endswith(_SUFFIXES):
        raise ValueError(f"{movements}: no such file (nor {str(path)}.movements); expected a "
                         "BonnMotion movements file")
    text = read_text(movements, "BonnMotion movements")   # the file named first
    params, param_lines = _read_params(params_path)
    if "duration" not in params:
        raise ValueError(f"{params_path}: missing duration=; expected the trace's length in s")
    duration = number(params_path, param_lines["duration"], "duration", params["duration"])
    if duration < 0:
        raise ValueError(f"{params_path}: line {param_lines['duration']}: duration: expected "
                         f">= 0 s, got {params['duration']!r}")
    rows = text.splitlines()
    while rows and not rows[-1].strip():
        rows.pop()
    header_3d = any(r.strip() == "#3D" for r in rows if r.startswith("#"))
    dim = _dimension(params, param_lines, params_path, header_3d, movements)
    width = dim + 1
    nodes = [(line_no, raw) for line_no, raw in enumerate(rows, 1) if not raw.startswith("#")]
    times, positions = _all_waypoints(movements, nodes, width, altitude)
    spans = [(t[0], t[-1]) for t in times]
    if not times:
        raise ValueError(f"{movements}: no node lines; expected one line of waypoints "
                         f"'{_fields(width)} ...' per node")
    if "nn" in params:
        try:
            nn = int(params["nn"])
        except ValueError:
            raise ValueError(f"{params_path}: line {param_lines['nn']}: nn: expected a node "
                             f"count, got {params['nn']!r}") from None
        if nn != len(times):
            raise ValueError(f"{movements}: {len(times)} node lines, but {params_path} line "
                             f"{param_lines['nn']} says nn={nn}")
    return ParsedTrace(tuple(range(len(times))), "bonnmotion", params, np.array(spans), 0.0,
                       resolve_end(end, duration, 0.0), tuple(times), tuple(positions))


def write_bonnmotion(plan: Plan, path, *, ids=None, max_chord_error=DEFAULT_CHORD_ERROR,
                     two_d=None, area=None, model=None, names=PYTHON_NAMES) -> WrittenTrace:
    """Write a plan as BonnMotion ``NAME.movements[.gz]`` and ``NAME.params``.

    Waypoints: :func:`~llt_jax.io.trace_write.written_waypoints` (one per segment
    boundary; arcs within ``max_chord_error`` m). Params: ``model``, ``ignore=0.0``,
    ``x``, ``y`` (, ``z``) the area, ``duration`` = ``plan.end``, ``nn`` the UAV count,
    ``circular=false``, ``J`` (``2D`` / ``3D``) and ``llt_jax_area`` (``given``, or
    ``extent``: the waypoints' extent from the origin, not a simulation area).

    Args:
      plan: the plan; it must start at t >= 0 and not jump.
      path: ``NAME.movements.gz`` (gzip), ``NAME.movements`` or ``NAME`` (gzip).
      ids: node ids; BonnMotion numbers nodes by line, so ids other than 0..N-1 go to
        the sidecar ``<movements>.ids.csv`` (:mod:`llt_jax.io.sidecars`).
      max_chord_error: m.
      two_d: None / False: 3-D (``#3D``, ``J=3D``), whatever the altitudes; True: 2-D
        (a note when the common z is not 0: the file cannot hold it), a ValueError
        when z varies.
      area: m, ``(x, y[, z])`` of the simulation area, or None (the extent).
      model: the ``model=`` value (BonnMotion's generator name when the trace came from
        one); default ``llt_jax waypoints (not a BonnMotion model)``.
      names: how messages name the options (:data:`~llt_jax.io.trace_write.PYTHON_NAMES`).

    Returns:
      A :class:`~llt_jax.io.trace_write.WrittenTrace`.

    Raises:
      ValueError: a bad option, a plan the format cannot hold, or a side file that is
        not this trace's (:func:`~llt_jax.io.sidecars.check_side_files`); nothing is
        written then.
    """
    n = plan.start.shape[0]
    nodes, side_ids = native_ids(ids, n, "bonnmotion")
    model = "llt_jax waypoints (not a BonnMotion model)" if model is None else str(model)
    if not model.strip() or any(c in model for c in "=\n\r"):
        raise ValueError(f"model: expected a name without '=' or line breaks, got {model!r}")
    times, positions = written_waypoints(plan, "BonnMotion", max_chord_error,
                                         from_zero=True, names=names)
    p = np.concatenate(positions)
    notes = []
    if two_d:
        if p[:, 2].min() != p[:, 2].max():
            raise ValueError(f"{names['two_d']}: altitudes vary ({p[:, 2].min()} to "
                             f"{p[:, 2].max()} m); a 2-D BonnMotion file has no z: drop "
                             f"{names['two_d']} to write 3-D")
        if p[0, 2] != 0:
            notes.append(("z_not_stored", float(p[0, 2])))
    dim = 2 if two_d else 3
    lines = ["#3D"] if dim == 3 else []
    for t, xyz in zip(times, positions):
        lines.append(" ".join(fmt_rows(np.column_stack([t, xyz[:, :dim]]).reshape(1, -1))[0]))
    box, given = resolve_area(area, positions, dim, names)
    params = [f"model={model}", "ignore=0.0"]
    params += [f"{k}={fmt(v)}" for k, v in zip("xyz", box)]
    params += [f"duration={fmt(plan.end)}", f"nn={n}", "circular=false", f"J={dim}D",
               f"llt_jax_area={'given' if given else 'extent'}"]
    movements, params_path = bonnmotion_paths(path, reading=False)
    other = (Path(str(movements)[:-3]) if movements.name.endswith(".gz") else
             Path(str(movements) + ".gz"))
    check_side_files(movements, [params_path], siblings=[other])
    sidecar = claim_ids_sidecar(movements, side_ids, nodes)
    data = ("\n".join(lines) + "\n").encode()
    if movements.name.endswith(".gz"):
        data = gzip.compress(data, compresslevel=6, mtime=0)
    side = sidecar()
    atomic_write(params_path, ("\n".join(params) + "\n").encode())
    atomic_write(movements, data)
    files = (movements, params_path) + ((side,) if side is not None else ())
    return WrittenTrace(files, "bonnmotion", dim, sum(len(t) for t in times), side, box,
                        given, tuple(notes))
