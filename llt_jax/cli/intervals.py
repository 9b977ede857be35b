"""``llt-jax intervals TRACE --range R --out links.csv``: every link interval of a trace.

::

    llt-jax intervals scenario.movements.gz --range 800 --out links.csv
    llt-jax intervals run.ns_movements --range 250 --start 100 --end 400 --out links.csv

The CSV has the header ``i,j,up,down,up_censored,down_censored``: node ids as in the
trace file (BonnMotion: line order from 0; ns-2: the ``$node_(id)`` numbers; CSV: the
``id`` column), i before j in the trace's node order, times in s (shortest text that
reads back the same float64), censoring flags 1 / 0 (a link already up at the window
start / still up at its end). The output is written atomically.

The window [--start, --end] must lie within the trace's span (its first time to its
end): outside it is an error, nothing is extrapolated; a trace of zero duration (one
fix per UAV) is an error too. ``--max-steps`` / ``--on-failure`` bound the certified
solve on arcs; the traces read here are straight pieces between waypoints, solved in
closed form, so they seldom matter.

An ``--out`` ending in ``.ionrc`` writes an ION contact plan instead
(:mod:`llt_jax.io.contacts`: ``a contact`` and ``a range`` lines in both directions,
whole seconds after ``--epoch``, rounded inward; ``--rate`` bytes/s is required,
``--owlt`` s defaults to the light time of the range rounded up; ION node numbers are
1 + the trace's row, listed in the file's header and, with ``--node-map FILE.csv``, as
CSV)::

    llt-jax intervals scenario.movements.gz --range 250 --out plan.ionrc --rate 125000
"""

from __future__ import annotations

import time
from pathlib import Path

from ..engine.options import DEFAULT_TOL
from .common import (add_precision, add_solver_options, finite, output_path, positive,
                     setup_jax, solver_options, trace_input, trace_window)

__all__ = ["add_parser", "run", "add_trace_options", "trace_intervals", "HEADER"]

HEADER = "i,j,up,down,up_censored,down_censored"


def add_trace_options(q) -> None:
    """The trace, window and solver options the ``intervals`` and ``stats`` subcommands
    share."""
    q.add_argument("trace", help="mobility trace: BonnMotion NAME.movements[.gz] (with "
                                 "NAME.params), ns-2 movements, or timestamped CSV")
    q.add_argument("--range", type=positive, required=True, help="transmission range, m")
    q.add_argument("--start", type=finite, default=None,
                   help="window start, s (default: the trace's first time)")
    q.add_argument("--end", type=finite, default=None,
                   help="window end, s (default: the trace's end)")
    q.add_argument("--format", choices=("bonnmotion", "ns2", "csv"), default=None,
                   help="trace format (default: from the file name)")
    q.add_argument("--tol", type=positive, default=DEFAULT_TOL,
                   help=f"m, certification depth on arcs (default {DEFAULT_TOL:g})")
    add_solver_options(q)
    add_precision(q)


def trace_intervals(args):
    """(TraceFile, LinkIntervals, seconds) for the trace and window named by ``args``; the
    file and window are checked with NumPy before JAX is imported."""
    parsed = trace_input(args.trace, args.format)
    trace_window(parsed, args.trace, args.start, args.end)
    setup_jax(args.precision)   # before the plan's arrays exist, so they take the precision
    from ..intervals import link_intervals
    from ..io.trace_common import trace_file

    trace = trace_file(parsed)
    begin = time.perf_counter()
    li = link_intervals(trace.plan, args.range, args.start, args.end, tol=args.tol,
                        **solver_options(args))
    return trace, li, time.perf_counter() - begin


def add_parser(subparsers):
    """Add the ``intervals`` subcommand; returns its parser."""
    q = subparsers.add_parser("intervals", help="every link interval of a mobility trace",
                              description="Every [up, down] on which a pair of nodes is "
                                          "within range, across all trajectory changes.")
    add_trace_options(q)
    q.add_argument("--out", required=True, help="output CSV (" + HEADER + "), or an ION "
                                                "contact plan NAME.ionrc")
    q.add_argument("--rate", type=positive, default=None,
                   help=".ionrc: transmission rate, bytes/s (a whole number)")
    q.add_argument("--owlt", type=finite, default=None,
                   help=".ionrc: one-way light time, whole s (default: the range's light "
                        "time rounded up, 1 s)")
    q.add_argument("--epoch", type=finite, default=None,
                   help=".ionrc: trace time written as +0, s (default: the window start)")
    q.add_argument("--node-map", default=None,
                   help=".ionrc: also write the ION node number of every id to this CSV "
                        "(node,id)")
    q.set_defaults(func=run)
    return q


def _csv(trace, li) -> bytes:
    """The CSV text (ids quoted where a CSV id needs it)."""
    import csv
    import io

    ids = [str(x) for x in trace.ids]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(HEADER.split(","))
    for a, b, u, d, cu, cd in zip(li.i.tolist(), li.j.tolist(), li.up.tolist(),
                                  li.down.tolist(), li.up_censored.tolist(),
                                  li.down_censored.tolist()):
        writer.writerow([ids[a], ids[b], repr(u), repr(d), int(cu), int(cd)])
    return buf.getvalue().encode()


def _contact_plan(args, out: Path) -> int:
    from ..io.atomic import atomic_write, check_folder
    from ..io.contacts import node_map_csv, write_ion_contact_plan

    if args.rate is None:
        raise ValueError("--rate: required for an ION contact plan (.ionrc), bytes/s")
    if args.node_map is not None:
        check_folder(args.node_map)
    trace, li, seconds = trace_intervals(args)
    # rate:, owlt:, epoch: in its messages become the flags in cli_message
    cp = write_ion_contact_plan(out, li, len(trace.ids), args.rate, ids=trace.ids,
                                owlt=args.owlt, comm_range=args.range, epoch=args.epoch)
    if args.node_map is not None:
        atomic_write(Path(args.node_map), node_map_csv(trace.ids).encode())
    print(f"nodes: {len(trace.ids)}  contacts: {cp.contacts} (x2 directions)  under 1 s "
          f"left out: {cp.dropped}  owlt: {cp.owlt} s  window: [{li.t_start:g}, "
          f"{li.t_end:g}] s  time: {seconds:.3f} s")
    print(f"wrote {out}" + (f" and {args.node_map}" if args.node_map else ""))
    return 0


def run(args) -> int:
    """Run ``llt-jax intervals``; returns the exit status (0)."""
    from ..io.atomic import atomic_write

    out = output_path(args.out, "--out", (".csv", ".ionrc"))
    if out.suffix.lower() == ".ionrc":
        return _contact_plan(args, out)
    for option in ("rate", "owlt", "epoch", "node_map"):
        if getattr(args, option) is not None:
            raise ValueError(f"--{option.replace('_', '-')}: only for an ION contact plan "
                             "(--out NAME.ionrc)")
    trace, li, seconds = trace_intervals(args)
    atomic_write(out, _csv(trace, li))
    pairs = len(set(zip(li.i.tolist(), li.j.tolist())))
    print(f"nodes: {len(trace.ids)}  intervals: {li.i.size}  pairs: {pairs}  window: "
          f"[{li.t_start:g}, {li.t_end:g}] s  time: {seconds:.3f} s")
    print(f"wrote {out}")
    return 0
