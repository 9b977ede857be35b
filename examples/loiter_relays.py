"""Where exact LLT matters most: routes through loitering relays.

A sparse swarm of smooth-turn UAVs (our mobility model, few neighbours at 800 m) is
bridged by relays that loiter on ellipses at constant ground speed (b/a 0.4-0.8,
both senses). A relay's heading turns all the time, so a straight-line link
expiration time ("let", Su-Lee-Gerla) from its Hello is wrong within seconds, while
the exact LLT of the relay's ellipse motion ("llt") is right until someone changes
trajectory. Four policies keep routes for random flows whose sources and
destinations are swarm UAVs (Hello every 1 s, re-route on break): max-min on exact
LLTs, max-min on LET, fewest hops, and the oracle bound (the true link lifetimes at
the same decision ticks). Printed: the summary table, and the share of routes that
use a relay.

    python examples/loiter_relays.py [--uavs 40] [--relays 10] [--duration 900]
                                     [--flows 40] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import llt_jax
from llt_jax.experiments.study_report import format_study_table, study_plan

RANGE = 800.0


def relay_plan(rng, relays: int, side: float, duration: float):
    """Relays on ellipses spread over the square: a in 300-600 m, b/a 0.4-0.8."""
    a = rng.uniform(300.0, 600.0, relays)
    return llt_jax.ellipse_orbit(rng.uniform(0.2 * side, 0.8 * side, (relays, 2)), a,
                                 a * rng.uniform(0.4, 0.8, relays), rng.uniform(20.0, 30.0,
                                                                                relays),
                                 duration, orientation=rng.uniform(-np.pi, np.pi, relays),
                                 direction=rng.choice([1, -1], relays), altitude=150.0,
                                 phase=rng.uniform(0.0, 1.0, relays))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--uavs", type=int, default=40)
    p.add_argument("--relays", type=int, default=10)
    p.add_argument("--duration", type=float, default=900.0)
    p.add_argument("--flows", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    jax.config.update("jax_enable_x64", True)

    swarm = study_plan(args.seed, args.uavs, args.duration, RANGE, neighbours=6.0)
    side = float(np.max(np.asarray(swarm.segments.position)[..., :2]))
    relays = relay_plan(np.random.default_rng(args.seed), args.relays, side, args.duration)
    plan = llt_jax.join_plans(swarm, relays)
    rng = np.random.default_rng(args.seed + 1)
    flows = np.stack([rng.choice(args.uavs, 2, replace=False) for _ in range(args.flows)])
    start = time.perf_counter()
    study = llt_jax.route_study(plan, RANGE, flows, key=args.seed)
    took = time.perf_counter() - start
    summary = llt_jax.study_summary(study)
    print(format_study_table(summary))
    relay = np.any(study.routes >= args.uavs, axis=1)
    for policy in ("llt", "let", "hops", "oracle"):
        mine = study.policy == policy
        print(f"{policy:7s} routes through a relay: {relay[mine].mean():.0%} of "
              f"{int(mine.sum())}")
    print(f"({args.uavs} smooth-turn UAVs + {args.relays} loitering relays, "
          f"{args.duration:g} s, {args.flows} flows: {took:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
