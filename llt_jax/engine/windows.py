"""The link-interval prefilter: time windows, each UAV's pieces and bounding sphere per
window, and the pairs whose spheres come within range (a NumPy strip sweep).

A plan's window [t_s, t_e] is cut into time windows at ``edges``. Within a window a UAV
flies *pieces*: the window cut at the UAV's segment changes, one constant-curvature
motion each. Its bounding sphere has centre c = p(window middle) and a radius that
bounds |p(t) - c| over the window, piece by piece: max(|p(a) - c|, |p(b) - c|) on a
straight piece [a, b] (the distance from a point to a point moving on a line is convex
in t), and (|p(a) - c| + |p(b) - c| + |v| (b - a)) / 2 on an arc (|p(t) - c| grows at
most at |v| from either end).

Two UAVs can be within r of each other during a window only if their spheres are within
r: |c_i - c_j| < r_ij + R_i + R_j. :func:`sphere_pairs` lists those pairs with a strip
sweep per window: UAVs sorted by (strip, x) with strips of height h = w / q, where
w = max r + 2 max R bounds every pair's reach; UAV a scans its own strip forward up to
its own reach rho_a = max r + R_a + max R, and the q strips above it over the x range
+-sqrt(rho_a^2 - dy^2), dy = (m - 1) h + (the top of a's strip - y_a) the least
distance to strip m above. Each pair is listed once. The x ranges are looked up in a
grid of x cells per strip (:data:`CELLS` per h; a stretch of the sorted order per run
of cells), or by binary search where such a grid would exceed :data:`GRID_CELLS` cells
per UAV-window (a swarm sparse over many strips); either gives the slots to test, a
few more than the exact range, and the exact test decides. This is the strip sweep of
:mod:`llt_jax.engine.candidates`, for many windows at once, with per-UAV reach and finer
strips (about half the candidates), in NumPy over a few windows at a time so that its
arrays stay in cache; measured faster than the JAX sweep for this use (its per-slot
binary search dominates there).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..batching import owner_index

__all__ = ["WindowPieces", "window_pieces", "holding_pieces", "sphere_radii", "sphere_pairs",
           "STRIPS", "CELLS", "GRID_CELLS"]

STRIPS = 2   # strips per sweep width
CELLS = 16        # x cells per strip height: the lookups' granularity
GRID_CELLS = 16   # at most this many cells per UAV-window (else binary searches)


class WindowPieces(NamedTuple):
    """Every UAV's pieces: the windows cut at its segment changes, flat, sorted by
    (uav, time). ``first[i, k]`` / ``count[i, k]``: UAV i's pieces in window k."""

    uav: np.ndarray
    seg: np.ndarray
    a: np.ndarray
    b: np.ndarray
    window: np.ndarray
    first: np.ndarray
    count: np.ndarray


def window_pieces(start: np.ndarray, edges: np.ndarray) -> WindowPieces:
    """The pieces of every UAV in every window.

    Args:
      start: (N, S) segment start times of a plan (padding +inf), s.
      edges: (K + 1,) increasing window edges, s; [edges[0], edges[-1]] is the window.

    Returns:
      :class:`WindowPieces`: piece [a, b] of UAV ``uav`` flies segment ``seg`` (the one
      holding at a, as :func:`llt_jax.plan_positions`: segment 0 before the first start).
      Every (UAV, window) has at least one piece; zero-length pieces appear where a
      change falls on an edge or two changes coincide.
    """
    n, s = start.shape
    k = edges.shape[0] - 1
    t_s, t_e = edges[0], edges[-1]
    change = (np.arange(s)[None, :] >= 1) & (start > t_s) & (start < t_e)
    cu, cs = np.nonzero(change)             # by UAV, then in time order
    per_uav = np.bincount(cu, minlength=n)
    sizes = k + 1 + per_uav
    block = np.cumsum(sizes) - sizes
    # merged points of a UAV, in (time, edge before change) order: a change goes after
    # the edges at or before it and the UAV's earlier changes; edges fill the other slots
    tc = start[cu, cs]
    after = np.searchsorted(edges, tc, side="right")      # edges at or before each change
    at = block[cu] + np.arange(cu.shape[0]) - (np.cumsum(per_uav) - per_uav)[cu] + after
    tag = np.zeros(int(sizes.sum()), np.int64)
    tag[at] = 1
    edge = tag == 0
    t = np.empty(tag.shape[0])
    t[at] = tc
    t[edge] = np.tile(edges, n)
    window = np.empty(tag.shape[0], np.int64)   # of an edge: its own; of a change: holding it
    window[at] = after - 1
    window[edge] = np.tile(np.arange(k + 1), n)
    uav = np.repeat(np.arange(n), sizes)
    # segment at each point: the one holding at t_s, plus the changes passed so far
    passed = np.cumsum(tag)
    before = np.where(block > 0, passed[np.maximum(block - 1, 0)], 0)
    seg = np.maximum(np.sum(start <= t_s, axis=1) - 1, 0)[uav] + passed - before[uav]
    keep = np.r_[uav[1:] == uav[:-1], False]          # every point but each UAV's t_e edge
    nxt = np.minimum(np.arange(t.shape[0]) + 1, t.shape[0] - 1)
    pu, pw = uav[keep], window[keep]
    count = np.bincount(pu * k + pw, minlength=n * k).reshape(n, k)
    first = (np.cumsum(count.ravel()) - count.ravel()).reshape(n, k)
    return WindowPieces(pu, seg[keep], t[keep], t[nxt][keep], pw, first, count)


def holding_pieces(pieces: WindowPieces, times) -> np.ndarray:
    """(K, N) index of the piece each UAV flies at ``times[k]`` (a time in window k):
    the last of its pieces in window k that starts at or before it.

    Args:
      pieces: the pieces. times: (K,) s, edges[k] <= times[k] <= edges[k + 1].
    """
    n = pieces.count.shape[0]
    held = pieces.first.T.copy()             # C order, never a view of the pieces
    count = pieces.count.T.ravel()
    multi = np.flatnonzero(count > 1)            # a change in the window: a few
    if multi.size:
        c = count[multi]
        owner = np.repeat(np.arange(multi.size), c)
        p = np.repeat(held.ravel()[multi], c) + np.arange(owner.size) - np.repeat(
            np.cumsum(c) - c, c)
        started = pieces.a[p] <= np.asarray(times)[np.repeat(multi // n, c)]
        flat = held.reshape(-1)
        flat[multi] += np.bincount(owner, weights=started, minlength=multi.size).astype(
            np.int64) - 1
    return held


def sphere_radii(pieces: WindowPieces, centers, pa, pb, curved, speed) -> np.ndarray:
    """(K, N) bounding-sphere radii (module doc).

    Args:
      pieces: the pieces. centers: (K, N, 3) sphere centres, m.
      pa, pb: (P, 3) positions at each piece's ends along its own segment, m.
      curved: (P,) bool, the piece is an arc. speed: (P,) |v| = sqrt(V^2 + vz^2), m/s.
    """
    c = centers[pieces.window, pieces.uav]
    da, db = _distance(pa, c), _distance(pb, c)
    bound = np.where(curved, 0.5 * (da + db + speed * (pieces.b - pieces.a)),
                     np.maximum(da, db))
    radii = np.maximum.reduceat(bound, pieces.first.ravel()).reshape(pieces.count.shape)
    return np.ascontiguousarray(radii.T)


def _distance(p, q):
    """(P,) |p - q| of (P, 3) rows: np.linalg.norm's sum of squares in x, y, z order (the
    same floats), a column at a time (a reduction along rows of 3 is several times
    slower)."""
    d = p - q
    s = d[:, 0] * d[:, 0]
    s += d[:, 1] * d[:, 1]
    s += d[:, 2] * d[:, 2]
    return np.sqrt(s)


def sphere_pairs(centers, radii, ranges, slack: float, strips: int = STRIPS):
    """Pairs of UAVs whose spheres are within range, per window (module doc).

    Args:
      centers: (C, N, 3) sphere centres of C windows, m. radii: (C, N) m.
      ranges: (N,) m. slack: m, added to every reach (rounding, certification depth).
      strips: strips per sweep width (q).

    Returns:
      (window (P,), i (P,), j (P,)) int64, i < j: every pair with
      |c_i - c_j| < min(r_i, r_j) + R_i + R_j + slack, window index in [0, C), listed
      window by window (``window`` non-decreasing), each pair once per window.
    """
    c_n, n = radii.shape
    r_max = float(np.max(ranges))
    r_big = radii.max(1)
    h = (r_max + 2.0 * r_big + slack) / strips
    x, y = centers[..., 0], centers[..., 1]
    y_low = y.min(1, keepdims=True)
    strip = np.floor((y - y_low) / h[:, None])
    height = int(strip.max()) + strips + 2
    x0 = float(x.min())
    span = float(x.max()) - x0 + 4.0 * float(np.max(r_max + 2.0 * r_big + slack)) + 1.0
    # one sort key: (window, strip) then x; strip m above is the same key + m * span
    block = (np.arange(c_n)[:, None] * height + strip).ravel()
    key = block * span + (x - x0).ravel()
    order = np.argsort(key)
    key, block = key[order], block[order].astype(np.int64)
    reach = (r_max + radii + r_big[:, None] + slack).ravel()[order]
    # x cells of width g within each block: the UAVs of a range of cells are one stretch
    # of the sorted order (a lookup, not a binary search; a few more slots than the x
    # range, all tested below). x is read back from the sorted keys, so that the cells
    # follow the sort whatever the rounding.
    xs = key - block * span
    m = c_n * n
    blocks = c_n * height
    if blocks <= GRID_CELLS * m // 4:
        # g: CELLS per strip height, coarser where the grid would outgrow GRID_CELLS * m
        # (a sparse swarm: then few UAVs per cell anyway)
        nx = int(min(float(xs.max()) // (float(h.min()) / CELLS), GRID_CELLS * m // blocks)) + 2
        g = (float(xs.max()) + 1.0) / (nx - 1)
        cell_start = np.zeros(blocks * nx + 1, np.int64)
        cells = np.clip(np.floor(xs / g), 0, nx - 1).astype(np.int64) + block * nx
        np.cumsum(np.bincount(cells, minlength=blocks * nx), out=cell_start[1:])

        def stretch_end(b, hi_x):
            """The end of the stretch of block b's UAVs with x <= hi_x (or a few more)."""
            return np.take(cell_start, b * nx + np.clip(np.floor(hi_x / g) + 1, 0, nx).astype(
                np.int64))

        def stretch_start(b, lo_x):
            """The start of the stretch of block b's UAVs with x >= lo_x (or a few more)."""
            return np.take(cell_start, b * nx + np.clip(np.floor(lo_x / g), 0, nx - 1).astype(
                np.int64))
    else:   # strips too many for a grid: binary searches in the sorted keys
        def stretch_end(b, hi_x):
            return np.searchsorted(key, b * span + hi_x, side="right")

        def stretch_start(b, lo_x):
            return np.searchsorted(key, b * span + lo_x, side="left")

    me = np.arange(m)
    starts = [me + 1]
    counts = [np.maximum(stretch_end(block, xs + reach) - me - 1, 0)]
    # a UAV of strip m above is at least (m - 1) h + (the top of a's strip - y_a) away
    top = (y_low + (strip + 1.0) * h[:, None] - y).ravel()[order]
    hs = np.repeat(h, n)[order]
    for s in range(1, strips + 1):
        dy = np.maximum((s - 1) * hs + top - 1e-6 * hs, 0.0)
        half = np.sqrt(np.maximum(reach * reach - dy * dy, 0.0))
        lo, hi = stretch_start(block + s, xs - half), stretch_end(block + s, xs + half)
        starts.append(lo)
        counts.append(np.where(dy < reach, hi - lo, 0))
    first = np.stack(starts, 1).ravel()
    cnt = np.stack(counts, 1).ravel()
    # b runs through [first, first + cnt) of each (a, strip) block; a-side and b-side
    # values are 1-D takes (much faster than row fancy-indexing; np.repeat would hold the
    # GIL, and this runs on threads)
    block_of = owner_index(cnt)
    a_of = block_of // (strips + 1)
    b = np.arange(block_of.shape[0]) + np.take(first - (np.cumsum(cnt) - cnt), block_of)
    flat_r = radii.ravel()[order]
    lim = np.take(flat_r + slack, a_of) + np.take(flat_r, b)
    if np.all(ranges == ranges[0]):
        lim += ranges[0]
    else:
        rr = np.tile(ranges, c_n)[order]
        lim += np.minimum(np.take(rr, a_of), np.take(rr, b))
    d2 = np.zeros(b.shape[0])
    for axis in range(3):
        c = centers[..., axis].ravel()[order]
        d = np.take(c, a_of) - np.take(c, b)
        d *= d
        d2 += d
    near = np.flatnonzero(d2 < lim * lim)
    a, b = np.take(a_of, near), np.take(b, near)
    uid = order % n
    i, j = np.take(uid, a), np.take(uid, b)
    return np.take(order // n, a), np.minimum(i, j), np.maximum(i, j)
