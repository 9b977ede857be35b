"""Mobility traces as plans: BonnMotion, ns-2 movement files, timestamped positions CSV.

A trace becomes a :class:`~llt_jax.Plan`: per node, straight segments with climb
between waypoints (a pause is speed 0), so :func:`~llt_jax.plan_positions` is the
linear interpolation of the file's waypoints (CSV ``arcs=True``: arcs through the
fixes). Writers turn arcs into waypoints whose interpolation stays within
``max_chord_error`` of the plan (:func:`~llt_jax.plans.plan_waypoints`). Formats:
:mod:`~llt_jax.io.bonnmotion`, :mod:`~llt_jax.io.ns2`, :mod:`~llt_jax.io.trace_csv`.

Reading is two steps (:func:`parse_trace_file`, NumPy only, every check; then the
plan, which imports JAX), so the command line rejects a bad file before importing JAX.

The format comes from the name when not given: ``.movements`` / ``.movements.gz``
BonnMotion, ``.ns_movements`` / ``.ns2`` / ``.tcl`` ns-2, ``.csv`` CSV.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..estimation import DEFAULT_COLLINEAR_TOL
from .bonnmotion import bonnmotion_paths, parse_bonnmotion, write_bonnmotion
from .ns2 import parse_ns2, write_ns2
from .sidecars import read_ids
from .trace_common import DEFAULT_CHORD_ERROR, ParsedTrace, TraceFile, trace_file
from .trace_csv import parse_trace_csv, write_trace_csv
from .trace_write import PYTHON_NAMES, WrittenTrace, note_text

if TYPE_CHECKING:
    from ..plans import Plan

__all__ = ["read_trace", "read_trace_file", "parse_trace_file", "write_trace", "TraceFile",
           "ParsedTrace", "WrittenTrace", "trace_format", "TRACE_FORMATS"]

TRACE_FORMATS = ("bonnmotion", "ns2", "csv")
_BY_SUFFIX = {".movements.gz": "bonnmotion", ".movements": "bonnmotion",
              ".ns_movements": "ns2", ".ns2": "ns2", ".tcl": "ns2", ".csv": "csv"}


def trace_format(path, format=None) -> str:
    """The trace format: ``format`` if given (checked), else from the file name."""
    if format is not None:
        if format not in TRACE_FORMATS:
            raise ValueError(f"format: expected one of {', '.join(TRACE_FORMATS)}, got "
                             f"{format!r}")
        return format
    name = Path(path).name
    for suffix, fmt_name in _BY_SUFFIX.items():
        if name.endswith(suffix):
            return fmt_name
    raise ValueError(f"{path}: cannot tell the trace format from the name (expected "
                     f"{', '.join(_BY_SUFFIX)}); pass format='bonnmotion', 'ns2' or 'csv'")


def _only(fmt_name: str, given: dict, allowed: tuple) -> None:
    extra = [k for k, v in given.items() if v is not None and k not in allowed]
    if extra:
        raise ValueError(f"{extra[0]}: not an option of the {fmt_name} format (its options: "
                         f"{', '.join(allowed) or 'none'})")


def read_trace_file(path, *, format=None, end=None, altitude=None, arcs=None,
                    collinear_tol=None) -> TraceFile:
    """Read a mobility trace with its node ids and metadata.

    Args:
      path: the file (BonnMotion: ``NAME.movements[.gz]`` with ``NAME.params``
        beside it, or ``NAME`` with ``format="bonnmotion"``).
      format: "bonnmotion", "ns2" or "csv"; default from the name.
      end: s, the plan's end time (defaults: BonnMotion ``duration``; ns-2
        ``set val(duration)`` of ``NAME.ns_params`` beside it, else the last
        command or arrival; CSV the latest fix).
      altitude: m, z of the nodes of a 2-D trace (BonnMotion 2-D; ns-2 nodes
        without ``set Z_``), default 0.
      arcs: CSV only: arcs through consecutive fixes (module
        :mod:`~llt_jax.io.trace_csv`) instead of straight lines.
      collinear_tol: CSV with ``arcs`` only, m.

    Returns:
      A :class:`TraceFile` (plan, ids, format, params, spans). BonnMotion and ns-2
      ids are the file's node numbers (ints), or the strings of the ids sidecar
      ``<file>.ids.csv`` beside it (:mod:`llt_jax.io.sidecars`) when there is one.

    Raises:
      ValueError: on malformed input, naming the file, the line and what was
        expected; on an option the format does not have.
    """
    return trace_file(parse_trace_file(path, format=format, end=end, altitude=altitude,
                                       arcs=arcs, collinear_tol=collinear_tol))


def parse_trace_file(path, *, format=None, end=None, altitude=None, arcs=None,
                     collinear_tol=None) -> ParsedTrace:
    """Read and check a mobility trace with NumPy alone (no JAX import): every error of
    :func:`read_trace_file` (same arguments), and a
    :class:`~llt_jax.io.trace_common.ParsedTrace` that
    :func:`~llt_jax.io.trace_common.trace_file` turns into its :class:`TraceFile`."""
    fmt_name = trace_format(path, format)
    given = dict(end=end, altitude=altitude, arcs=arcs, collinear_tol=collinear_tol)
    if fmt_name == "csv":
        _only(fmt_name, given, ("end", "arcs", "collinear_tol"))
        if collinear_tol is not None and not arcs:
            raise ValueError("collinear_tol: only with arcs=True")
        return parse_trace_csv(path, end=end, arcs=bool(arcs),
                               collinear_tol=(DEFAULT_COLLINEAR_TOL if collinear_tol is None
                                              else collinear_tol))
    _only(fmt_name, given, ("end", "altitude"))
    reader = parse_bonnmotion if fmt_name == "bonnmotion" else parse_ns2
    parsed = reader(path, end=end, altitude=0.0 if altitude is None else altitude)
    main = bonnmotion_paths(path)[0] if fmt_name == "bonnmotion" else path
    ids = read_ids(main, parsed.ids)       # the ids a writer put beside the file
    return parsed if ids is None else parsed._replace(ids=ids)


def read_trace(path, *, format=None, **options) -> Plan:
    """The :class:`~llt_jax.Plan` of a mobility trace (:func:`read_trace_file` for the
    node ids and metadata; same arguments)."""
    return read_trace_file(path, format=format, **options).plan


def write_trace(plan: Plan, path, *, format=None, ids=None,
                max_chord_error: float = DEFAULT_CHORD_ERROR, two_d=None, area=None,
                model=None, names=None) -> WrittenTrace:
    """Write a plan as a mobility trace, atomically (no half-written file is left).

    Arcs (curvature != 0) become waypoints: for every t in the plan's window
    [min start, end], the linear interpolation of the written waypoints is within
    ``max_chord_error`` m of :func:`~llt_jax.plan_positions` (an arc piece of angle
    theta on radius R is off its chord by at most R (1 - cos(theta / 2)), its
    sagitta; an ellipse segment is cut by its acceleration bound V^2 a / b^2; see
    :func:`~llt_jax.plans.plan_waypoints`). Straight segments need
    only their end points, so waypoint plans read back equal to float rounding
    (numbers are written as the shortest text that reads back the same float64), one
    waypoint per segment boundary (:mod:`llt_jax.io.trace_write`).

    Nothing is dropped without a word: every format keeps z (BonnMotion 3-D unless
    ``two_d=True``; ns-2 by ``set Z_``), ids the format cannot hold go to the sidecar
    ``<file>.ids.csv`` (read back by :func:`read_trace_file`), and what a file cannot
    hold (altitude changes in 2-D ns-2, a constant z in 2-D BonnMotion, the 3-D ns-2
    form that ns-3 ignores) is a ``UserWarning``. A side file (``.params``,
    ``.ns_params``, ids sidecar) that is not this output's own is never replaced
    (:mod:`llt_jax.io.sidecars`).

    Args:
      plan: the plan.
      path: the file; the format's side file goes beside it (BonnMotion
        ``NAME.params``, ns-2 ``NAME.ns_params``).
      format: "bonnmotion", "ns2" or "csv"; default from the name.
      ids: node ids to write (e.g. :attr:`TraceFile.ids`), distinct non-empty strings
        (or ints) without surrounding white space.
      max_chord_error: m, > 0.
      two_d: BonnMotion: None / False 3-D (``J=3D``), True 2-D (error if z varies).
        ns-2: None / True 2-D ``setdest x y speed`` with ``set Z_`` (what ns-3 reads;
        a node whose altitude varies keeps its first z, with a warning), False 3-D
        ``setdest x y z speed`` (with a warning: ns-3 ignores it). Not for CSV.
      area: m, ``(x, y[, z])``: the simulation area for BonnMotion ``x=``/``y=``/``z=``
        and ns-2 ``set val(x)``...; None: the waypoints' extent, marked as such.
      model: BonnMotion only: the ``model=`` value (default says it is llt_jax
        waypoints, not a BonnMotion model).
      names: how warnings and errors name the options (default the Python arguments;
        ``llt-jax convert`` passes its flags).

    Returns:
      A :class:`~llt_jax.io.trace_write.WrittenTrace`: files, dims, waypoint count,
      ids sidecar, area and notes.

    Raises:
      ValueError: a bad option, ids, or a plan the format cannot hold (a jump in
        BonnMotion or CSV; times before 0 in BonnMotion or ns-2), or a side file that is
        not this output's.
    """
    import warnings

    names = PYTHON_NAMES if names is None else {**PYTHON_NAMES, **names}
    fmt_name = trace_format(path, format)
    if fmt_name == "csv":
        _only(fmt_name, dict(two_d=two_d, area=area, model=model), ())
        written = write_trace_csv(plan, path, ids=ids, max_chord_error=max_chord_error,
                                  names=names)
    elif fmt_name == "bonnmotion":
        written = write_bonnmotion(plan, path, ids=ids, max_chord_error=max_chord_error,
                                   two_d=two_d, area=area, model=model, names=names)
    else:
        _only(fmt_name, dict(model=model), ())
        written = write_ns2(plan, path, ids=ids, max_chord_error=max_chord_error,
                            two_d=two_d, area=area, names=names)
    for note in written.notes:
        warnings.warn(f"{written.files[0]}: {note_text(note, names, ids)}", UserWarning,
                      stacklevel=2)
    return written
