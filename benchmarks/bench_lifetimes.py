"""Benchmark: lifetime_matrix against the methods people use today, same run.

Standard swarm (llt_jax.scenarios.standard_swarm): N UAVs uniform over a
square sized for a mean of 10 neighbours within 800 m, altitudes 100-300 m,
speeds 10-40 m/s, radii 50-600 m, a third straight; horizon 3600 s, float64.

Baselines (benchmarks/baselines.py, NumPy): (a) vectorised time stepping of
the linked pairs at 1.0 s and 0.1 s; (b) the report's method (12 Taylor terms
+ polynomial roots) on a sample of pairs, timed per pair. Errors are against
the float64 engine, itself spot-checked against the independent dense-sampling
reference (tests/reference.py) on a sample of pairs.

Mixed swarm: the same standard swarm with a third of the UAVs on ellipses (b/a
uniform in 0.4-0.9, semi-major axis the drawn radius), timed beside the circular one
in the same run: seconds, Fourier terms K, distance evaluations per pair by pair class
(circle/straight-only, one ellipse, two ellipses), and the cost ratio.

Targets (issue 19), each ratio from one run: ``--targets`` times the N = 1000 swarm's
warm ``lifetime_matrix`` against NumPy time stepping at dt = 0.1 s, both over 600 s
(target >= 100x), and the mixed swarm against the circular one, warm (calls alternated,
medians; target <= 1.5x) and first call (each in a fresh process with the compile cache
off; target <= 2x).

    python benchmarks/bench_lifetimes.py [--sizes 500 1000 2000] [--mixed-sizes 1000]
                                         [--save [--json PATH]]
    python benchmarks/bench_lifetimes.py --targets [--repeats 15]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
from benchlib import save_json  # noqa: E402
sys.path[:0] = [str(HERE), str(HERE.parent / "tests")]

import baselines  # noqa: E402
import reference  # noqa: E402

from llt_jax import lifetime_matrix  # noqa: E402
from llt_jax.ellipse import swarm_terms  # noqa: E402
from llt_jax.scenarios import standard_swarm  # noqa: E402

RANGE, HORIZON = 800.0, 3600.0


def best_time(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def errors(got, want):
    """Max and median |got - want| over pairs where both are finite, plus the count of
    pairs where exactly one is infinite."""
    both = np.isfinite(got) & np.isfinite(want)
    diff = np.abs(got[both] - want[both])
    mismatched = int(np.sum(np.isfinite(got) != np.isfinite(want)))
    return (float(diff.max()) if diff.size else 0.0,
            float(np.median(diff)) if diff.size else 0.0, mismatched)


def run(n, repeats, taylor_sample, ref_sample, seed=0):
    swarm = standard_swarm(n, key=seed)
    fields = [np.asarray(f) for f in swarm[:5]]
    llt, evals = lifetime_matrix(swarm, RANGE, HORIZON, return_evaluations=True)
    llt, evals = np.asarray(llt), np.asarray(evals)
    i, j = np.nonzero(np.triu(llt > 0, 1))
    pairs = np.c_[i, j]
    exact = llt[i, j]
    engine = lambda: lifetime_matrix(swarm, RANGE, HORIZON).block_until_ready()
    engine()
    t_engine = best_time(engine, repeats)
    rows = [dict(method="llt_jax lifetime_matrix", seconds=t_engine, pairs=len(pairs),
                 max_err=0.0, median_err=0.0, inf_mismatch=0)]
    for dt in (1.0, 0.1):
        out = {}
        step = lambda: out.setdefault("v", baselines.time_stepping_lifetimes(
            *fields, pairs, RANGE, dt, HORIZON))
        t = best_time(lambda: (out.clear(), step()), 1)
        mx, med, mis = errors(out["v"], exact)
        rows.append(dict(method=f"NumPy time stepping dt={dt:g} s", seconds=t, pairs=len(pairs),
                         max_err=mx, median_err=med, inf_mismatch=mis))
    rng = np.random.default_rng(seed)
    sample = pairs[rng.choice(len(pairs), min(taylor_sample, len(pairs)), replace=False)]
    start = time.perf_counter()
    taylor = baselines.report_taylor_lifetimes(*fields, sample, RANGE, include_z=True)
    t_taylor = time.perf_counter() - start
    want = llt[sample[:, 0], sample[:, 1]]
    mx, med, mis = errors(np.asarray(taylor), want)
    off = float(np.mean(~np.isclose(taylor, want, rtol=0, atol=1.0)))
    rows.append(dict(method=f"report Taylor-12 ({len(sample)} pairs)", seconds=t_taylor,
                     pairs=len(sample), max_err=mx, median_err=med, inf_mismatch=mis,
                     off_by_more_than_1s=off))
    # the engine itself against the independent dense-sampling reference
    uavs = reference.from_engine_fields(*fields)
    spot = pairs[rng.choice(len(pairs), min(ref_sample, len(pairs)), replace=False)]
    spot = spot[np.isfinite(llt[spot[:, 0], spot[:, 1]])]
    ref_vals = np.array([reference.first_break(uavs[a], uavs[b], RANGE, HORIZON) for a, b in spot])
    ref_err = errors(llt[spot[:, 0], spot[:, 1]], ref_vals)
    e = evals[i, j]
    return dict(n=n, linked_pairs=len(pairs), rows=rows,
                evaluations=dict(mean=float(e.mean()), median=float(np.median(e)),
                                 p99=float(np.percentile(e, 99)), max=int(e.max())),
                engine_vs_reference=dict(pairs=len(spot), max_err=ref_err[0],
                                         median_err=ref_err[1], inf_mismatch=ref_err[2]))


def evaluation_stats(e):
    return dict(pairs=int(e.size), mean=float(e.mean()) if e.size else 0.0,
                p99=float(np.percentile(e, 99)) if e.size else 0.0,
                max=int(e.max()) if e.size else 0)


def mixed(n, repeats, seed=0):
    """The circular standard swarm and the same swarm with a third on ellipses."""
    out = {}
    for name, frac in (("circular", 0.0), ("mixed", 1 / 3)):
        swarm = standard_swarm(n, key=seed, ellipse_fraction=frac)
        llt, evals = (np.asarray(a) for a in lifetime_matrix(swarm, RANGE, HORIZON,
                                                             return_evaluations=True))
        engine = lambda: lifetime_matrix(swarm, RANGE, HORIZON).block_until_ready()  # noqa: E731
        engine()
        linked = np.triu(llt > 0, 1)
        row = dict(seconds=best_time(engine, repeats), linked_pairs=int(linked.sum()))
        on = (np.zeros(n, bool) if swarm.ellipse is None
              else np.asarray(swarm.ellipse.semi_major) > 0)
        cls = on[:, None].astype(int) + on[None, :]
        row["evaluations"] = evaluation_stats(evals[linked])
        row["by_class"] = {label: evaluation_stats(evals[linked & (cls == k)])
                           for k, label in enumerate(("no ellipse", "one ellipse",
                                                      "two ellipses"))}
        row["terms"] = swarm_terms(swarm) if swarm.ellipse is not None else 0
        row["ellipses"] = int(on.sum())
        out[name] = row
    out["ratio"] = out["mixed"]["seconds"] / out["circular"]["seconds"]
    out["n"] = n
    return out


def print_mixed(res):
    print(f"\nN = {res['n']}, mixed swarm ({res['mixed']['ellipses']} on ellipses, K = "
          f"{res['mixed']['terms']} Fourier terms) vs circular:")
    for name in ("circular", "mixed"):
        r = res[name]
        parts = ", ".join(f"{k} {v['pairs']} pairs mean {v['mean']:.1f} max {v['max']}"
                          for k, v in r["by_class"].items() if v["pairs"])
        print(f"  {name:9s} {r['seconds']:8.4f} s  evaluations per pair mean "
              f"{r['evaluations']['mean']:.1f}, p99 {r['evaluations']['p99']:.0f} ({parts})")
    print(f"  mixed / circular: {res['ratio']:.2f}x (target <= 2x)")


def print_table(res):
    base = res["rows"][0]
    print(f"\nN = {res['n']}: {res['linked_pairs']} linked pairs; distance evaluations per pair "
          f"mean {res['evaluations']['mean']:.1f}, median {res['evaluations']['median']:.0f}, "
          f"p99 {res['evaluations']['p99']:.0f}, max {res['evaluations']['max']}")
    print(f"{'method':38s} {'seconds':>10s} {'pairs/s':>12s} {'max err s':>10s} "
          f"{'median err':>10s} {'inf miss':>8s} {'engine speed-up':>15s}")
    for r in res["rows"]:
        rate = r["pairs"] / r["seconds"]
        ratio = (base["pairs"] / base["seconds"]) / rate
        r["pairs_per_second"], r["engine_speedup_per_pair"] = rate, ratio
        print(f"{r['method']:38s} {r['seconds']:10.4f} {rate:12.0f} {r['max_err']:10.2e} "
              f"{r['median_err']:10.2e} {r['inf_mismatch']:8d} {ratio:14.1f}x")
    taylor = res["rows"][-1]
    print(f"report Taylor-12: {100 * taylor['off_by_more_than_1s']:.1f} % of sampled pairs off "
          "by more than 1 s")
    ev = res["engine_vs_reference"]
    print(f"engine vs independent reference ({ev['pairs']} pairs): max {ev['max_err']:.2e} s, "
          f"median {ev['median_err']:.2e} s, inf mismatches {ev['inf_mismatch']}")


def median_times(fns, repeats):
    """Median seconds of each warm function, the calls alternated (a shared, noisy
    machine drifts; alternating puts every function in the same drift)."""
    for fn in fns:
        fn()
    times = [[] for _ in fns]
    for _ in range(repeats):
        for fn, t in zip(fns, times):
            start = time.perf_counter()
            fn()
            t.append(time.perf_counter() - start)
    return [float(np.median(t)) for t in times]


TARGET_HORIZON = 600.0


def first_call(frac, n=1000):
    """Seconds of the first lifetime_matrix call in a fresh process, compile cache off."""
    env = dict(os.environ, LLT_JAX_CACHE="")
    out = subprocess.run([sys.executable, __file__, "--first-call", str(frac), "--n", str(n)],
                         env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def time_first_call(frac, n):
    swarm = standard_swarm(n, key=0, ellipse_fraction=frac)
    start = time.perf_counter()
    lifetime_matrix(swarm, RANGE, HORIZON).block_until_ready()
    print(f"{time.perf_counter() - start:.3f}")


def targets(n, repeats, seed=0):
    """The issue's speed targets, each ratio from one run (module doc)."""
    circ = standard_swarm(n, key=seed)
    mix = standard_swarm(n, key=seed, ellipse_fraction=1 / 3)
    fields = [np.asarray(f) for f in circ[:5]]
    llt = np.asarray(lifetime_matrix(circ, RANGE, TARGET_HORIZON))
    i, j = np.nonzero(np.triu(llt > 0, 1))
    start = time.perf_counter()
    baselines.time_stepping_lifetimes(*fields, np.c_[i, j], RANGE, 0.1, TARGET_HORIZON)
    t_numpy = time.perf_counter() - start
    t_600, t_circ, t_mix = median_times(
        [lambda: lifetime_matrix(circ, RANGE, TARGET_HORIZON).block_until_ready(),
         lambda: lifetime_matrix(circ, RANGE, HORIZON).block_until_ready(),
         lambda: lifetime_matrix(mix, RANGE, HORIZON).block_until_ready()], repeats)
    f_circ, f_mix = first_call(0.0, n), first_call(1 / 3, n)
    print(f"\nN = {n}, {len(i)} linked pairs, horizon {TARGET_HORIZON:g} s: lifetime_matrix "
          f"{t_600:.4f} s warm (median of {repeats}), NumPy time stepping dt = 0.1 s "
          f"{t_numpy:.3f} s: {t_numpy / t_600:.1f}x (target >= 100x)")
    print(f"horizon {HORIZON:g} s, warm: circular {t_circ:.4f} s, mixed {t_mix:.4f} s: "
          f"{t_mix / t_circ:.2f}x (target <= 1.5x)")
    print(f"first call (fresh process, cache off): circular {f_circ:.2f} s, mixed "
          f"{f_mix:.2f} s: {f_mix / f_circ:.2f}x (target <= 2x)")
    return dict(n=n, linked_pairs=len(i), numpy_600s=t_numpy, engine_600s=t_600,
                speedup=t_numpy / t_600, warm_circular=t_circ, warm_mixed=t_mix,
                warm_ratio=t_mix / t_circ, first_circular=f_circ, first_mixed=f_mix,
                first_ratio=f_mix / f_circ)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[500, 1000, 2000])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--taylor-sample", type=int, default=200)
    p.add_argument("--ref-sample", type=int, default=10)
    p.add_argument("--mixed-sizes", type=int, nargs="*", default=[1000])
    p.add_argument("--json", default=str(HERE / "results" / "lifetimes.json"))
    p.add_argument("--targets", action="store_true",
                   help="only the issue's target ratios (module doc)")
    p.add_argument("--n", type=int, default=1000, help="swarm size of --targets")
    p.add_argument("--first-call", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--save", action="store_true",
                   help="write the JSON result to --json (default: print only, keep the "
                        "committed results)")
    args = p.parse_args(argv)
    if args.first_call is not None:
        return time_first_call(args.first_call, args.n)
    if args.targets:
        return targets(args.n, args.repeats)
    results = [run(n, args.repeats, args.taylor_sample, args.ref_sample) for n in args.sizes]
    for res in results:
        print_table(res)
    mixed_results = [mixed(n, args.repeats) for n in args.mixed_sizes]
    for res in mixed_results:
        print_mixed(res)
    meta = dict(machine=platform.machine(), processor=platform.processor(),
                cpus=os.cpu_count(), jax=jax.__version__, backend=jax.default_backend(),
                precision="float64", range_m=RANGE, horizon_s=HORIZON)
    out = Path(args.json)
    if not args.save:
        print(f"\nnot saved (--save writes {out})")
        return
    print(f"\nwrote {save_json(out, dict(meta=meta, results=results, mixed=mixed_results))}")


if __name__ == "__main__":
    main()
