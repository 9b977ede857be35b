"""Sparse max-min routes (route forest) against brute force and the dense solvers.

References written here or in test_routes, independent of the forest code:
(max, min) Floyd-Warshall, a widest-path Dijkstra with a heap, Kruskal with a
stable sort and a plain union-find, breadth-first search over the links at or
above a threshold, networkx spanning trees and components; and the dense
``route_lifetimes`` / ``widest_route`` / ``widest_routes_from`` (Prim, row BFS,
hop-layered Bellman-Ford), compared exactly.
"""

import heapq
import itertools
import math

import jax
import jax.numpy as jnp
import networkx as nx
import numpy as np
import pytest
from test_routes import bfs_hops, check_route, fw_maxmin, geometric_graph, random_graph

import llt_jax as R
from llt_jax.routing import forest

INF = math.inf


# --------------------------------------------------------------------------- helpers

def coo(w, rng=None):
    """Pair list of a symmetric matrix (upper triangle, LLT > 0); shuffled rows and
    random orientation when rng is given."""
    i, j = np.nonzero(np.triu(np.asarray(w) > 0, 1))
    pairs, life = np.stack([i, j], -1), np.asarray(w)[i, j]
    if rng is not None and len(pairs):
        perm = rng.permutation(len(pairs))
        pairs, life = pairs[perm], life[perm]
        flip = rng.random(len(pairs)) < 0.5
        pairs[flip] = pairs[flip][:, ::-1]
    return pairs, life


def matrix_of(pairs, life, n):
    w = np.zeros((n, n))
    for (a, b), x in zip(np.asarray(pairs).tolist(), np.asarray(life).tolist()):
        w[a, b] = w[b, a] = x
    np.fill_diagonal(w, INF)
    return w


def widest_dijkstra(n, pairs, life, s):
    """Max-min route lifetimes from s by a label-setting Dijkstra on (max, min)."""
    adj = [[] for _ in range(n)]
    for (a, b), x in zip(np.asarray(pairs).tolist(), np.asarray(life).tolist()):
        if x > 0:
            adj[a].append((b, x))
            adj[b].append((a, x))
    best = [0.0] * n
    best[s] = INF
    heap = [(-INF, s)]
    done = [False] * n
    while heap:
        neg, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        for v, x in adj[u]:
            cand = min(-neg, x)
            if cand > best[v]:
                best[v] = cand
                heapq.heappush(heap, (-cand, v))
    return np.array(best)


def kruskal_stable(pairs, life, n):
    """Kruskal with a stable sort (ties by row) and a plain union-find: the forest rows."""
    parent = list(range(n))

    def find(v):
        while parent[v] != v:
            v = parent[v]
        return v

    rows = sorted((r for r in range(len(life)) if life[r] > 0), key=lambda r: -life[r])
    out = []
    for r in rows:
        a, b = find(int(pairs[r][0])), find(int(pairs[r][1]))
        if a != b:
            parent[b] = a
            out.append(r)
    return out


def graphs(seed, sizes, reps=4):
    """Random graphs with ties (few values), +inf links, several components and
    isolated nodes (low link probability), as symmetric matrices."""
    rng = np.random.default_rng(seed)
    for n in sizes:
        for p in (0.1, 0.3, 0.7):
            for _ in range(reps):
                yield rng, random_graph(rng, n, p, values=(1.0, 2.0, 3.0), p_inf=0.15)


# --------------------------------------------------------------------------- lifetimes

@pytest.mark.parametrize("sizes,seed", [((0, 1, 2, 3), 0), ((5, 8), 1), ((13,), 2)])
def test_queries_match_floyd_warshall_and_dense(sizes, seed):
    for rng, w in graphs(seed, sizes):
        n = len(w)
        f = R.route_forest(*coo(w, rng), n)
        ref = fw_maxmin(w)
        ids = np.arange(n)
        allpairs = R.route_lifetime_between(f, ids[:, None], ids[None, :])
        np.testing.assert_array_equal(allpairs, ref)
        if n:
            np.testing.assert_array_equal(allpairs, np.asarray(R.route_lifetimes(w)))
        for s in range(n):
            np.testing.assert_array_equal(R.route_lifetimes_from(f, s), ref[s])
            d = int(rng.integers(n))
            got = R.route_lifetime_between(f, s, d)
            assert isinstance(got, float) and got == ref[s, d]


@pytest.mark.slow
def test_geometric_swarm_against_dijkstra_and_prim():
    rng = np.random.default_rng(3)
    n = 2000
    pts = rng.random((n, 2))
    r = math.sqrt(10 / (math.pi * n))
    i, j = np.nonzero(np.triu(np.linalg.norm(pts[:, None] - pts[None], axis=-1) < r, 1))
    life = rng.exponential(60.0, i.size)
    life[rng.random(i.size) < 0.05] = INF
    life[rng.random(i.size) < 0.05] = 30.0          # ties
    pairs = np.stack([i, j], -1)
    f = R.route_forest(pairs, life, n)
    w = matrix_of(pairs, life, n)
    prim = np.asarray(jax.jit(R.route_lifetimes)(jnp.asarray(w)))     # traced: dense Prim
    for s in rng.integers(0, n, 4).tolist():
        ref = widest_dijkstra(n, pairs, life, s)
        np.testing.assert_array_equal(R.route_lifetimes_from(f, s), ref)
        np.testing.assert_array_equal(prim[s], ref)
    q = rng.integers(0, n, (2, 500))
    np.testing.assert_array_equal(R.route_lifetime_between(f, q[0], q[1]), prim[q[0], q[1]])
    for s, d in q[:, :20].T.tolist():
        route, t = R.forest_route(f, s, d)
        assert t == prim[s, d]
        if t > 0 and s != d:
            check_route(w, route, s, d, t, _bfs_hops_links(n, pairs, life, s, d, t))


def _bfs_hops_links(n, pairs, life, s, d, t):
    adj = [[] for _ in range(n)]
    for (a, b), x in zip(pairs.tolist(), life.tolist()):
        if x >= t:
            adj[a].append(b)
            adj[b].append(a)
    dist = {s: 0}
    frontier = [s]
    while frontier and d not in dist:
        nxt = []
        for u in frontier:
            for v in adj[u]:
                if v not in dist:
                    dist[v] = dist[u] + 1
                    nxt.append(v)
        frontier = nxt
    return dist.get(d)


# --------------------------------------------------------------------------- routes

@pytest.mark.slow
@pytest.mark.parametrize("sizes,seed", [((1, 2, 4), 4), ((7,), 5)])
def test_routes_match_dense_routes_and_bfs(sizes, seed):
    for rng, w in graphs(seed, sizes, reps=2):
        n = len(w)
        f = R.route_forest(*coo(w, rng), n)
        ref = fw_maxmin(w)
        for s in range(n):
            sr = R.widest_routes_from(w, s)
            for d in range(n):
                route, life = R.forest_route(f, s, d)
                assert route.dtype == np.int64 and life == ref[s, d]
                dense_route, dense_life = R.widest_route(w, s, d)
                assert list(route) == list(dense_route) and life == dense_life
                assert list(route) == list(R.route_from_predecessors(sr.pred, s, d))
                if ref[s, d] > 0:
                    check_route(w, route, s, d, life, bfs_hops(w, s, d, life))
                else:
                    assert route.size == 0 and life == 0.0


def test_fewest_hops_win_ties_and_tie_break():
    # 0-1-2-3-4 all 5 s; 0-5-4 also 5 s; a 9 s detour 0-6-4 broken by a 1 s link;
    # 0-7-4 another 2-hop 5 s route: 5 < 7, so the route goes through 5.
    links = [(0, 1, 5), (1, 2, 5), (2, 3, 5), (3, 4, 5), (0, 7, 5), (7, 4, 5), (0, 5, 5),
             (5, 4, 5), (0, 6, 9), (6, 4, 1)]
    pairs = [(a, b) for a, b, _ in links]
    f = R.route_forest(pairs, [x for *_, x in links], 8)
    route, life = R.forest_route(f, 0, 4)
    assert list(route) == [0, 5, 4] and life == 5.0
    assert list(R.forest_route(f, 4, 0)[0]) == [4, 5, 0]


def test_inf_links_and_components():
    pairs = [(0, 1), (1, 2), (2, 3), (0, 3), (4, 5)]
    f = R.route_forest(pairs, [INF, INF, INF, 100.0, 7.0], 7)      # node 6 isolated
    assert R.route_lifetime_between(f, 0, 3) == INF
    assert list(R.forest_route(f, 0, 3)[0]) == [0, 1, 2, 3]
    assert R.route_lifetime_between(f, 0, 4) == 0.0
    assert R.forest_route(f, 6, 0)[0].size == 0
    route, life = R.forest_route(f, 6, 6)
    assert list(route) == [6] and life == INF
    assert list(f.component) == [0, 0, 0, 0, 1, 1, 2]
    np.testing.assert_array_equal(R.route_lifetimes_from(f, 5), [0, 0, 0, 0, 7, INF, 0])


def test_zero_lifetime_rows_are_not_links():
    f = R.route_forest([(0, 1), (1, 2)], [3.0, 0.0], 3)
    assert R.route_lifetime_between(f, 0, 2) == 0.0
    assert f.tree.tolist() == [[0, 1]] and f.links.neighbour.size == 2


# --------------------------------------------------------------------------- forest

def test_forest_is_kruskal_with_stable_ties():
    rng = np.random.default_rng(6)
    for _ in range(20):
        n = int(rng.integers(2, 40))
        w = random_graph(rng, n, rng.uniform(0.05, 0.5), values=(1.0, 2.0, 3.0), p_inf=0.2)
        pairs, life = coo(w, rng)
        f = R.route_forest(pairs, life, n)
        rows = kruskal_stable(pairs, life, n)
        expect = np.sort(pairs[rows], axis=1) if rows else np.zeros((0, 2), int)
        np.testing.assert_array_equal(f.tree, expect)
        np.testing.assert_array_equal(f.tree_lifetime, life[rows])
        g = nx.Graph()
        g.add_nodes_from(range(n))
        g.add_weighted_edges_from((int(a), int(b), float(x)) for (a, b), x in zip(pairs, life))
        mst = sorted(d["weight"] for *_, d in nx.maximum_spanning_tree(g).edges(data=True))
        assert sorted(f.tree_lifetime.tolist()) == mst
        comps = sorted(nx.connected_components(g), key=min)
        for c, members in enumerate(comps):
            assert set(np.flatnonzero(f.component == c).tolist()) == members
        np.testing.assert_array_equal(f.order[f.position], np.arange(n))


def test_ties_by_row_order():
    f = R.route_forest([(0, 1), (1, 2), (0, 2)], [5.0, 5.0, 5.0], 3)
    assert f.tree.tolist() == [[0, 1], [1, 2]]
    f = R.route_forest([(2, 0), (1, 2), (0, 1)], [5.0, 5.0, 5.0], 3)
    assert f.tree.tolist() == [[0, 2], [1, 2]]


def test_sparse_table_is_range_minimum():
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 31, 32, 33, 100):
        gap = rng.choice([0.0, 1.0, 2.0, INF], n)
        table = forest._sparse_table(gap)
        for lev in range(table.shape[0]):
            for k in range(n):
                assert table[lev, k] == gap[k:k + 2 ** lev].min()


# --------------------------------------------------------------------------- edge cases

def test_empty_and_tiny():
    f = R.route_forest(np.zeros((0, 2), int), np.zeros(0), 0)
    assert f.order.size == 0 and f.tree.shape == (0, 2)
    assert R.route_lifetime_between(f, np.zeros(0, int), np.zeros(0, int)).shape == (0,)
    with pytest.raises(ValueError, match="^src:"):
        R.route_lifetimes_from(f, 0)
    f = R.route_forest([], [], 1)
    assert R.route_lifetime_between(f, 0, 0) == INF
    assert R.forest_route(f, 0, 0)[1] == INF
    np.testing.assert_array_equal(R.route_lifetimes_from(f, 0), [INF])
    f = R.route_forest([(1, 0)], [2.5], 2)
    assert R.route_lifetime_between(f, [0, 1, 0], [1, 0, 0]).tolist() == [2.5, 2.5, INF]
    assert list(R.forest_route(f, 1, 0)[0]) == [1, 0]


def test_dtypes():
    f = R.route_forest([(0, 1)], np.array([1.5], np.float32), 2)
    assert f.gap.dtype == np.float32 and f.tree_lifetime.dtype == np.float32
    assert R.route_lifetime_between(f, np.array([0]), np.array([1])).dtype == np.float32
    assert R.route_lifetimes_from(f, 0).dtype == np.float32
    f = R.route_forest(np.array([(0, 1)], np.int32), np.array([3]), np.int64(2))
    assert f.gap.dtype == np.float64 and R.route_lifetime_between(f, 0, 1) == 3.0
    x = 1.0 + 1e-12                                   # float64 kept exactly
    f = R.route_forest([(0, 1), (1, 2)], [x, 2.0], 3)
    assert R.route_lifetime_between(f, 0, 2) == x


def test_orientation_and_row_order_do_not_matter():
    rng = np.random.default_rng(8)
    w = geometric_graph(rng, 80)
    ref = fw_maxmin(w)
    ids = np.arange(80)
    for _ in range(3):
        f = R.route_forest(*coo(w, rng), 80)
        np.testing.assert_array_equal(R.route_lifetime_between(f, ids[:, None], ids), ref)
        assert list(R.forest_route(f, 3, 71)[0]) == list(R.widest_route(w, 3, 71)[0])


# --------------------------------------------------------------------------- bad input

GOOD = ([(0, 1), (1, 2)], [1.0, 2.0], 3)

BAD_INPUT = [
    (([0, 1], [1.0], 3), "^pairs:.*shape"),
    (([(0, 1, 2)], [1.0], 3), "^pairs:.*shape"),
    ((np.zeros((1, 2, 1), int), [1.0], 3), "^pairs:.*shape"),
    (([(0.0, 1.0)], [1.0], 3), "^pairs:.*integer"),
    (([(True, False)], [1.0], 3), "^pairs:.*integer"),
    (([("a", "b")], [1.0], 3), "^pairs:.*integer"),
    (([(0, 3)], [1.0], 3), "^pairs:.*must be in"),
    (([(-1, 1)], [1.0], 3), "^pairs:.*must be in"),
    (([(1, 1)], [1.0], 3), "^pairs:.*itself"),
    (([(0, 1), (1, 0)], [1.0, 2.0], 3), "^pairs:.*more than once"),
    (([(0, 1), (2, 1), (0, 1)], [1.0, 2.0, 3.0], 3), r"^pairs:.*\(0, 1\).*more than once"),
    (([(0, 1)], [1.0, 2.0], 3), "^lifetimes:.*shape"),
    (([(0, 1)], [[1.0]], 3), "^lifetimes:.*shape"),
    (([(0, 1)], [np.nan], 3), "^lifetimes:.*NaN"),
    (([(0, 1)], [-1.0], 3), "^lifetimes:.*>= 0"),
    (([(0, 1)], [-INF], 3), "^lifetimes:"),
    (([(0, 1)], [1 + 1j], 3), "^lifetimes:.*real"),
    (([(0, 1)], ["a"], 3), "^lifetimes:.*real"),
    (([(0, 1)], [1.0], -1), "^n_uavs:"),
    (([(0, 1)], [1.0], 2.0), "^n_uavs:"),
    (([(0, 1)], [1.0], True), "^n_uavs:"),
]


@pytest.mark.parametrize("args,msg", BAD_INPUT)
def test_bad_input_raises(args, msg):
    with pytest.raises(ValueError, match=msg):
        R.route_forest(*args)


@pytest.mark.parametrize("src,dst,name", [(3, 0, "src"), (-1, 0, "src"), (0, 3, "dst"),
                                          (0.0, 1, "src"), (True, 1, "src"), ("1", 0, "src")])
def test_bad_node_raises(src, dst, name):
    f = R.route_forest(*GOOD)
    with pytest.raises(ValueError, match=f"^{name}:"):
        R.forest_route(f, src, dst)
    with pytest.raises(ValueError, match=f"^{name}:"):
        R.route_lifetime_between(f, np.array([src]) if name == "src" else 0,
                                 np.array([dst]) if name == "dst" else 0)
    if name == "src":
        with pytest.raises(ValueError, match="^src:"):
            R.route_lifetimes_from(f, src)


def test_not_a_forest_raises():
    for call in (R.route_lifetime_between, R.forest_route):
        with pytest.raises(ValueError, match="^forest:"):
            call((np.arange(3),), 0, 1)
    with pytest.raises(ValueError, match="^forest:"):
        R.route_lifetimes_from(None, 0)


def test_merge_order_ties_by_row():
    w = np.array([2.0, INF, 2.0, 1.0, INF, 2.0, 0.5])
    assert forest.merge_order(w).tolist() == [1, 4, 0, 2, 5, 3, 6]
    rng = np.random.default_rng(9)
    w = rng.choice([1.0, 2.0, 3.0, INF], 5000)
    np.testing.assert_array_equal(forest.merge_order(w), np.argsort(-w, kind="stable"))
    assert list(itertools.islice(forest.merge_order(np.zeros(0)), 1)) == []
