"""``llt-jax stats TRACE --range R [--json [--timeline]]``: link and mobility statistics.

The table has one row per metric: our name, the value, its unit (``1`` dimensionless,
``s``, ``m/s``) and BonnMotion Statistics' name for the same metric (``*`` where
BonnMotion computes it differently; README, "Link statistics and BonnMotion"). Link
metrics: :func:`llt_jax.link_statistics`; mobility metrics:
:func:`llt_jax.mobility_stats.mobility_statistics` (``--no-mobility`` skips them).

``--json`` prints one object instead (:data:`JSON_HELP` lists every field): every
scalar (NaN as ``null``), ``range`` (m), ``units`` and ``bonnmotion`` (name -> unit,
name -> BonnMotion's name), and only with ``--timeline`` the per-event step functions
``times``, ``degree`` and ``components``. ``--out FILE`` writes the output to a file
(atomically) instead of stdout.
"""

from __future__ import annotations

import argparse
import json
import math

from .common import emit, output_path
from .intervals import add_trace_options, trace_intervals

__all__ = ["add_parser", "run", "statistics_json", "JSON_HELP"]

#: The fields of the ``--json`` object (also the subcommand's ``--help`` epilog).
JSON_HELP = """\
JSON fields (--json):
  n_uavs, duration (s), links, total_link_time (s), mean_link_duration (s),
  link_breaks, mean_time_to_break (s), std_time_to_break (s), mean_degree,
  linked_pairs, link_changes, mean_partitions, partitioning_degree,
  connected_pairs, path_availability: link statistics (llt_jax.link_statistics);
  average_speed (m/s), relative_mobility (m/s), spatial_dependence,
  relative_speed (m/s), temporal_dependence, dependence_time and
  relative_speed_time (pair-seconds in the spatial dependence and relative speed
  averages): mobility statistics (absent with --no-mobility);
  range: m; units: name -> unit ("1" dimensionless); bonnmotion: name ->
  BonnMotion Statistics' name; NaN is written null.
  With --timeline only: times (s, t_start then every distinct link-event time),
  degree (mean degree 2|E|/N) and components (number of connected components),
  each value holding from its time to the next (the last to the window end)."""


def add_parser(subparsers):
    """Add the ``stats`` subcommand; returns its parser."""
    q = subparsers.add_parser("stats", help="link and mobility statistics of a mobility trace",
                              description="Link durations, breaks, degree, partitions, "
                                          "path availability and BonnMotion's mobility "
                                          "metrics, with units and BonnMotion's names "
                                          "(connectivity exact at every link event).",
                              epilog=JSON_HELP,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_trace_options(q)
    q.add_argument("--json", action="store_true", help="print JSON instead of a table")
    q.add_argument("--timeline", action="store_true",
                   help="with --json: add the per-event arrays times, degree, components")
    q.add_argument("--no-mobility", action="store_true",
                   help="skip the mobility metrics (speed, relative mobility, spatial "
                        "and temporal dependence, relative speed)")
    q.add_argument("--out", default=None, help="write the output to this file (.json or .txt)")
    q.set_defaults(func=run)
    return q


def _number(x):
    x = float(x)
    return None if math.isnan(x) else x


def _value(x):
    return int(x) if isinstance(x, int) else _number(x)


def statistics_json(stats, mobility=None, *, comm_range=None, timeline: bool = False) -> dict:
    """The statistics as a JSON-ready dict (:data:`JSON_HELP`; NaN as None).

    Args:
      stats: :class:`~llt_jax.LinkStatistics`.
      mobility: optional :class:`~llt_jax.mobility_stats.MobilityStatistics`.
      comm_range: m, written as ``range`` when given.
      timeline: add the per-event arrays ``times``, ``degree``, ``components``.
    """
    from ..link_stats import FIELDS, SCALARS
    from ..mobility_stats import FIELDS as MOBILITY_FIELDS

    out = {name: _value(getattr(stats, name)) for name in SCALARS}
    meta = {name: FIELDS[name] for name in SCALARS}
    if mobility is not None:
        out.update({name: _value(v) for name, v in mobility._asdict().items()})
        meta.update(MOBILITY_FIELDS)
        meta.update({name: ("s", "", "") for name in ("dependence_time", "relative_speed_time")})
    if comm_range is not None:
        out["range"] = float(comm_range)
    out["units"] = {name: m[0] for name, m in meta.items()}
    out["bonnmotion"] = {name: m[1] for name, m in meta.items() if m[1]}
    if timeline:
        out["times"] = [float(t) for t in stats.times]
        out["degree"] = [float(d) for d in stats.degree]
        out["components"] = [int(c) for c in stats.components]
    return out


def run(args) -> int:
    """Run ``llt-jax stats``; returns the exit status (0)."""
    out = None if args.out is None else output_path(args.out, "--out", (".json", ".txt"))
    if args.timeline and not args.json:
        raise ValueError("--timeline: only with --json (the table has no per-event rows)")
    trace, li, _ = trace_intervals(args)       # the trace checked before JAX is imported
    from ..link_stats import format_link_statistics, link_statistics
    from ..mobility_stats import mobility_statistics

    stats = link_statistics(li, len(trace.ids))
    mobility = None if args.no_mobility else \
        mobility_statistics(trace.plan, args.range, li.t_start, li.t_end)
    if args.json:
        text = json.dumps(statistics_json(stats, mobility, comm_range=args.range,
                                          timeline=args.timeline))
    else:
        text = format_link_statistics(stats, mobility)
    emit(text + "\n", out)
    return 0
