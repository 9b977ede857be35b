"""``llt-jax convert IN OUT``: a mobility trace from one format to another.

::

    llt-jax convert scenario.movements.gz scenario.ns_movements
    llt-jax convert fixes.csv --arcs scenario.movements.gz --max-chord-error 0.05
    llt-jax convert log.csv log.movements.gz --area 3000 3000 300

Formats from the names (``--in-format`` / ``--out-format`` to force): BonnMotion
``.movements[.gz]`` (+ ``.params``), ns-2 ``.ns_movements`` / ``.ns2`` / ``.tcl``, CSV
``.csv``. Waypoint traces convert exactly (to float64 rounding), one waypoint per
segment boundary. Arcs (a CSV read with ``--arcs``: circles through consecutive fixes,
as our smooth-turn model flies them) become waypoints whose linear interpolation stays
within ``--max-chord-error`` m of the arcs at every time; the bound is printed.

Nothing is dropped without a word:

* z: BonnMotion output is 3-D (``J=3D``) unless ``--two-d`` (or the input is a 2-D
  BonnMotion file); ns-2 output is what ns-3's ``Ns2MobilityHelper`` reads, 2-D
  ``setdest`` with the altitude kept by ``set Z_``, and a warning where a node's altitude
  varies (``--three-d`` writes the 3-D form, which ns-3 ignores: also a warning).
* ids: kept where the output format holds them (CSV any; ns-2 non-negative integers);
  otherwise the output's nodes are 0..N-1 and ``OUT.ids.csv`` (``node,id``) maps them.
* area: a BonnMotion input's ``x``/``y``/``z``, or ``--area``; else the waypoints'
  extent, marked as such in the side file and in the printed summary.
* side files: an existing ``.params`` / ``.ns_params`` / ids sidecar that is not OUT's
  own (OUT does not exist yet, or another trace shares it) is never replaced.
"""

from __future__ import annotations

import math
from pathlib import Path

from .common import positive, setup_jax

__all__ = ["add_parser", "run"]

FORMATS = ("bonnmotion", "ns2", "csv")


def add_parser(subparsers):
    """Add the ``convert`` subcommand; returns its parser."""
    q = subparsers.add_parser("convert", help="convert a mobility trace between BonnMotion, "
                                              "ns-2 and CSV")
    q.add_argument("input", help="the trace to read")
    q.add_argument("output", help="the trace to write (side files go beside it)")
    q.add_argument("--in-format", choices=FORMATS, default=None)
    q.add_argument("--out-format", choices=FORMATS, default=None)
    q.add_argument("--arcs", action="store_true",
                   help="CSV input: arcs through consecutive fixes instead of straight lines")
    q.add_argument("--max-chord-error", type=positive, default=0.1,
                   help="m: bound on the distance from the arcs to the written waypoints' "
                        "interpolation (default 0.1)")
    dims = q.add_mutually_exclusive_group()
    dims.add_argument("--two-d", action="store_true",
                      help="BonnMotion output: 2-D (error if the altitude varies; default "
                           "3-D). ns-2 output is 2-D (with set Z_) already")
    dims.add_argument("--three-d", action="store_true",
                      help="ns-2 output: 3-D setdest x y z speed, which ns-3 ignores "
                           "(default: 2-D setdest with set Z_, what ns-3 reads)")
    q.add_argument("--area", type=float, nargs="+", metavar="M", default=None,
                   help="BonnMotion / ns-2 output: the simulation area X Y [Z], m "
                        "(default: a BonnMotion input's, else the waypoints' extent)")
    q.set_defaults(func=run)
    return q


def _check(args, out_fmt: str) -> None:
    if out_fmt == "csv":
        for flag, given in (("--two-d", args.two_d), ("--three-d", args.three_d),
                            ("--area", args.area is not None)):
            if given:
                raise ValueError(f"{flag}: not an option of the csv output (it always has z "
                                 "and no area)")
    if args.three_d and out_fmt == "bonnmotion":
        raise ValueError("--three-d: BonnMotion output is 3-D already (--two-d for 2-D)")
    if args.area is not None and (len(args.area) not in (2, 3) or
                                  not all(math.isfinite(v) and v >= 0 for v in args.area)):
        raise ValueError(f"--area: expected 2 or 3 numbers >= 0 (X Y [Z], m), got "
                         f"{' '.join(map(str, args.area))}")


def _input_area(trace):
    """A BonnMotion input's area (x, y[, z]) from its params, or None."""
    if trace.format != "bonnmotion":
        return None
    try:
        box = [float(trace.params[k]) for k in "xyz" if k in trace.params]
    except ValueError:
        return None
    return tuple(box) if len(box) >= 2 and all(math.isfinite(v) for v in box) else None


def _flat_input(trace) -> bool:
    """A 2-D BonnMotion input (J=2D, or neither J nor z: BonnMotion's rule)."""
    if trace.format != "bonnmotion":
        return False
    j = trace.params.get("J", "3D" if "z" in trace.params else "2D")
    return j.upper() == "2D"


def run(args) -> int:
    """Run ``llt-jax convert``; returns the exit status (0)."""
    from ..io.trace_write import CLI_NAMES
    from ..io.traces import read_trace_file, trace_format, write_trace

    out_fmt = trace_format(args.output, args.out_format)
    _check(args, out_fmt)
    setup_jax("float64")   # positions are copied, not computed: never round them to float32
    try:
        trace = read_trace_file(args.input, format=args.in_format, arcs=args.arcs or None)
    except ValueError as e:
        raise ValueError(str(e).replace("arcs: not an option", "--arcs: not an option")) from None
    from ..plans import segment_counts   # after the NumPy checks: imports JAX

    plan = trace.plan
    given = args.area if args.area is not None else _input_area(trace)
    two_d = None
    if args.two_d or (out_fmt == "bonnmotion" and _flat_input(trace)):
        two_d = True
    elif args.three_d:
        two_d = False
    options = {} if out_fmt == "csv" else {"two_d": two_d, "area": given}
    if out_fmt == "bonnmotion":
        model = trace.params.get("model") if trace.format == "bonnmotion" else None
        if model and "=" in model:      # BonnMotion splits params lines at every '='
            model = None
        options["model"] = model or (f"{trace.format} trace converted by llt-jax (not a "
                                     "BonnMotion model)")
    written = write_trace(plan, args.output, format=out_fmt, ids=trace.ids,
                          max_chord_error=args.max_chord_error, names=CLI_NAMES, **options)
    arcs = bool((abs(plan.segments.curvature) > 0).any())
    print(f"read {args.input} ({trace.format}): {len(trace.ids)} nodes, "
          f"{int(segment_counts(plan).sum())} segments")
    bound = (f"arcs as waypoints within {args.max_chord_error:g} m of the trajectory"
             if arcs else "straight segments: exact")
    print(f"wrote {Path(args.output)} ({out_fmt}, {written.dims}-D): {written.waypoints} "
          f"waypoints; {bound}")
    if written.ids_file is not None:
        print(f"ids: the {out_fmt} file numbers nodes 0..{len(trace.ids) - 1}; "
              f"{written.ids_file} (node,id) maps them to the input's ids")
    if written.area is not None:
        box = " ".join(f"{k}={v:g}" for k, v in zip("xyz", written.area))
        why = ("--area" if args.area is not None else "the input's .params"
               if written.area_given else "the waypoints' extent: the input has no area; "
               "--area X Y [Z] sets it")
        print(f"area: {box} ({why})")
    return 0
