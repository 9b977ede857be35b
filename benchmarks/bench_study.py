"""Benchmark: the route maintenance study of issue 10 at its target size.

300 UAVs of the smooth-turn model (:func:`llt_jax.experiments.study_report.study_plan`:
waits 30-90 s, 10-40 m/s, a square for 10 mean neighbours at 800 m) over 1 h, 100
random flows, the four policies (llt, let, hops, oracle), Hello every 1 s, re-route on
break. Reported: the warm wall and CPU time of ``llt_jax.route_study`` end to end (link
intervals, Hello predictions, routes; after a first call over the same window with one
flow and the predicting policies, which compiles every kernel size the timed call
needs), the link-interval part alone, and the summary table. Targets (issue 20): <= 6 s
on 2 cores; ``--uavs 1000 --flows 200`` <= 60 s; ``--scenario rwp2d`` <= 2 s;
``--reroute on_change`` <= 2x on_break (other sizes print no verdict).

``--scenario rwp2d``: a sparse 2-D random-waypoint trace like BonnMotion's
RandomWaypoint (50 nodes in 3000 m x 3000 m, legs to uniform points at 10-40 m/s, pauses
of 0-5 s; 900 s, range 250 m, 50 flows unless given): a flow is connected ~5 % of the
time, so most Hello ticks find no route. The machine may be shared with other jobs:
times are noisy. The script uses only ``route_study``, ``link_intervals`` and
``study_summary``, so a copy of it run in a checkout of an older commit measures that
commit the same way.

    python benchmarks/bench_study.py [--scenario smooth|rwp2d] [--uavs 300]
                                     [--duration 3600] [--flows 100]
                                     [--reroute on_break] [--profile] [--save]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
from benchlib import RESULTS, environment, save_json  # noqa: E402
sys.path.insert(0, str(HERE.parent))

RANGE = 800.0
#: issue 20's targets, s warm, by (scenario, UAVs, duration s, flows) under on_break
TARGET_S = {("smooth", 300, 3600.0, 100): 6.0, ("smooth", 1000, 3600.0, 200): 60.0,
            ("rwp2d", 50, 900.0, 50): 2.0}
#: --scenario rwp2d: (UAVs, duration s, range m, flows, side m)
RWP2D = (50, 900.0, 250.0, 50, 3000.0)


def rwp2d_plan(n, duration, side, seed):
    """A 2-D random-waypoint plan (module doc): waypoint legs at 10-40 m/s, pauses 0-5 s."""
    import numpy as np

    import llt_jax

    rng = np.random.default_rng(seed)
    legs = int(np.ceil(duration * 40.0 / side)) + 4     # enough legs at the top speed
    times, points = [], []
    for _ in range(n):
        p = rng.uniform([0.0, 0.0, 0.0], [side, side, 0.0], (legs + 1, 3))
        fly = np.linalg.norm(np.diff(p, axis=0), axis=1) / rng.uniform(10.0, 40.0, legs)
        pause = rng.uniform(0.0, 5.0, legs)
        arrive = np.cumsum(fly + pause) - pause          # arrival at leg k's end
        times.append(np.concatenate([[0.0], np.ravel(np.stack([arrive, arrive + pause], 1))]))
        points.append(np.concatenate([p[:1], np.repeat(p[1:], 2, axis=0)]))
    return llt_jax.plan_from_waypoints(times, points, duration)


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - wall, time.process_time() - cpu, out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", choices=("smooth", "rwp2d"), default="smooth")
    p.add_argument("--uavs", type=int, default=None, help="300 (rwp2d: 50)")
    p.add_argument("--duration", type=float, default=None, help="3600 (rwp2d: 900)")
    p.add_argument("--flows", type=int, default=None, help="100 (rwp2d: 50)")
    p.add_argument("--reroute", choices=("on_break", "on_change"), default="on_break")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profile", action="store_true", help="print where the time goes")
    p.add_argument("--save", action="store_true", help="write benchmarks/results/study.json")
    args = p.parse_args(argv)

    import jax
    jax.config.update("jax_enable_x64", True)
    import llt_jax
    from llt_jax.cli.study import summary_json
    from llt_jax.experiments.study_report import format_study_table, study_plan

    rwp = args.scenario == "rwp2d"
    uavs, duration, comm_range, flows, side = RWP2D if rwp else (300, 3600.0, RANGE, 100,
                                                                 None)
    args.uavs = uavs if args.uavs is None else args.uavs
    args.duration = duration if args.duration is None else args.duration
    args.flows = flows if args.flows is None else args.flows
    target = (TARGET_S.get((args.scenario, args.uavs, float(args.duration), args.flows))
              if args.reroute == "on_break" else None)
    plan = (rwp2d_plan(args.uavs, args.duration, side, args.seed) if rwp
            else study_plan(args.seed, args.uavs, args.duration, comm_range))

    def study():
        return llt_jax.route_study(plan, comm_range, args.flows, key=args.seed,
                                   reroute=args.reroute)

    first, _, _ = timed(lambda: llt_jax.route_study(plan, comm_range, 1, key=args.seed,
                                                    policies=("llt", "let"),
                                                    reroute=args.reroute))
    t_iv, c_iv, li = timed(lambda: llt_jax.link_intervals(plan, comm_range))
    if args.profile:
        prof = cProfile.Profile()
        t_all, c_all, st = timed(lambda: prof.runcall(study))
    else:
        t_all, c_all, st = timed(study)
    summary = llt_jax.study_summary(st)
    print(f"scenario: {args.scenario}, {args.uavs} UAVs, {args.duration:g} s, "
          f"{int(llt_jax.segment_counts(plan).sum())} segments, range {comm_range:g} m, "
          f"{li.i.size} link intervals")
    print(format_study_table(summary))
    verdict = ("no target at this size" if target is None else
               f"target <= {target:g} s; {'met' if t_all <= target else 'NOT met'}")
    print(f"route_study warm: {t_all:.1f} s wall, {c_all:.1f} s CPU ({verdict}); link "
          f"intervals alone {t_iv:.1f} s wall; first call (1 flow, compiles) {first:.1f} s; "
          f"shared machine, {os.cpu_count()} CPUs")
    if args.profile:
        pstats.Stats(prof).sort_stats("cumulative").print_stats(30)
    if args.save:
        info = environment("shared machine: one warm run, noisy wall times")
        body = dict(scenario=args.scenario, uavs=args.uavs, duration=args.duration,
                    flows=args.flows, range=comm_range, seed=args.seed,
                    reroute=args.reroute, study_s=t_all, study_cpu_s=c_all,
                    intervals_s=t_iv, first_call_s=first, target_s=target,
                    summary=summary_json(summary), environment=info)
        print(f"wrote {save_json(RESULTS / 'study.json', body)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
