"""Benchmark: how the engine scales with the swarm, from 10^3 to 10^6 UAVs.

Standard swarm (``llt_jax.standard_swarm(N, key=seed)``: uniform over a square sized
for a mean of 10 neighbours within 800 m, speeds 10-40 m/s, radii 50-600 m, a third
straight), horizon 3600 s, float64. Two forms:

* pair lists, ``lifetime_links`` (COO, no N x N array): N up to 10^6;
* the dense matrix, ``lifetime_matrix``: N up to 2 x 10^4.

Every (form, N) runs in a fresh Python process, so that its first call includes the
whole trace and compile (no persistent compilation cache) and its peak RSS is its
own. Reported per N: the first call, the best warm call of ``--repeats``, links per
second and microseconds per link (warm), and the peak resident memory of the process.
``--baseline DIR`` runs the same measurements, in the same run, with the ``llt_jax``
package found in DIR (e.g. ``git worktree add /tmp/base <commit>``) and prints the
ratios. Runs on whatever JAX's default backend is (CPU, or a GPU when one is
installed); the device is recorded.

    python benchmarks/bench_scale.py [--links 1000 10000 100000 1000000]
        [--dense 1000 5000 20000] [--repeats 3] [--baseline DIR] [--save]

``--save`` writes ``benchmarks/results/scale.json`` and a log-log figure
``benchmarks/results/scale.png`` (seconds against N, with N and N^2 slopes).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
from benchlib import RESULTS, save_json  # noqa: E402
RANGE, HORIZON = 800.0, 3600.0


def child(form: str, n: int, seed: int, repeats: int) -> dict:
    """One measurement in this (fresh) process; returns a JSON-able dict."""
    import resource

    import jax

    jax.config.update("jax_enable_x64", True)
    import llt_jax

    swarm = llt_jax.standard_swarm(n, key=seed)
    jax.block_until_ready(swarm.position)
    if form == "links":
        def call():
            pairs, llt = llt_jax.lifetime_links(swarm, RANGE, HORIZON)
            jax.block_until_ready(llt)
            return int(pairs.shape[0])
    else:
        def call():
            m = llt_jax.lifetime_matrix(swarm, RANGE, HORIZON)
            jax.block_until_ready(m)
            return int((jax.numpy.sum(m > 0) - n) // 2)
    start = time.perf_counter()
    links = call()
    first = time.perf_counter() - start
    warm = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        warm.append(time.perf_counter() - start)
    dev = jax.devices()[0]
    return dict(form=form, n=n, links=links, first_s=first, warm_s=min(warm),
                warm_all_s=warm, links_per_s=links / min(warm),
                us_per_link=1e6 * min(warm) / max(links, 1),
                peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                device=f"{dev.platform}: {getattr(dev, 'device_kind', '')}",
                package=str(Path(llt_jax.__file__).resolve().parent))


def run_child(form, n, seed, repeats, package_dir=None, timeout=3600):
    """Run :func:`child` in a fresh interpreter (with ``package_dir``'s llt_jax first)."""
    # an editable install's import hook would win over sys.path: drop it for a baseline
    hide = "sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in str(f).lower()]\n"
    code = ("import sys, json\n"
            + (hide + f"sys.path.insert(0, {str(package_dir)!r})\n" if package_dir else "")
            + f"sys.path.insert(0, {str(HERE)!r})\n"
            + "import bench_scale\n"
            + f"print('RESULT', json.dumps(bench_scale.child({form!r}, {n}, {seed}, {repeats})))\n")
    env = dict(os.environ, LLT_JAX_CACHE="")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=timeout)
    for line in r.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"{form} N={n} failed:\n{r.stderr[-3000:]}")


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from llt_jax.plotting import save_figure

    fig, ax = plt.subplots(figsize=(7, 5))
    for (form, which), style in ((("links", "new"), "o-"), (("dense", "new"), "s-"),
                                 (("links", "baseline"), "o--"),
                                 (("dense", "baseline"), "s--")):
        sel = sorted((r for r in rows if r["form"] == form and r["which"] == which),
                     key=lambda r: r["n"])
        if not sel:
            continue
        n = np.array([r["n"] for r in sel], float)
        label = f"{'lifetime_links' if form == 'links' else 'lifetime_matrix'}"
        label += "" if which == "new" else " (baseline)"
        ax.loglog(n, [r["warm_s"] for r in sel], style, label=label + ", warm")
        ax.loglog(n, [r["first_s"] for r in sel], style, alpha=0.35, label=label + ", first call")
    ns = np.array(sorted({r["n"] for r in rows}), float)
    ref = min(r["warm_s"] for r in rows if r["n"] == ns[0])
    ax.loglog(ns, ref * ns / ns[0], "k:", lw=1, label="slope N")
    ax.loglog(ns, ref * (ns / ns[0]) ** 2, "k-.", lw=1, label="slope N^2")
    ax.set_xlabel("UAVs N")
    ax.set_ylabel("seconds")
    ax.set_title("llt_jax link lifetimes, standard swarm, float64, horizon 3600 s")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, path)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--links", type=int, nargs="*", default=[1000, 10_000, 100_000, 1_000_000])
    p.add_argument("--dense", type=int, nargs="*", default=[1000, 5000, 20_000])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--baseline", default=None, help="directory holding a baseline llt_jax")
    p.add_argument("--save", action="store_true")
    args = p.parse_args(argv)
    rows = []
    jobs = [("links", n) for n in args.links] + [("dense", n) for n in args.dense]
    print(f"{'form':6s} {'which':8s} {'N':>8s} {'links':>9s} {'first s':>8s} {'warm s':>8s} "
          f"{'links/s':>10s} {'us/link':>8s} {'RSS MB':>7s}")
    for form, n in jobs:
        for which, pkg in (("new", None),) + ((("baseline", args.baseline),)
                                                if args.baseline else ()):
            r = run_child(form, n, args.seed, args.repeats, pkg)
            r["which"] = which
            rows.append(r)
            print(f"{form:6s} {which:8s} {n:8d} {r['links']:9d} {r['first_s']:8.2f} "
                  f"{r['warm_s']:8.3f} {r['links_per_s']:10.0f} {r['us_per_link']:8.2f} "
                  f"{r['peak_rss_mb']:7.0f}", flush=True)
    new = {(r["form"], r["n"]): r for r in rows if r["which"] == "new"}
    if args.baseline:
        print("\nbaseline / new (warm, first call):")
        for r in rows:
            if r["which"] == "baseline":
                m = new[(r["form"], r["n"])]
                print(f"  {r['form']:6s} N={r['n']:8d}: warm {r['warm_s'] / m['warm_s']:5.2f}x, "
                      f"first {r['first_s'] / m['first_s']:5.2f}x")
    links = sorted((r for r in rows if r["which"] == "new" and r["form"] == "links"),
                   key=lambda r: r["n"])
    if len(links) > 1:
        print(f"\nus/link at N={links[-1]['n']} over N={links[0]['n']}: "
              f"{links[-1]['us_per_link'] / links[0]['us_per_link']:.2f}; "
              + ", ".join(f"N={r['n']}: {r['us_per_link']:.2f}" for r in links))
    meta = dict(machine=platform.machine(), processor=platform.processor(),
                cpus=os.cpu_count(), loadavg_end=os.getloadavg(), python=platform.python_version(),
                device=rows[0]["device"] if rows else None, precision="float64",
                range_m=RANGE, horizon_s=HORIZON, seed=args.seed, repeats=args.repeats,
                baseline=args.baseline)
    print(f"\ndevice {meta['device']}, load average at the end {meta['loadavg_end']}")
    if args.save:
        out = save_json(RESULTS / "scale.json", dict(meta=meta, results=rows))
        plot(rows, RESULTS / "scale.png")
        print(f"wrote {out} and {RESULTS / 'scale.png'}")


if __name__ == "__main__":
    main()
