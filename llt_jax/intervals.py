"""Link intervals along a plan: every [up, down] on which a pair is within range.

``link_intervals(plan, r)`` lists, for every pair, each maximal time interval in the
window [t_start, t_end] on which |p_i(t) - p_j(t)| < r_ij, across all segment changes of
both UAVs, not only the first break (:func:`llt_jax.plan_lifetimes`).

**Method.**

1. *Prefilter* (:mod:`llt_jax.engine.windows`). The window is cut into time windows of
   fixed length w (default r / v_max, which minimises (r + v w)^2 / w, the candidate
   work per unit time). Per window and UAV, a bounding sphere: centre c = p(window
   middle), radius the largest distance from c over the window, bounded piece by piece
   between segment changes: max(|p(a) - c|, |p(b) - c|) on a straight piece [a, b]
   (distance to a point moving on a line is convex), (|p(a) - c| + |p(b) - c| +
   |v| (b - a)) / 2 on an arc. A strip sweep lists the pairs whose spheres are within
   r_ij of each other; only those (pair, window) combinations are solved, so the work
   grows with the pairs that come near each other, not with N^2.
2. *Runs and epochs.* The windows are processed a chunk at a time (16 384 UAV-windows),
   in time order. A chunk's candidates are grouped by pair (two radix passes on the UAV
   ids). A *run* is a stretch of consecutive windows of one pair in which both UAVs fly
   one straight piece, on the same two segments throughout (most candidates: a
   waypoint trace's segments last many windows); it is one epoch, solved once from its
   first window's start states. The other candidates are cut at both UAVs' segment
   changes into epochs of one motion each (the non-empty intersections of the two
   UAVs' pieces).
3. *Pieces.* Straight/straight epochs (waypoint traces, pauses included): the
   quadratic |D0 + W t|^2 < r^2, closed form, vectorised in NumPy float64 on the host
   (:func:`~llt_jax.engine.crossings.host_straight_pieces`, the roots of
   :func:`~llt_jax.engine.bounds.quadratic_interval` for the epochs whose coefficients
   allow a piece; positions on straight pieces are
   p + v (t - start) in NumPy too, no JAX call). Epochs with an arc or an ellipse: the
   certified crossing finder of :mod:`llt_jax.engine.crossings` (no excursion into or
   out of range deeper than ``tol`` is missed).
4. *Merge.* Pieces of one pair that touch (one ends exactly where the next begins: a
   window edge or a segment change, the same float, with d < r there) are one interval;
   a pair that only reaches d = r at that instant is down then, and its two pieces stay
   two intervals (linked means d < r, as for the lifetimes); one that reaches
   the last edge of a chunk stays open for the next. An interval that begins at the
   window start was up there (``up_censored``); one that ends at the window end was
   still up (``down_censored``).

**Threads.** The chunks of windows are independent: ``threads`` workers (default
:data:`~llt_jax.batching.DEFAULT_THREADS`, at most the cores this process may use) run
the prefilter and the pieces of one chunk each (NumPy, which releases the GIL in its
loops), the merge takes them in time order, so the intervals are the same, bit for bit,
for any thread count. The chunks' temporaries are megabytes each: the call first lets the
C allocator keep freed memory for reuse (:func:`~llt_jax.batching.reuse_freed_memory`),
else glibc maps fresh pages for most of them (on the trace below 16 000 / 22 000 page
faults per call with 1 / 2 threads, 20 / 1 800 with the reuse).

Cost on a 1000-UAV, 1 h random-waypoint trace (290 000 intervals): about 1.5 million
candidate (pair, window)s in 540 000 runs, about 0.4 s of one core (shared 2-core VM;
``benchmarks/bench_linkdump.py`` compares it with BonnMotion's LinkDump on one file).
Solving a run at once instead of window by window moves its endpoints by rounding only
(about 1e-11 s on that trace); a pair reaching d = r exactly inside a run cannot be in
range on both sides (|D|^2 is convex on one straight/straight epoch), so the merge rules
of step 4 give the same intervals.

**Exactness.** On straight segments the endpoints are the roots of the quadratic in
float64, exact to rounding (about 1e-12 s on a 1 h trace); on arcs and ellipses they are range
crossings to 1e-10 s relative, certified to ``tol``.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import jax
import numpy as np

from .batching import (chunked_map, chunks, owner_index, resolve_threads, reuse_freed_memory,
                       run_positions, thread_map)
from .engine.crossings import DEFAULT_MAX_STEPS, curved_pieces, host_straight_pieces
from .engine.options import DEFAULT_TOL, positive_int, uav_ranges
from .engine.pair import uav_table
from .engine.windows import (WindowPieces, holding_pieces, sphere_pairs, sphere_radii,
                             window_pieces)
from .limits import check_number
from .motion import kinematics
from .plans import (Plan, check_in_span, check_plan, plan_span, plan_terms,
                    segment_orbit_rows, segment_states)
from .status import ON_FAILURE, SolveError, Status

__all__ = ["LinkIntervals", "link_intervals", "DEFAULT_MAX_STEPS"]

CHUNK_UAV_WINDOWS = 16384  # (UAV, window)s per chunk: runs span it, its arrays stay in cache
CALL = 4096                # rows per kernel call (padded): one compile for every size


class LinkIntervals(NamedTuple):
    """Every link interval of a plan within a window (NumPy, host-sized).

    Attributes:
      i, j: (L,) int64 UAV rows, i < j.
      up, down: (L,) s, the interval [up, down] on which d_ij < r_ij; sorted by
        (i, j, up).
      up_censored: (L,) bool, up == t_start and d < r there: the link was already up at
        the window start (a pair at exactly d = r then comes up at t_start, uncensored).
      down_censored: (L,) bool, down == t_end: still up at the window end.
      t_start, t_end: the window, s.
      failed: (F, 2) int64 pairs whose solve failed on some epoch (step limit); their
        intervals are left out. Empty when every pair succeeded.
      failed_status: (F,) int8 :class:`~llt_jax.status.Status` of each failed pair.
    """

    i: np.ndarray
    j: np.ndarray
    up: np.ndarray
    down: np.ndarray
    up_censored: np.ndarray
    down_censored: np.ndarray
    t_start: float
    t_end: float
    failed: np.ndarray
    failed_status: np.ndarray


# --------------------------------------------------------------------------- checks

# --------------------------------------------------------------------------- kernels

def _states_at(plan: Plan, uav, seg, t, terms):
    """:func:`~llt_jax.plans.segment_states` on host arrays, NumPy out."""
    return chunked_map(lambda u, g, tt: segment_states(plan, u, g, tt, terms), uav.shape[0],
                       uav, seg, t, size=CALL)


def _epoch_tables(plan: Plan, uav, seg, t, r, terms):
    """(F, M) UAV tables of UAVs ``uav`` on segments ``seg`` at times t (an epoch's
    start, its time 0), range rows r; ellipse rows from the plan's series."""
    return _table(segment_states(plan, uav, seg, t, terms), r,
                  segment_orbit_rows(plan, uav, seg, t, terms))


@jax.jit
def _table(states, r, orbits):
    return uav_table(kinematics(states), r, orbits)


def _positions(motion: "_Motion", uav, seg, t):
    """(M, 3) float64 positions of UAVs ``uav`` flying segments ``seg`` at times t:
    p + v (t - start) on straight segments (NumPy, no dispatch: most rows of a waypoint
    trace), the plan evaluator (:func:`_states_at`) on arcs and ellipses."""
    row = _segment_row(motion, uav, seg)
    p = _per_row(motion, "position", row) + _per_row(motion, "vel", row) * (
        t - _per_row(motion, "start", row))[:, None]
    curved = np.flatnonzero(_per_row(motion, "curved", row))
    if curved.size:
        p[curved] = _states_at(motion.plan, uav[curved], seg[curved], t[curved],
                               motion.terms).position
    return p


def _segment_row(motion: "_Motion", uav, seg):
    """Flat (UAV, segment) rows of the plan's (N, S) tables."""
    return uav * motion.fields["start"].shape[1] + seg


def _per_row(motion: "_Motion", name: str, row):
    """Field ``name`` of :func:`_segment_fields` at flat rows: one 1-D gather (a few
    times faster than indexing the (N, S, ...) table by (uav, seg))."""
    table = motion.fields[name]
    return np.take(table.reshape((-1,) + table.shape[2:]), row, axis=0)


def _along(motion: "_Motion", pieces: WindowPieces, pa, vel, curved, p, t):
    """(M, 3) positions on pieces ``p`` at times t (within them): from the piece's start
    position ``pa`` at its velocity on straight pieces, :func:`_positions` on the others."""
    out = np.take(pa, p, axis=0) + np.take(vel, p, axis=0) * (t - np.take(pieces.a, p))[:, None]
    arc = np.flatnonzero(np.take(curved, p))
    if arc.size:
        q = p[arc]
        out[arc] = _positions(motion, pieces.uav[q], pieces.seg[q], t[arc])
    return out


def _straight(D0, W, r, t0, t1):
    """In-range pieces of straight/straight epochs with relative state (D0, W) at t0
    (closed form in NumPy, :func:`~llt_jax.engine.crossings.host_straight_pieces`):
    (rows with a piece, up, down, open); ``open``: d < r at t0 (the piece continues one
    that ends there).

    A piece touching an epoch end gets that end's own float64 value, so that pieces
    meeting at a change or a window edge share one number exactly."""
    rows, a, b, opened, at_end = host_straight_pieces(D0, W, r, t1 - t0)
    t0, t1 = np.take(t0, rows), np.take(t1, rows)
    return rows, np.where(opened, t0, t0 + a), np.where(at_end, t1, t0 + b), opened


# --------------------------------------------------------------------------- steps

class _Epochs(NamedTuple):
    """Epochs of candidate (window, pair)s, grouped by candidate, in time order within one."""

    owner: np.ndarray     # index of the candidate (window, pair)
    i: np.ndarray
    j: np.ndarray
    a: np.ndarray         # piece of UAV i (:class:`WindowPieces` row)
    b: np.ndarray         # piece of UAV j
    t0: np.ndarray
    t1: np.ndarray


def _epochs(kk, pi, pj, pieces: WindowPieces) -> _Epochs:
    """The non-empty intersections of the two UAVs' pieces in each candidate's window."""
    k = pieces.count.shape[1]
    ia, ib = pi * k + kk, pj * k + kk
    fa, na = np.take(pieces.first, ia), np.take(pieces.count, ia)
    fb, nb = np.take(pieces.first, ib), np.take(pieces.count, ib)
    combos = na * nb
    owner = owner_index(combos)          # np.repeat would hold the GIL (this runs on threads)
    local = run_positions(combos, owner)
    ai, bi = np.divmod(local, nb[owner])
    a = fa[owner] + ai
    b = fb[owner] + bi
    t0 = np.maximum(pieces.a[a], pieces.a[b])
    t1 = np.minimum(pieces.b[a], pieces.b[b])
    keep = t0 < t1
    owner, a, b, t0, t1 = owner[keep], a[keep], b[keep], t0[keep], t1[keep]
    # combos run over i's pieces, then j's: in time order unless both UAVs change
    both = np.flatnonzero(((na >= 2) & (nb >= 2))[owner])
    if both.size:
        fix = both[np.lexsort((t0[both], owner[both]))]
        a[both], b[both], t0[both], t1[both] = a[fix], b[fix], t0[fix], t1[fix]
    return _Epochs(owner, pi[owner], pj[owner], a, b, t0, t1)


class _Merger:
    """Touching pieces as intervals, chunk after chunk of windows in time order.

    A chunk's pieces are grouped by pair and merged where one ends where the next
    begins *in range* (the later piece is open: d < r at its start; a pair that only
    reaches d = r there is down at that instant, so the two stay two intervals); an
    interval that ends exactly at the chunk's last edge stays *pending* and is continued
    by the same pair's open interval that begins exactly at the next chunk's first edge
    (the same float). Intervals of one pair are emitted in time order, each with the
    open flag of its first piece (in range at its up time: censored at the window start)."""

    def __init__(self, n: int):
        self.n = n
        self.open_key = np.zeros(0, np.int64)
        self.open_up = np.zeros(0)
        self.open_flag = np.zeros(0, bool)
        self.keys, self.ups, self.downs, self.flags = [], [], [], []

    def _emit(self, key, up, down, flag):
        self.keys.append(key)
        self.ups.append(up)
        self.downs.append(down)
        self.flags.append(flag)

    def add(self, key, up, down, opened, t_first: float, t_last: float) -> None:
        """Pieces of one chunk, sorted by (key, up); the chunk covers [t_first, t_last]."""
        if key.size:
            new = np.ones(key.shape[0], bool)
            new[1:] = (key[1:] != key[:-1]) | (up[1:] != down[:-1]) | ~opened[1:]
            starts = np.flatnonzero(new)
            ends = np.r_[starts[1:] - 1, key.shape[0] - 1]
            key, up, down, opened = key[starts], up[starts], down[ends], opened[starts]
        cont = np.zeros(self.open_key.shape[0], bool)
        if self.open_key.size and key.size:
            at = np.minimum(np.searchsorted(self.open_key, key), self.open_key.size - 1)
            hit = (up == t_first) & opened & (self.open_key[at] == key)
            up = np.where(hit, self.open_up[at], up)
            opened = np.where(hit, self.open_flag[at], opened)
            cont[at[hit]] = True
        self._emit(self.open_key[~cont], self.open_up[~cont], np.full(int((~cont).sum()),
                                                                       t_first),
                   self.open_flag[~cont])
        still = down == t_last
        self._emit(key[~still], up[~still], down[~still], opened[~still])
        self.open_key, self.open_up, self.open_flag = key[still], up[still], opened[still]

    def finish(self, t_end: float):
        """(key, up, down, open) of every interval, sorted by (key, up)."""
        self._emit(self.open_key, self.open_up, np.full(self.open_key.shape[0], t_end),
                   self.open_flag)
        key = np.concatenate(self.keys)
        order = _pair_order(key // self.n, key % self.n, self.n)   # emitted in time order
        return (key[order], np.concatenate(self.ups)[order], np.concatenate(self.downs)[order],
                np.concatenate(self.flags)[order])


def _default_window(ranges, fields, length) -> float:
    v = float(np.max(fields["vmag"][fields["real"]], initial=0.0))
    w = float(np.max(ranges)) / v if v > 0 else length
    return float(min(max(w, 1.0), 600.0, length))


def _segment_fields(plan: Plan) -> dict:
    seg = plan.segments
    start = np.asarray(plan.start)
    speed = np.asarray(seg.speed)
    heading = np.asarray(seg.heading)
    climb = np.asarray(seg.climb_rate)
    curvature = np.asarray(seg.curvature)
    vel = np.stack([speed * np.cos(heading), speed * np.sin(heading), climb], -1)
    return dict(real=np.isfinite(start), curved=(curvature != 0) & (speed > 0),
                vmag=np.hypot(speed, climb), vel=vel, position=np.asarray(seg.position),
                start=start)


class _Motion(NamedTuple):
    """What evaluating positions needs: the plan, its float64 segment fields and the
    Fourier terms of its ellipse segments (None without)."""

    plan: Plan
    fields: dict
    terms: int | None


class _Context(NamedTuple):
    motion: _Motion
    pieces: WindowPieces
    piece_pos: np.ndarray     # (3, P) position at each piece's start
    piece_vel: np.ndarray     # (3, P) velocity on each piece (straight pieces)
    piece_curved: np.ndarray  # (P,) the piece is an arc or an ellipse
    ranges: np.ndarray
    one_range: bool           # every UAV has the same range (no per-pair gather)
    edges: np.ndarray
    run_code: np.ndarray      # (K * N,) window-major: the segment where the UAV flies one
                              # straight piece through the window, else -1
    code_base: int            # S: (segment of i, segment of j) as one int
    p0: np.ndarray            # (3, K * N) position at the window start (where single)
    v0: np.ndarray            # (3, K * N) velocity (where single)
    tol: float
    max_steps: int


def _pair_ranges(ctx: _Context, i, j):
    """r_ij = min(r_i, r_j) of pairs (i, j): a scalar when every UAV has one range."""
    if ctx.one_range:
        return ctx.ranges[0]
    return np.minimum(ctx.ranges[i], ctx.ranges[j])


def _general_pieces(ctx: _Context, kk, pi, pj):
    """Pieces of candidates whose UAVs change segment or turn in the window: (candidate,
    up, down, open) in (candidate, time) order, and the failed pair keys."""
    n = ctx.pieces.count.shape[0]
    ep = _epochs(kk, pi, pj, ctx.pieces)
    r = np.broadcast_to(_pair_ranges(ctx, ep.i, ep.j), ep.i.shape)
    curved = ctx.piece_curved[ep.a] | ctx.piece_curved[ep.b]
    line = np.flatnonzero(~curved)
    a, b, t0 = ep.a[line], ep.b[line], ep.t0[line]
    ha, hb = t0 - ctx.pieces.a[a], t0 - ctx.pieces.a[b]
    W = [np.take(v, a) - np.take(v, b) for v in ctx.piece_vel]
    D0 = [np.take(p, a) - np.take(p, b) + np.take(v, a) * ha - np.take(v, b) * hb
          for p, v in zip(ctx.piece_pos, ctx.piece_vel)]
    rows, up, down, opened = _straight(D0, W, r[line], t0, ep.t1[line])
    epoch, ups, downs, opens = [line[rows]], [up], [down], [opened]
    failed = np.zeros(0, np.int64)
    arc = np.flatnonzero(curved)
    if arc.size:
        t0, t1 = ep.t0[arc], ep.t1[arc]
        motion = ctx.motion
        dtype = motion.plan.start.dtype

        def table(u, piece):
            return chunked_map(lambda *x: _epoch_tables(motion.plan, *x, motion.terms),
                               arc.size, u, ctx.pieces.seg[piece], t0.astype(dtype),
                               r[arc].astype(dtype), size=CALL, axis=-1)
        res = curved_pieces(table(ep.i[arc], ep.a[arc]), table(ep.j[arc], ep.b[arc]),
                            t1 - t0, tol=ctx.tol, max_steps=ctx.max_steps)
        e = res.epoch
        epoch.append(arc[e])
        ups.append(np.where(res.at_start, t0[e], t0[e] + res.a))
        downs.append(np.where(res.at_end, t1[e], t0[e] + res.b))
        opens.append(res.at_start)
        bad = arc[res.status != Status.OK]
        failed = ep.i[bad] * n + ep.j[bad]
    epoch, up, down, opened = (np.concatenate(x) for x in (epoch, ups, downs, opens))
    if arc.size:
        order = np.argsort(epoch, kind="stable")      # epoch order, time order within one
        epoch, up, down, opened = epoch[order], up[order], down[order], opened[order]
    return np.take(ep.owner, epoch), up, down, opened, failed


def _pair_order(pi, pj, n: int):
    """Order grouping candidates by pair (i, j), stable: candidates listed window by
    window stay in window order within a pair. Two radix passes on 16-bit ids (a
    fraction of a comparison sort's cost) when the UAVs fit, else a lexsort."""
    if n > 1 << 16:
        return np.lexsort((pj, pi))
    o = np.argsort(pj.astype(np.uint16), kind="stable")
    return np.take(o, np.argsort(np.take(pi.astype(np.uint16), o), kind="stable"))


def _merge_order(first, second):
    """Destinations of two sorted position lists (no position in both) in their merged
    order: (where each of ``first`` goes, where each of ``second`` goes)."""
    return (np.arange(first.shape[0]) + np.searchsorted(second, first),
            np.arange(second.shape[0]) + np.searchsorted(first, second))


def _chunk_pieces(ctx: _Context, kk, pi, pj):
    """In-range pieces of one chunk's candidates: (key, up, down, open) sorted by (key,
    up), and the keys of pairs whose arc solve failed.

    The candidates, grouped by pair in window order, form *runs*: consecutive windows in
    which both UAVs fly one straight segment each, the same one throughout (most
    candidates). A run is one straight/straight epoch, solved once from its first
    window's start states; the other candidates are cut into epochs (:func:`_epochs`)."""
    n = ctx.pieces.count.shape[0]
    m = kk.shape[0]
    order = _pair_order(pi, pj, n)
    kk, pi, pj = np.take(kk, order), np.take(pi, order), np.take(pj, order)
    key = pi * n + pj
    ga, gb = kk * n + pi, kk * n + pj
    # (segment of i, segment of j) where both fly one straight piece, else -1
    ca, cb = np.take(ctx.run_code, ga), np.take(ctx.run_code, gb)
    one = (ca >= 0) & (cb >= 0)
    code = np.where(one, ca * ctx.code_base + cb, -1)
    # same pair in the next window (key * (K + 1) + window steps by one), same segments
    step = key * (ctx.edges.shape[0]) + kk
    cont = np.zeros(m, bool)     # continues the run of the row before
    cont[1:] = (step[1:] == step[:-1] + 1) & (code[1:] == code[:-1]) & one[1:]
    breaks = np.flatnonzero(~cont)
    single = np.take(one, breaks)
    start = breaks[single]
    last = (np.r_[breaks[1:], m] - 1)[single]
    ga, gb = np.take(ga, start), np.take(gb, start)
    rows, up1, down1, open1 = _straight(
        [np.take(x, ga) - np.take(x, gb) for x in ctx.p0],
        [np.take(x, ga) - np.take(x, gb) for x in ctx.v0],
        _pair_ranges(ctx, np.take(pi, start), np.take(pj, start)),
        np.take(ctx.edges, np.take(kk, start)), np.take(ctx.edges, np.take(kk, last) + 1))
    g = np.flatnonzero(~one)
    owner, up2, down2, open2, failed = _general_pieces(ctx, kk[g], pi[g], pj[g])
    # both lists are in (pair, time) order: interleave them by candidate position
    p1, p2 = np.take(start, rows), np.take(g, owner)
    at1, at2 = _merge_order(p1, p2)
    size = at1.shape[0] + at2.shape[0]
    out_key, up, down, opened = (np.empty(size, np.int64), np.empty(size), np.empty(size),
                                 np.empty(size, bool))
    out_key[at1], out_key[at2] = np.take(key, p1), np.take(key, p2)
    up[at1], up[at2] = up1, up2
    down[at1], down[at2] = down1, down2
    opened[at1], opened[at2] = open1, open2
    return out_key, up, down, opened, failed


# --------------------------------------------------------------------------- public API

def link_intervals(plan: Plan, comm_range, t_start=None, t_end=None, *, tol=DEFAULT_TOL,
                   window=None, max_steps: int = DEFAULT_MAX_STEPS,
                   on_failure: str = "raise", threads: int | None = None) -> LinkIntervals:
    """Every interval on which a pair of UAVs of a plan is within range (module doc).

    Args:
      plan: the :class:`~llt_jax.Plan` (positions as :func:`llt_jax.plan_positions`).
      comm_range: m, a scalar or one per UAV (r_ij = min(r_i, r_j)).
      t_start, t_end: s, the window (default: the plan's span, from its first segment
        start to ``plan.end``, :func:`~llt_jax.plans.plan_span`); t_start < t_end, both
        inside the span: a window reaching outside it is a ValueError (nothing is
        extrapolated, neither before the trace starts nor after it ends).
      tol: m; on arcs and ellipses no excursion into or out of range deeper than ``tol`` is missed
        (straight segments are exact).
      window: s, the prefilter's time-window length (tuning, not semantics; default
        r / v_max, within [1, 600] s).
      max_steps: distance evaluations per arc epoch before its pair is declared failed.
      on_failure: "raise" (default), "warn" or "ignore" when a pair fails.
      threads: worker threads for the chunks of windows (default
        :data:`~llt_jax.batching.DEFAULT_THREADS`, 2; never more than the cores this
        process may use); the intervals are the same, bit for bit, for every count.

    Returns:
      :class:`LinkIntervals`, sorted by (i, j, up); a link up at ``t_start`` starts
      there and one still up at ``t_end`` ends there, both flagged.

    Raises:
      ValueError: a bad plan, range, window or option, naming it.
      SolveError: some pairs failed (``on_failure="raise"``); their intervals would be
        incomplete.
    """
    check_plan(plan)
    if on_failure not in ON_FAILURE:
        raise ValueError(f"on_failure: expected one of {ON_FAILURE}, got {on_failure!r}")
    max_steps = positive_int("max_steps", max_steps)
    tol = check_number("tol", tol, low=0, low_open=True, unit="m")
    workers = resolve_threads(threads)
    start = np.asarray(plan.start)
    n, s = start.shape
    dtype = start.dtype
    ranges = np.asarray(uav_ranges(comm_range, n, dtype))
    first, last = plan_span(plan)
    t_s = first if t_start is None else check_number("t_start", t_start, unit="s")
    t_e = last if t_end is None else check_number("t_end", t_end, unit="s")
    check_in_span("t_start", t_s, plan)
    check_in_span("t_end", t_e, plan)
    if not t_s < t_e:
        raise ValueError(f"t_start, t_end: expected t_start < t_end, got {t_s} and {t_e}")
    fields = {f: (a.astype(np.float64) if a.dtype.kind == "f" else a)
              for f, a in _segment_fields(plan).items()}
    w = _default_window(ranges, fields, t_e - t_s) if window is None else \
        check_number("window", window, low=0, low_open=True, unit="s")
    k = max(1, int(math.ceil((t_e - t_s) / w)))
    edges = np.unique(np.r_[t_s + w * np.arange(k, dtype=np.float64), t_e])
    k = edges.shape[0] - 1
    empty = np.zeros(0, np.int64)
    if n < 2:
        return LinkIntervals(empty, empty, np.zeros(0), np.zeros(0), np.zeros(0, bool),
                             np.zeros(0, bool), t_s, t_e, np.zeros((0, 2), np.int64),
                             np.zeros(0, np.int8))

    reuse_freed_memory()     # the chunks' temporaries: reused memory, not fresh pages
    pieces = window_pieces(start.astype(np.float64), edges)
    motion = _Motion(plan, fields, plan_terms(plan))
    mids = 0.5 * (edges[:-1] + edges[1:])
    pa = _positions(motion, pieces.uav, pieces.seg, pieces.a)
    row = _segment_row(motion, pieces.uav, pieces.seg)
    vel, curved = _per_row(motion, "vel", row), _per_row(motion, "curved", row)
    ranges = ranges.astype(np.float64)

    def spheres():
        """Every window's bounding spheres, and the sweep's slack for rounding."""
        pb = _along(motion, pieces, pa, vel, curved, np.arange(pieces.a.shape[0]), pieces.b)
        held = holding_pieces(pieces, mids).ravel()                      # (K * N,)
        centers = _along(motion, pieces, pa, vel, curved, held, np.repeat(mids, n)).reshape(
            k, n, 3)
        radii = sphere_radii(pieces, centers, pa, pb, curved, _per_row(motion, "vmag", row))
        scale = float(np.max(np.abs(centers)) + np.max(radii))
        return centers, radii, tol + 64 * float(np.finfo(dtype).eps) * scale

    def context():
        first = pieces.first.T.ravel()                      # (K * N) window-major
        return _Context(motion, pieces, np.ascontiguousarray(pa.T), np.ascontiguousarray(vel.T),
                        curved, ranges, bool(np.all(ranges == ranges[0])), edges,
                        np.where((pieces.count.T.ravel() == 1) & ~curved[first],
                                 pieces.seg[first], -1), s,
                        np.ascontiguousarray(pa[first].T), np.ascontiguousarray(vel[first].T),
                        tol, int(max_steps))

    # two independent parts of the set-up, side by side where there are threads
    (centers, radii, slack), ctx = thread_map(lambda part: part(), [spheres, context], workers)
    merger = _Merger(n)
    failed = []
    spans = list(chunks(k, max(1, CHUNK_UAV_WINDOWS // n)))

    def chunk(span):
        k0, k1 = span
        kk, pi, pj = sphere_pairs(centers[k0:k1], radii[k0:k1], ctx.ranges, slack)
        return _chunk_pieces(ctx, kk + k0, pi, pj)

    # chunks are independent; the merge takes them in time order, whatever the threads
    for (k0, k1), (key, up, down, opened, bad) in zip(spans, thread_map(chunk, spans, workers)):
        merger.add(key, up, down, opened, edges[k0], edges[k1])
        failed.append(bad)
    key, up, down, opened = merger.finish(t_e)
    failed_keys = np.unique(np.concatenate(failed))
    if failed_keys.size:
        ok = ~np.isin(key, failed_keys)
        key, up, down, opened = key[ok], up[ok], down[ok], opened[ok]
        if on_failure != "ignore":
            msg = (f"link_intervals: {failed_keys.size} pair(s) hit the step limit "
                   f"max_steps={max_steps} on some epoch; raise max_steps. Their intervals "
                   "are left out (LinkIntervals.failed lists them)")
            if on_failure == "raise":
                counts = np.zeros(len(Status), np.int64)
                counts[Status.MAX_STEPS] = failed_keys.size
                raise SolveError(msg + ". Pass on_failure='warn' to get the others anyway.",
                                 counts)
            warnings.warn(msg + ".", RuntimeWarning, stacklevel=2)
    failed = np.stack([failed_keys // n, failed_keys % n], -1).astype(np.int64)
    return LinkIntervals(key // n, key % n, up, down, (up == t_s) & opened, down == t_e, t_s, t_e,
                         failed, np.full(failed.shape[0], Status.MAX_STEPS, np.int8))
