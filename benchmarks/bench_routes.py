"""Benchmark: all-pairs max-min route lifetimes, llt_jax against networkx and SciPy.

Matrices are shaped like a real swarm: UAVs uniform in a square, a link where
two are within the radius giving about ``--degree`` neighbours (a random
geometric graph), LLT exponential with mean 60 s, a few links +inf, diagonal
+inf. All three methods get the same matrices in the same run:

* ``llt_jax.route_lifetimes`` (dense Prim with the bottleneck fill; timed warm,
  with its input checks and without);
* networkx: ``maximum_spanning_tree`` and, from every node, a walk of the tree
  carrying the weakest link so far (all pairs);
* SciPy: ``minimum_spanning_tree`` on ``-LLT`` (inf replaced by a finite value
  above every LLT) and an all-pairs fill from the tree in NumPy (tree edges by
  decreasing LLT, joining two components sets their whole block).

The three results must agree exactly (every value is a copy of an input
entry). Prints one table and writes JSON (default benchmarks/results/routes.json).

    python benchmarks/bench_routes.py [--sizes 1000 2000 4000] [--repeats 10] [--thp]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))


def swarm_like_llt(n: int, degree: float = 10.0, mean: float = 60.0, p_inf: float = 0.05,
                   seed: int = 0, dtype=np.float32) -> np.ndarray:
    """Symmetric (n, n) LLT matrix of a random geometric graph with ~degree neighbours."""
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2))
    r2 = degree / (np.pi * n)
    w = np.zeros((n, n), dtype)
    chunk = 512
    for a in range(0, n, chunk):                   # distances in row chunks
        d2 = ((pts[a:a + chunk, None, :] - pts[None, :, :]) ** 2).sum(-1)
        i, j = np.nonzero(d2 < r2)
        i = i + a
        keep = i < j
        i, j = i[keep], j[keep]
        x = rng.exponential(mean, i.size).astype(dtype)
        x[rng.random(i.size) < p_inf] = np.inf
        w[i, j] = x
        w[j, i] = x
    np.fill_diagonal(w, np.inf)
    return w


# --------------------------------------------------------------------------- baselines

def scipy_route(w: np.ndarray) -> np.ndarray:
    """All-pairs bottleneck via scipy.sparse.csgraph.minimum_spanning_tree on -LLT."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree

    n = w.shape[0]
    w = np.array(w, dtype=np.float64)
    np.fill_diagonal(w, 0.0)
    finite = w[np.isfinite(w)]
    big = 2.0 * (finite.max() if finite.size else 1.0) + 1.0
    w[np.isinf(w)] = big
    tree = minimum_spanning_tree(csr_matrix(-w)).tocoo()
    order = np.argsort(tree.data, kind="stable")          # most negative = longest LLT first
    rows, cols, vals = tree.row[order], tree.col[order], -tree.data[order]

    out = np.zeros((n, n))
    parent = np.arange(n)
    members = [np.array([v]) for v in range(n)]

    def find(v):
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    for a, b, x in zip(rows, cols, vals):
        ra, rb = find(a), find(b)
        ma, mb = members[ra], members[rb]
        out[np.ix_(ma, mb)] = x
        out[np.ix_(mb, ma)] = x
        if ma.size < mb.size:
            ra, rb = rb, ra
        parent[rb] = ra
        members[ra] = np.concatenate([members[ra], members[rb]])
        members[rb] = None
    out[out == big] = np.inf
    np.fill_diagonal(out, np.inf)
    return out


def networkx_route(w: np.ndarray) -> np.ndarray:
    """All-pairs bottleneck via networkx maximum_spanning_tree and tree walks."""
    import networkx as nx

    n = w.shape[0]
    i, j = np.nonzero(np.triu(w, 1) > 0)
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_weighted_edges_from(zip(i.tolist(), j.tolist(), w[i, j].astype(float).tolist()))
    tree = nx.maximum_spanning_tree(g)
    out = np.zeros((n, n))
    for s in range(n):
        best = {s: np.inf}
        for u, v in nx.bfs_edges(tree, s):
            best[v] = min(best[u], tree[u][v]["weight"])
        out[s, list(best)] = list(best.values())
    return out


# --------------------------------------------------------------------------- timing

def timed(fn, repeats: int):
    """(min seconds, median seconds, last result) over ``repeats`` calls."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times), result


def _loadavg():
    try:
        return [float(v) for v in Path("/proc/loadavg").read_text().split()[:3]]
    except (OSError, ValueError):
        return None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 4000])
    p.add_argument("--repeats", type=int, default=10,
                   help="timed calls per method, best kept (default 10; networkx at most 2)")
    p.add_argument("--networkx-max", type=int, default=2000,
                   help="skip networkx above this N (its all-pairs walk is Python; default 2000)")
    p.add_argument("--degree", type=float, default=10.0, help="mean neighbours per UAV")
    p.add_argument("--precision", choices=("float32", "float64"), default="float32")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--thp", action="store_true",
                   help="rerun this script with GLIBC_TUNABLES=glibc.malloc.hugetlb=1 (transparent "
                        "huge pages for large allocations: fewer page faults for every method)")
    p.add_argument("--json", default=str(HERE / "results" / "routes.json"))
    args = p.parse_args(argv)
    tunable = "glibc.malloc.hugetlb=1"
    if args.thp and tunable not in os.environ.get("GLIBC_TUNABLES", ""):
        env = dict(os.environ)
        env["GLIBC_TUNABLES"] = ":".join(filter(None, [env.get("GLIBC_TUNABLES"), tunable]))
        os.execve(sys.executable, [sys.executable, str(Path(__file__).resolve()),
                                   *(sys.argv[1:] if argv is None else argv)], env)
    load_before = _loadavg()

    import jax

    if args.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from llt_jax import route_lifetimes

    dtype = np.float32 if args.precision == "float32" else np.float64
    rows = []
    skipped = []
    for n in args.sizes:
        w = swarm_like_llt(n, args.degree, seed=args.seed + n, dtype=dtype)
        links = int(np.count_nonzero(np.triu(w, 1) > 0))
        x = jnp.asarray(w)

        def ours(check=True):
            return route_lifetimes(x, validate=check).block_until_ready()

        ours()                                           # compile and warm up
        ours(False)
        t_jax, m_jax, b_jax = timed(ours, args.repeats)
        t_raw, m_raw, _ = timed(lambda: ours(False), args.repeats)
        b_jax = np.asarray(b_jax).astype(np.float64)
        t_sp, m_sp, b_sp = timed(lambda: scipy_route(w), args.repeats)
        agree_sp = bool(np.array_equal(b_jax, b_sp))
        t_nx = m_nx = None
        agree_nx = None
        if n <= args.networkx_max:
            t_nx, m_nx, b_nx = timed(lambda: networkx_route(w), max(1, min(args.repeats, 2)))
            agree_nx = bool(np.array_equal(b_jax, b_nx))
        else:
            skipped.append(n)
        rows.append({"n": n, "links": links, "mean_degree": 2 * links / n,
                     "jax_s": t_jax, "jax_median_s": m_jax,
                     "jax_unchecked_s": t_raw, "jax_unchecked_median_s": m_raw,
                     "scipy_s": t_sp, "scipy_median_s": m_sp,
                     "networkx_s": t_nx, "networkx_median_s": m_nx,
                     "scipy_over_jax": t_sp / t_jax,
                     "networkx_over_jax": None if t_nx is None else t_nx / t_jax,
                     "agree_scipy": agree_sp, "agree_networkx": agree_nx})
        if not agree_sp or agree_nx is False:
            print(f"N={n}: results DISAGREE (scipy {agree_sp}, networkx {agree_nx})",
                  file=sys.stderr)

    head = (f"{'N':>6} {'links':>7} {'jax s':>9} {'(median)':>9} {'unchecked':>9} {'scipy s':>9} "
            f"{'networkx s':>10} {'scipy/jax':>9} {'nx/jax':>8}  agree")
    print(f"all-pairs max-min route lifetimes, {args.precision}, best of {args.repeats} warm "
          f"calls (networkx: best of {max(1, min(args.repeats, 2))}); {os.cpu_count()} CPUs, "
          f"load average {load_before}"
          + ("; GLIBC_TUNABLES=" + os.environ["GLIBC_TUNABLES"] if "GLIBC_TUNABLES" in os.environ
             else ""))
    print(head)
    for r in rows:
        nx_s = f"{r['networkx_s']:10.4f}" if r["networkx_s"] is not None else f"{'skipped':>10}"
        nx_r = f"{r['networkx_over_jax']:8.1f}" if r["networkx_s"] is not None else f"{'-':>8}"
        agree = "yes" if r["agree_scipy"] and r["agree_networkx"] in (True, None) else "NO"
        print(f"{r['n']:>6} {r['links']:>7} {r['jax_s']:9.4f} {r['jax_median_s']:9.4f} "
              f"{r['jax_unchecked_s']:9.4f} "
              f"{r['scipy_s']:9.4f} {nx_s} {r['scipy_over_jax']:9.1f} {nx_r}  {agree}")
    if skipped:
        print(f"networkx skipped for N > {args.networkx_max} (N = "
              f"{', '.join(map(str, skipped))}); raise --networkx-max to include it")

    result = {
        "benchmark": "routes: all-pairs max-min route lifetimes",
        "settings": {"sizes": args.sizes, "repeats": args.repeats, "degree": args.degree,
                     "llt_mean_s": 60.0, "p_inf": 0.05, "precision": args.precision,
                     "seed": args.seed, "networkx_max": args.networkx_max},
        "machine": {"cpu_count": os.cpu_count(), "loadavg_before": load_before,
                    "loadavg_after": _loadavg(),
                    "glibc_tunables": os.environ.get("GLIBC_TUNABLES"),
                    "platform": platform.platform(),
                    "python": platform.python_version(), "jax": jax.__version__,
                    "devices": [str(d) for d in jax.devices()]},
        "results": rows,
    }
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, out)
    print(f"wrote {out}")
    ok = all(r["agree_scipy"] and r["agree_networkx"] in (True, None) for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
