"""The link-interval prefilter (:mod:`llt_jax.engine.windows`) and the straight/straight
closed form (:func:`llt_jax.engine.crossings.straight_pieces`), against brute force.

References are written differently from the engine: pieces by scanning every UAV's
segment starts per time, sphere pairs by an all-pairs distance test, straight pieces by
``np.roots`` on the quadratic and sampled distances.
"""

import jax.numpy as jnp
import numpy as np
import pytest

from llt_jax.engine.crossings import host_straight_pieces, straight_pieces
from llt_jax.engine.windows import holding_pieces, sphere_pairs, window_pieces


def segment_at(start_row, t):
    """The segment holding at t: the last start <= t (segment 0 before the first)."""
    return max(int(np.sum(start_row <= t)) - 1, 0)


def random_starts(rng, n, s, edges):
    """(N, S) segment starts with changes inside windows, on edges, and coinciding."""
    t_s, t_e = edges[0], edges[-1]
    start = np.full((n, s), np.inf)
    for u in range(n):
        k = int(rng.integers(1, s + 1))
        inner = rng.uniform(t_s, t_e, k - 1)
        if k > 2:
            inner[0] = edges[int(rng.integers(1, edges.shape[0] - 1))] if edges.shape[0] > 2 \
                else inner[0]
            inner[1] = inner[0] if rng.random() < 0.5 else inner[1]
        start[u, :k] = np.sort(np.r_[t_s - rng.uniform(0, 5), inner])
    return start


@pytest.mark.parametrize("k", [1, 3])
def test_pieces_and_holding_piece_against_a_scan(k):
    rng = np.random.default_rng(k)
    edges = np.linspace(10.0, 70.0, k + 1)
    start = random_starts(rng, 6, 5, edges)
    pieces = window_pieces(start, edges)
    first = pieces.first.copy()
    for u in range(6):
        for w in range(k):
            lo, c = pieces.first[u, w], pieces.count[u, w]
            assert c >= 1 and np.all(pieces.uav[lo:lo + c] == u)
            a, b = pieces.a[lo:lo + c], pieces.b[lo:lo + c]
            # the pieces tile the window in time order
            assert a[0] == edges[w] and b[-1] == edges[w + 1]
            np.testing.assert_array_equal(a[1:], b[:-1])
            for q in range(lo, lo + c):
                if pieces.b[q] > pieces.a[q]:   # each piece flies the segment holding in it
                    mid = 0.5 * (pieces.a[q] + pieces.b[q])
                    assert pieces.seg[q] == segment_at(start[u], mid)
    times = edges[:-1] + rng.uniform(0, 1, k) * np.diff(edges)
    held = holding_pieces(pieces, times)
    np.testing.assert_array_equal(pieces.first, first)      # the pieces are not written
    assert held.shape == (k, 6)
    for w in range(k):
        for u in range(6):
            q = held[w, u]
            assert pieces.uav[q] == u and pieces.window[q] == w
            assert pieces.a[q] <= times[w] <= pieces.b[q]
            assert pieces.seg[q] == segment_at(start[u], times[w])


@pytest.mark.parametrize("per_uav", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_sphere_pairs_equal_all_pairs(per_uav, seed):
    rng = np.random.default_rng(seed)
    c_n, n = 3, 60
    centers = rng.uniform(0, 3000.0, (c_n, n, 3)) * np.array([1.0, 1.0, 0.1])
    radii = rng.uniform(0.0, 150.0, (c_n, n))
    ranges = rng.uniform(100.0, 400.0, n) if per_uav else np.full(n, 300.0)
    slack = 1e-3
    kk, i, j = sphere_pairs(centers, radii, ranges, slack)
    assert np.all(i < j) and np.all(np.diff(kk) >= 0)       # window by window
    got = kk * n * n + i * n + j
    assert np.unique(got).size == got.size                  # each pair once per window
    want = []
    for w in range(c_n):
        d = np.linalg.norm(centers[w][:, None] - centers[w][None], axis=-1)
        lim = np.minimum(ranges[:, None], ranges[None]) + radii[w][:, None] + radii[w][None] \
            + slack
        a, b = np.nonzero(np.triu(d < lim, 1))
        want.append(w * n * n + a * n + b)
    want = np.concatenate(want)
    assert want.size > 30
    np.testing.assert_array_equal(np.sort(got), np.sort(want))


def test_straight_pieces_numpy_and_jax_agree_with_roots():
    rng = np.random.default_rng(3)
    e = 400
    D0 = rng.uniform(-900.0, 900.0, (3, e))
    W = rng.uniform(-40.0, 40.0, (3, e))
    W[:, :20] = 0.0                                   # hovering pairs: constant distance
    r = np.full(e, 500.0)
    length = rng.uniform(1.0, 60.0, e)
    host = straight_pieces(D0, W, r, length, xp=np)
    dev = straight_pieces(jnp.asarray(D0), jnp.asarray(W), jnp.asarray(r),
                          jnp.asarray(length), xp=jnp)
    for x, y in zip(host, dev):                       # one implementation serves both
        np.testing.assert_allclose(x, np.asarray(y), rtol=1e-12, atol=1e-9)
    a, b, has, at_start, at_end = host
    for q in range(e):
        d0, w = D0[:, q], W[:, q]
        inside0 = d0 @ d0 < r[q] ** 2
        assert at_start[q] == inside0
        roots = np.roots([w @ w, 2 * d0 @ w, d0 @ d0 - r[q] ** 2]) if w @ w > 0 else []
        real = sorted(z.real for z in roots if abs(z.imag) < 1e-9)
        if len(real) == 2 and max(real[0], 0.0) < min(real[1], length[q]):
            assert has[q]
            np.testing.assert_allclose([a[q], b[q]], [max(real[0], 0.0), min(real[1],
                                                                            length[q])],
                                       rtol=0, atol=1e-9)
            assert at_end[q] == (real[1] >= length[q])
        else:
            assert has[q] == (inside0 and w @ w == 0)
            if has[q]:
                assert (a[q], b[q]) == (0.0, length[q])
        if has[q]:        # sampled: inside the piece d < r, outside (on the epoch) d >= r
            h = np.linspace(0.0, length[q], 101)
            d = np.linalg.norm(d0[:, None] + w[:, None] * h, axis=0)
            margin = 1e-6 * np.linalg.norm(w) + 1e-9
            assert np.all(d[(h > a[q] + margin) & (h < b[q] - margin)] < r[q])
            assert np.all(d[(h < a[q] - margin) | (h > b[q] + margin)] >= r[q])


def test_host_straight_pieces_are_the_full_closed_form_where_it_has_a_piece():
    """The host form skips the roots of epochs without a piece: at every other epoch it
    gives straight_pieces' floats bit for bit, and it drops no epoch with a piece; edge
    cases included (|D0| = r exactly, D0 . W = 0, W = 0 inside, at and outside the range,
    tangencies, pairs moving apart)."""
    rng = np.random.default_rng(11)
    r = 500.0
    cases = [((r, 0, 0), (-3, 0, 0)), ((r, 0, 0), (3, 0, 0)), ((r, 0, 0), (0, 3, 0)),
             ((r, 0, 0), (0, 0, 0)), ((100, 0, 0), (0, 0, 0)), ((900, 0, 0), (0, 0, 0)),
             ((-900, r, 0), (10, 0, 0)), ((-900, 0, r), (10, 0, 0)), ((0, 0, 0), (0, 0, 0)),
             ((200, 0, 0), (0, 5, 0)), ((900, 0, 0), (-20, 0, 0)), ((900, 0, 0), (20, 0, 0)),
             ((-600, 0, 0), (30, 0, 0)), ((0, 0, 0), (30, 0, 0))]
    d0 = np.array([c[0] for c in cases], float).T
    w = np.array([c[1] for c in cases], float).T
    e = 3000
    D0 = np.concatenate([d0, rng.uniform(-900.0, 900.0, (3, e))], axis=1)
    W = np.concatenate([w, rng.uniform(-40.0, 40.0, (3, e))], axis=1)
    W[:, -50:] = 0.0
    length = rng.uniform(0.5, 80.0, D0.shape[1])
    length[:len(cases)] = 120.0                      # tangencies at t = 90 s
    ranges = np.full(D0.shape[1], r)
    for rr in (ranges, r):                               # per epoch or one scalar
        a, b, has, at_start, at_end = straight_pieces(D0, W, rr, length, xp=np)
        rows, ha, hb, hs, he = host_straight_pieces(D0, W, rr, length)
        want = np.flatnonzero(has)
        assert want.size > 300 and want.size < D0.shape[1] - 300
        np.testing.assert_array_equal(rows, want)
        for got, full in ((ha, a), (hb, b), (hs, at_start), (he, at_end)):
            assert got.dtype == full.dtype
            np.testing.assert_array_equal(got, full[want])
            assert np.array_equal(np.signbit(got), np.signbit(full[want]))
    assert set(rows[rows < len(cases)].tolist()) == {0, 4, 8, 9, 10, 12, 13}
