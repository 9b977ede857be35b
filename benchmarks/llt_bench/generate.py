"""Regenerate the benchmark's cases and their certified answers.

    python benchmarks/llt_bench/generate.py [--out PATH] [--scale 1.0] [--jobs 2]

For every family of :data:`llt_bench.families.FAMILIES` and k = 0, 1, ... the case is
drawn with ``numpy.random.default_rng([family number, k, attempt])`` and certified by
:func:`llt_bench.exact.certify`; a draw is kept only if its class is certain with room
to spare (a finite answer's first excursion proven at least
:data:`~llt_bench.families.MIN_DEPTH` deep; an inf answer proven the family's margin
inside the range), else the next attempt is drawn. Deterministic: the same command
writes the same file. Takes a few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE.parent.parent)]
os.environ.setdefault("JAX_ENABLE_X64", "1")       # standard_swarm's rows in float64
os.environ.setdefault("JAX_PLATFORMS", "cpu")

from llt_bench import exact, families  # noqa: E402
from llt_bench.cases import CASES, answer_record, save_cases  # noqa: E402

MAX_ATTEMPTS = 200


def accepted(ans, margin: float) -> bool:
    """Whether an answer's class is certain enough to commit (module doc)."""
    if ans.cls == "finite":
        return ans.depth >= families.MIN_DEPTH
    if ans.cls == "inf":
        return ans.margin >= margin
    return True


def one_case(task):
    """Case k of a family: (case dict with its answer, attempts, rejected reasons)."""
    import numpy as np

    number, name, k = task
    make, _, margin = families.FAMILIES[name]
    reasons = {}
    for attempt in range(MAX_ATTEMPTS):
        seed = [number, k, attempt]
        c = make(np.random.default_rng(seed))
        if c is None:
            reasons["draw"] = reasons.get("draw", 0) + 1
            continue
        try:
            ans = exact.certify(c["a"], c["b"], c["range"], c["horizon"], margin=margin)
        except exact.Uncertified:
            reasons["uncertified"] = reasons.get("uncertified", 0) + 1
            continue
        if not accepted(ans, margin):
            reasons[ans.cls] = reasons.get(ans.cls, 0) + 1
            continue
        out = dict(id=f"{name}/{k}", family=name, seed=seed, params={
            key: (float(f"{v:.6g}") if isinstance(v, float) else v)
            for key, v in c["params"].items()}, a=c["a"], b=c["b"], range=c["range"],
            horizon=c["horizon"], answer=answer_record(ans))
        return out, attempt + 1, reasons
    raise RuntimeError(f"{name}/{k}: no acceptable draw in {MAX_ATTEMPTS} attempts "
                       f"({reasons})")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=CASES)
    parser.add_argument("--scale", type=float, default=1.0,
                        help="fraction of each family's case count (a quick trial: 0.05)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument("--families", nargs="*", default=None)
    args = parser.parse_args(argv)
    names = args.families or list(families.FAMILIES)
    tasks = [(number, name, k) for number, name in enumerate(families.FAMILIES)
             if name in names
             for k in range(max(1, round(families.FAMILIES[name][1] * args.scale)))]
    start = time.perf_counter()
    if args.jobs > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            results = pool.map(one_case, tasks, chunksize=4)
    else:
        results = [one_case(t) for t in tasks]
    cases = [r[0] for r in results]
    seconds = time.perf_counter() - start
    certificate = dict(
        reference="llt_bench.exact.certify (mpmath, closed-form motion, second-order "
                  "step bound on |D|^2)", dps=exact.DPS, bracket_width_s=str(exact.WIDTH),
        min_depth_m=families.MIN_DEPTH,
        inf_margin_m={n: f[2] for n, f in families.FAMILIES.items()},
        seconds=round(seconds, 1), attempts=sum(r[1] for r in results))
    save_cases(args.out, cases, certificate)
    by = {}
    for c in cases:
        key = (c["family"], c["answer"]["class"])
        by[key] = by.get(key, 0) + 1
    for name in names:
        counts = {cls: by.get((name, cls), 0) for cls in ("zero", "inf", "finite")}
        print(f"{name:16s} {counts}")
    print(f"{len(cases)} cases in {seconds:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
