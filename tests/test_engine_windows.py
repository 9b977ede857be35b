"""llt_jax.engine.windows: pieces, bounding spheres and the strip sweep, by brute force.

* ``window_pieces``: per UAV and window the pieces tile the window in order, no segment
  change falls inside a piece, and each piece carries the segment holding on it (the
  last start <= its middle, segment 0 before the first start).
* ``sphere_radii``: every position sampled on a piece (reference motion, centre/angle
  form) lies within the radius of its window's sphere.
* ``sphere_pairs``: exactly the pairs of a double loop over every window, each once.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import engine_cases as cases
import reference as ref
from llt_jax.engine.windows import sphere_pairs, sphere_radii, window_pieces


def random_plan_starts(rng, n, s, edges):
    """(n, s) increasing segment starts around the window, with padding +inf, changes
    before the window, on its edges, coincident ones and segment 0 starting late."""
    span = edges[-1] - edges[0]
    start = np.sort(rng.uniform(edges[0] - 0.3 * span, edges[-1] + 0.3 * span, (n, s)), axis=1)
    start[:, 0] = np.where(rng.random(n) < 0.8, edges[0] - 1.0, start[:, 0])
    on_edge = rng.random((n, s)) < 0.1
    start = np.where(on_edge, rng.choice(edges, (n, s)), start)
    start[:, 1:] = np.where(rng.random((n, s - 1)) < 0.1, start[:, :-1], start[:, 1:])
    start = np.sort(start, axis=1)
    pad = rng.integers(0, s, n)
    start[np.arange(s)[None, :] > pad[:, None]] = np.inf
    return start


def holding(start_i, t):
    """Segment holding at t: the last start <= t (0 before the first)."""
    return max(int(np.sum(start_i <= t)) - 1, 0)


def check_pieces(start, edges):
    pc = window_pieces(start, edges)
    n, k = start.shape[0], edges.size - 1
    assert pc.first.shape == pc.count.shape == (n, k)
    assert np.all(pc.count >= 1)
    order = np.lexsort((pc.a, pc.uav))
    np.testing.assert_array_equal(order, np.arange(pc.a.size))    # sorted by (uav, time)
    for i in range(n):
        inside = start[i, 1:][(start[i, 1:] > edges[0]) & (start[i, 1:] < edges[-1])]
        for w in range(k):
            sl = slice(pc.first[i, w], pc.first[i, w] + pc.count[i, w])
            a, b = pc.a[sl], pc.b[sl]
            assert np.all(pc.uav[sl] == i) and np.all(pc.window[sl] == w)
            assert a[0] == edges[w] and b[-1] == edges[w + 1]
            np.testing.assert_array_equal(a[1:], b[:-1])
            assert np.all(a <= b)
            # cut at every change inside; a change on an edge may add a zero-length piece
            cuts = set(a[1:].tolist())
            assert set(inside[(inside > edges[w]) & (inside < edges[w + 1])].tolist()) <= cuts
            assert cuts <= set(inside[(inside >= edges[w]) & (inside <= edges[w + 1])].tolist())
            for ap, bp, sg in zip(a, b, pc.seg[sl]):
                if bp > ap:
                    assert sg == holding(start[i], 0.5 * (ap + bp)), (i, w, ap, bp, sg)
                assert 0 <= sg < start.shape[1]
    assert pc.a.size == pc.count.sum()
    return pc


@pytest.mark.parametrize("seed", range(4))
def test_window_pieces(seed):
    rng = np.random.default_rng(seed)
    edges = np.cumsum(np.r_[rng.uniform(0, 50), rng.uniform(1.0, 30.0, 1 + seed)])
    check_pieces(random_plan_starts(rng, 12, 5, edges), edges)


@given(seed=st.integers(0, 2 ** 31 - 1), n=st.integers(1, 8), s=st.integers(1, 6),
       k=st.integers(1, 5))
def test_window_pieces_property(seed, n, s, k):
    rng = np.random.default_rng(seed)
    edges = np.cumsum(np.r_[rng.uniform(-10, 10), rng.uniform(0.5, 20.0, k)])
    check_pieces(random_plan_starts(rng, n, s, edges), edges)


def piece_motions(rng, pc):
    """A random reference motion (straight or arc, climbing) per piece."""
    out = []
    for _ in range(pc.a.size):
        p = rng.uniform(-500.0, 500.0, 3)
        kind = rng.choice(["S", "A", "H"])
        climb = float(rng.uniform(-3.0, 3.0))
        if kind == "A":
            out.append(cases.arc(rng, p, radius=rng.uniform(20.0, 400.0), climb=climb))
        else:
            out.append(cases.straight(rng, p, 0.0 if kind == "H" else None, climb))
    return out


@pytest.mark.parametrize("seed", range(3))
def test_sphere_radii_bound_sampled_positions(seed):
    rng = np.random.default_rng(10 + seed)
    edges = np.cumsum(np.r_[0.0, rng.uniform(5.0, 60.0, 3)])
    start = random_plan_starts(rng, 6, 4, edges)
    pc = window_pieces(start, edges)
    motions = piece_motions(rng, pc)
    pa = np.array([ref.positions(u, [a])[0] for u, a in zip(motions, pc.a)])
    pb = np.array([ref.positions(u, [b])[0] for u, b in zip(motions, pc.b)])
    curved = np.array([u["state"] != 0 for u in motions])
    speed = np.array([math.hypot(u["speed"], u["climb_rate"]) for u in motions])
    k, n = edges.size - 1, start.shape[0]
    centers = rng.uniform(-600.0, 600.0, (k, n, 3))
    radii = sphere_radii(pc, centers, pa, pb, curved, speed)
    assert radii.shape == (k, n)
    for p, u in enumerate(motions):
        t = np.linspace(pc.a[p], pc.b[p], 400)
        far = np.linalg.norm(ref.positions(u, t) - centers[pc.window[p], pc.uav[p]], axis=1)
        assert far.max() <= radii[pc.window[p], pc.uav[p]] * (1 + 1e-12) + 1e-9, p


def brute_pairs(centers, radii, ranges, slack):
    """(window, i, j) with |c_i - c_j| < min(r_i, r_j) + R_i + R_j + slack, and those
    within 1e-9 relative of the limit (either answer is right there)."""
    want, edge = set(), set()
    c_n, n = radii.shape
    for w in range(c_n):
        for i in range(n):
            d = np.sqrt(np.sum((centers[w, i + 1:] - centers[w, i]) ** 2, axis=1))
            lim = np.minimum(ranges[i], ranges[i + 1:]) + radii[w, i] + radii[w, i + 1:] + slack
            for j in np.flatnonzero(d < lim):
                want.add((w, i, i + 1 + int(j)))
            for j in np.flatnonzero(np.abs(d - lim) <= 1e-9 * lim):
                edge.add((w, i, i + 1 + int(j)))
    return want, edge


def check_sphere_pairs(centers, radii, ranges, slack, strips):
    w, i, j = sphere_pairs(centers, radii, ranges, slack, strips)
    assert np.all(i < j) and np.all((0 <= w) & (w < radii.shape[0]))
    got = list(zip(w.tolist(), i.tolist(), j.tolist()))
    assert len(set(got)) == len(got)                     # each pair once
    want, edge = brute_pairs(centers, radii, ranges, slack)
    assert set(got) - edge == want - edge
    return len(want)


@pytest.mark.parametrize("strips", [1, 2, 3])
@pytest.mark.parametrize("per_uav", [False, True])
def test_sphere_pairs_vs_brute_force(strips, per_uav):
    rng = np.random.default_rng(strips + 10 * per_uav)
    c_n, n = 3, 150
    centers = rng.uniform(0.0, 6000.0, (c_n, n, 3)) * np.array([1.0, 1.0, 0.05])
    centers[1, :40] = rng.normal(3000.0, 50.0, (40, 3))       # a clump in one window
    radii = rng.uniform(0.0, 300.0, (c_n, n))
    radii[2] = 0.0                                           # points
    ranges = rng.uniform(300.0, 900.0, n) if per_uav else np.full(n, 700.0)
    assert check_sphere_pairs(centers, radii, ranges, 3.0, strips) > 50


@pytest.mark.parametrize("grid", [0, 1, 16])
def test_sphere_pairs_by_cell_grid_or_binary_search(grid, monkeypatch):
    # GRID_CELLS = 0: no grid (binary searches in the sorted keys); 1: a grid capped far
    # coarser than the strips (many UAVs per cell); 16: the default. The same pairs as a
    # double loop, and the same lists, whatever the lookup
    monkeypatch.setattr("llt_jax.engine.windows.GRID_CELLS", grid)
    rng = np.random.default_rng(5)
    c_n, n = 2, 200
    centers = rng.uniform(0.0, 9000.0, (c_n, n, 3)) * np.array([1.0, 1.0, 0.03])
    centers[1, :30, 0] = 4500.0 + rng.uniform(0, 1e-6, 30)     # on one x, cell edges
    radii = rng.uniform(0.0, 200.0, (c_n, n))
    ranges = np.full(n, 600.0)
    assert check_sphere_pairs(centers, radii, ranges, 0.01, 2) > 100
    got = sphere_pairs(centers, radii, ranges, 0.01)
    monkeypatch.setattr("llt_jax.engine.windows.GRID_CELLS", 0)
    other = sphere_pairs(centers, radii, ranges, 0.01)
    key = [np.lexsort((x[2], x[1], x[0])) for x in (got, other)]
    for a, b in zip(got, other):
        np.testing.assert_array_equal(a[key[0]], b[key[1]])


@given(seed=st.integers(0, 2 ** 31 - 1), n=st.integers(2, 40), c_n=st.integers(1, 3),
       strips=st.integers(1, 4), spread=st.floats(10.0, 1e5), slack=st.floats(0.0, 50.0),
       per_uav=st.booleans())
def test_sphere_pairs_property(seed, n, c_n, strips, spread, slack, per_uav):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-spread, spread, (c_n, n, 3))
    radii = rng.uniform(0.0, 0.2 * spread, (c_n, n)) * (rng.random((c_n, n)) < 0.8)
    ranges = rng.uniform(0.05, 0.5, n) * spread if per_uav else np.full(n, 0.3 * spread)
    check_sphere_pairs(centers, radii, ranges, slack, strips)


@given(counts=st.lists(st.integers(0, 5), max_size=60))
def test_owner_index_is_repeat(counts):
    # the sweep's GIL-free np.repeat(arange, counts): zeros anywhere, leading and trailing
    from llt_jax.batching import owner_index

    c = np.array(counts, np.int64)
    got = owner_index(c)
    np.testing.assert_array_equal(got, np.repeat(np.arange(c.size), c))
    assert got.dtype.kind == "i"


@given(counts=st.lists(st.integers(0, 5), max_size=60), data=st.data())
def test_run_positions_and_spans_against_python(counts, data):
    # the flat-run helpers every module shares: positions within each run, and the
    # index spans lo[i] .. lo[i] + counts[i] - 1 end to end (zero-length runs anywhere)
    from llt_jax.batching import run_positions, spans

    c = np.array(counts, np.int64)
    lo = np.array(data.draw(st.lists(st.integers(-50, 50), min_size=c.size,
                                     max_size=c.size)), np.int64)
    want_pos = [k for n in counts for k in range(n)]
    want_span = [a + k for a, n in zip(lo.tolist(), counts) for k in range(n)]
    np.testing.assert_array_equal(run_positions(c), np.array(want_pos, np.int64))
    np.testing.assert_array_equal(spans(lo, c), np.array(want_span, np.int64))
    assert run_positions(c).dtype == np.int64 and spans(lo, c).dtype == np.int64
