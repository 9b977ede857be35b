"""Score link-lifetime methods on the benchmark's certified cases, family by family.

    python benchmarks/llt_bench/score.py [--cases PATH] [--methods NAME ...] [--save]

Each method (:data:`llt_bench.methods.METHODS`, or any function of the same form) gets
every family's pairs in one call and is scored per case against the certified answer:

* ``exact``: the same class (0 / +inf / finite) and, if finite, within 1e-6 s;
* ``late``: both finite, the method's break more than 1e-6 s after the true first
  break (it missed the first break: the failure that matters);
* ``early``: both finite, more than 1e-6 s before it (a break that is not there);
* ``class``: wrong class (0 vs +inf vs finite; e.g. a missed break reported as +inf);
* ``failed``: the method reported a failure (a status, or NaN) instead of a number;
* ``late > 1 s``: the late ones more than a second late (a missed excursion rather
  than a step's rounding);
* ``s``: wall time of the method's calls on the family (the first call of a JAX method
  includes compiling unless the persistent compile cache has the kernel).

``--save`` writes benchmarks/results/llt_bench.json (benchmarks/benchlib.py).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE.parent.parent)]

from llt_bench.cases import CASES, arrays, load_cases  # noqa: E402

EXACT_S = 1e-6
OUTCOMES = ("exact", "late", "early", "class", "failed")


def classes(t) -> np.ndarray:
    """"zero" / "inf" / "finite" / "nan" of lifetimes."""
    t = np.asarray(t, float)
    return np.where(np.isnan(t), "nan", np.where(t == 0, "zero",
                                                  np.where(np.isinf(t), "inf", "finite")))


def outcomes(t_method, failed, t_exact, cls_exact) -> np.ndarray:
    """Per case one of :data:`OUTCOMES` (module doc)."""
    got = classes(t_method)
    bad = np.asarray(failed, bool) | (got == "nan")
    same = got == np.asarray(cls_exact)
    both = same & (got == "finite")
    with np.errstate(invalid="ignore"):
        err = np.where(both, np.asarray(t_method, float) - t_exact, 0.0)
    out = np.where(same, "exact", "class")
    out = np.where(both & (err > EXACT_S), "late", out)
    out = np.where(both & (err < -EXACT_S), "early", out)
    return np.where(bad, "failed", out)


def score(method, cases: list) -> dict:
    """{family: {n, exact, late, early, class, failed, late_1s, s, worst_late_s, cases}}
    and "all" (``cases``: up to 20 ids per bad outcome)."""
    a, b, r, h, t, cls = arrays(cases)
    fam = np.array([c["family"] for c in cases])
    table = {}
    for name in dict.fromkeys(fam):
        idx = np.flatnonzero(fam == name)
        start = time.perf_counter()
        got, failed = method(a[idx], b[idx], r[idx], h[idx])
        seconds = time.perf_counter() - start
        o = outcomes(got, failed, t[idx], cls[idx])
        late = o == "late"
        row = {k: int(np.sum(o == k)) for k in OUTCOMES}
        row.update(n=int(idx.size), s=round(seconds, 3),
                   late_1s=int(np.sum(got[late] - t[idx][late] > 1.0)),
                   worst_late_s=float(np.max(got[late] - t[idx][late])) if late.any() else 0.0,
                   cases={k: [cases[i]["id"] for i in idx[o == k]][:20]
                          for k in OUTCOMES[1:]})
        table[name] = row
    total = {k: sum(v[k] for v in table.values()) for k in OUTCOMES + ("n", "late_1s")}
    total["s"] = round(sum(v["s"] for v in table.values()), 3)
    total["worst_late_s"] = max(v["worst_late_s"] for v in table.values())
    table["all"] = total
    return table


def format_table(name: str, table: dict) -> str:
    """Markdown table of one method's scores."""
    lines = [f"**{name}**", "", "| family | n | exact | late | early | class | failed "
             "| late > 1 s | s |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for fam, row in table.items():
        lines.append(f"| {fam} | {row['n']} | " + " | ".join(str(row[k]) for k in OUTCOMES)
                     + f" | {row['late_1s']} | {row['s']:.2f} |")
    return "\n".join(lines)


def format_summary(results: dict) -> str:
    """Markdown: one row per method (all cases), then exact counts per family."""
    lines = ["| method | exact | late | early | class | failed | late > 1 s | worst late s "
             "| s |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, table in results.items():
        row = table["all"]
        worst = row["worst_late_s"]
        lines.append(f"| {name} | " + " | ".join(str(row[k]) for k in OUTCOMES)
                     + f" | {row['late_1s']} | {worst:.3g} | {row['s']:.1f} |")
    families = [f for f in next(iter(results.values())) if f != "all"]
    lines += ["", "Exact answers per family (of n):", "",
              "| family | n | " + " | ".join(results) + " |",
              "|---|---:|" + "---:|" * len(results)]
    for fam in families:
        n = next(iter(results.values()))[fam]["n"]
        lines.append(f"| {fam} | {n} | "
                     + " | ".join(str(results[m][fam]["exact"]) for m in results) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from llt_bench.methods import METHODS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=Path, default=CASES)
    parser.add_argument("--methods", nargs="*", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--families", nargs="*", default=None)
    parser.add_argument("--detail", action="store_true", help="print per-method tables")
    parser.add_argument("--save", action="store_true",
                        help="write benchmarks/results/llt_bench.json")
    args = parser.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)      # the float64 adapter; float32 is explicit
    cases = load_cases(args.cases)
    if args.families:
        cases = [c for c in cases if c["family"] in args.families]
    start = time.perf_counter()
    results = {}
    for name in args.methods:
        results[name] = score(METHODS[name], cases)
        if args.detail:
            print(format_table(name, results[name]) + "\n", flush=True)
    seconds = time.perf_counter() - start
    print(format_summary(results))
    print(f"\n{len(cases)} cases, {len(results)} methods, {seconds:.1f} s "
          f"({os.cpu_count()} CPUs)")
    if args.save:
        from benchlib import RESULTS, environment, save_json

        path = save_json(RESULTS / "llt_bench.json", dict(
            environment=environment("wall times on a shared machine; llt_jax's first call "
                                    "per kernel shape includes compiling unless cached"),
            cases=str(args.cases), exact_within_s=EXACT_S, seconds=round(seconds, 1),
            results=results))
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["score", "outcomes", "classes", "format_table", "format_summary"]
