"""``llt-jax study TRACE|--smooth-turn N --range R --flows F``: how long routes last.

::

    llt-jax study --smooth-turn 300 --range 800 --flows 100 --duration 3600
    llt-jax study scenario.movements.gz --range 250 --flows 50 --json --out study.json
    llt-jax study --smooth-turn 100 --range 800 --flows 30 --records routes.csv
    llt-jax study --smooth-turn 100 --range 800 --flows 30 --replicates 10 --out ci.md

Runs :func:`llt_jax.route_study` (policies llt, let, hops, oracle by default) on a
mobility trace or on the study's smooth-turn swarm
(:func:`llt_jax.experiments.study_report.study_plan`) and prints the per-policy summary
table, or with ``--json`` the :func:`llt_jax.study_summary` object (NaN as ``null``).
``--png`` draws the lifetime CDF and predicted-vs-actual figure; ``--records`` writes
every route used as a table (:mod:`llt_jax.experiments.study_records`, CSV or JSON).
``--replicates K`` runs K studies (seeds SEED .. SEED+K-1) and prints the mean and 95 %
t interval per metric and policy (:mod:`llt_jax.experiments.study_replicates`).
Outputs are written atomically. With a trace, ``--duration`` must fit in it (nothing is
extrapolated); ``--max-steps`` sets the step limit of the link-interval solve (there is
no ``--on-failure``: a study cannot be made from links whose timeline is unknown).
"""

from __future__ import annotations

import argparse
import json
import math
import time

from ..engine.options import DEFAULT_TOL
from .common import (add_precision, add_solver_options, at_least, emit, output_path, positive,
                     setup_jax, trace_input, trace_window)

__all__ = ["add_parser", "run", "summary_json", "METRICS_HELP"]

#: s, the smooth-turn run's length when --duration is not given.
SMOOTH_TURN_DURATION = 3600.0

#: What the summary's columns mean (the --help epilog).
METRICS_HELP = """\
policies: llt / let = max-min on LLT / straight-line predictions from the latest Hello;
  hops = fewest hops; oracle = perfect knowledge at the same decision instants (Hello
  ticks): the route reaching farthest, a bound (no policy taking a live route whenever
  one exists at its ticks breaks less); oracle_instant = perfect knowledge reconnecting
  at any instant (what the Hello delay costs; not a bound).
metrics, per policy:
  route lifetime distribution: mean / median / p10 / p90 actual lifetime, s (a route up
    at the window end counts with its censored lifetime);
  breaks/flow-h: routes broken per hour of flow time; breaks/conn-h: per hour with a
    route in use;
  connected: share of flow time with a route in use; outage in two parts: no-route
    (no route existed at all) and policy out (a route existed but the policy had none);
  searches/flow-h: route searches (decisions without a route in use: a control-overhead
    proxy); switches: routes replaced before they broke (--reroute on_change);
  paired: mean actual / bound over the routes used, the bound being the oracle's route
    lifetime at the same decision instant (1 for the oracle);
  mean / median err: |predicted - actual| over routes that broke; hops: mean hops."""


def add_parser(subparsers):
    """Add the ``study`` subcommand; returns its parser."""
    from ..experiments.study_options import KNOWN_POLICIES, POLICIES, REROUTE

    q = subparsers.add_parser("study", help="route maintenance: how long routes last under "
                                            "llt / let / hops / oracle routing",
                              description="Replay a trace or a smooth-turn swarm with flows "
                                          "and compare routing policies against the exact "
                                          "link timeline.",
                              epilog=METRICS_HELP,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("trace", nargs="?", default=None,
                   help="mobility trace (BonnMotion, ns-2 or CSV); or use --smooth-turn")
    q.add_argument("--smooth-turn", type=at_least(1), default=None, metavar="N",
                   help="simulate N UAVs of the smooth-turn model instead of a trace")
    q.add_argument("--range", type=positive, required=True, help="transmission range, m")
    q.add_argument("--flows", type=at_least(1), required=True,
                   help="random (source, destination) pairs")
    q.add_argument("--duration", type=positive, default=None,
                   help=f"s, the smooth-turn run (default {SMOOTH_TURN_DURATION:g}); with a "
                        "trace, the window length from its start (default: the whole trace)")
    q.add_argument("--seed", type=int, default=0, help="random seed (swarm and flows)")
    q.add_argument("--hello", type=positive, default=1.0, help="Hello interval, s")
    q.add_argument("--policies", default=",".join(POLICIES),
                   help=f"comma-separated, some of {','.join(KNOWN_POLICIES)} (default "
                        f"{','.join(POLICIES)})")
    q.add_argument("--reroute", choices=REROUTE, default="on_break")
    q.add_argument("--format", choices=("bonnmotion", "ns2", "csv"), default=None,
                   help="trace format (default: from the file name)")
    q.add_argument("--json", action="store_true", help="print JSON instead of a table")
    q.add_argument("--out", default=None, help="write the table / JSON to this file")
    q.add_argument("--png", default=None, help="also draw the figure to this PNG (with "
                   "--replicates: each metric's mean and 95 %% interval per policy)")
    q.add_argument("--records", default=None, metavar="FILE.csv|FILE.json",
                   help="also write every route used (one row per route: policy, flow, "
                        "time, route, predicted, actual, censored, used, switched, bound)")
    q.add_argument("--replicates", type=at_least(1), default=1, metavar="K",
                   help="K replicates: seeds SEED .. SEED+K-1 of the smooth-turn model "
                        "(swarm and flows), or of the flows on a trace; prints the mean and "
                        "95%% t interval per metric and policy (Markdown; --json, or --out "
                        "FILE.md|.csv|.json)")
    # no --on-failure: a study cannot be made from links whose timeline is unknown
    add_solver_options(q, on_failure=False)
    add_precision(q)
    q.set_defaults(func=run)
    return q


def _null(x):
    return None if isinstance(x, float) and math.isnan(x) else x


def summary_json(summary: dict) -> dict:
    """The summary with NaN as None (infinite values cannot occur: lifetimes are
    censored at t_end)."""
    out = {k: _null(v) for k, v in summary.items() if k != "policies"}
    out["policies"] = {p: {k: _null(v) for k, v in s.items()}
                       for p, s in summary["policies"].items()}
    return out


def _checked(args):
    """Argument checks before JAX is imported; returns the policies."""
    from ..experiments.study_options import check_policies

    if (args.trace is None) == (args.smooth_turn is None):
        raise ValueError("give a TRACE or --smooth-turn N (one of them)")
    try:
        policies = check_policies([p.strip() for p in args.policies.split(",") if p.strip()])
    except ValueError as e:
        raise ValueError(f"--{e}") from None
    if args.png is not None:
        args.png = output_path(args.png, "--png", (".png",))
    if args.replicates > 1:
        for name in ("records",):
            if getattr(args, name) is not None:
                raise ValueError(f"--{name}: one study's output; not with --replicates "
                                 f"{args.replicates}")
    if args.out is not None:
        args.out = output_path(args.out, "--out", (".json", ".txt") if args.replicates == 1
                               else (".json", ".txt", ".md", ".csv"))
    if args.records is not None:
        from ..experiments.study_records import RECORD_SUFFIXES

        args.records = output_path(args.records, "--records", RECORD_SUFFIXES)
    from ..experiments.study_options import check_flow_count

    try:
        check_flow_count(args.flows)
    except ValueError as e:
        raise ValueError(f"--{e}") from None
    if args.trace is None or args.duration is not None:
        _check_hello(args.hello, args.duration or SMOOTH_TURN_DURATION)
    return policies


def _check_hello(hello: float, duration: float) -> None:
    """--hello against the window's tick limit, before any work."""
    from ..experiments.study_options import check_ticks

    try:
        check_ticks(hello, float(duration))
    except ValueError as e:
        raise ValueError(f"--hello: {str(e).partition(': ')[2]}") from None


def run(args) -> int:
    """Run ``llt-jax study``; returns the exit status (0)."""
    policies = _checked(args)
    parsed = t_end = None
    if args.trace is not None:
        parsed = trace_input(args.trace, args.format)
        t_end = None if args.duration is None else float(parsed.start) + args.duration
        trace_window(parsed, args.trace, None, t_end, end_flag="--duration")
        _check_hello(args.hello, (parsed.end if t_end is None else t_end) - parsed.start)
    setup_jax(args.precision)   # before the plan's arrays exist, so they take the precision
    from ..intervals import link_intervals
    from ..io.trace_common import trace_file
    from ..experiments.study import route_study, study_summary
    from ..experiments.study_replicates import format_replicates, replicate_summary
    from ..experiments.study_report import (format_study_table, plot_replicates, plot_study,
                                        study_plan)

    begin = time.perf_counter()
    seeds = [args.seed + k for k in range(args.replicates)]
    trace = None if parsed is None else trace_file(parsed)
    plan = None if trace is None else trace.plan
    # the study's own link timeline, with the step limit the flag sets (a trace's is
    # shared by its replicates: only their flows differ)
    intervals = None if args.max_steps is None or plan is None else link_intervals(
        plan, args.range, None, t_end, tol=DEFAULT_TOL, max_steps=args.max_steps)
    studies = []
    for s in seeds:
        p = plan
        if p is None:
            p = study_plan(s, args.smooth_turn, args.duration or SMOOTH_TURN_DURATION, args.range)
        li = intervals if plan is not None or args.max_steps is None else link_intervals(
            p, args.range, None, t_end, tol=DEFAULT_TOL, max_steps=args.max_steps)
        studies.append(route_study(p, args.range, args.flows, policies=policies, t_end=t_end,
                                   hello_interval=args.hello, reroute=args.reroute, key=s,
                                   intervals=li))
    if args.replicates > 1:
        rep = replicate_summary([study_summary(st) for st in studies])
        suffix = "" if args.out is None else args.out.suffix.lower()
        fmt = ("json" if args.json or suffix == ".json" else
               "csv" if suffix == ".csv" else "markdown")
        emit(format_replicates(rep, fmt) + ("\n" if fmt == "json" else ""), args.out)
        if args.png is not None:
            plot_replicates(rep, args.png)
            if fmt != "json":
                print(f"wrote {args.png}")
        if fmt != "json":
            print(f"{sum(len(st.policy) for st in studies)} routes in "
                  f"{time.perf_counter() - begin:.1f} s")
        return 0
    study = studies[0]
    summary = study_summary(study)
    text = (json.dumps(summary_json(summary)) if args.json
            else format_study_table(summary)) + "\n"
    emit(text, args.out)
    if args.png is not None:
        plot_study(study, args.png)
        print(f"wrote {args.png}")
    if args.records is not None:
        from ..experiments.study_records import write_records

        ids = None if trace is None else [str(x) for x in trace.ids]
        print(f"wrote {write_records(study, args.records, ids=ids)}")
    if not args.json:
        print(f"{len(study.policy)} routes in {time.perf_counter() - begin:.1f} s")
    return 0
