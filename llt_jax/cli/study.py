"""``llt-jax study TRACE|--smooth-turn N --range R --flows F``: how long routes last.

::

    llt-jax study --smooth-turn 300 --range 800 --flows 100 --duration 3600
    llt-jax study scenario.movements.gz --range 250 --flows 50 --json --out study.json

Runs :func:`llt_jax.route_study` (policies llt, let, hops, oracle by default) on a
mobility trace or on the study's smooth-turn swarm
(:func:`llt_jax.routing.study_report.study_plan`) and prints the per-policy summary
table, or with ``--json`` the :func:`llt_jax.study_summary` object (NaN as ``null``).
``--png`` draws the lifetime CDF and predicted-vs-actual figure. Outputs are written
atomically. With a trace, ``--duration`` must fit in it (nothing is extrapolated);
``--max-steps`` sets the step limit of the link-interval solve (there is no
``--on-failure``: a study cannot be made from links whose timeline is unknown).
"""

from __future__ import annotations

import json
import math
import time

from .common import (add_precision, add_solver_options, at_least, emit, output_path, positive,
                     setup_jax, trace_input, trace_window)

__all__ = ["add_parser", "run", "summary_json"]


def add_parser(subparsers):
    """Add the ``study`` subcommand; returns its parser."""
    from ..routing.study_options import POLICIES, REROUTE

    q = subparsers.add_parser("study", help="route maintenance: how long routes last under "
                                            "llt / let / hops / oracle routing",
                              description="Replay a trace or a smooth-turn swarm with flows "
                                          "and compare routing policies against the exact "
                                          "link timeline.")
    q.add_argument("trace", nargs="?", default=None,
                   help="mobility trace (BonnMotion, ns-2 or CSV); or use --smooth-turn")
    q.add_argument("--smooth-turn", type=at_least(1), default=None, metavar="N",
                   help="simulate N UAVs of the smooth-turn model instead of a trace")
    q.add_argument("--range", type=positive, required=True, help="transmission range, m")
    q.add_argument("--flows", type=at_least(1), required=True,
                   help="random (source, destination) pairs")
    q.add_argument("--duration", type=positive, default=None,
                   help="s, the smooth-turn run (default 3600); with a trace, the window "
                        "length from its start (default: the whole trace)")
    q.add_argument("--seed", type=int, default=0, help="random seed (swarm and flows)")
    q.add_argument("--hello", type=positive, default=1.0, help="Hello interval, s")
    q.add_argument("--policies", default=",".join(POLICIES),
                   help=f"comma-separated, some of {','.join(POLICIES)}")
    q.add_argument("--reroute", choices=REROUTE, default="on_break")
    q.add_argument("--format", choices=("bonnmotion", "ns2", "csv"), default=None,
                   help="trace format (default: from the file name)")
    q.add_argument("--json", action="store_true", help="print JSON instead of a table")
    q.add_argument("--out", default=None, help="write the table / JSON to this file")
    q.add_argument("--png", default=None, help="also draw the figure to this PNG")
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
    from ..routing.study_options import check_policies

    if (args.trace is None) == (args.smooth_turn is None):
        raise ValueError("give a TRACE or --smooth-turn N (one of them)")
    try:
        policies = check_policies([p.strip() for p in args.policies.split(",") if p.strip()])
    except ValueError as e:
        raise ValueError(f"--{e}") from None
    if args.png is not None:
        args.png = output_path(args.png, "--png", (".png",))
    if args.out is not None:
        args.out = output_path(args.out, "--out", (".json", ".txt"))
    return policies


def run(args) -> int:
    """Run ``llt-jax study``; returns the exit status (0)."""
    policies = _checked(args)
    parsed = t_end = None
    if args.trace is not None:
        parsed = trace_input(args.trace, args.format)
        t_end = None if args.duration is None else float(parsed.start) + args.duration
        trace_window(parsed, args.trace, None, t_end, end_flag="--duration")
    setup_jax(args.precision)   # before the plan's arrays exist, so they take the precision
    from ..intervals import link_intervals
    from ..io.trace_common import trace_file
    from ..lifetimes import DEFAULT_TOL
    from ..routing.study import route_study, study_summary
    from ..routing.study_report import format_study_table, plot_study, study_plan

    begin = time.perf_counter()
    if parsed is None:
        plan = study_plan(args.seed, args.smooth_turn, args.duration or 3600.0, args.range)
    else:
        plan = trace_file(parsed).plan
    # the study's own link timeline, with the step limit the flag sets
    intervals = None if args.max_steps is None else link_intervals(
        plan, args.range, None, t_end, tol=DEFAULT_TOL, max_steps=args.max_steps)
    study = route_study(plan, args.range, args.flows, policies=policies, t_end=t_end,
                        hello_interval=args.hello, reroute=args.reroute, key=args.seed,
                        intervals=intervals)
    summary = study_summary(study)
    text = (json.dumps(summary_json(summary)) if args.json
            else format_study_table(summary)) + "\n"
    emit(text, args.out)
    if args.png is not None:
        plot_study(study, args.png)
        print(f"wrote {args.png}")
    if not args.json:
        print(f"{len(study.policy)} routes in {time.perf_counter() - begin:.1f} s")
    return 0
