"""Max-min routes against brute force.

References written here in NumPy/Python, independent of the engine:
(max, min) Floyd-Warshall for all-pairs lifetimes, exhaustive enumeration of
simple paths for (lifetime, fewest hops), and breadth-first search over the
links at or above each destination's threshold for larger graphs.
"""

import argparse
import itertools
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import llt_jax as R
from llt_jax.cli import routes as routes_cli
from llt_jax.routing import dense

INF = math.inf


# --------------------------------------------------------------------------- references

def fw_maxmin(w):
    """(max, min) Floyd-Warshall: O(N^3). Diagonal inf, 0 where no route."""
    b = np.array(w, dtype=float, copy=True)
    np.fill_diagonal(b, INF)
    for k in range(len(b)):
        b = np.maximum(b, np.minimum(b[:, [k]], b[[k], :]))
    return b


def all_simple_paths(w, s, d):
    """Every simple path s..d over links with LLT > 0 (s == d gives [s])."""
    n = len(w)
    out = []

    def walk(path, seen):
        u = path[-1]
        if u == d:
            out.append(list(path))
            return
        for v in range(n):
            if v not in seen and v != u and w[u][v] > 0:
                seen.add(v)
                path.append(v)
                walk(path, seen)
                path.pop()
                seen.discard(v)

    walk([s], {s})
    return out


def path_life(w, p):
    return min((w[a][b] for a, b in zip(p, p[1:])), default=INF)


def brute_best(w, s, d):
    """(lifetime, fewest hops, set of optimal routes) by enumeration; (0, None, {}) if none."""
    paths = all_simple_paths(w, s, d)
    if not paths:
        return 0.0, None, set()
    life = max(path_life(w, p) for p in paths)
    best = [p for p in paths if path_life(w, p) == life]
    hops = min(len(p) - 1 for p in best)
    return life, hops, {tuple(p) for p in best if len(p) - 1 == hops}


def bfs_hops(w, s, d, t):
    """Fewest hops s..d over links with LLT >= t (and > 0); None if unreachable."""
    n = len(w)
    dist = {s: 0}
    frontier = [s]
    while frontier:
        nxt = []
        for u in frontier:
            for v in range(n):
                if v not in dist and v != u and w[u][v] > 0 and w[u][v] >= t:
                    dist[v] = dist[u] + 1
                    nxt.append(v)
        frontier = nxt
    return dist.get(d)


def random_graph(rng, n, p=0.5, values=(1.0, 2.0, 3.0), p_inf=0.1):
    """Symmetric LLT matrix with few distinct values (many ties), some inf, diag inf."""
    w = np.zeros((n, n))
    for i, j in itertools.combinations(range(n), 2):
        if rng.random() < p:
            w[i, j] = w[j, i] = INF if rng.random() < p_inf else rng.choice(values)
    np.fill_diagonal(w, INF)
    return w


def geometric_graph(rng, n, k=6.0, mean=60.0, p_inf=0.05):
    """Random geometric graph (about k neighbours), exponential LLT, some inf."""
    pts = rng.random((n, 2))
    r = math.sqrt(k / (math.pi * n))
    near = np.linalg.norm(pts[:, None] - pts[None], axis=-1) < r
    vals = rng.exponential(mean, (n, n))
    vals[rng.random((n, n)) < p_inf] = INF
    vals = np.triu(vals, 1)
    vals = vals + vals.T
    w = np.where(near, vals, 0.0)
    np.fill_diagonal(w, INF)
    return w


def check_route(w, route, s, d, life, hops):
    """route is a simple path s..d of the given hops whose weakest link is life."""
    route = list(route)
    assert route[0] == s and route[-1] == d
    assert len(set(route)) == len(route)
    assert len(route) - 1 == hops
    assert all(w[a][b] > 0 for a, b in zip(route, route[1:]))
    assert path_life(w, route) == life


# --------------------------------------------------------------------------- all pairs

@pytest.mark.parametrize("n", [2, 5, 8])
def test_route_lifetimes_match_floyd_warshall(n):
    rng = np.random.default_rng(n)
    for p in (0.2, 0.5, 0.9):
        for _ in range(6):
            w = random_graph(rng, n, p)
            got = np.asarray(R.route_lifetimes(w))
            np.testing.assert_array_equal(got, fw_maxmin(w))


def test_route_lifetimes_float32_with_ties():
    rng = np.random.default_rng(11)        # float32 takes the top_k path of Prim
    for n in (8, 64):
        for p in (0.05, 0.3):
            w = random_graph(rng, n, p).astype(np.float32)
            got = np.asarray(R.route_lifetimes(w))
            assert got.dtype == np.float32
            np.testing.assert_array_equal(got, fw_maxmin(w))


def test_route_lifetimes_match_floyd_warshall_geometric():
    rng = np.random.default_rng(1)
    for n in (64, 129):      # one fill block exactly; three blocks with padding
        w = geometric_graph(rng, n)
        got = np.asarray(R.route_lifetimes(w))
        np.testing.assert_array_equal(got, fw_maxmin(w))
        np.testing.assert_array_equal(got, got.T)


def test_disconnected_components_give_zero():
    w = np.zeros((6, 6))
    w[0, 1] = w[1, 0] = 5.0
    w[1, 2] = w[2, 1] = 3.0
    w[3, 4] = w[4, 3] = INF          # second component; node 5 alone
    got = np.asarray(R.route_lifetimes(w))
    np.testing.assert_array_equal(got, fw_maxmin(w))
    assert got[0, 3] == got[2, 4] == got[5, 0] == 0.0
    assert got[3, 4] == INF and got[0, 2] == 3.0
    assert np.all(np.diag(got) == INF)
    route, life = R.widest_route(w, 0, 4)
    assert route.size == 0 and route.dtype == np.int64 and life == 0.0
    sr = R.widest_routes_from(w, 5)
    assert list(sr.hops) == [-1, -1, -1, -1, -1, 0]
    assert list(sr.lifetime) == [0, 0, 0, 0, 0, INF]
    assert R.route_from_predecessors(sr.pred, 5, 0).size == 0


def test_many_components_across_fill_blocks():
    rng = np.random.default_rng(2)
    w = random_graph(rng, 129, p=0.012, values=(1.0, 2.0, 4.0))
    got = np.asarray(R.route_lifetimes(w))
    np.testing.assert_array_equal(got, fw_maxmin(w))
    assert np.count_nonzero(got == 0) > 0


def test_no_links_at_all():
    w = np.zeros((4, 4))
    expect = np.where(np.eye(4, dtype=bool), INF, 0.0)
    np.testing.assert_array_equal(np.asarray(R.route_lifetimes(w)), expect)


def test_equal_llt_everywhere_direct_links_win():
    n = 6
    w = np.full((n, n), 7.5)
    np.fill_diagonal(w, 0.0)          # diagonal is ignored
    got = np.asarray(R.route_lifetimes(w))
    np.testing.assert_array_equal(got, np.where(np.eye(n, dtype=bool), INF, 7.5))
    for s, d in [(0, 5), (3, 1), (4, 2)]:
        route, life = R.widest_route(w, s, d)
        assert list(route) == [s, d] and life == 7.5
    sr = R.widest_routes_from(w, 2)
    assert list(sr.hops) == [1, 1, 0, 1, 1, 1]


def test_single_node():
    for w in ([[INF]], [[0.0]], np.array([[3.0]])):
        np.testing.assert_array_equal(np.asarray(R.route_lifetimes(w)), [[INF]])
        route, life = R.widest_route(w, 0, 0)
        assert list(route) == [0] and life == INF
        sr = R.widest_routes_from(w, 0)
        assert list(sr.lifetime) == [INF] and list(sr.hops) == [0]
        assert list(R.route_from_predecessors(sr.pred, 0, 0)) == [0]


def test_empty_matrix():
    assert R.route_lifetimes(np.zeros((0, 0))).shape == (0, 0)


def test_inf_links():
    w = np.zeros((4, 4))
    for a, b in [(0, 1), (1, 2), (2, 3)]:
        w[a, b] = w[b, a] = INF
    w[0, 3] = w[3, 0] = 100.0         # direct but finite
    got = np.asarray(R.route_lifetimes(w))
    assert np.all(got == INF)
    route, life = R.widest_route(w, 0, 3)
    assert list(route) == [0, 1, 2, 3] and life == INF
    w[1, 2] = w[2, 1] = 50.0          # now the direct link is better
    route, life = R.widest_route(w, 0, 3)
    assert list(route) == [0, 3] and life == 100.0


def test_jit_and_validate_off():
    w = geometric_graph(np.random.default_rng(3), 64)
    expect = fw_maxmin(w)
    np.testing.assert_array_equal(np.asarray(jax.jit(R.route_lifetimes)(jnp.asarray(w))), expect)
    np.testing.assert_array_equal(np.asarray(R.route_lifetimes(w, validate=False)), expect)


def _prim_calls(monkeypatch):
    """Count the calls of dense Prim made by route_lifetimes."""
    calls = []
    prim = dense._prim_order_jit

    def spy(x):
        calls.append(x.shape[0])
        return prim(x)

    monkeypatch.setattr(dense, "_prim_order_jit", spy)
    return calls


@pytest.mark.parametrize("force_prim", [False, True])
def test_forest_and_prim_paths_match_floyd_warshall(monkeypatch, force_prim):
    calls = _prim_calls(monkeypatch)
    monkeypatch.setattr(dense, "FOREST_MIN_N", 10**9 if force_prim else 0)
    monkeypatch.setattr(dense, "PRIM_WORD_SHARE", 1.0)
    rng = np.random.default_rng(13)
    cases = [random_graph(rng, n, p) for n in (9, 70) for p in (0.05, 0.3, 0.9)]
    cases += [geometric_graph(rng, 70), np.zeros((9, 9))]
    for w in cases:
        np.testing.assert_array_equal(np.asarray(R.route_lifetimes(w)), fw_maxmin(w))
        w32 = w.astype(np.float32)
        got = R.route_lifetimes(w32)
        assert got.dtype == jnp.float32
        np.testing.assert_array_equal(np.asarray(got), fw_maxmin(w32).astype(np.float32))
    assert len(calls) == (2 * len(cases) if force_prim else 0)
    for w, msg in BAD_MATRICES[3:9]:
        with pytest.raises(ValueError, match=msg):
            R.route_lifetimes(w)
    nudged = _with(_sym(4, 10.0), 0, 1, 10.0 * (1 + 1e-7), sym=False)   # within tolerance
    np.testing.assert_allclose(np.asarray(R.route_lifetimes(nudged)), fw_maxmin(nudged),
                               rtol=1e-6)
    tiny = _with(np.zeros((3, 3)), 0, 1, 5e-7, sym=False)                # within atol of 0
    assert np.asarray(R.route_lifetimes(tiny))[2, 0] == 0.0
    signed = _with(_sym(3, 2.0), 0, 1, -0.0)                             # -0.0: no link
    np.testing.assert_array_equal(np.asarray(R.route_lifetimes(signed)), fw_maxmin(signed))


def test_dense_graph_takes_prim(monkeypatch):
    calls = _prim_calls(monkeypatch)
    rng = np.random.default_rng(14)
    n = 400                                          # a smaller threshold keeps FW quick
    monkeypatch.setattr(dense, "FOREST_MIN_N", n)
    w = rng.choice([1.0, 2.0, 5.0, INF], (n, n))     # half of all pairs linked
    w[rng.random((n, n)) < 0.5] = 0.0
    w = np.triu(w, 1) + np.triu(w, 1).T
    np.testing.assert_array_equal(np.asarray(R.route_lifetimes(w)), fw_maxmin(w))
    assert calls == [n]
    calls.clear()
    sparse = geometric_graph(rng, n)
    np.testing.assert_array_equal(np.asarray(R.route_lifetimes(sparse)), fw_maxmin(sparse))
    assert calls == []
    monkeypatch.setattr(dense, "FOREST_MIN_N", n + 1)                  # now below it
    np.testing.assert_array_equal(np.asarray(R.route_lifetimes(sparse)), fw_maxmin(sparse))
    assert calls == [n]


# --------------------------------------------------------------------------- dtypes

def test_float64_input_keeps_float64():
    w = geometric_graph(np.random.default_rng(4), 64)
    w[0, 1] = w[1, 0] = 1.0 + 1e-12       # not representable in float32
    got = R.route_lifetimes(w)
    assert got.dtype == jnp.float64
    np.testing.assert_array_equal(np.asarray(got), fw_maxmin(w))
    assert R.widest_routes_from(w, 0).lifetime.dtype == np.float64


def test_float32_input_stays_float32_under_x64():
    w = geometric_graph(np.random.default_rng(5), 64).astype(np.float32)
    got = R.route_lifetimes(w)
    assert got.dtype == jnp.float32
    np.testing.assert_array_equal(np.asarray(got), fw_maxmin(w).astype(np.float32))


def test_float32_mode(float32):
    w = geometric_graph(np.random.default_rng(6), 64)      # float64 NumPy input
    got = R.route_lifetimes(w)
    assert got.dtype == jnp.float32
    w32 = w.astype(np.float32)
    np.testing.assert_array_equal(np.asarray(got), fw_maxmin(w32).astype(np.float32))
    s, d = 0, int(np.argmax(np.where(np.isfinite(got[0]), got[0], -1)))
    route, life = R.widest_route(w, s, d)
    assert life == float(got[s, d])
    assert R.route_lifetime(route, w32) == life


def test_integer_and_bool_input():
    w = np.array([[0, 3, 0], [3, 0, 2], [0, 2, 0]])
    np.testing.assert_array_equal(np.asarray(R.route_lifetimes(w)), fw_maxmin(w))
    b = w > 0
    np.testing.assert_array_equal(np.asarray(R.route_lifetimes(b)), fw_maxmin(b.astype(float)))


# --------------------------------------------------------------------------- one pair

def test_widest_route_matches_enumeration():
    rng = np.random.default_rng(7)
    for n in (4, 7):
        for _ in range(8):
            w = random_graph(rng, n, p=rng.uniform(0.25, 0.8))
            for s, d in itertools.product(range(n), repeat=2):
                route, life = R.widest_route(w, s, d)
                blife, bhops, best = brute_best(w, s, d)
                assert life == blife
                if bhops is None:
                    assert route.size == 0 and s != d
                else:
                    assert tuple(route) in best, (w, s, d, route)
                    assert R.route_lifetime(route, w) == life


def test_fewest_hops_win_ties():
    # 0-1-2-3-4 all 5 s; a shortcut 0-5-4 also 5 s; a 9 s detour 0-6-4 broken by a 1 s link.
    w = np.zeros((7, 7))
    for a, b, x in [(0, 1, 5), (1, 2, 5), (2, 3, 5), (3, 4, 5), (0, 5, 5), (5, 4, 5),
                    (0, 6, 9), (6, 4, 1)]:
        w[a, b] = w[b, a] = x
    route, life = R.widest_route(w, 0, 4)
    assert list(route) == [0, 5, 4] and life == 5.0
    # the spanning-tree path (the 5 s chain) has the same lifetime but more hops
    assert R.route_lifetime([0, 1, 2, 3, 4], w) == 5.0


def test_single_source_counterexample_to_one_tree():
    # s=0, x=1, a=2, b=3, y=4: best to x is 0-2-3-1 (10 s), best to y is 0-1-4 (1 s, 2 hops).
    # A (max bottleneck, min hops) label-setting Dijkstra keeps only x's label (10, 3)
    # and would route y as 0-2-3-1-4. No predecessor tree holds both routes.
    w = np.zeros((5, 5))
    for a, b, x in [(0, 1, 1), (0, 2, 10), (2, 3, 10), (3, 1, 10), (1, 4, 1)]:
        w[a, b] = w[b, a] = x
    sr = R.widest_routes_from(w, 0)
    assert list(sr.lifetime) == [INF, 10, 10, 10, 1]
    assert list(sr.hops) == [0, 3, 1, 2, 2]
    assert list(R.route_from_predecessors(sr.pred, 0, 1)) == [0, 2, 3, 1]
    assert list(R.route_from_predecessors(sr.pred, 0, 4)) == [0, 1, 4]
    assert list(R.widest_route(w, 0, 4)[0]) == [0, 1, 4]


# --------------------------------------------------------------------------- one source

def test_widest_routes_from_matches_enumeration():
    rng = np.random.default_rng(8)
    for n in (5, 7):
        for _ in range(6):
            w = random_graph(rng, n, p=rng.uniform(0.3, 0.8))
            for s in range(n):
                sr = R.widest_routes_from(w, s)
                for d in range(n):
                    blife, bhops, best = brute_best(w, s, d)
                    assert sr.lifetime[d] == blife
                    assert sr.hops[d] == (-1 if bhops is None else bhops)
                    route = R.route_from_predecessors(sr.pred, s, d)
                    if bhops is None:
                        assert route.size == 0
                    else:
                        assert tuple(route) in best
                        pair_route, _ = R.widest_route(w, s, d)
                        assert list(route) == list(pair_route)


def test_widest_routes_from_geometric_against_bfs():
    rng = np.random.default_rng(9)
    w = geometric_graph(rng, 64, k=5.0)
    b = fw_maxmin(w)
    for s in (0, 17, 42):
        sr = R.widest_routes_from(w, s)
        np.testing.assert_array_equal(sr.lifetime, b[s])
        for d in range(len(w)):
            h = bfs_hops(w, s, d, b[s, d]) if b[s, d] > 0 else None
            assert sr.hops[d] == (-1 if h is None else h)
            route = R.route_from_predecessors(sr.pred, s, d)
            if h is not None:
                check_route(w, route, s, d, b[s, d], h)
        for d in rng.integers(0, len(w), 5):
            route, life = R.widest_route(w, s, int(d))
            assert life == b[s, d]
            assert list(route) == list(R.route_from_predecessors(sr.pred, s, int(d)))


def test_route_from_predecessors_1d_and_errors():
    pred = np.array([-1, 0, 1, -1])
    assert list(R.route_from_predecessors(pred, 0, 2)) == [0, 1, 2]
    assert R.route_from_predecessors(pred, 0, 3).size == 0
    with pytest.raises(ValueError, match="cycle"):
        R.route_from_predecessors(np.array([-1, 2, 1]), 0, 2)
    with pytest.raises(ValueError, match="pred"):
        R.route_from_predecessors(np.zeros((2, 3), int), 0, 1)
    with pytest.raises(ValueError, match="dst"):
        R.route_from_predecessors(pred, 0, 4)


# --------------------------------------------------------------------------- one route

def test_route_lifetime_under_new_matrix():
    w = np.zeros((4, 4))
    for a, b, x in [(0, 1, 30), (1, 2, 20), (2, 3, INF)]:
        w[a, b] = w[b, a] = x
    route = [0, 1, 2, 3]
    assert R.route_lifetime(route, w) == 20.0
    later = w.copy()
    later[1, 2] = later[2, 1] = 0.0           # link 1-2 has gone
    assert R.route_lifetime(route, later) == 0.0
    later[1, 2] = later[2, 1] = 4.5
    assert R.route_lifetime(np.array(route), later) == 4.5
    assert R.route_lifetime([2, 3], w) == INF
    assert R.route_lifetime([3], w) == INF
    assert R.route_lifetime([], w) == 0.0
    assert R.route_lifetime([0, 0, 1], w) == 30.0
    with pytest.raises(ValueError, match="route"):
        R.route_lifetime([0, 4], w)
    with pytest.raises(ValueError, match="route"):
        R.route_lifetime([0.5, 1.0], w)
    bad = w.copy()
    bad[0, 1] = np.nan
    with pytest.raises(ValueError, match="llt"):
        R.route_lifetime(route, bad)


# --------------------------------------------------------------------------- bad input

def _sym(n=3, x=1.0):
    w = np.full((n, n), x)
    np.fill_diagonal(w, INF)
    return w


def _with(w, i, j, x, sym=True):
    w = w.copy()
    w[i, j] = x
    if sym:
        w[j, i] = x
    return w


BAD_MATRICES = [
    (np.zeros((2, 3)), "square"),
    (np.zeros(4), "square"),
    (np.zeros((2, 2, 2)), "square"),
    (_with(_sym(), 0, 1, np.nan), "NaN"),
    (_with(_sym(), 0, 1, -1.0), "negative"),
    (_with(_sym(), 2, 2, -1.0), "negative"),
    (_with(_sym(), 0, 1, 2.0, sym=False), "symmetric"),
    (_with(_sym(), 0, 1, INF, sym=False), "symmetric"),
    (_with(_sym(129), 128, 3, 2.0, sym=False), "symmetric"),    # beyond the first tile
    (np.ones((2, 2), complex), "real"),
    ([["a", "b"], ["c", "d"]], "real"),
]


@pytest.mark.parametrize("w,msg", BAD_MATRICES)
def test_bad_matrix_raises(w, msg):
    for call in (lambda: R.route_lifetimes(w), lambda: R.widest_route(w, 0, 1),
                 lambda: R.widest_routes_from(w, 0), lambda: R.validate_llt(w)):
        with pytest.raises(ValueError, match=msg) as e:
            call()
        assert str(e.value).startswith("llt:")


def test_small_asymmetry_within_tolerance_is_accepted():
    w = _with(_sym(4, 10.0), 0, 1, 10.0 * (1 + 1e-7), sym=False)
    assert R.route_lifetimes(w).shape == (4, 4)


def test_asymmetry_within_tolerance_still_routes():
    rng = np.random.default_rng(12)
    w = geometric_graph(rng, 64)
    upper = np.triu_indices(64, 1)
    w[upper] *= 1 + 1e-7 * rng.random(upper[0].size)                  # upper side nudged
    b = np.asarray(R.route_lifetimes(w))
    for s in (0, 33):
        sr = R.widest_routes_from(w, s)
        np.testing.assert_allclose(sr.lifetime, b[s], rtol=1e-6)
        for d in range(0, 64, 4):
            route, life = R.widest_route(w, s, d)
            assert (route.size > 0) == (b[s, d] > 0)
            assert life == pytest.approx(b[s, d], rel=1e-6)
            again = R.route_from_predecessors(sr.pred, s, d)
            assert (again.size > 0) == (b[s, d] > 0)
            if again.size:
                assert R.route_lifetime(again, w) == pytest.approx(b[s, d], rel=1e-6)


@pytest.mark.parametrize("src,dst,name", [(3, 0, "src"), (-1, 0, "src"), (0, 3, "dst"),
                                          (0.0, 1, "src"), (True, 1, "src"),
                                          (np.int64(1), 7, "dst"), ("1", 0, "src")])
def test_bad_node_raises(src, dst, name):
    w = _sym()
    with pytest.raises(ValueError, match=f"^{name}:"):
        R.widest_route(w, src, dst)
    if name == "src":
        with pytest.raises(ValueError, match="^src:"):
            R.widest_routes_from(w, src)


def test_numpy_integer_nodes_accepted():
    w = _sym(4)
    route, life = R.widest_route(w, np.int32(0), np.array(3))
    assert list(route) == [0, 3] and life == 1.0


# --------------------------------------------------------------------------- CLI

def _cli(argv, rows=True):
    """``llt-jax routes`` in-process; ``rows``: the id-less matrices here name UAVs by
    0-based row (``--rows``)."""
    if rows and "--range" not in argv and any(a in argv for a in ("--src", "--dst")):
        argv = [*argv, "--rows"]
    parser = argparse.ArgumentParser(prog="llt-jax")
    sub = parser.add_subparsers(dest="command", required=True)
    routes_cli.add_parser(sub)
    args = parser.parse_args(["routes", *argv])
    return args.func(args)


@pytest.fixture
def llt_file(tmp_path):
    w = np.zeros((5, 5))
    for a, b, x in [(0, 1, 1), (0, 2, 10), (2, 3, 10), (3, 1, 10), (1, 4, 1), (3, 4, INF)]:
        w[a, b] = w[b, a] = x
    path = tmp_path / "llt.npy"
    np.save(path, w)
    return path, w


def test_cli_pair_json(llt_file, capsys):
    path, w = llt_file
    assert _cli([str(path), "--src", "0", "--dst", "4"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"route": ["0", "2", "3", "4"], "lifetime": 10.0, "hops": 3}   # ids: text
    assert _cli([str(path), "--src", "2", "--dst", "2"]) == 0
    assert json.loads(capsys.readouterr().out) == {"route": ["2"], "lifetime": None, "hops": 0}


def test_cli_no_route_json(tmp_path, capsys):
    path = tmp_path / "llt.npy"
    np.save(path, np.zeros((3, 3)))
    assert _cli([str(path), "--src", "0", "--dst", "2"]) == 0
    assert json.loads(capsys.readouterr().out) == {"route": [], "lifetime": 0.0, "hops": None}


def test_cli_single_source_json(llt_file, capsys):
    path, w = llt_file
    assert _cli([str(path), "--src", "0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["src"] == "0"
    by_dst = {r["dst"]: r for r in out["routes"]}
    assert by_dst["1"] == {"dst": "1", "route": ["0", "2", "3", "1"], "lifetime": 10.0,
                         "hops": 3}
    assert by_dst["0"] == {"dst": "0", "route": ["0"], "lifetime": None, "hops": 0}


@pytest.mark.parametrize("suffix", [".npy", ".csv"])
def test_cli_out_writes_matrix(llt_file, tmp_path, capsys, suffix):
    path, w = llt_file
    out = tmp_path / f"routes{suffix}"
    assert _cli([str(path), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    got = np.load(out) if suffix == ".npy" else np.loadtxt(out, delimiter=",")
    np.testing.assert_array_equal(got, fw_maxmin(w))


def test_cli_out_with_pair_keeps_stdout_json(llt_file, tmp_path, capsys):
    path, w = llt_file
    out = tmp_path / "routes.npy"
    assert _cli([str(path), "--src", "1", "--dst", "4", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["lifetime"] == 10.0
    assert "wrote" in captured.err
    assert out.exists()


def test_cli_matrix_csv_input(llt_file, tmp_path, capsys):
    _, w = llt_file
    path = tmp_path / "llt.csv"
    np.savetxt(path, w, delimiter=",")
    assert _cli([str(path), "--src", "0", "--dst", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["route"] == ["0", "2", "3", "1"]


def test_cli_swarm_csv_input(tmp_path, capsys):
    formats = pytest.importorskip("llt_jax")
    import llt_jax

    # three UAVs on a line, 500 m apart, flying the same way: 0-1 and 1-2 linked at 800 m
    swarm = llt_jax.Swarm.create(position=np.array([[0.0, 0, 100], [500, 0, 100], [1000, 0, 100]]),
                                 heading=np.zeros(3), speed=np.full(3, 20.0))
    path = tmp_path / "swarm.csv"
    formats.write_swarm(swarm, path)
    assert _cli([str(path), "--range", "800", "--src", "0", "--dst", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"route": ["0", "1", "2"], "lifetime": None, "hops": 2}   # the file's ids
    with pytest.raises(ValueError, match="range"):
        _cli([str(path), "--src", "0", "--dst", "2"])


@pytest.mark.parametrize("argv,msg", [
    (["--src", "9", "--dst", "0"], "--src"),
    (["--src", "0", "--dst", "-2"], "--dst"),
    (["--dst", "1"], "--dst"),
    ([], "nothing to do"),
    (["--out", "x.txt"], "--out"),
    (["--range", "800", "--src", "0", "--dst", "1"], "--range"),
])
def test_cli_bad_arguments(llt_file, argv, msg):
    path, _ = llt_file
    with pytest.raises(ValueError, match=msg):
        _cli([str(path), *argv])


@pytest.mark.parametrize("w,msg", [(np.zeros((2, 3)), "square"),
                                   (_with(_sym(), 0, 1, -1.0), "negative"),
                                   (_with(_sym(), 0, 1, np.nan), "NaN"),
                                   (_with(_sym(), 0, 1, 5.0, sym=False), "symmetric")])
def test_cli_bad_matrix_names_file(tmp_path, w, msg):
    path = tmp_path / "bad.npy"
    np.save(path, w)
    with pytest.raises(ValueError, match=msg) as e:
        _cli([str(path), "--src", "0", "--dst", "1"])
    assert str(e.value).startswith(str(path))


def test_cli_unknown_suffix(tmp_path):
    path = tmp_path / "llt.txt"
    path.write_text("0")
    with pytest.raises(ValueError, match="npy"):
        _cli([str(path), "--src", "0", "--dst", "0"])


def test_fewest_hop_route_against_unweighted_shortest_paths():
    from scipy.sparse.csgraph import shortest_path

    from llt_jax import fewest_hop_route
    rng = np.random.default_rng(31)
    for n in (2, 9, 40):
        x = np.triu(rng.random((n, n)) < 0.12, 1) * rng.uniform(1, 50, (n, n))
        x = x + x.T
        hops = shortest_path(x > 0, unweighted=True, directed=False)
        for src, dst in [(0, n - 1), (n // 2, 0)]:
            route = fewest_hop_route(x, src, dst)
            if np.isinf(hops[src, dst]):
                assert len(route) == 0
                continue
            assert route[0] == src and route[-1] == dst
            assert len(route) - 1 == hops[src, dst]
            assert all(x[a, b] > 0 for a, b in zip(route[:-1], route[1:]))
