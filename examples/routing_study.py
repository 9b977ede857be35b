"""Route maintenance: do max-min routes on exact LLTs last longer? (issue 10)

300 UAVs of our smooth-turn model (waits 30-90 s, 10-40 m/s, a square for 10 mean
neighbours at 800 m) fly for 1 h; 100 random flows keep a route from source to
destination, re-routing when it breaks. Four policies pick routes from what the UAVs
know (Hello every 1 s): max-min on exact LLTs ("llt"), max-min on straight-line link
expiration times ("let", Su-Lee-Gerla), fewest hops ("hops"), and the "oracle" that
knows the true link lifetimes and decides at the same Hello ticks (the bound: no policy
that takes a live route whenever one exists at its ticks breaks less). Printed: the
summary table (with the outage split into no route / the policy had none, route
searches and the paired ratio to the oracle); drawn: the CDF of actual route lifetimes
and predicted against actual lifetime.

The control: the same trajectories flown along chords (straight segments within 20 m
of the arcs), where an LLT prediction *is* the straight-line expiration time, so "llt"
and "let" must pick the same routes (checked).

    python examples/routing_study.py [--n 300] [--duration 3600] [--flows 100]
                                     [--png routing_study.png]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np

import llt_jax
from llt_jax.experiments.study_report import format_study_table, plot_study, study_plan

RANGE = 800.0


def run(plan, flows, seed):
    start = time.perf_counter()
    study = llt_jax.route_study(plan, RANGE, flows, key=seed)
    return study, time.perf_counter() - start


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=300)
    p.add_argument("--duration", type=float, default=3600.0)
    p.add_argument("--flows", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--png", type=Path, default=Path("routing_study.png"))
    args = p.parse_args(argv)
    jax.config.update("jax_enable_x64", True)

    study, seconds = run(study_plan(args.seed, args.n, args.duration, RANGE), args.flows,
                         args.seed)
    print("smooth-turn swarm")
    print(format_study_table(llt_jax.study_summary(study)))
    print(f"({seconds:.0f} s)\n")
    plot_study(study, args.png, title=f"Route lifetimes: {args.n} UAVs, {args.flows} flows, "
                                      f"{args.duration:g} s (smooth turn)")
    print(f"wrote {args.png}\n")

    chords = study_plan(args.seed, args.n, args.duration, RANGE, chord_error=20.0)
    control, seconds = run(chords, args.flows, args.seed)
    print("control: the same swarm flown along chords (straight segments only)")
    print(format_study_table(llt_jax.study_summary(control)))
    a, b = control.policy == "llt", control.policy == "let"
    same = a.sum() == b.sum() and np.array_equal(control.routes[a], control.routes[b])
    print(f"({seconds:.0f} s) llt and let pick the same routes: {'yes' if same else 'NO'}"
          f" ({a.sum()} routes each)")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
