"""What the UAVs know at each Hello tick and the truth routes are judged by, for
:mod:`llt_jax.experiments.study` (host-side NumPy; JAX only to evaluate plan states and
solve LLTs).

**Ticks.** Hello ticks are t_k = t_start + k * hello_interval (t_k < t_end). At t_k
every UAV broadcasts its state (:func:`llt_jax.plan_state`: position, heading, speed,
curvature, climb rate; a change at t_k counts as made). A pair *knows* a link at tick k
when it is within range then (the two exchange Hellos: the report's link
establishment), i.e. when an interval of :func:`llt_jax.intervals.link_intervals` has
up <= t_k < down.

**Predictions made at tick k** for a known link, as absolute expiry times E (the
predicted residual lifetime at t >= t_k is E - t; +inf when E - t_k exceeds the
horizon):

* ``"llt"``: t_k + LLT of the two Hello states (constant-curvature extrapolation, the
  engine's certified first crossing). Computed without a solve per tick: the
  extrapolation *is* the plan until c, the next trajectory change of either UAV after
  t_k, so E is the true interval end when that comes first, and otherwise
  c + LLT(extrapolated states at c), one engine solve per (interval, c), shared by every
  tick that sees the same c. (A link still up at t_end is solved from t_end.)
* ``"let"``: t_k + the straight-line expiration time from the Hello positions and
  velocity vectors (:func:`llt_jax.routing.let.expiration_time`).

:func:`predict_at` makes either prediction from both UAVs' states at given times (the
announcements of ``reroute="on_change"``). :func:`route_truths` gives the true residual
lifetime of routes from the intervals. All times here are float64 NumPy.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..batching import bucket, chunks, padded, spans
from ..ground_truth import solve_states
from ..plans import Plan, plan_terms, segment_states
from ..swarm import Swarm
from ..routing.forest import route_forest, route_lifetime_between
from ..routing.let import expiration_time, straight_velocities

__all__ = ["Truth", "prepare_truth", "hello_ticks", "tick_of", "ChunkLinks", "chunk_links",
           "predict_at", "route_truths", "route_truth", "STATE_CALL", "Connectivity",
           "flow_connectivity", "next_connected", "max_min_at"]

STATE_CALL = 4096   # rows per plan-state evaluation (padded: one compile for every size)


class Truth(NamedTuple):
    """Link intervals prepared for look-ups (NumPy), sorted by (i, j, up).

    Attributes:
      i, j: (L,) UAV rows, i < j; up, down: (L,) s; censored: (L,) bool, still up at
      t_end (down == t_end); key: (L,) int64 i * n + j; k_lo, k_hi: (L,) the Hello ticks
      the interval covers, k_lo <= k < k_hi (up <= t_k < down); n: UAVs; t_start, t_end: s.
    """

    i: np.ndarray
    j: np.ndarray
    up: np.ndarray
    down: np.ndarray
    censored: np.ndarray
    key: np.ndarray
    k_lo: np.ndarray
    k_hi: np.ndarray
    n: int
    t_start: float
    t_end: float


def hello_ticks(t_start: float, t_end: float, hello_interval: float) -> np.ndarray:
    """(K,) Hello tick times t_start + k * hello_interval < t_end, s (float64)."""
    k = int(math.ceil((t_end - t_start) / hello_interval))
    ticks = t_start + hello_interval * np.arange(k + 1, dtype=np.float64)
    return ticks[ticks < t_end]


def tick_of(ticks: np.ndarray, t) -> np.ndarray:
    """Index k of the latest tick t_k <= t (vectorised; t >= ticks[0])."""
    return np.searchsorted(ticks, t, side="right") - 1


def prepare_truth(intervals, n: int, ticks: np.ndarray) -> Truth:
    """:class:`Truth` from :class:`llt_jax.intervals.LinkIntervals`."""
    i = np.asarray(intervals.i, np.int64)
    j = np.asarray(intervals.j, np.int64)
    up = np.asarray(intervals.up, np.float64)
    down = np.asarray(intervals.down, np.float64)
    key = i * n + j
    return Truth(i, j, up, down, np.asarray(intervals.down_censored, bool), key,
                 np.searchsorted(ticks, up, side="left"),
                 np.searchsorted(ticks, down, side="left"), n,
                 float(intervals.t_start), float(intervals.t_end))


# --------------------------------------------------------------------------- plan states

def _rows(fn, m: int, *arrays) -> Swarm:
    """``fn`` over host arrays in padded calls of :data:`STATE_CALL` rows; float64 NumPy."""
    parts = []
    for a, b in chunks(m, STATE_CALL):
        out = fn(*[jnp.asarray(padded(x[a:b], STATE_CALL, x[a])) for x in arrays])
        parts.append(jax.tree_util.tree_map(lambda f: np.asarray(f, np.float64)[:b - a], out))
    if not parts:
        return Swarm(np.zeros((0, 3)), *[np.zeros(0)] * 4)
    return jax.tree_util.tree_map(lambda *f: np.concatenate(f), *parts)


def _host_states(plan: Plan, uav, t) -> Swarm:
    """:func:`llt_jax.plans.states_at` of UAVs ``uav`` (M,) at times t (M,), float64 NumPy,
    with the segment index found on the host: the same segments (the first with start <=
    t, as ``segment_index``, compared in the dtype JAX gives t) and the same evaluator,
    without the eager device gather of ``plan.start[uav]`` per call."""
    uav = np.asarray(uav, np.int64)
    t = np.asarray(t, np.float64)
    start = np.asarray(plan.start)
    tc = t.astype(jax.dtypes.canonicalize_dtype(np.float64))
    seg = np.empty(uav.shape[0], np.int64)
    for a, b in chunks(uav.shape[0], STATE_CALL):   # (rows, S) comparisons, bounded
        seg[a:b] = np.sum(start[uav[a:b]] <= tc[a:b, None], axis=1) - 1
    return _rows(_along_fn(plan), uav.shape[0], uav, np.maximum(seg, 0), t)


def _segments_at(start: np.ndarray, ticks: np.ndarray):
    """(T, N) segment active at each tick and the next trajectory change after it."""
    s = start.shape[1]
    seg = np.sum(start[None, :, :] <= ticks[:, None, None], axis=2) - 1        # (T, N)
    seg = np.maximum(seg, 0)
    nxt = np.take_along_axis(np.broadcast_to(np.c_[start, np.full(start.shape[0], np.inf)],
                                             (ticks.shape[0], start.shape[0], s + 1)),
                             (seg + 1)[..., None], axis=2)[..., 0]
    return seg, nxt


# --------------------------------------------------------------------------- known links

class ChunkLinks(NamedTuple):
    """The links known at the ticks of a chunk, one row per (tick, interval).

    Attributes:
      k: (M,) absolute tick index; iv: (M,) interval (row of :class:`Truth`);
      e_llt, e_let: (M,) s, predicted absolute expiries (None when not asked for).
    """

    k: np.ndarray
    iv: np.ndarray
    e_llt: np.ndarray | None
    e_let: np.ndarray | None


def _llt_expiries(plan: Plan, truth: Truth, ranges, k, iv, seg, nxt, ticks, k0, horizon,
                  tol):
    """Absolute LLT expiries of known links (module doc: one solve per (interval, c)).
    The rows come interval by interval, ticks ascending within (chunk_links), so c, the
    next change after the tick, never decreases along an interval's rows: each (interval,
    c) is a run of rows, in (interval, c) order, found without a sort."""
    i, j = truth.i[iv], truth.j[iv]
    si, sj = seg[k - k0, i], seg[k - k0, j]
    c = np.minimum(nxt[k - k0, i], nxt[k - k0, j])
    down = truth.down[iv]
    e = down.copy()
    solve = (down >= c) | truth.censored[iv]
    idx = np.flatnonzero(solve)
    if idx.size:
        first = np.r_[True, (iv[idx][1:] != iv[idx][:-1])
                      | (c[idx][1:] != c[idx][:-1])]
        group = np.cumsum(first) - 1
        rep = idx[first]
        tau = np.minimum(c[rep], down[rep])
        a = _rows(_along_fn(plan), rep.size, i[rep], si[rep], tau)
        b = _rows(_along_fn(plan), rep.size, j[rep], sj[rep], tau)
        life = _solve(a, b, ranges[i[rep]], ranges[j[rep]], horizon, tol)
        e[idx] = (tau + life)[group]
    t_k = ticks[k]
    return np.where(e - t_k > horizon, np.inf, e)


def _solve(a: Swarm, b: Swarm, ri, rj, horizon: float, tol: float) -> np.ndarray:
    """:func:`~llt_jax.ground_truth.solve_states` of M pairs with every input padded to
    the solver's own bucketed size (copies of the first pair, dropped after): its failure
    check then sees a few sizes, not a new one (and a new compile) per call."""
    m = ri.shape[0]
    if m == 0:
        return np.zeros(0)
    size = bucket(m)
    pad = (lambda x: padded(x, size, x[0]))
    a, b = (jax.tree_util.tree_map(pad, s) for s in (a, b))
    return solve_states(a, b, pad(ri), pad(rj), np.full(size, horizon), tol=tol)[:m]


def _along_fn(plan: Plan):
    """State of ``uav`` at t along its segment ``seg`` (extrapolated past the segment):
    the plan evaluator with the plan's Fourier terms chosen once."""
    terms = plan_terms(plan)
    return lambda uav, seg, t: segment_states(plan, uav, seg, t, terms)


def _let_expiries(plan: Plan, truth: Truth, ranges, k, iv, ticks, k0, k1, horizon):
    n = truth.n
    kt = np.repeat(np.arange(k0, k1), n)
    uav = np.tile(np.arange(n), k1 - k0)
    states = _host_states(plan, uav, ticks[kt])
    pos, vel = states.position, straight_velocities(states)     # row (k - k0) n + uav
    i, j = truth.i[iv], truth.j[iv]
    a, b = (k - k0) * n + i, (k - k0) * n + j
    # np.take: a row gather several times faster than fancy indexing
    let = expiration_time(np.take(pos, a, axis=0) - np.take(pos, b, axis=0),
                          np.take(vel, a, axis=0) - np.take(vel, b, axis=0),
                          np.minimum(ranges[i], ranges[j]), horizon)
    return ticks[k] + let


def chunk_links(plan: Plan, truth: Truth, ranges: np.ndarray, ticks: np.ndarray, k0: int,
                k1: int, *, llt: bool, let: bool, horizon: float, tol: float) -> ChunkLinks:
    """The links known at ticks k0 <= k < k1 and their predicted expiries (module doc)."""
    sel = np.flatnonzero((truth.k_lo < k1) & (truth.k_hi > k0) & (truth.k_lo < truth.k_hi))
    lo = np.maximum(truth.k_lo[sel], k0)
    hi = np.minimum(truth.k_hi[sel], k1)
    count = hi - lo
    iv = np.repeat(sel, count)
    k = spans(lo, count)
    order = np.argsort(k, kind="stable")
    e_llt = e_let = None
    if llt:
        seg, nxt = _segments_at(np.asarray(plan.start, np.float64), ticks[k0:k1])
        # solved in the rows' interval-major order (_llt_expiries), then by tick
        e_llt = _llt_expiries(plan, truth, ranges, k, iv, seg, nxt, ticks, k0, horizon,
                              tol)[order]
    k, iv = k[order], iv[order]
    if let:
        e_let = _let_expiries(plan, truth, ranges, k, iv, ticks, k0, k1, horizon)
    return ChunkLinks(k, iv, e_llt, e_let)


def predict_at(plan: Plan, ranges: np.ndarray, i, j, t, policy: str, *, horizon: float,
               tol: float) -> np.ndarray:
    """Absolute predicted expiries of links (i, j) made from both UAVs' plan states at
    times t (an announcement): t + LLT (``"llt"``, the engine) or t + LET (``"let"``);
    +inf when the lifetime exceeds ``horizon``; t where the pair is out of range then."""
    i, j = np.asarray(i), np.asarray(j)
    t = np.asarray(t, np.float64)
    m = i.size
    both = _host_states(plan, np.r_[i, j], np.r_[t, t])
    a, b = (jax.tree_util.tree_map(lambda f, s=s: f[s], both) for s in (slice(None, m),
                                                                          slice(m, None)))
    if policy == "llt":
        life = _solve(a, b, ranges[i], ranges[j], horizon, tol)
    else:
        life = expiration_time(a.position - b.position,
                               straight_velocities(a) - straight_velocities(b),
                               np.minimum(ranges[i], ranges[j]))
    return np.where(life > horizon, np.inf, t + life)


# --------------------------------------------------------------------------- truth

def route_truths(truth: Truth, routes, t) -> np.ndarray:
    """True residual lifetimes of routes at times t, s: per route, the earliest end of
    the intervals that contain its t (up <= t < down) of its links, minus t; 0.0 when a
    link is not up then. Binary search on the (pair, up) order, then back from each
    pair's last interval (a pair has few). ``routes``: a list of node-id arrays (each
    with >= 2 nodes); t: one time per route."""
    t = np.asarray(t, np.float64)
    count = np.array([len(r) - 1 for r in routes], np.int64)
    owner = np.repeat(np.arange(count.size), count)
    nodes = np.concatenate([np.asarray(r) for r in routes]) if routes else np.zeros(0, int)
    ends = np.cumsum(count + 1)
    tail = np.ones(nodes.size, bool)
    tail[ends - 1] = False                  # a link starts at every node but the last
    u, v = nodes[tail], nodes[np.flatnonzero(tail) + 1]
    key = np.minimum(u, v) * truth.n + np.maximum(u, v)
    tt = t[owner]
    lo = np.searchsorted(truth.key, key, side="left")
    pos = np.searchsorted(truth.key, key, side="right") - 1
    while True:
        back = (pos >= lo) & (truth.up[np.maximum(pos, 0)] > tt)
        if not back.any():
            break
        pos = pos - back
    down = np.where((pos >= lo) & (truth.down[np.maximum(pos, 0)] > tt),
                    truth.down[np.maximum(pos, 0)], -np.inf)
    first = np.full(count.size, np.inf)
    np.minimum.at(first, owner, down)
    return np.maximum(first - t, 0.0)


def route_truth(truth: Truth, route: np.ndarray, t: float) -> float:
    """:func:`route_truths` of one route at one time, s."""
    return float(route_truths(truth, [route], [t])[0])


# --------------------------------------------------------------------------- connectivity

class Connectivity(NamedTuple):
    """When each flow's source and destination are truly connected (a route of links up
    exists), exact at every link event.

    Attributes:
      start, end: (C,) s, the connected periods [start, end), flow by flow in time order
        (consecutive periods of one flow are separated by a disconnected stretch);
      offset: (F + 1,) the periods of flow f are rows offset[f]:offset[f + 1];
      no_route: (F,) s, the time in the window with no route at all.
    """

    start: np.ndarray
    end: np.ndarray
    offset: np.ndarray
    no_route: np.ndarray


def _up_at(truth: Truth, t: float) -> np.ndarray:
    """Rows of the intervals up at t (up <= t < down)."""
    return np.flatnonzero((truth.up <= t) & (truth.down > t))


def flow_connectivity(truth: Truth, flows: np.ndarray) -> Connectivity:
    """The connected periods of every flow (:class:`Connectivity`).

    Connectivity changes only at an instant where a link event merges or splits
    components (:func:`llt_jax.connectivity.component_events`, removals first at an
    instant); at the window start and at each such instant the components of the links
    up then are recomputed (:func:`llt_jax.connectivity.component_labels`, all flows
    queried at once)."""
    from ..connectivity import MERGE, SPLIT, component_events, component_labels

    t_s, t_e, m = truth.t_start, truth.t_end, truth.up.size
    t = np.r_[truth.up, truth.down]
    insert = np.r_[np.ones(m, bool), np.zeros(m, bool)]
    order = np.lexsort((insert, t))
    ev = component_events(truth.n, insert[order], np.tile(truth.i, 2)[order],
                          np.tile(truth.j, 2)[order])
    moved = t[order][(ev.change == MERGE) | (ev.change == SPLIT)]
    instants = np.unique(np.r_[t_s, moved[(moved > t_s) & (moved < t_e)]])
    src, dst = flows[:, 0], flows[:, 1]
    prev = np.zeros(len(flows), bool)
    flips_f, flips_t = [], []                 # (flow, instant) where connectivity flips
    for x in instants:
        up = _up_at(truth, x)
        lab = component_labels(truth.i[up], truth.j[up], truth.n)
        on = lab[src] == lab[dst]
        flip = np.flatnonzero(on != prev)
        flips_f.append(flip)
        flips_t.append(np.full(flip.size, x))
        prev = on
    last = np.flatnonzero(prev)                # still connected at t_end: close there
    f = np.concatenate(flips_f + [last]).astype(np.int64)
    t = np.concatenate(flips_t + [np.full(last.size, t_e)])
    order = np.lexsort((t, f))
    f, t = f[order], t[order]                  # per flow: rise, fall, rise, fall, ...
    start, end = t[0::2], t[1::2]
    counts = np.bincount(f[0::2], minlength=len(flows))
    offset = np.r_[0, np.cumsum(counts)].astype(np.int64)
    connected = np.bincount(f[0::2], weights=end - start, minlength=len(flows))
    return Connectivity(start, end, offset, (t_e - t_s) - connected)


def next_connected(conn: Connectivity, f: int, t: float, t_end: float) -> float:
    """The first instant >= t at which flow f is connected (t_end when never again)."""
    lo, hi = conn.offset[f], conn.offset[f + 1]
    k = lo + int(np.searchsorted(conn.end[lo:hi], t, side="right"))
    if k >= hi:
        return t_end
    return max(float(conn.start[k]), t)


def max_min_at(truth: Truth, src, dst, t) -> np.ndarray:
    """The true max-min residual route lifetime from src to dst at t, s, over the links up
    at t (0 when none connects them; +inf never: lifetimes end at t_end at the latest).
    One forest per distinct t; ``src``, ``dst``, ``t``: (Q,)."""
    src, dst = np.asarray(src, np.int64), np.asarray(dst, np.int64)
    t = np.asarray(t, np.float64)
    out = np.zeros(t.shape)
    times, inverse = np.unique(t, return_inverse=True)
    for q, x in enumerate(times):
        up = _up_at(truth, x)
        if not up.size:
            continue
        rows = np.flatnonzero(inverse == q)
        forest = route_forest(np.c_[truth.i[up], truth.j[up]], truth.down[up] - x, truth.n)
        out[rows] = np.asarray(route_lifetime_between(forest, src[rows], dst[rows])).reshape(-1)
    return out
