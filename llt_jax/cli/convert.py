"""``llt-jax convert IN OUT``: a mobility trace from one format to another.

::

    llt-jax convert scenario.movements.gz scenario.ns_movements
    llt-jax convert fixes.csv --arcs scenario.movements.gz --max-chord-error 0.05

Formats from the names (``--in-format`` / ``--out-format`` to force): BonnMotion
``.movements[.gz]`` (+ ``.params``), ns-2 ``.ns_movements`` / ``.ns2`` / ``.tcl``, CSV
``.csv``. Waypoint traces convert exactly (to float64 rounding). Arcs (a CSV read with
``--arcs``: circles through consecutive fixes, as our smooth-turn model flies them)
become waypoints whose linear interpolation stays within ``--max-chord-error`` m of the
arcs at every time; the bound is printed. Node ids are kept where the output format has
them (ns-2: non-negative integers; CSV: any).
"""

from __future__ import annotations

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
    q.add_argument("--two-d", action="store_true",
                   help="BonnMotion / ns-2 output: 2-D (error if the altitude varies)")
    q.set_defaults(func=run)
    return q


def _ids(trace, fmt: str):
    """Node ids the output format can hold (None: its own row numbers)."""
    if fmt == "bonnmotion":
        return None
    if fmt == "ns2" and not all(isinstance(x, int) or str(x).isdigit() for x in trace.ids):
        raise ValueError(f"--out-format ns2: node ids must be non-negative integers, got "
                         f"{next(x for x in trace.ids if not str(x).isdigit())!r}")
    return [int(x) for x in trace.ids] if fmt == "ns2" else [str(x) for x in trace.ids]


def run(args) -> int:
    """Run ``llt-jax convert``; returns the exit status (0)."""
    from ..io.traces import read_trace_file, trace_format, write_trace

    out_fmt = trace_format(args.output, args.out_format)
    setup_jax("float64")   # positions are copied, not computed: never round them to float32
    try:
        trace = read_trace_file(args.input, format=args.in_format, arcs=args.arcs or None)
    except ValueError as e:
        raise ValueError(str(e).replace("arcs: not an option", "--arcs: not an option")) from None
    from ..plans import plan_waypoints, segment_counts   # after the NumPy checks: imports JAX

    plan = trace.plan
    two_d = True if args.two_d else None
    if out_fmt == "csv":
        two_d = None
        if args.two_d:
            raise ValueError("--two-d: not an option of the csv format (it always has z)")
    write_trace(plan, args.output, format=out_fmt, ids=_ids(trace, out_fmt),
                max_chord_error=args.max_chord_error, two_d=two_d)
    arcs = bool((abs(plan.segments.curvature) > 0).any())
    times, _ = plan_waypoints(plan, max_chord_error=args.max_chord_error)
    print(f"read {args.input} ({trace.format}): {len(trace.ids)} nodes, "
          f"{int(segment_counts(plan).sum())} segments")
    bound = (f"arcs as waypoints within {args.max_chord_error:g} m of the trajectory"
             if arcs else "straight segments: exact")
    print(f"wrote {Path(args.output)} ({out_fmt}): {sum(len(t) for t in times)} waypoints; "
          f"{bound}")
    return 0
