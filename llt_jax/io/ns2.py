"""ns-2 movement files (as written by ns-2's setdest, BonnMotion and SUMO; read by ns-3's
``Ns2MobilityHelper``).

Lines understood (``#`` starts a comment; ``$god_`` lines and ``$ns_ at t "$god_ ..."``
are skipped; anything else is an error):

* ``$node_(i) set X_ v`` / ``Y_`` / ``Z_``: the initial position, wherever in the file
  (also after the first ``$ns_ at``). X_ and Y_ are required for every node; a node
  without Z_ is at ``altitude``.
* ``$ns_ at t "$node_(i) setdest x y speed"``: from t the node heads in a straight line
  for (x, y) at horizontal ``speed`` (m/s), keeping its altitude; it arrives after
  |dxy| / speed and waits there until its next command.
* ``$ns_ at t "$node_(i) setdest x y z speed"`` (BonnMotion's 3-D form): the same in
  3-D, ``speed`` along the 3-D line (BonnMotion writes 3-D distance / time).
  ns-3's helper skips this form; :func:`write_ns2` writes it only on request
  (``two_d=False``), by default the 2-D form with ``set Z_``.
* ``$ns_ at t "$node_(i) set X_ v"`` (or Y_, Z_): a jump; from t the node is at its
  position then with that coordinate replaced, and stands still (as in ns-3, where
  setting a position stops the node).

A setdest issued while the node is still moving changes course from where it is at t
(ns-2 and ns-3 agree; ns-3 drops z there, this reader keeps it). ``speed`` 0 stops
the node where it is. Commands of one node must come in time order (nodes may
interleave). Node ids are non-negative integers, possibly sparse: plan rows are the
ids in ascending order (:attr:`TraceFile.ids`).

The plan covers [0, end] with end = ``end`` if given, else ``set val(duration)`` of
``NAME.ns_params`` beside the file (BonnMotion writes one), else the last command or
arrival of any node.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .atomic import atomic_write
from .sidecars import check_side_files, claim_ids_sidecar
from .tables import MAX_MAGNITUDE
from .trace_common import (DEFAULT_CHORD_ERROR, ParsedTrace, TraceFile, check_altitude, fmt,
                           fmt_rows, number, read_text, resolve_end, trace_file)
from .trace_write import (PYTHON_NAMES, WrittenTrace, native_ids, resolve_area,
                          varying_altitude, written_waypoints)

if TYPE_CHECKING:
    from ..plans import Plan

__all__ = ["read_ns2", "parse_ns2", "write_ns2", "ns2_params_path"]

_NODE = r"\$node_\(\s*([^)\s]*)\s*\)"
_INITIAL = re.compile(rf"^{_NODE}\s+set\s+(\S+)\s+(\S+)$")
_AT = re.compile(r'^\$ns_?\s+at\s+(\S+)\s+"\s*(.*?)\s*"$')
_COMMAND = re.compile(rf"^{_NODE}\s+(\S+)\s*(.*)$")
# the common line, parsed in one go (anything unusual takes the checked path below)
_SETDEST = re.compile(r'^\$ns_?\s+at\s+(\S+)\s+"\s*\$node_\((\d+)\)\s+setdest\s+(\S+)\s+(\S+)'
                      r'\s+(\S+)(?:\s+(\S+))?\s*"$')
_PARAM = re.compile(r"^set\s+val\((\w+)\)\s+(\S+)")
_AXES = {"X_": 0, "Y_": 1, "Z_": 2}
_EXPECTED = ('expected `$node_(i) set X_|Y_|Z_ v`, `$ns_ at t "$node_(i) setdest x y [z] '
             'speed"` or `$ns_ at t "$node_(i) set X_|Y_|Z_ v"`')


def ns2_params_path(path) -> Path:
    """``NAME.ns_params`` for ``NAME.ns_movements`` (or any ``NAME.ext``, or ``NAME``)."""
    path = Path(path)
    return path.with_suffix(".ns_params") if path.suffix else Path(str(path) + ".ns_params")


def _node_id(path, line_no, token) -> int:
    if not (token.isascii() and token.isdigit()):
        raise ValueError(f"{path}: line {line_no}: node id {token!r}: expected a non-negative "
                         "integer, as in $node_(3)")
    return int(token)


def _parse(path, text):
    """Initial coordinates {id: {axis: (value, line)}} and commands {id: [(t, kind, args,
    line)]} in file order."""
    initial: dict[int, dict] = {}
    commands: dict[int, list] = {}

    def add(node, t, cmd, line_no):
        todo = commands.setdefault(node, [])
        if todo and t < todo[-1][0]:
            raise ValueError(f"{path}: line {line_no}: node {node}: time goes backwards (t = "
                             f"{t} after its command at t = {todo[-1][0]} on line "
                             f"{todo[-1][3]}); expected each node's commands in time order")
        todo.append((t, *cmd, line_no))

    for line_no, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip().rstrip(";").strip()
        if not line or line.startswith("$god_"):
            continue
        fast = _SETDEST.match(line)
        if fast:
            g = fast.groups()            # t, node, x, y, speed or z, speed or None
            try:
                t, *values = map(float, [g[0], g[2], g[3], g[4]] + ([g[5]] if g[5] else []))
            except ValueError:
                t, values = math.nan, []
            if 0 <= t <= MAX_MAGNITUDE and all(abs(v) <= MAX_MAGNITUDE for v in values) and \
                    values and values[-1] >= 0:
                add(int(g[1]), t, ("setdest", values), line_no)
                continue
        m = _INITIAL.match(line)
        if m:
            node = _node_id(path, line_no, m.group(1))
            if m.group(2) not in _AXES:
                raise ValueError(f"{path}: line {line_no}: unknown variable {m.group(2)!r}; "
                                 "expected X_, Y_ or Z_")
            value = number(path, line_no, m.group(2), m.group(3))
            initial.setdefault(node, {})[_AXES[m.group(2)]] = (value, line_no)
            continue
        m = _AT.match(line)
        if not m:
            raise ValueError(f"{path}: line {line_no}: unknown command {line!r}; {_EXPECTED}")
        t = number(path, line_no, "time", m.group(1))
        if t < 0:
            raise ValueError(f"{path}: line {line_no}: time: expected t >= 0 s, got "
                             f"{m.group(1)!r}")
        inner = m.group(2)
        if inner.startswith("$god_"):
            continue
        c = _COMMAND.match(inner)
        if not c:
            raise ValueError(f"{path}: line {line_no}: unknown command {inner!r}; {_EXPECTED}")
        node = _node_id(path, line_no, c.group(1))
        verb, args = c.group(2), c.group(3).split()
        if verb == "setdest":
            if len(args) not in (3, 4):
                raise ValueError(f"{path}: line {line_no}: setdest: {len(args)} numbers; "
                                 "expected setdest x y speed or setdest x y z speed")
            names = ("x", "y", "speed") if len(args) == 3 else ("x", "y", "z", "speed")
            values = [number(path, line_no, f"setdest {n}", a) for n, a in zip(names, args)]
            if values[-1] < 0:
                raise ValueError(f"{path}: line {line_no}: setdest speed: expected >= 0 m/s, "
                                 f"got {args[-1]!r}")
            cmd = ("setdest", values)
        elif verb == "set" and len(args) == 2 and args[0] in _AXES:
            cmd = ("set", (_AXES[args[0]], number(path, line_no, args[0], args[1])))
        else:
            raise ValueError(f"{path}: line {line_no}: unknown command {inner!r}; {_EXPECTED}")
        add(node, t, cmd, line_no)
    return initial, commands


def _waypoints(start, commands):
    """Breakpoints (t, position) of one node: piecewise linear motion, jumps as repeats."""
    pos = np.array(start, dtype=float)
    times, points = [0.0], [pos.copy()]
    moving = None                       # (t_start, p_start, destination, t_arrive)
    for t, kind, args, _ in commands:
        if moving is not None:
            t_s, p_s, dest, t_a = moving
            if t_a <= t:
                pos = dest
                times.append(t_a)
                points.append(dest)
            else:                       # interrupted: where it is at t
                pos = p_s + (dest - p_s) * ((t - t_s) / (t_a - t_s))
            moving = None
        times.append(t)
        points.append(pos.copy())
        if kind == "set":
            axis, value = args
            pos = pos.copy()
            pos[axis] = value
            times.append(t)
            points.append(pos.copy())
            continue
        dest = pos.copy()
        dest[:len(args) - 1] = args[:-1]   # 2-D setdest keeps z
        speed = args[-1]
        dist = math.dist(dest, pos)
        if speed > 0 and dist > 0:
            moving = (t, pos, dest, t + dist / speed)
    if moving is not None:
        times.append(moving[3])
        points.append(moving[2])
    return np.array(times), np.array(points)


def _read_params(path: Path) -> tuple[dict, dict]:
    values, lines = {}, {}
    if not path.exists():
        return values, lines
    for line_no, raw in enumerate(read_text(path, "ns-2 params").splitlines(), 1):
        m = _PARAM.match(raw.strip())
        if m:
            values[m.group(1)] = m.group(2)
            lines[m.group(1)] = line_no
    return values, lines


def read_ns2(path, *, end=None, altitude=0.0) -> TraceFile:
    """Read an ns-2 movement file (semantics in the module doc): :func:`parse_ns2` and
    its plan (imports JAX)."""
    return trace_file(parse_ns2(path, end=end, altitude=altitude))


def parse_ns2(path, *, end=None, altitude=0.0) -> ParsedTrace:
    """Read and check an ns-2 movement file with NumPy alone (no JAX import).

    Args:
      path: the movement file.
      end: s, the plan's end (default: ``set val(duration)`` in ``NAME.ns_params``
        beside it, else the last command or arrival).
      altitude: m, z of the nodes without ``set Z_``.

    Returns:
      A :class:`TraceFile`: ids the node ids ascending, params the ``.ns_params``
      values (empty without one), spans [0, last command or arrival].

    Raises:
      ValueError: naming the file and line: an unknown command, a non-numeric or
        non-finite number, a negative time or speed, time going backwards for a
        node, a node without an initial X_ and Y_, or no nodes.
    """
    altitude = check_altitude(altitude)
    path = Path(path)
    initial, commands = _parse(path, read_text(path, "ns-2 movement"))
    ids = sorted(set(initial) | set(commands))
    if not ids:
        raise ValueError(f"{path}: no nodes; expected lines like `$node_(0) set X_ 10.0`")
    times, positions = [], []
    for node in ids:
        axes = initial.get(node, {})
        missing = [a for a, k in (("X_", 0), ("Y_", 1)) if k not in axes]
        if missing:
            where = (f"first used on line {commands[node][0][3]}" if node in commands else
                     f"line {min(v[1] for v in axes.values())}")
            raise ValueError(f"{path}: node {node} has no initial position ({where}): "
                             f"expected `$node_({node}) set {' and '.join(missing)} <value>`")
        start = [axes[0][0], axes[1][0], axes[2][0] if 2 in axes else altitude]
        todo = commands.get(node, [])
        t, p = _waypoints(start, todo)
        if not t[-1] <= MAX_MAGNITUDE:    # only the last setdest can arrive that late
            line = [c[3] for c in todo if c[1] == "setdest"][-1]
            raise ValueError(f"{path}: line {line}: node {node}: setdest arrives at t = "
                             f"{t[-1]:g} s (too slow for its distance); expected arrivals by "
                             f"t = {MAX_MAGNITUDE:g} s")
        times.append(t)
        positions.append(p)
    params_path = ns2_params_path(path)
    params, lines = _read_params(params_path)
    last = max(float(t[-1]) for t in times)
    default = last
    if "duration" in params:
        default = number(params_path, lines["duration"], "set val(duration)",
                         params["duration"])
        if default < 0:
            raise ValueError(f"{params_path}: line {lines['duration']}: duration: expected "
                             f">= 0 s, got {params['duration']!r}")
    spans = np.array([(0.0, float(t[-1])) for t in times])
    return ParsedTrace(tuple(ids), "ns2", params, spans, 0.0, resolve_end(end, default, 0.0),
                       tuple(times), tuple(positions))


def write_ns2(plan: Plan, path, *, ids=None, max_chord_error=DEFAULT_CHORD_ERROR,
              two_d=None, area=None, names=PYTHON_NAMES) -> WrittenTrace:
    """Write a plan as an ns-2 movement file and ``NAME.ns_params`` beside it.

    Every node gets ``set X_``, ``Y_``, ``Z_`` (its position at the plan's start),
    then per waypoint interval (:func:`~llt_jax.io.trace_write.written_waypoints`, arcs
    within ``max_chord_error`` m) a ``setdest`` at its start time towards its end at
    distance / duration; pauses need no command (the node waits where it arrived); a
    jump is ``set X_`` / ``Y_`` (/ ``Z_``) at its time. ``.ns_params`` holds
    ``set val(x)``, ``val(y)`` (, ``val(z)``) the area (a ``# area:`` comment says
    whether it was given or is the waypoints' extent), ``val(nn)`` (largest node
    number + 1) and ``val(duration)`` (``plan.end``).

    Args:
      plan: the plan (starting at t >= 0).
      path: the movement file.
      ids: node ids: distinct non-negative integers are the node numbers; other ids
        get nodes 0..N-1 and the sidecar ``<path>.ids.csv`` (:mod:`llt_jax.io.sidecars`).
      max_chord_error: m.
      two_d: None / True (the default): ``setdest x y speed`` (horizontal speed), the
        altitude kept by ``set Z_``: what ns-3's ``Ns2MobilityHelper`` reads. A node
        whose altitude varies stays at its first z, with a note saying so. False: 3-D
        ``setdest x y z speed`` (BonnMotion's form, 3-D speed), with a note that ns-3
        ignores it.
      area: m, ``(x, y[, z])`` of the simulation area, or None (the extent).
      names: how notes and messages name the options.

    Returns:
      A :class:`~llt_jax.io.trace_write.WrittenTrace`.

    Raises:
      ValueError: a bad option, a plan starting before 0, or a side file that is not
        this file's (:func:`~llt_jax.io.sidecars.check_side_files`); nothing is
        written then.
    """
    n = plan.start.shape[0]
    path = Path(path)
    params_path = ns2_params_path(path)
    if params_path == path:
        raise ValueError(f"{path}: is where the .ns_params file goes; name the movement file "
                         "NAME.ns_movements")
    node_ids, side_ids = native_ids(ids, n, "ns2")
    times, positions = written_waypoints(plan, "ns-2", max_chord_error, jumps=True,
                                         from_zero=True)
    three_d = two_d is False
    notes = [("ns2_3d", None)] if three_d else []
    varying = [] if three_d else varying_altitude(positions)
    if varying:
        notes.append(("altitude_lost", varying))
    dim = 3 if three_d else 2
    form = ("setdest x y z speed (3-D)" if three_d else
            "setdest x y speed (2-D, altitude by set Z_)")
    lines = [f"# ns-2 movements by llt_jax: {n} nodes, {form}, until t = {fmt(plan.end)} s"]
    for node, t, p in zip(node_ids, times, positions):
        ref = f"$node_({node})"
        lines += [f"{ref} set {axis} {v}" for axis, v in zip(_AXES, fmt_rows(p[:1])[0])]
        step, dt = np.diff(p, axis=0), np.diff(t)
        dist = np.linalg.norm(step[:, :dim], axis=1)
        speed = np.where(dt > 0, dist / np.where(dt > 0, dt, 1.0), 0.0)
        text = fmt_rows(np.column_stack([t[:-1], p[1:], speed]))    # t x y z speed
        for k in np.flatnonzero((dt == 0) | (dist > 0)):            # pauses need no line
            tk, *xyz, v = text[k]
            if dt[k] == 0:                                          # a jump
                lines += [f'$ns_ at {tk} "{ref} set {axis} {c}"'
                          for axis, c, d in list(zip(_AXES, xyz, step[k]))[:dim] if d != 0]
            else:
                lines.append(f'$ns_ at {tk} "{ref} setdest {" ".join(xyz[:dim])} {v}"')
    box, given = resolve_area(area, positions, dim, names)
    said = "given" if given else "the extent of the waypoints, not a simulation area"
    params = [f"# area: {said}"]
    params += [f"set val({k}) {fmt(v)}" for k, v in zip("xyz", box)]
    params += [f"set val(nn) {max(node_ids) + 1}", f"set val(duration) {fmt(plan.end)}"]
    check_side_files(path, [params_path],
                     siblings=[path.with_suffix(s) for s in (".ns_movements", ".ns2", ".tcl")])
    sidecar = claim_ids_sidecar(path, side_ids)
    side = sidecar()
    atomic_write(params_path, ("\n".join(params) + "\n").encode())
    atomic_write(path, ("\n".join(lines) + "\n").encode())
    files = (path, params_path) + ((side,) if side is not None else ())
    return WrittenTrace(files, "ns2", dim, sum(len(t) for t in times), side, box, given,
                        tuple(notes))
