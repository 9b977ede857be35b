"""Benchmark: a smooth-turn run, every link's true termination, and the recomputation.

The issue's target: 1000 UAVs for one simulated hour, about a minute between
trajectory changes (waits uniform in 30-90 s), every link's termination along
the plans, in at most 60 s on 2 CPU cores. Stages, each timed cold (first call
in the process: compilation included) and warm (the same call again):

* ``plan``: :func:`llt_jax.smooth_turn_plan` (the ``lax.scan`` over changes);
* ``links``: :func:`llt_jax.experiments.recompute.plan_links`: links on 1 s Hello ticks and
  each one's certified first break across the trajectory changes;
* ``recompute``: :func:`llt_jax.experiments.recompute.recompute_lifetimes`: the prediction
  at establishment and at every change of either UAV before the break.

A sample of terminations is cross-checked by dense sampling of the plan's
distance (1 cm of relative motion per sample). Prints a table; with ``--save`` also
writes JSON (default benchmarks/results/mobility.json).

    python benchmarks/bench_mobility.py [--n 1000] [--duration 3600] [--precision float64] [--save]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
from benchlib import save_json  # noqa: E402
sys.path.insert(0, str(HERE.parent))


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def dense_check(plan, links, comm_range, sample: int, seed: int, chunk: int = 1 << 16):
    """Max |termination - first dense crossing| over a sample of broken links, s.

    Each link's two UAVs are sampled (as a two-UAV plan, fixed-size time chunks)
    from establishment to just past the termination, 1 cm of relative motion per step."""
    import jax

    from llt_jax import Plan, plan_positions

    rng = np.random.default_rng(seed)
    done = np.flatnonzero(np.isfinite(links.terminated))
    pick = rng.choice(done, size=min(sample, done.size), replace=False)
    vmax = np.hypot(np.asarray(plan.segments.speed), np.asarray(plan.segments.climb_rate))
    vmax = vmax.max(axis=1)
    worst, steps = 0.0, []
    for k in pick:
        (i, j), te, tb = links.pairs[k], float(links.established[k]), float(links.terminated[k])
        two = Plan(plan.start[np.array([i, j])],
                   jax.tree_util.tree_map(lambda a: a[np.array([i, j])], plan.segments),
                   plan.end)
        step = 0.01 / (vmax[i] + vmax[j])
        steps.append(step)
        t = np.arange(te, min(tb + 0.5, float(two.end)), step)   # plans are not extrapolated
        first = None
        for a in range(0, t.size, chunk):
            tt = np.full(chunk, t[-1])
            tt[:min(chunk, t.size - a)] = t[a:a + chunk]
            p = np.asarray(plan_positions(two, tt))
            hit = np.flatnonzero(np.linalg.norm(p[:, 0] - p[:, 1], axis=1) >= comm_range)
            if hit.size:
                first = tt[hit[0]]
                break
        worst = max(worst, abs(first - tb) if first is not None else np.inf)
    return worst, int(pick.size), float(np.max(steps)) if steps else 0.0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--duration", type=float, default=3600.0, help="simulated s")
    p.add_argument("--range", type=float, default=800.0, help="m")
    p.add_argument("--neighbours", type=float, default=10.0,
                   help="mean neighbours: sets the square's side")
    p.add_argument("--min-wait", type=float, default=30.0)
    p.add_argument("--max-wait", type=float, default=90.0)
    p.add_argument("--hello", type=float, default=1.0, help="Hello interval, s")
    p.add_argument("--precision", choices=("float32", "float64"), default="float64")
    p.add_argument("--check", type=int, default=30, help="links cross-checked densely")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=str(HERE / "results" / "mobility.json"))
    p.add_argument("--save", action="store_true",
                   help="write the JSON result to --json (default: print only, keep the "
                        "committed results)")
    args = p.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", args.precision == "float64")
    from llt_jax import SmoothTurn, segment_counts, smooth_turn_plan
    from llt_jax.experiments.recompute import plan_links, recompute_lifetimes, recomputation_table
    from llt_jax.scenarios import area_side

    side = area_side(args.n, args.range, args.neighbours)
    model = SmoothTurn(area=(0.0, 0.0, side, side), min_wait=args.min_wait,
                       max_wait=args.max_wait)
    key = jax.random.key(args.seed)

    def make_plan():
        return jax.block_until_ready(smooth_turn_plan(key, args.n, args.duration, model))

    rows = {}
    for phase in ("cold", "warm"):
        t_plan, plan = timed(make_plan)
        t_links, links = timed(lambda: plan_links(plan, args.range, args.hello))
        t_rec, preds = timed(lambda: recompute_lifetimes(plan, links, args.range))
        rows[phase] = dict(plan_s=t_plan, links_s=t_links, recompute_s=t_rec,
                           target_s=t_plan + t_links, total_s=t_plan + t_links + t_rec)

    changes = int(segment_counts(plan).sum() - args.n)
    broken = int(np.isfinite(links.terminated).sum())
    worst, checked, step = dense_check(plan, links, args.range, args.check, args.seed)
    table = recomputation_table(preds)

    print(f"smooth-turn run: {args.n} UAVs, {args.duration:g} s, square {side:.0f} m, range "
          f"{args.range:g} m, waits {args.min_wait:g}-{args.max_wait:g} s, {args.precision}, "
          f"{os.cpu_count()} CPUs")
    print(f"  {changes} trajectory changes, {len(links.established)} links "
          f"({broken} broke within the run), {preds.order.size} predictions")
    print(f"{'':>6} {'plan s':>8} {'links s':>8} {'target s':>9} {'recompute s':>12} "
          f"{'total s':>8}")
    for phase, r in rows.items():
        print(f"{phase:>6} {r['plan_s']:8.2f} {r['links_s']:8.2f} {r['target_s']:9.2f} "
              f"{r['recompute_s']:12.2f} {r['total_s']:8.2f}")
    ok = rows["cold"]["target_s"] <= 60.0
    print(f"target (plan + every link's termination) <= 60 s: "
          f"{'met' if ok else 'MISSED'} cold ({rows['cold']['target_s']:.1f} s), "
          f"warm {rows['warm']['target_s']:.1f} s")
    print(f"dense cross-check of {checked} terminations (step {step * 1e3:.3f} ms): "
          f"max |difference| {worst:.2e} s")

    result = {
        "benchmark": "mobility: smooth-turn run, link terminations along plans, recomputation",
        "settings": {"n": args.n, "duration_s": args.duration, "range_m": args.range,
                     "side_m": side, "min_wait_s": args.min_wait, "max_wait_s": args.max_wait,
                     "hello_s": args.hello, "precision": args.precision, "seed": args.seed},
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version(), "jax": jax.__version__,
                    "devices": [str(d) for d in jax.devices()]},
        "counts": {"changes": changes, "links": int(len(links.established)), "broken": broken,
                   "predictions": int(preds.order.size)},
        "timings_s": rows,
        "target_met": ok,
        "dense_check": {"links": checked, "step_s": step, "max_abs_diff_s": worst},
        "recomputation": table,
    }
    out = Path(args.json)
    if not args.save:
        print(f"not saved (--save writes {out})")
        return 0 if ok else 1
    print(f"wrote {save_json(out, result)}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
