"""Benchmark: max-min routes, llt_jax against SciPy and networkx, all in one run.

Two parts, both on swarm-like random geometric graphs (UAVs uniform in a square,
a link where two are within the radius giving about ``--degree`` neighbours,
LLT exponential with mean 60 s, 5 % of links +inf):

* Sparse (pair list, no N x N array): ``llt_jax.route_forest`` build time per N
  up to 10^6 UAVs (~5e6 links), then the time of one ``route_lifetime_between``
  query (scalar call; also per pair of a vectorised call), one
  ``route_lifetimes_from`` and one ``forest_route``. Baselines in the same run:
  SciPy ``minimum_spanning_tree`` on ``-LLT`` (COO -> CSR included; inf
  replaced by a finite value above every LLT) and, for a query, SciPy
  ``breadth_first_order`` on that tree plus the walk back along the path
  (bottleneck of the tree path); networkx ``maximum_spanning_tree`` up to
  ``--networkx-max-links``. Query answers are checked against the SciPy tree
  paths.
* Dense (N x N matrix): ``llt_jax.route_lifetimes`` (timed warm, with its input
  checks and without; and with its dense-Prim path forced, for the gain of the
  forest path) in float64 and float32, against SciPy
  ``minimum_spanning_tree`` on ``-LLT`` with an all-pairs fill from the tree in
  NumPy (tree edges by decreasing LLT, joining two components sets their whole
  block) and networkx (``maximum_spanning_tree`` and, from every node, a walk of
  the tree carrying the weakest link so far). All results must agree exactly
  (every value is a copy of an input entry).

Prints the tables with ratios; writes JSON (benchmarks/results/routes.json, or
``--json``) only with ``--save``.

    python benchmarks/bench_routes.py [--forest-sizes 1000 10000 100000 1000000]
        [--sizes 1000 2000 4000] [--precisions float64 float32] [--repeats 10] [--save]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
from benchlib import save_json  # noqa: E402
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


def swarm_like_links(n: int, degree: float = 10.0, mean: float = 60.0, p_inf: float = 0.05,
                     seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Pair list (K, 2), i < j, and float64 lifetimes (K,) of a random geometric graph with
    ~degree neighbours per UAV, without any N x N array (SciPy's k-d tree)."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2))
    pairs = cKDTree(pts).query_pairs(np.sqrt(degree / (np.pi * n)), output_type="ndarray")
    life = rng.exponential(mean, len(pairs))
    life[rng.random(len(pairs)) < p_inf] = np.inf
    return pairs.astype(np.int64), life


def scipy_forest(pairs: np.ndarray, life: np.ndarray, n: int):
    """Maximum spanning forest by SciPy: minimum_spanning_tree on -LLT (from the COO),
    as a symmetric CSR tree with LLT weights (inf restored)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree

    finite = life[np.isfinite(life)]
    big = 2.0 * (finite.max() if finite.size else 1.0) + 1.0
    w = np.where(np.isinf(life), big, life)
    graph = coo_matrix((-w, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
    tree = minimum_spanning_tree(graph)
    tree = -(tree + tree.T).tocsr()
    tree.data[tree.data == big] = np.inf
    return tree


def scipy_pair_bottleneck(tree, s: int, d: int) -> float:
    """Weakest link on the tree path s .. d: SciPy breadth-first order, then the walk back."""
    from scipy.sparse.csgraph import breadth_first_order

    if s == d:
        return np.inf
    _, pred = breadth_first_order(tree, s, directed=False, return_predecessors=True)
    if pred[d] < 0:
        return 0.0
    best, v = np.inf, d
    while v != s:
        u = pred[v]
        best = min(best, tree[u, v])
        v = u
    return float(best)


def networkx_forest(pairs: np.ndarray, life: np.ndarray, n: int):
    import networkx as nx

    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_weighted_edges_from(zip(pairs[:, 0].tolist(), pairs[:, 1].tolist(), life.tolist()))
    return nx.maximum_spanning_tree(g)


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


def bench_forest(n: int, args) -> dict:
    import llt_jax

    pairs, life = swarm_like_links(n, args.degree, seed=args.seed + n)
    k = len(pairs)
    repeats = max(1, args.repeats if n <= 100_000 else min(args.repeats, 3))
    llt_jax.route_forest(pairs[:1000], life[:1000], n)                  # warm the imports
    t_build, m_build, f = timed(lambda: llt_jax.route_forest(pairs, life, n), repeats)
    t_sp, m_sp, tree = timed(lambda: scipy_forest(pairs, life, n), repeats)
    t_nx = None
    if k <= args.networkx_max_links:
        t_nx, _, _ = timed(lambda: networkx_forest(pairs, life, n), 1)
    same_forest = bool(np.array_equal(np.sort(f.tree_lifetime), np.sort(tree.data)[::2]))

    rng = np.random.default_rng(args.seed)
    q = rng.integers(0, n, (2, args.queries)).tolist()
    times = []
    got = []
    for s_, d_ in zip(*q):
        start = time.perf_counter()
        got.append(llt_jax.route_lifetime_between(f, s_, d_))
        times.append(time.perf_counter() - start)
    t_query = statistics.median(times)
    qa = rng.integers(0, n, (2, 100_000))
    t_vec, _, _ = timed(lambda: llt_jax.route_lifetime_between(f, qa[0], qa[1]), 3)
    t_from, _, _ = timed(lambda: llt_jax.route_lifetimes_from(f, q[0][0]), 3)
    route_times = []
    for s_, d_ in list(zip(*q))[:args.routes]:
        start = time.perf_counter()
        llt_jax.forest_route(f, s_, d_)
        route_times.append(time.perf_counter() - start)
    checks = list(zip(*q))[:args.check_queries]
    sp_times = []
    agree = True
    for (s_, d_), mine in zip(checks, got):
        start = time.perf_counter()
        ref = scipy_pair_bottleneck(tree, s_, d_)
        sp_times.append(time.perf_counter() - start)
        agree &= ref == mine
    t_sp_query = statistics.median(sp_times)
    return {"n": n, "links": k, "mean_degree": 2 * k / n, "build_s": t_build,
            "build_median_s": m_build, "scipy_mst_s": t_sp, "scipy_mst_median_s": m_sp,
            "networkx_mst_s": t_nx, "query_s": t_query, "query_vectorised_s": t_vec / qa.shape[1],
            "from_source_s": t_from, "route_median_s": statistics.median(route_times),
            "route_max_s": max(route_times), "scipy_query_s": t_sp_query,
            "scipy_mst_over_build": t_sp / t_build, "scipy_query_over_query": t_sp_query / t_query,
            "same_forest_lifetimes": same_forest, "agree_scipy": bool(agree)}


def bench_dense(n: int, precision: str, args) -> dict:
    import jax.numpy as jnp

    from llt_jax import route_lifetimes
    from llt_jax.routing import dense

    dtype = np.float32 if precision == "float32" else np.float64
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
    keep, dense.FOREST_MIN_N = dense.FOREST_MIN_N, n + 1     # the Prim path, same matrix
    try:
        ours()
        t_prim, m_prim, b_prim = timed(ours, args.repeats)
    finally:
        dense.FOREST_MIN_N = keep
    agree_prim = bool(np.array_equal(b_jax, np.asarray(b_prim)))
    t_sp, m_sp, b_sp = timed(lambda: scipy_route(w), args.repeats)
    agree_sp = bool(np.array_equal(b_jax, b_sp))
    t_nx = m_nx = agree_nx = None
    if n <= args.networkx_max:
        t_nx, m_nx, b_nx = timed(lambda: networkx_route(w), max(1, min(args.repeats, 2)))
        agree_nx = bool(np.array_equal(b_jax, b_nx))
    return {"n": n, "precision": precision, "links": links, "mean_degree": 2 * links / n,
            "jax_s": t_jax, "jax_median_s": m_jax,
            "jax_unchecked_s": t_raw, "jax_unchecked_median_s": m_raw,
            "prim_s": t_prim, "prim_median_s": m_prim, "prim_over_jax": t_prim / t_jax,
            "path": "forest" if n >= dense.FOREST_MIN_N else "prim", "agree_prim": agree_prim,
            "scipy_s": t_sp, "scipy_median_s": m_sp,
            "networkx_s": t_nx, "networkx_median_s": m_nx,
            "scipy_over_jax": t_sp / t_jax,
            "networkx_over_jax": None if t_nx is None else t_nx / t_jax,
            "agree_scipy": agree_sp, "agree_networkx": agree_nx}


def _num(x, width, fmt):
    return f"{x:{width}{fmt}}" if x is not None else f"{'-':>{width}}"


def print_forest(rows, args, load):
    print(f"\nsparse route forest (pair list), build best of {args.repeats} (3 above 1e5 UAVs), "
          f"scalar query median of {args.queries}; {os.cpu_count()} CPUs, load average {load}")
    print(f"{'N':>8} {'links':>8} {'build s':>8} {'scipy s':>8} {'nx s':>8} {'sp/ours':>7} "
          f"{'query us':>8} {'vec us':>7} {'sp q ms':>8} {'sp/ours':>8} {'from ms':>8} "
          f"{'route ms':>8}  agree")
    for r in rows:
        ok = "yes" if r["agree_scipy"] and r["same_forest_lifetimes"] else "NO"
        print(f"{r['n']:>8} {r['links']:>8} {r['build_s']:8.3f} {r['scipy_mst_s']:8.3f} "
              f"{_num(r['networkx_mst_s'], 8, '.3f')} {r['scipy_mst_over_build']:7.2f} "
              f"{1e6 * r['query_s']:8.1f} {1e6 * r['query_vectorised_s']:7.2f} "
              f"{1e3 * r['scipy_query_s']:8.2f} {r['scipy_query_over_query']:8.0f} "
              f"{1e3 * r['from_source_s']:8.2f} {1e3 * r['route_median_s']:8.2f}  {ok}")
    print("build: route_forest (checks, Boruvka, Kruskal leaf order, sparse table, CSR of all "
          "links); scipy: minimum_spanning_tree only. query: one route_lifetime_between call; "
          "vec: per pair of 1e5 at once; sp q: SciPy BFS on the tree + path walk; from: "
          "route_lifetimes_from; route: forest_route (median)")


def print_dense(rows, args, load):
    print(f"\nall-pairs max-min route lifetimes (dense), best of {args.repeats} warm calls "
          f"(networkx: best of {max(1, min(args.repeats, 2))}); {os.cpu_count()} CPUs, load "
          f"average {load}" + ("; GLIBC_TUNABLES=" + os.environ["GLIBC_TUNABLES"]
                              if "GLIBC_TUNABLES" in os.environ else ""))
    print(f"{'N':>6} {'dtype':>7} {'links':>7} {'path':>6} {'jax s':>8} {'(median)':>8} "
          f"{'unchecked':>9} {'prim s':>8} {'scipy s':>8} {'nx s':>8} {'prim/jax':>8} "
          f"{'scipy/jax':>9} {'nx/jax':>7}  agree")
    for r in rows:
        agree = ("yes" if r["agree_scipy"] and r["agree_prim"]
                 and r["agree_networkx"] in (True, None) else "NO")
        nx_r = _num(r["networkx_over_jax"], 7, ".1f")
        print(f"{r['n']:>6} {r['precision']:>7} {r['links']:>7} {r['path']:>6} {r['jax_s']:8.4f} "
              f"{r['jax_median_s']:8.4f} {r['jax_unchecked_s']:9.4f} {r['prim_s']:8.4f} "
              f"{r['scipy_s']:8.4f} {_num(r['networkx_s'], 8, '.3f')} {r['prim_over_jax']:8.2f} "
              f"{r['scipy_over_jax']:9.1f} {nx_r}  {agree}")
    print("path: the one route_lifetimes took; prim s: the same call with dense Prim forced "
          "(checks on)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--forest-sizes", type=int, nargs="*",
                   default=[1000, 10_000, 100_000, 1_000_000])
    p.add_argument("--sizes", type=int, nargs="*", default=[1000, 2000, 4000],
                   help="dense N (default 1000 2000 4000)")
    p.add_argument("--precisions", nargs="+", choices=("float64", "float32"),
                   default=["float64", "float32"])
    p.add_argument("--repeats", type=int, default=10,
                   help="timed calls per method, best kept (default 10; networkx at most 2)")
    p.add_argument("--queries", type=int, default=2000, help="scalar queries timed per N")
    p.add_argument("--routes", type=int, default=20, help="forest_route calls timed per N")
    p.add_argument("--check-queries", type=int, default=20,
                   help="queries checked against SciPy tree paths per N (default 20)")
    p.add_argument("--networkx-max", type=int, default=2000,
                   help="skip dense networkx above this N (its all-pairs walk is Python)")
    p.add_argument("--networkx-max-links", type=int, default=100_000,
                   help="skip networkx's spanning tree above this many links")
    p.add_argument("--degree", type=float, default=10.0, help="mean neighbours per UAV")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--thp", action="store_true",
                   help="rerun this script with GLIBC_TUNABLES=glibc.malloc.hugetlb=1 (transparent "
                        "huge pages for large allocations: fewer page faults for every method)")
    p.add_argument("--save", action="store_true", help="write the JSON results")
    p.add_argument("--json", default=str(HERE / "results" / "routes.json"))
    args = p.parse_args(argv)
    tunable = "glibc.malloc.hugetlb=1"
    if args.thp and tunable not in os.environ.get("GLIBC_TUNABLES", ""):
        env = dict(os.environ)
        env["GLIBC_TUNABLES"] = ":".join(filter(None, [env.get("GLIBC_TUNABLES"), tunable]))
        os.execve(sys.executable, [sys.executable, str(Path(__file__).resolve()),
                                   *(sys.argv[1:] if argv is None else argv)], env)

    import jax

    jax.config.update("jax_enable_x64", True)       # float64 runs; float32 input stays float32
    load_before = _loadavg()
    forest_rows = [bench_forest(n, args) for n in args.forest_sizes]
    load_mid = _loadavg()
    dense_rows = [bench_dense(n, prec, args) for prec in args.precisions for n in args.sizes]
    if forest_rows:
        print_forest(forest_rows, args, load_before)
    if dense_rows:
        print_dense(dense_rows, args, load_mid)
    skipped = [n for n in args.sizes if n > args.networkx_max]
    if dense_rows and skipped:
        print(f"networkx skipped for dense N > {args.networkx_max} (N = "
              f"{', '.join(map(str, skipped))}); raise --networkx-max to include it")
    ok = all(r["agree_scipy"] and r["agree_prim"] and r["agree_networkx"] in (True, None)
             for r in dense_rows)
    ok &= all(r["agree_scipy"] and r["same_forest_lifetimes"] for r in forest_rows)
    if not ok:
        print("results DISAGREE with a baseline", file=sys.stderr)
    if args.save:
        result = {
            "benchmark": "routes: sparse route forest and dense all-pairs max-min lifetimes",
            "settings": {"forest_sizes": args.forest_sizes, "sizes": args.sizes,
                         "precisions": args.precisions, "repeats": args.repeats,
                         "queries": args.queries, "degree": args.degree, "llt_mean_s": 60.0,
                         "p_inf": 0.05, "seed": args.seed, "networkx_max": args.networkx_max,
                         "networkx_max_links": args.networkx_max_links},
            "machine": {"cpu_count": os.cpu_count(), "loadavg_before": load_before,
                        "loadavg_after": _loadavg(),
                        "glibc_tunables": os.environ.get("GLIBC_TUNABLES"),
                        "platform": platform.platform(),
                        "python": platform.python_version(), "jax": jax.__version__,
                        "devices": [str(d) for d in jax.devices()]},
            "forest": forest_rows,
            "dense": dense_rows,
        }
        print(f"wrote {save_json(args.json, result)}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
