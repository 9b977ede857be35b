"""Benchmark: cost of exact lifetime gradients relative to the forward solve, same run.

Standard swarm (llt_jax.scenarios.standard_swarm, N = 1000 by default: ~10
neighbours within 800 m, speeds 10-40 m/s, radii 50-600 m, a third straight),
horizon 3600 s, float64. Timed warm (after one compiling call), interleaved so
that load on a shared machine hits all rows alike; best and median of
``--repeats``:

* forward: ``lifetime_matrix(swarm, 800, 3600)``;
* gradient: ``jax.grad`` of sum of the finite, positive LLTs with respect to
  every field of the Swarm (position, heading, speed, curvature, climb rate):
  the solve plus the implicit-function JVP, transposed (reverse mode);
* jvp: ``jax.jvp`` of the whole matrix along one random direction of all
  fields (forward mode);
* pair_gradients: all 15 partial derivatives of every linked pair
  (``llt_jax.sensitivity.pair_gradients``, forward mode over 15 directions).

Target: gradient <= 3x forward. Prints a table; with ``--save`` also writes JSON
(default benchmarks/results/gradients.json).

    python benchmarks/bench_gradients.py [--n 1000] [--repeats 7] [--save [--json PATH]]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
from benchlib import save_json  # noqa: E402
sys.path.insert(0, str(HERE.parent))

from llt_jax import Swarm, lifetime_matrix  # noqa: E402
from llt_jax.scenarios import standard_swarm  # noqa: E402
from llt_jax.sensitivity import pair_gradients  # noqa: E402

RANGE, HORIZON, TARGET = 800.0, 3600.0, 3.0


def total_finite(swarm: Swarm) -> jax.Array:
    """Sum of the finite, positive lifetimes of the matrix, s (each pair counted twice)."""
    llt = lifetime_matrix(swarm, RANGE, HORIZON)
    return jnp.sum(jnp.where(jnp.isfinite(llt) & (llt > 0), llt, 0.0))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--json", type=Path, default=HERE / "results" / "gradients.json")
    p.add_argument("--save", action="store_true",
                   help="write the JSON result to --json (default: print only, keep the "
                        "committed results)")
    args = p.parse_args(argv)

    swarm = standard_swarm(args.n, key=args.seed, comm_range=RANGE)
    rng = np.random.default_rng(1)
    direction = jax.tree_util.tree_map(lambda f: jnp.asarray(rng.normal(size=np.shape(f))), swarm)
    grad = jax.grad(total_finite)

    calls = {
        "forward": lambda: lifetime_matrix(swarm, RANGE, HORIZON),
        "gradient": lambda: grad(swarm),
        "jvp": lambda: jax.jvp(lambda s: lifetime_matrix(s, RANGE, HORIZON), (swarm,),
                               (direction,)),
        "pair_gradients": lambda: pair_gradients(swarm, RANGE, horizon=HORIZON),
    }
    first = {}
    for name, fn in calls.items():          # compile (and check) once
        start = time.perf_counter()
        jax.block_until_ready(fn())
        first[name] = time.perf_counter() - start
    g = grad(swarm)
    finite = all(bool(jnp.all(jnp.isfinite(x))) for x in g)
    m = np.asarray(lifetime_matrix(swarm, RANGE, HORIZON))
    links = int(np.sum(np.triu(m > 0, 1)))
    solved = int(np.sum(np.triu(np.isfinite(m) & (m > 0), 1)))

    times = {name: [] for name in calls}
    for _ in range(args.repeats):           # interleaved
        for name, fn in calls.items():
            start = time.perf_counter()
            jax.block_until_ready(fn())
            times[name].append(time.perf_counter() - start)
    best = {k: min(v) for k, v in times.items()}
    median = {k: statistics.median(v) for k, v in times.items()}

    print(f"N = {args.n} (standard swarm, seed {args.seed}), range {RANGE:.0f} m, horizon "
          f"{HORIZON:.0f} s, float64, {links} linked pairs ({solved} break within the "
          f"horizon); {jax.devices()[0].platform}, {os.cpu_count()} CPUs; gradient finite: "
          f"{finite}")
    print(f"{'call':16s} {'best s':>9s} {'median s':>9s} {'x fwd best':>10s} "
          f"{'x fwd median':>12s} {'first s':>8s}")
    for name in calls:
        print(f"{name:16s} {best[name]:9.4f} {median[name]:9.4f} "
              f"{best[name] / best['forward']:10.2f} {median[name] / median['forward']:12.2f} "
              f"{first[name]:8.2f}")
    ratio = median["gradient"] / median["forward"]
    print(f"target: gradient <= {TARGET:g}x forward -> {ratio:.2f}x (median), "
          f"{best['gradient'] / best['forward']:.2f}x (best): "
          f"{'met' if ratio <= TARGET else 'NOT met'}")

    result = dict(n=args.n, seed=args.seed, range_m=RANGE, horizon_s=HORIZON,
                  precision="float64", linked_pairs=links, solved_pairs=solved,
                  gradient_finite=finite, repeats=args.repeats,
                  best_s=best, median_s=median, first_call_s=first,
                  ratio_to_forward_median={k: median[k] / median["forward"] for k in calls},
                  ratio_to_forward_best={k: best[k] / best["forward"] for k in calls},
                  target_gradient_over_forward=TARGET,
                  machine=dict(platform=platform.platform(), cpus=os.cpu_count(),
                               device=str(jax.devices()[0]), jax=jax.__version__))
    if not args.save:
        print(f"not saved (--save writes {args.json})")
        return
    print(f"wrote {save_json(args.json, result)}")


if __name__ == "__main__":
    main()
