"""``llt-jax stats TRACE --range R [--json]``: link statistics of a trace.

A table of BonnMotion's link metrics (:func:`llt_jax.link_statistics`), or with
``--json`` an object with every field: the scalars (NaN as ``null``) and the two step
functions ``degree`` and ``components`` over ``times`` (each value holds from its time
to the next). ``--out FILE`` writes it to a file (atomically) instead of stdout.
"""

from __future__ import annotations

import json
import math

from .common import emit, output_path
from .intervals import add_trace_options, trace_intervals

__all__ = ["add_parser", "run", "statistics_json"]


def add_parser(subparsers):
    """Add the ``stats`` subcommand; returns its parser."""
    q = subparsers.add_parser("stats", help="link statistics of a mobility trace",
                              description="Link durations, breaks, degree, partitions and "
                                          "path availability (BonnMotion's definitions; "
                                          "connectivity exact at every link event).")
    add_trace_options(q)
    q.add_argument("--json", action="store_true", help="print JSON instead of a table")
    q.add_argument("--out", default=None, help="write the output to this file (.json or .txt)")
    q.set_defaults(func=run)
    return q


def _number(x):
    x = float(x)
    return None if math.isnan(x) else x


def statistics_json(stats) -> dict:
    """The statistics as a JSON-ready dict (NaN as None)."""
    from ..link_stats import SCALARS

    out = {}
    for name in SCALARS:
        value = getattr(stats, name)
        out[name] = int(value) if isinstance(value, int) else _number(value)
    out["times"] = [float(t) for t in stats.times]
    out["degree"] = [float(d) for d in stats.degree]
    out["components"] = [int(c) for c in stats.components]
    return out


def run(args) -> int:
    """Run ``llt-jax stats``; returns the exit status (0)."""
    from ..link_stats import format_link_statistics, link_statistics

    out = None if args.out is None else output_path(args.out, "--out", (".json", ".txt"))
    trace, li, _ = trace_intervals(args)
    stats = link_statistics(li, len(trace.ids))
    text = (json.dumps(statistics_json(stats)) if args.json
            else format_link_statistics(stats)) + "\n"
    emit(text, out)
    return 0
