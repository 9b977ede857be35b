"""What the mobility-trace formats share: the :class:`TraceFile` result, reading text
(gzip or not) with errors that name the file, numbers with errors that name the line,
and the waypoints a writer puts in a file.

Reading is two steps so that the command line rejects a bad file before it imports
JAX: each format's ``parse_*`` checks everything with NumPy and returns a
:class:`ParsedTrace`; :func:`trace_file` turns that into the :class:`TraceFile` (this
step imports JAX). Nothing here imports JAX at module import time."""

from __future__ import annotations

import gzip
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..limits import DEFAULT_CHORD_ERROR
from .tables import MAX_MAGNITUDE, bounded_number

if TYPE_CHECKING:
    from ..plans import Plan

__all__ = ["TraceFile", "ParsedTrace", "trace_file", "read_text", "number", "fmt",
           "fmt_rows", "check_altitude", "resolve_end", "check_speeds",
           "DEFAULT_CHORD_ERROR"]



class TraceFile(NamedTuple):
    """A mobility trace as read from a file.

    Attributes:
      plan: the :class:`~llt_jax.Plan`, one row per node.
      ids: the file's node ids in row order (ints for BonnMotion and ns-2, strings
        for CSV).
      format: "bonnmotion", "ns2" or "csv".
      params: metadata read with the trace, str -> str: BonnMotion's ``.params``
        (``duration``, ``nn``, ``x``, ``y``, ``model``, ...), the ``set val(key)``
        lines of an ns-2 ``.ns_params`` beside the file; empty for CSV.
      spans: (N, 2) s, the first and last time the file says where each node is
        (first and last waypoint or fix; for ns-2, 0 and the last command or
        arrival). The plan holds a node's position outside its span.
    """

    plan: Plan
    ids: tuple
    format: str
    params: dict
    spans: np.ndarray


class ParsedTrace(NamedTuple):
    """A trace file read and checked with NumPy alone (no JAX import): everything a
    :class:`TraceFile` holds, with the plan still as NumPy waypoints or segments.

    Attributes:
      ids, format, params, spans: as in :class:`TraceFile`.
      start: s, the plan's first time.
      end: s, the plan's end (>= start).
      times, positions: per node, (K,) waypoint times (s, non-decreasing) and (K, 3)
        positions (m); None when ``segments`` holds the plan.
      segments: None, or the flat segment list of
        :func:`~llt_jax.plans.plan_from_segments`: (uav (M,), start (M,), position
        (M, 3), heading, speed, curvature, climb_rate (M,) each), NumPy.
    """

    ids: tuple
    format: str
    params: dict
    spans: np.ndarray
    start: float
    end: float
    times: tuple | None = None
    positions: tuple | None = None
    segments: tuple | None = None


def trace_file(parsed: ParsedTrace) -> TraceFile:
    """The :class:`TraceFile` of a parsed trace (imports JAX: the plan's arrays take
    JAX's default float)."""
    from ..plans import plan_from_segments, plan_from_waypoints
    from ..swarm import Swarm

    if parsed.segments is None:
        plan = plan_from_waypoints(parsed.times, parsed.positions, parsed.end,
                                   start=parsed.start)
    else:
        uav, start, *fields = parsed.segments
        plan = plan_from_segments(uav, start, Swarm(*fields), parsed.end, n=len(parsed.ids))
    return TraceFile(plan, parsed.ids, parsed.format, parsed.params, parsed.spans)


def read_text(path, kind: str) -> str:
    """The text of a file (gunzipped when its name ends in .gz).

    Raises:
      ValueError: a missing or unreadable file, a truncated or corrupt gzip
        stream, or bytes that are not UTF-8 (naming the line), naming the file.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file; expected a {kind} file") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: is a folder; expected a {kind} file") from None
    except OSError as e:
        raise ValueError(f"{path}: cannot read {kind} file ({e.strerror})") from None
    if path.name.endswith(".gz"):
        try:
            data = gzip.decompress(data)
        except (EOFError, zlib.error, OSError) as e:
            raise ValueError(f"{path}: truncated or corrupt gzip file ({e}); expected a "
                             f"gzip-compressed {kind} file") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise ValueError(f"{path}: line {line}: not UTF-8 text; expected a {kind} "
                         "file") from None


def number(path, line: int, what: str, token: str) -> float:
    """A finite float of magnitude <= :data:`~llt_jax.io.tables.MAX_MAGNITUDE` from a
    token; ValueError naming the file, line and field."""
    try:
        value = float(token)
    except ValueError:
        raise ValueError(f"{path}: line {line}: {what}: {token!r} is not a number") from None
    return bounded_number(value, f"{path}: line {line}: {what}", token)


def check_speeds(t: np.ndarray, xyz: np.ndarray, where) -> None:
    """ValueError when a node moves faster than :data:`~llt_jax.io.tables.MAX_MAGNITUDE`
    m/s between two waypoints (waypoints close in time, far apart: the plan's speed
    would overflow); ``where(k)`` names waypoint k (file, line, node) for the message."""
    dt = np.diff(t)
    step = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        speed = np.where(dt > 0, step / np.where(dt > 0, dt, 1.0), 0.0)
    bad = np.flatnonzero(~(speed <= MAX_MAGNITUDE))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{where(k + 1)}: moves {step[k]:g} m in {dt[k]:g} s; expected speeds "
                         f"<= {MAX_MAGNITUDE:g} m/s")


def fmt(x) -> str:
    """A float as the shortest text that reads back to the same float64."""
    return repr(float(x))


def fmt_rows(rows) -> list[list[str]]:
    """:func:`fmt` of every entry of a 2-D array, as lists of strings per row."""
    return [list(map(repr, r)) for r in np.asarray(rows, dtype=float).tolist()]


def check_altitude(altitude) -> float:
    """The z given to nodes of 2-D traces: a finite number, m."""
    try:
        z = float(altitude)
    except (TypeError, ValueError):
        raise ValueError(f"altitude: expected a number (m), got {altitude!r}") from None
    return bounded_number(z, "altitude")


def resolve_end(end, default: float, start: float) -> float:
    """The plan's end: ``end`` when given (finite, >= start), else ``default``."""
    if end is None:
        return float(default)
    try:
        value = float(end)
    except (TypeError, ValueError):
        raise ValueError(f"end: expected a time in s, got {end!r}") from None
    if not (abs(value) <= MAX_MAGNITUDE and value >= start):
        raise ValueError(f"end: expected a finite time >= {start} s (the trace's start), got "
                         f"{end!r}")
    return value
