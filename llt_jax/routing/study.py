"""Route maintenance over time: how long the routes of a routing policy really last.

:func:`route_study` replays a plan (our smooth-turn model or any trace) for a set of
flows (source, destination) and, for each routing policy, follows the route each flow
uses from ``t_start`` to ``t_end`` against the exact link timeline
(:func:`llt_jax.intervals.link_intervals`). It answers the report's claim: do max-min
routes on accurate LLTs last longer than routes chosen on straight-line predictions or
by hop count?

**What the UAVs know.** Hello ticks t_k = t_start + k * hello_interval; at each tick
every UAV broadcasts its state (position, heading, speed, curvature, climb rate) and a
pair within range then knows the link (the report's link establishment). A policy
deciding at time t in [t_k, t_{k+1}) knows the links of tick k and its own prediction
for each, made from the Hello states (:mod:`llt_jax.routing.study_views`):

* ``"llt"``: the exact LLT of the constant-curvature extrapolation (the report's
  method, done exactly); route = max-min on the predicted residual lifetimes
  (E - t), fewest hops among equals, ties to the lowest node ids.
* ``"let"``: the straight-line link expiration time (Su, Lee and Gerla, 3-D vectors:
  :mod:`llt_jax.routing.let`); max-min as above.
* ``"hops"``: fewest hops over the known links (ties to the lowest node ids, AODV/OLSR
  style); it predicts nothing (predicted lifetime NaN).
* ``"oracle"``: knows the true link state at t (every interval up <= t < down, at once,
  no Hello lag) and the true residual lifetimes down - t; max-min on those. An upper
  bound no protocol reaches; its prediction is its actual lifetime.

A max-min route is unchanged by subtracting t from every lifetime, so a Hello policy's
route at any t in a Hello interval is the route of that tick (one table per tick, every
flow at once, :func:`llt_jax.routing.study_kernels.tick_routes`); its predicted
lifetime is B - t, and when B <= t the policy believes no route is alive.

**A flow over time** (a discrete-event simulation per flow and policy):

* it picks a route at t_start and whenever the route in use breaks (the first true
  link-down on it, exact from the intervals);
* a route whose link is already truly down when it is picked (a link that broke after
  the last Hello) is used and breaks at once: actual lifetime 0, counted as a break; the
  flow then waits for the next Hello tick (new knowledge) instead of picking again at
  the same instant;
* a Hello policy whose knowledge gives, at a break, the very route that just broke (its
  view has not changed since) waits for the next tick without a new record;
* while a Hello policy knows no route (or believes every route expired) the flow is
  down until the next tick; the oracle, while no route exists, waits for the first link
  coming up that connects source and destination (found exactly: a tick window whose
  links, all taken together, do not connect them is skipped whole; otherwise every
  link-up time in it is tried in order);
* a route alive at t_end is censored there.

**reroute="on_change"** also re-evaluates at every trajectory change of a UAV on the
route in use (before it breaks): the changing UAV announces its new state at once (as
the report assumes), so every link known at the last tick with an endpoint that changed
since then is re-predicted from both UAVs' states at that change; the policy then
recomputes the route in use's predicted lifetime and the best available one and
switches when the route in use is predicted to live shorter. Decisions after a break use
the same updated knowledge. ``"hops"`` has no lifetimes and is not affected; the oracle
compares true lifetimes.

**Records** (:class:`RouteStudy`): one per route used, with the selection time, the
route, the predicted and the actual lifetime (first true break; censored at t_end), how
long it was used (shorter than its lifetime only after an ``"on_change"`` switch) and
its hops. :func:`study_summary` gives per policy: route breaks per flow-hour, mean and
median actual route lifetime, mean |predicted - actual|, the fraction of time
connected, mean hops.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..keys import as_key
from ..lifetimes import DEFAULT_HORIZON, DEFAULT_TOL, uav_ranges
from ..plans import Plan
from . import study_views as views
from .study_kernels import graph_tables, oracle_values, threshold_routes, tick_routes

__all__ = ["RouteStudy", "route_study", "study_summary", "POLICIES", "REROUTE",
           "CHUNK_TICKS"]

#: The routing policies :func:`route_study` knows.
POLICIES = ("llt", "let", "hops", "oracle")
#: Re-routing rules.
REROUTE = ("on_break", "on_change")
#: Hello ticks per block of the timeline (tables are built a block at a time).
CHUNK_TICKS = 64

_WIDEST = ("llt", "let")


class RouteStudy(NamedTuple):
    """Every route used in a route study (NumPy arrays, one row per route; see the module
    doc). Rows are grouped by policy (in ``policies`` order), then flow, then time.

    Attributes:
      policy: (R,) str; flow: (R,) int64 row of ``flows``; time: (R,) s, when picked.
      routes: (R, W) int32 UAV rows from source to destination, -1 after it (its length
        is hops + 1).
      hops: (R,) int32 links on the route.
      predicted: (R,) s, the predicted lifetime at selection (NaN for "hops", +inf when
        beyond the horizon).
      actual: (R,) s, from selection to the first true break on the route (0 when a link
        was already down), or to t_end when ``censored``.
      censored: (R,) bool, the route was still up at t_end.
      used: (R,) s, how long the flow used it (= actual unless ``switched``).
      switched: (R,) bool, replaced before it broke (``reroute="on_change"``).
      flows: (F, 2) int64 (source, destination) rows.
      policies: the policies, in order.
      t_start, t_end, hello_interval: s. reroute: the rule. n_uavs: N.
    """

    policy: np.ndarray
    flow: np.ndarray
    time: np.ndarray
    routes: np.ndarray
    hops: np.ndarray
    predicted: np.ndarray
    actual: np.ndarray
    censored: np.ndarray
    used: np.ndarray
    switched: np.ndarray
    flows: np.ndarray
    policies: tuple
    t_start: float
    t_end: float
    hello_interval: float
    reroute: str
    n_uavs: int


# --------------------------------------------------------------------------- checks

def _positive(name, value, allow_inf=False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not (x > 0 and (allow_inf or math.isfinite(x))):
        raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
    return x


def _policies(policies) -> tuple:
    if isinstance(policies, str):
        policies = (policies,)
    try:
        out = tuple(policies)
    except TypeError:
        raise ValueError(f"policies: expected a sequence of {POLICIES}, got {policies!r}") \
            from None
    if not out:
        raise ValueError(f"policies: expected at least one of {POLICIES}")
    for p in out:
        if p not in POLICIES:
            raise ValueError(f"policies: unknown policy {p!r}; expected some of {POLICIES}")
    if len(set(out)) != len(out):
        raise ValueError(f"policies: each policy at most once, got {out}")
    return out


def _flows(flows, n: int, key) -> np.ndarray:
    """(F, 2) int64 flows; an int F draws F distinct (source, destination) pairs."""
    if isinstance(flows, (int, np.integer)) and not isinstance(flows, (bool, np.bool_)):
        f = int(flows)
        if f < 1:
            raise ValueError(f"flows: expected a count >= 1, got {f}")
        if n < 2 or f > n * (n - 1):
            raise ValueError(f"flows: {f} distinct (source, destination) pairs need "
                             f"{f} <= N (N - 1) = {n * (n - 1)}")
        if key is None:
            raise ValueError("key: needed to draw random flows (flows is a count); pass a "
                             "jax.random key or an int seed")
        import jax

        idx = np.asarray(jax.random.choice(as_key(key), n * (n - 1), (f,), replace=False))
        src = idx // (n - 1)
        dst = idx % (n - 1)
        return np.stack([src, dst + (dst >= src)], -1).astype(np.int64)
    a = np.asarray(flows)
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] == 0 or not (
            np.issubdtype(a.dtype, np.integer) and not np.issubdtype(a.dtype, np.bool_)):
        raise ValueError(f"flows: expected a count or a non-empty (F, 2) integer array of "
                         f"(source, destination) UAV rows, got shape {a.shape} dtype "
                         f"{a.dtype}")
    bad = np.flatnonzero((a < 0).any(1) | (a >= n).any(1))
    if bad.size:
        raise ValueError(f"flows: flow {bad[0]} = {a[bad[0]].tolist()}: UAV rows must lie "
                         f"in [0, {n})")
    same = np.flatnonzero(a[:, 0] == a[:, 1])
    if same.size:
        raise ValueError(f"flows: flow {same[0]} goes from UAV {a[same[0], 0]} to itself")
    return a.astype(np.int64)


# --------------------------------------------------------------------------- records

class _Records:
    """Rows of one policy, appended in flow-time order per flow (sorted at the end)."""

    def __init__(self):
        self.rows = []

    def add(self, flow, time, route, predicted, actual, censored, used, switched=False):
        self.rows.append((flow, time, route, predicted, actual, censored, used, switched))

    def arrays(self):
        rows = sorted(self.rows, key=lambda r: (r[0], r[1]))
        if not rows:
            return (np.zeros(0, np.int64), np.zeros(0), [], np.zeros(0), np.zeros(0),
                    np.zeros(0, bool), np.zeros(0), np.zeros(0, bool))
        cols = list(zip(*rows))
        return (np.asarray(cols[0], np.int64), np.asarray(cols[1], np.float64), list(cols[2]),
                np.asarray(cols[3], np.float64), np.asarray(cols[4], np.float64),
                np.asarray(cols[5], bool), np.asarray(cols[6], np.float64),
                np.asarray(cols[7], bool))


def _assemble(records: dict, policies, flows, t_start, t_end, hello, reroute, n):
    parts = [(p, records[p].arrays()) for p in policies]
    width = max([len(r) for _, a in parts for r in a[2]], default=1)
    routes = np.full((sum(len(a[0]) for _, a in parts), width), -1, np.int32)
    row = 0
    for _, a in parts:
        for r in a[2]:
            routes[row, :len(r)] = r
            row += 1
    cat = [np.concatenate([a[c] for _, a in parts]) for c in (0, 1, 3, 4, 5, 6, 7)]
    policy = np.concatenate([np.full(len(a[0]), p, dtype="<U6") for p, a in parts])
    hops = (np.sum(routes >= 0, axis=1) - 1).astype(np.int32)
    return RouteStudy(policy, cat[0], cat[1], routes, hops, cat[2], cat[3], cat[4], cat[5],
                      cat[6], flows, tuple(policies), t_start, t_end, hello, reroute, n)


# --------------------------------------------------------------------------- Hello policies

class _Flow:
    """Simulation state of one flow under one policy."""

    __slots__ = ("t", "prev", "mode", "window", "cands")

    def __init__(self, t):
        self.t = t            # next decision time
        self.prev = None      # the route that just broke at t (bytes), for the same-route rule
        self.mode = "decide"  # oracle: decide / scan / candidates
        self.window = -1
        self.cands = None


def _shared_tables(links: views.ChunkLinks, slots: views.Slots, truth: views.Truth, ticks,
                   k0: int, k1: int) -> dict:
    """The parts of a chunk's Hello tables every Hello policy shares: neighbours, each
    slot's interval, its end and the pair's next start as time ranks, the next tick."""
    n, size, c = truth.n, CHUNK_TICKS, k1 - k0
    iv = links.iv
    m = iv.size
    t_next = np.r_[ticks, truth.t_end][k0 + 1:k1 + 1]
    tr, _ = views.rank_values(np.r_[truth.down[iv], truth.next_up[iv], t_next])
    tn = np.zeros(size, np.int32)
    tn[:c] = tr[2 * m:]
    return dict(nbr=views.neighbours(slots, size, n),
                down=views.table(slots, size, n, tr[:m], 0),
                ivs=views.table(slots, size, n, iv.astype(np.int32), -1),
                reup=views.table(slots, size, n, tr[m:2 * m], 0), t_next=tn)


def _tables(shared: dict, links: views.ChunkLinks, slots: views.Slots, k0: int, k1: int,
            flows, policy: str, hmax: int):
    """Route tables of one Hello policy for the ticks k0 <= k < k1 (every flow): weights
    are the ranks of the policy's predicted expiries (all equal for "hops")."""
    c = k1 - k0
    n = shared["nbr"].shape[1]
    if policy == "hops":
        wv, values = np.ones(links.k.size, np.int32), None
    else:
        wv, values = views.rank_values(links.e_llt if policy == "llt" else links.e_let)
    w = views.table(slots, CHUNK_TICKS, n, wv, 0)
    src = jnp.asarray(flows[:, 0], jnp.int32)
    dst = jnp.asarray(flows[:, 1], jnp.int32)
    while True:
        out = tick_routes(shared["nbr"], w, shared["down"], shared["ivs"], shared["reup"],
                          shared["t_next"], src, dst, hmax=hmax)
        route, hops, first, slow, value, cut = (np.asarray(x) for x in out)
        if not cut[:c].any():
            return (route[:c], hops[:c], first[:c], slow[:c], value[:c], values), hmax
        hmax *= 2


def _hello_chunk(tab, truth: views.Truth, ticks, k0, k1, flows, states, rec: _Records,
                 widest: bool):
    """Advance every flow of one Hello policy through the ticks k0 <= k < k1 (module doc)."""
    route, hops, first, slow, value, values = tab
    t_stop = ticks[k1] if k1 < ticks.size else truth.t_end
    t_end = truth.t_end
    down = truth.down
    nan = math.nan
    for f, st in enumerate(states):
        t, prev = st.t, st.prev
        while t < t_stop:
            k = int(np.searchsorted(ticks, t, side="right")) - 1
            g = k - k0
            later = ticks[k + 1] if k + 1 < ticks.size else t_end
            h = int(hops[g, f])
            if h < 0:
                t, prev = later, None
                continue
            if widest:
                b = float(values[value[g, f] - 1])
                if not b > t:
                    t, prev = later, None
                    continue
            r = route[g, f, :h + 1]
            key = r.tobytes()
            if key == prev:
                t, prev = later, None
                continue
            if slow[g, f]:
                life, _ = views.route_truth(truth, r, t)
                d = t + life
            else:
                d = float(down[first[g, f]])
                life = d - t if d > t else 0.0
            censored = life > 0 and d >= t_end
            if censored:
                life = t_end - t
            rec.add(f, t, r.astype(np.int64), (b - t) if widest else nan, life, censored,
                    life)
            if censored:
                t = t_end
            elif life > 0:
                t, prev = d, key
            else:
                t, prev = later, None
        st.t, st.prev = t, prev


# --------------------------------------------------------------------------- the oracle

def _oracle_bank(truth: views.Truth, links: views.ChunkLinks, ticks, k0: int, k1: int):
    """The oracle's graphs for the ticks of a chunk.

    The oracle weighs a link by the absolute time it goes down. A link already down has
    a weight <= t, so it can be on no route whose value exceeds t: the graph at t in a
    Hello window may keep every link up at the tick plus those that came up since, and
    a route exists iff its max-min value exceeds t. Per tick: the links up then (the
    *base*, whose Prim tables give every max-min rank at once) and the links coming up
    before the next tick (*extra*, sorted by time), as slots with time ranks.
    """
    n = truth.n
    size = CHUNK_TICKS
    k_up = np.searchsorted(ticks, truth.up, side="right") - 1
    late = np.flatnonzero((k_up >= k0) & (k_up < k1) & (truth.up > ticks[np.maximum(k_up, 0)]))
    late = late[np.lexsort((truth.up[late], k_up[late]))]
    g = np.r_[links.k - k0, k_up[late] - k0]
    iv = np.r_[links.iv, late]
    base = np.r_[np.ones(links.k.size, bool), np.zeros(late.size, bool)]
    slots = views.directed_slots(g, truth.i[iv], truth.j[iv], n)
    edges = np.r_[ticks, truth.t_end][k0:k1 + 1]
    _, uniq = views.rank_values(np.r_[truth.up[iv], truth.down[iv], edges])
    up_r = views.time_ranks(uniq, truth.up[iv])
    down_r = views.time_ranks(uniq, truth.down[iv])
    nbr = views.neighbours(slots, size, n)
    w = views.table(slots, size, n, down_r, 0)
    pos, table = graph_tables(nbr, views.table(slots, size, n, np.where(base, down_r, 0), 0))
    # the extra links of each tick, padded to one width
    ge = k_up[late] - k0
    count = np.bincount(ge, minlength=size)
    width = max(8, 1 << max(0, int(count.max(initial=0)) - 1).bit_length())
    col = np.arange(ge.size) - np.searchsorted(ge, ge, side="left")
    extra = [np.zeros((size, width), np.int32) for _ in range(4)]
    for arr, vals in zip(extra, (truth.i[late], truth.j[late], down_r[base.size - late.size:],
                                 up_r[base.size - late.size:])):
        arr[ge, col] = vals
    return dict(nbr=nbr, w=w, vf=views.table(slots, size, n, up_r, 0), down=w,
                ivs=views.table(slots, size, n, iv.astype(np.int32), -1), pos=pos,
                table=table, extra=extra, uniq=uniq, edges=edges, ups_g=ge,
                ups_t=truth.up[late])


def _padded_call(fn, q: int, *arrays):
    """``fn`` on int32 host arrays padded to a bucketed length; NumPy results cut to q."""
    size = views.bucket_rows(q)
    out = fn(*[jnp.asarray(views.padded(np.asarray(x, np.int32), size, 0)) for x in arrays])
    return [np.asarray(x)[:q] for x in (out if isinstance(out, tuple) else (out,))]


def _oracle_routes(bank, graph, src, dst, a, b, hmax):
    """Routes at given max-min ranks (threshold_routes), re-asked with a larger hmax when
    one is cut; returns ((route, hops, first), hmax)."""
    while True:
        route, hops, first = _padded_call(
            lambda *x: threshold_routes(bank["nbr"], bank["w"], bank["vf"], bank["down"],
                                        bank["ivs"], *x, hmax=hmax),
            len(graph), graph, src, dst, a, b)
        if int(hops.max(initial=0)) <= hmax:
            return (route, hops, first), hmax
        hmax *= 2


def _oracle_chunk(bank, truth: views.Truth, ticks, k0, k1, flows, states, rec: _Records,
                  hmax):
    """Advance every flow of the oracle through the ticks k0 <= k < k1, in waves (one
    batch of max-min values for every flow's current step, then one batch of routes):

    * *decide* at t: the max-min value on the graph at t; a route iff it exceeds t;
    * *scan* (no route at t): per later window of the chunk, the value with every link
      of the window taken together; the first window where it exceeds the window's
      start (or t) may connect;
    * *candidates*: the window's start and each link-up time in it, in order; the first
      at which the value exceeds the time is where the flow reconnects.
    """
    uniq, edges = bank["uniq"], bank["edges"]
    ups_g, ups_t = bank["ups_g"], bank["ups_t"]
    t_stop = edges[-1]
    t_end = truth.t_end
    every = np.iinfo(np.int32).max

    def values(ask):
        return _padded_call(
            lambda *x: oracle_values(bank["pos"], bank["table"], *bank["extra"], *x),
            len(ask), [q[2] for q in ask], flows[[q[0] for q in ask], 0],
            flows[[q[0] for q in ask], 1], [q[3] for q in ask])[0]

    while True:
        ask = []          # (flow, kind, graph, a, time, window)
        for f, st in enumerate(states):
            if st.t >= t_stop:
                continue
            k = int(np.searchsorted(ticks, st.t, side="right")) - 1
            if st.mode == "decide":
                ask.append((f, "decide", k - k0, views.time_ranks(uniq, st.t), st.t, k))
            elif st.mode == "scan":
                for m in range(k, k1):
                    ask.append((f, "scan", m - k0, every, max(st.t, ticks[m]), m))
            else:
                for tau in st.cands:
                    ask.append((f, "cand", st.window - k0, views.time_ranks(uniq, tau), tau,
                                st.window))
        if not ask:
            return hmax
        value = values(ask)
        chosen = []       # (flow, time, graph, a, b)
        done = set()
        for q, (f, kind, g, a, tau, m) in enumerate(ask):
            if f in done:
                continue
            st = states[f]
            alive = value[q] > views.time_ranks(uniq, tau)
            if kind == "scan":
                if alive:
                    lo, hi = np.searchsorted(ups_g, [g, g + 1])
                    c = ups_t[lo:hi]
                    start = ticks[m:m + 1]
                    st.cands = np.unique(np.r_[start[start > st.t], c[c > st.t]])
                    st.window, st.mode = m, "candidates"
                    done.add(f)
                elif m == k1 - 1:                # nothing in the chunk: go on after it
                    st.t, st.mode = t_stop, "decide"
                continue
            if alive:
                chosen.append((f, tau, g, a, value[q]))
                done.add(f)
            elif kind == "decide":
                st.mode = "scan"
                done.add(f)
            elif tau == st.cands[-1]:            # no candidate connected: scan on
                st.t = edges[m + 1 - k0]
                st.mode = "scan" if st.t < t_stop else "decide"
                done.add(f)
        if not chosen:
            continue
        (route, hops, _), hmax = _oracle_routes(
            bank, [c[2] for c in chosen], flows[[c[0] for c in chosen], 0],
            flows[[c[0] for c in chosen], 1], [c[3] for c in chosen],
            [c[4] for c in chosen], hmax)
        for q, (f, t, _, _, b) in enumerate(chosen):
            death = float(uniq[b - 1])
            censored = death >= t_end
            life = (t_end if censored else death) - t
            rec.add(f, t, route[q, :hops[q] + 1].astype(np.int64), life, life, censored, life)
            states[f].t, states[f].mode = (t_end if censored else death), "decide"


# --------------------------------------------------------------------------- entry point

def route_study(plan: Plan, comm_range, flows, *, policies=POLICIES, t_start=None, t_end=None,
                hello_interval: float = 1.0, reroute: str = "on_break", key=None,
                horizon: float = DEFAULT_HORIZON, tol: float = DEFAULT_TOL,
                intervals=None) -> RouteStudy:
    """How long routes last under each routing policy, flow by flow (module doc).

    Args:
      plan: the :class:`~llt_jax.Plan` (smooth-turn model or a trace).
      comm_range: m, a scalar or one per UAV (r_ij = min(r_i, r_j)).
      flows: (F, 2) integer (source, destination) UAV rows, or a count F of random
        distinct pairs (source != destination) drawn from ``key``.
      policies: some of ``("llt", "let", "hops", "oracle")``.
      t_start, t_end: s, the window (default: the plan's).
      hello_interval: s, between Hello ticks.
      reroute: ``"on_break"`` (re-route when the route breaks) or ``"on_change"`` (also
        re-evaluate at trajectory changes of UAVs on the route).
      key: a ``jax.random`` key or int seed, for ``flows`` given as a count.
      horizon: s; predictions beyond it are +inf (finite > 0).
      tol: m, the certification tolerance of the link intervals and LLT solves.
      intervals: optional precomputed :func:`llt_jax.intervals.link_intervals` of this
        plan, range and window (saves recomputing it).

    Returns:
      :class:`RouteStudy` (summary: :func:`study_summary`).

    Raises:
      ValueError: a bad argument, naming it.
      SolveError: a link interval or LLT solve failed (no silent answers).
    """
    from ..intervals import link_intervals

    policies = _policies(policies)
    if reroute not in REROUTE:
        raise ValueError(f"reroute: expected one of {REROUTE}, got {reroute!r}")
    hello = _positive("hello_interval", hello_interval)
    horizon = _positive("horizon", horizon)
    if not isinstance(plan, Plan):
        raise ValueError(f"plan: expected a llt_jax.Plan, got {type(plan).__name__}")
    n = int(np.shape(plan.start)[0])
    flows = _flows(flows, n, key)
    ranges = np.asarray(uav_ranges(comm_range, n, jnp.result_type(float)), np.float64)
    if intervals is None:
        intervals = link_intervals(plan, comm_range, t_start, t_end, tol=tol)
    elif (t_start is not None and float(t_start) != intervals.t_start) or (
            t_end is not None and float(t_end) != intervals.t_end):
        raise ValueError(f"intervals: computed for [{intervals.t_start}, {intervals.t_end}], "
                         f"not for t_start={t_start}, t_end={t_end}")
    t_s, t_e = float(intervals.t_start), float(intervals.t_end)
    ticks = views.hello_ticks(t_s, t_e, hello)
    truth = views.prepare_truth(intervals, n, ticks)
    if reroute == "on_change":
        from .study_change import run_on_change
        records = run_on_change(plan, truth, ranges, ticks, flows, policies, horizon, tol)
        return _assemble(records, policies, flows, t_s, t_e, hello, reroute, n)

    records = {p: _Records() for p in policies}
    states = {p: [_Flow(t_s) for _ in range(len(flows))] for p in policies}
    hmax = {p: 32 for p in policies}
    for k0 in range(0, ticks.size, CHUNK_TICKS):
        k1 = min(k0 + CHUNK_TICKS, ticks.size)
        links = views.chunk_links(plan, truth, ranges, ticks, k0, k1,
                                  llt="llt" in policies, let="let" in policies,
                                  horizon=horizon, tol=tol)
        hello_policies = [p for p in policies if p != "oracle"]
        if hello_policies:
            slots = views.directed_slots(links.k - k0, truth.i[links.iv], truth.j[links.iv], n)
            shared = _shared_tables(links, slots, truth, ticks, k0, k1)
            for p in hello_policies:
                tab, hmax[p] = _tables(shared, links, slots, k0, k1, flows, p, hmax[p])
                _hello_chunk(tab, truth, ticks, k0, k1, flows, states[p], records[p],
                             p in _WIDEST)
        if "oracle" in policies:
            hmax["oracle"] = _oracle_chunk(_oracle_bank(truth, links, ticks, k0, k1), truth,
                                           ticks, k0, k1, flows, states["oracle"],
                                           records["oracle"], hmax["oracle"])
    return _assemble(records, policies, flows, t_s, t_e, hello, reroute, n)


# --------------------------------------------------------------------------- summary

def _stat(fn, x) -> float:
    return float(fn(x)) if x.size else math.nan


def study_summary(study: RouteStudy) -> dict:
    """Per-policy summary of a :class:`RouteStudy`, JSON-ready (NaN for an empty mean).

    For each policy: ``routes`` (records), ``breaks`` (routes that broke while in use,
    dead-on-arrival ones included) and ``breaks_per_flow_hour``; ``dead_on_arrival``
    (a link already down when picked); ``switches`` (``"on_change"``); ``mean_lifetime``
    and ``median_lifetime``, s, of the actual lifetimes of all routes used (a route alive
    at t_end counts with its censored lifetime, a lower bound); ``mean_abs_error``, s,
    mean |predicted - actual| over routes with a finite prediction that were not
    censored (NaN for "hops"); ``unbounded_predictions`` (predicted +inf);
    ``connected_fraction``, the share of flow time with a route in use; ``mean_hops``.
    Also ``flows``, ``flow_hours``, the window and the options.
    """
    duration = study.t_end - study.t_start
    f = len(study.flows)
    flow_hours = f * duration / 3600.0
    out = {"flows": f, "flow_hours": flow_hours, "t_start": study.t_start,
           "t_end": study.t_end, "hello_interval": study.hello_interval,
           "reroute": study.reroute, "n_uavs": study.n_uavs, "policies": {}}
    for p in study.policies:
        m = study.policy == p
        actual, pred = study.actual[m], study.predicted[m]
        cens, sw = study.censored[m], study.switched[m]
        breaks = int(np.count_nonzero(~cens & ~sw))
        finite = np.isfinite(pred) & ~cens
        out["policies"][p] = {
            "routes": int(m.sum()), "breaks": breaks,
            "breaks_per_flow_hour": breaks / flow_hours,
            "dead_on_arrival": int(np.count_nonzero(actual == 0)),
            "switches": int(np.count_nonzero(sw)),
            "mean_lifetime": _stat(np.mean, actual),
            "median_lifetime": _stat(np.median, actual),
            "mean_abs_error": _stat(np.mean, np.abs(pred[finite] - actual[finite])),
            "unbounded_predictions": int(np.count_nonzero(np.isinf(pred))),
            "connected_fraction": float(study.used[m].sum() / (f * duration)),
            "mean_hops": _stat(np.mean, study.hops[m].astype(float)),
        }
    return out
