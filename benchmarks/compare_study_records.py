"""Save / compare the RouteStudy records of four small scenarios bit for bit (for speed
work on the route study: the records must not change).

Scenarios: smooth-turn plans (study_report.study_plan) of 60 UAVs x 900 s x 25 flows,
40 x 600 s x 30 flows at 15 mean neighbours, 80 x 700 s x 20 flows with Hello every
2.5 s, and bench_study's rwp2d trace (50 nodes, 900 s, 250 m, 30 flows). Each is run
with ``--reroute`` on_break (the four default policies) and on_change (the four and the
instant oracle: on_change runs it in its own Hello-window loop); ``--instant`` adds the
instant oracle to the on_break runs too. Compared: every RouteStudy array field (NaN
equal to NaN), keyed ``scenario/field`` for on_break (as before) and
``scenario/on_change/field``; a check reads only the keys it computes.

    PYTHONPATH=/tmp/base python benchmarks/compare_study_records.py save REF.npz
    PYTHONPATH=. python benchmarks/compare_study_records.py check REF.npz
    ... [--reroute on_break on_change] [--scenarios smooth60 rwp2d] [--instant]
    ... check REF.npz --atol 1e-12     # integers equal, floats within 1e-12 s
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

SCENARIOS = ("smooth60", "smooth40dense", "rwp2d", "smooth80hello")
FIELDS = ("policy", "flow", "time", "routes", "hops", "predicted", "actual", "censored",
          "used", "switched", "bound", "searches", "no_route", "flows")
DEFAULT = ("llt", "let", "hops", "oracle")


def scenarios(names):
    from llt_jax.experiments.study_report import study_plan
    from bench_study import rwp2d_plan
    make = {
        "smooth60": lambda: (study_plan(3, 60, 900.0, 800.0), 800.0, 25, 3),
        "smooth40dense": lambda: (study_plan(7, 40, 600.0, 800.0, neighbours=15.0), 800.0,
                                  30, 7),
        "rwp2d": lambda: (rwp2d_plan(50, 900.0, 3000.0, 1), 250.0, 30, 1),
        "smooth80hello": lambda: (study_plan(11, 80, 700.0, 800.0), 800.0, 20, 11),
    }
    return [(name,) + make[name]() for name in names]


def records(names, reroutes, instant):
    import jax
    jax.config.update("jax_enable_x64", True)
    import llt_jax
    print("llt_jax from", llt_jax.__file__, flush=True)
    out = {}
    for name, plan, rng, flows, seed in scenarios(names):
        hello = 2.5 if name == "smooth80hello" else 1.0
        for reroute in reroutes:
            policies = DEFAULT + (("oracle_instant",)
                                  if instant or reroute == "on_change" else ())
            t = time.perf_counter()
            st = llt_jax.route_study(plan, rng, flows, key=seed, hello_interval=hello,
                                     policies=policies, reroute=reroute)
            print(name, reroute, len(st.time), "records",
                  f"{time.perf_counter() - t:.1f} s", flush=True)
            prefix = name if reroute == "on_break" else f"{name}/{reroute}"
            for f in FIELDS:
                out[f"{prefix}/{f}"] = np.asarray(getattr(st, f))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mode", choices=("save", "check"))
    p.add_argument("path", help=".npz of saved records")
    p.add_argument("--reroute", nargs="+", choices=("on_break", "on_change"),
                   default=["on_break", "on_change"])
    p.add_argument("--scenarios", nargs="+", choices=SCENARIOS, default=list(SCENARIOS))
    p.add_argument("--instant", action="store_true",
                   help="also the instant oracle under on_break")
    p.add_argument("--atol", type=float, default=0.0,
                   help="s: float fields may differ by this much (same NaN/inf pattern); "
                        "integer and bool fields must stay equal (for engine changes that "
                        "move crossing times by rounding)")
    args = p.parse_args(argv)
    got = records(args.scenarios, args.reroute, args.instant)
    if args.mode == "save":
        np.savez(args.path, **got)
        return 0
    ref = np.load(args.path)
    missing = sorted(set(got) - set(ref.files))
    if missing:
        print("not in", args.path, ":", ", ".join(missing))
        return 1
    bad, worst = 0, 0.0
    for k in got:
        a, b = ref[k], got[k]
        same = a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
        if not same and args.atol > 0 and a.shape == b.shape and a.dtype.kind == "f":
            finite = np.isfinite(a) & np.isfinite(b)
            gap = float(np.max(np.abs(a[finite] - b[finite]), initial=0.0))
            same = np.array_equal(np.where(finite, 0.0, a), np.where(finite, 0.0, b),
                                  equal_nan=True) and gap <= args.atol
            worst = max(worst, gap)
        if not same:
            bad += 1
            print("DIFFERENT", k, a.shape, b.shape)
    within = f" (floats within {worst:.2g} s)" if worst else ""
    print(f"{len(got)} fields compared:", f"all records identical{within}" if not bad
          else f"{bad} fields differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
