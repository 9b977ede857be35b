"""Save / compare the RouteStudy records of four small scenarios bit for bit (for speed
work on the route study: the records must not change).

Scenarios: smooth-turn plans (study_report.study_plan) of 60 UAVs x 900 s x 25 flows,
40 x 600 s x 30 flows at 15 mean neighbours, 80 x 700 s x 20 flows with Hello every
2.5 s, and bench_study's rwp2d trace (50 nodes, 900 s, 250 m, 30 flows); the four
policies, reroute on_break. Compared: every RouteStudy array field (NaN equal to NaN).

    PYTHONPATH=/work/main python benchmarks/compare_study_records.py save REF.npz
    PYTHONPATH=. python benchmarks/compare_study_records.py check REF.npz
"""
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def scenarios():
    from llt_jax.experiments.study_report import study_plan
    from bench_study import rwp2d_plan
    return [
        ("smooth60", study_plan(3, 60, 900.0, 800.0), 800.0, 25, 3),
        ("smooth40dense", study_plan(7, 40, 600.0, 800.0, neighbours=15.0), 800.0, 30, 7),
        ("rwp2d", rwp2d_plan(50, 900.0, 3000.0, 1), 250.0, 30, 1),
        ("smooth80hello", study_plan(11, 80, 700.0, 800.0), 800.0, 20, 11),
    ]


def records():
    import jax
    jax.config.update("jax_enable_x64", True)
    import llt_jax
    out = {}
    for name, plan, rng, flows, seed in scenarios():
        hello = 2.5 if name == "smooth80hello" else 1.0
        t = time.perf_counter()
        st = llt_jax.route_study(plan, rng, flows, key=seed, hello_interval=hello,
                                 policies=("llt", "let", "hops", "oracle"))
        print(name, len(st.time), "records", f"{time.perf_counter() - t:.1f} s", flush=True)
        for f in ("policy", "flow", "time", "routes", "hops", "predicted", "actual", "censored",
                  "used", "switched", "bound", "searches", "no_route", "flows"):
            out[f"{name}/{f}"] = np.asarray(getattr(st, f))
    return out


def main():
    mode, path = sys.argv[1], sys.argv[2]
    got = records()
    if mode == "save":
        np.savez(path, **got)
        return 0
    ref = np.load(path)
    bad = 0
    for k in ref.files:
        a, b = ref[k], got[k]
        same = a.shape == b.shape and (np.array_equal(a, b, equal_nan=True) if a.dtype.kind == "f"
                                       else np.array_equal(a, b))
        if not same:
            bad += 1
            print("DIFFERENT", k, a.shape, b.shape)
    print("all records identical" if not bad else f"{bad} fields differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
