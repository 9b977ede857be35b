"""Route maintenance over time: how long the routes of a routing policy really last.

:func:`route_study` replays a plan (our smooth-turn model or any trace) for a set of
flows (source, destination) and, for each routing policy, follows the route each flow
uses from ``t_start`` to ``t_end`` against the exact link timeline
(:func:`llt_jax.intervals.link_intervals`). It answers the report's claim: do max-min
routes on accurate LLTs last longer than routes chosen on straight-line predictions or
by hop count?

**What the UAVs know.** Hello ticks t_k = t_start + k * hello_interval; at each tick
every UAV broadcasts its state (position, heading, speed, curvature, climb rate) and a
pair within range then knows the link. A policy deciding at t in [t_k, t_{k+1}) uses the
links of tick k and, for each, a predicted absolute expiry E made from the Hello states
(:mod:`llt_jax.experiments.study_views`); a link with E <= t (+ :data:`EXPIRY_TOL`) is
believed gone.

* ``"llt"``: E = t_k + the exact LLT of the constant-curvature extrapolation (the
  report's method); route = max-min on the predicted residual lifetimes E - t.
* ``"let"``: E = t_k + the straight-line link expiration time (Su, Lee and Gerla, 3-D
  vectors: :mod:`llt_jax.routing.let`); max-min as above.
* ``"hops"``: fewest hops over the known links; it predicts nothing (predicted NaN).
* ``"oracle"``: perfect knowledge at the same decision instants as the Hello policies:
  at a Hello tick it takes the route that reaches farthest, the max-min over the links
  truly up then weighed by their true residual lifetimes (its prediction is its actual
  lifetime). It is the bound: a route alive at t is alive at every later instant until
  it breaks, so within a connected period the farthest reach never decreases, and by
  induction the oracle's k-th break comes no earlier than the k-th break of any policy
  that takes a live route whenever one exists at its decision ticks (interval cover: no
  such policy breaks less); at every decision instant no route outlives the oracle's
  choice then (``RouteStudy.bound``, the paired metric). A policy can break less only
  by idling while a route exists, which the outage split shows (``study_summary``).
  With ``reroute="on_change"`` the oracle re-decides at every trajectory change of any
  UAV (a superset of every policy's switch instants, so the bound still holds),
  switching when a route reaches farther than its own.
* ``"oracle_instant"`` (on request, not a bound): perfect knowledge reconnecting at any
  instant, at the break itself or at the first instant a route exists (exact, from the
  flow's connected periods); it measures what the Hello delay costs. (One forest per
  Hello window serves it: every link up at some instant of the window, weighed by its
  down time, is a superset of the truth at t; when the route it gives is truly up at t
  with the same value it is the truth's route, else the forest of the links up at t is
  built.)

Routes come from :func:`llt_jax.routing.forest.forest_route` (max-min value, then
fewest hops among those routes, ties to the lowest node ids). Subtracting the same t
from every weight changes no max-min route, so one forest per tick and policy serves
every decision in that Hello interval. Under ``reroute="on_break"`` the Hello policies
decide at ticks only, each decision a function of its tick alone, so they run batched:
the graphs of a chunk of :data:`CHUNK_TICKS` ticks side by side, one forest per
weighting for all of them, the flows advancing in rounds of batched route searches
(:mod:`llt_jax.experiments.study_ticks`); the same routes and records as one forest per
tick. Under ``reroute="on_change"`` a decision of ``"llt"``, ``"let"`` or the oracle is a
function of its instant alone (a tick or a trajectory change, with the announcements
made since the tick), so they run batched the same way over every tick and change
instant of a chunk, each link re-predicted once per announcement
(:mod:`llt_jax.experiments.study_changes`; ``"hops"`` never switches: it decides at
ticks there). The instant oracle runs one Hello window at a time.

**A flow over time** (a discrete-event simulation per flow and policy):

* it picks a route at t_start and, after the route in use breaks (the first true
  link-down on it, exact from the intervals), at the first Hello tick at or after the
  break: the policies decide at Hello ticks, with the knowledge of that tick (the
  instant oracle excepted);
* a link known at a tick is truly up then, so a route picked at a tick is alive; a
  route picked at a trajectory change (``"on_change"``) may hold a link that went down
  since the tick: it is used and breaks at once (actual lifetime 0, counted as a
  break), and the flow waits for the next tick;
* while a policy knows no route (or believes every route expired) the flow is down
  until the next tick;
* a route still up at t_end is censored there.

**Connectivity** (:func:`llt_jax.experiments.study_views.flow_connectivity`): when each
flow's source and destination are truly connected, exact at every link event; it
gives each flow's no-route time and the instant oracle's reconnection instants.

**reroute="on_change"**: every UAV also announces its state at each trajectory change
(a triggered Hello, its neighbours answering), so a link's prediction is the one made
from both UAVs' states at the latest announcement by either end (the tick or a change
since). At each trajectory change of a UAV on the route in use the policy recomputes
the route's predicted lifetime and the best available one, and switches when the route
in use is predicted to live shorter by more than :data:`EXPIRY_TOL` (a route predicted to
end with the one in use, within rounding, is no reason to switch). ``"hops"`` has no
lifetimes and never switches; the oracle compares true residual lifetimes, with the same
margin.

**Records** (:class:`RouteStudy`, as a table: :mod:`llt_jax.experiments.study_records`):
one per route used, with the selection time, the route, the predicted and the actual
lifetime (first true break, censored at t_end), how long it was used (shorter only
after an ``"on_change"`` switch), its hops and the paired bound (the oracle's route
lifetime at that instant); per policy and flow the route searches; per flow the time
no route existed.

**Metrics** (:func:`study_summary`, per policy): the route lifetime distribution (mean,
median, 10th and 90th percentiles); breaks per flow-hour and per connected flow-hour
(per hour with a route in use); the connected fraction and the outage in two parts (no
route existed / a route existed but the policy had none); route searches per flow-hour
(a control-overhead proxy: each would be a route discovery) and switches; the paired
metric (mean actual / bound and mean bound - actual over the records, 1 and 0 for the
oracle); prediction errors; hops.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..batching import owner_index, run_positions, spans
from ..engine.options import DEFAULT_HORIZON, DEFAULT_TOL
from ..limits import check_number
from ..plans import Plan
from ..status import SolveError, Status
from . import study_views as views
from ..routing.forest import forest_route, route_forest, route_lifetime_between
from .study_options import (KNOWN_POLICIES, POLICIES, REROUTE, check_flows, check_policies,
                            check_reroute, check_ticks)
from .study_changes import (CHANGE_POLICIES, ChangeFlow, change_flows, decide_changes,
                            next_change, tick_time)
from .study_routes import forest_routes
from .study_ticks import (TICK_POLICIES, Records, RouteRows, decide_chunk, route_rows,
                          tick_flows)

__all__ = ["RouteStudy", "route_study", "study_summary", "POLICIES", "KNOWN_POLICIES", "REROUTE",
           "CHUNK_TICKS", "EXPIRY_TOL"]

#: Hello ticks whose known links are predicted together (one batch of LLT solves).
CHUNK_TICKS = 64

#: s: a route predicted to live no longer than this at a decision is believed expired.
#: At the instant a predicted break happens, the LLT (the exact interval end) and the
#: straight-line closed form give the same expiry up to rounding (~1e-14 s); without a
#: tolerance one would see the link expired and the other not. Under on_change it is
#: also the margin by which a route must outlive the one in use for a switch (two routes
#: through one bottleneck link end together, up to the rounding of their lifetimes).
EXPIRY_TOL = 1e-9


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
      bound: (R,) s, the paired bound: the true max-min residual route lifetime at the
        record's ``time`` (the oracle's choice had it decided then; censored at t_end).
        ``actual <= bound`` always; the oracle's own records have ``actual == bound``.
      searches: (P, F) int64, route searches of each policy and flow: the decisions made
        without a route in use (t_start, each Hello tick until one is found, right after
        a switch; the instant oracle's at breaks and reconnections).
      no_route: (F,) s, the time no route truly existed for each flow (the same for
        every policy).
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
    bound: np.ndarray
    searches: np.ndarray
    no_route: np.ndarray
    flows: np.ndarray
    policies: tuple
    t_start: float
    t_end: float
    hello_interval: float
    reroute: str
    n_uavs: int


# --------------------------------------------------------------------------- simulation

class _Sim(NamedTuple):
    """What every decision reads: the plan, the truth, the options, the changes."""

    plan: Plan
    truth: views.Truth
    ranges: np.ndarray
    ticks: np.ndarray
    flows: np.ndarray
    on_change: bool
    horizon: float
    tol: float
    change_t: np.ndarray      # every trajectory change in the window, sorted, s
    change_u: np.ndarray      # ... and its UAV
    change_pad: np.ndarray    # (N, S) each UAV's change times in the window, inf padded
    conn: views.Connectivity  # when each flow is truly connected


class _Tick:
    """The instant oracle's view of one Hello window: the links known at the tick and the
    forests built from them or from the truth (cached)."""

    def __init__(self, sim: _Sim, links: views.ChunkLinks, k: int):
        lo, hi = np.searchsorted(links.k, [k, k + 1])
        self.iv = links.iv[lo:hi]
        self.t = float(sim.ticks[k])
        self.next = tick_time(sim, k + 1)
        self.forests = {}
        self.cache = {}
        self.lives = {}

    def routes(self, sim: _Sim, fs, t) -> None:
        """Routes of flows ``fs`` deciding at times ``t`` on the window's forest and their
        true lifetimes then, one batch
        (:func:`~llt_jax.experiments.study_routes.forest_routes`,
        :func:`~llt_jax.experiments.study_views.route_truths`), into the caches."""
        t = np.asarray(t, np.float64)
        forest = self.forest(sim, "oracle_instant", t[0])
        flows = sim.flows[np.asarray(fs)]
        routes, b = forest_routes(forest, flows[:, 0], flows[:, 1])
        some = [q for q, r in enumerate(routes) if r.size]
        lives = views.route_truths(sim.truth, [routes[q] for q in some], t[some])
        for q, life in zip(some, lives):
            self.lives[fs[q]] = (t[q], routes[q], float(life))
        for q, f in enumerate(fs):
            self.cache[f] = (routes[q], float(b[q]))

    def life(self, sim: _Sim, f: int, route, t: float) -> float:
        """True residual lifetime of flow f's route at t (from the batch when there)."""
        got = self.lives.get(f)
        if got is not None and got[0] == t and got[1] is route:
            return got[2]
        return views.route_truth(sim.truth, route, t)

    def route(self, sim: _Sim, f: int):
        """(route, forest value) of flow f on the window's forest (cached)."""
        if f not in self.cache:
            forest = self.forest(sim, "oracle_instant", self.t)
            routes, b = forest_routes(forest, sim.flows[f:f + 1, 0], sim.flows[f:f + 1, 1])
            self.cache[f] = (routes[0], float(b[0]))
        return self.cache[f]

    def forest(self, sim: _Sim, kind: str, t: float):
        """``"oracle"``: the forest of the links truly up at t, weighed by their true
        residual lifetimes (at the tick: the links known then). ``"oracle_instant"``:
        every link truly up at some instant of the Hello window, weighed by its absolute
        down time (a pair's latest interval), a superset of the truth at any t in the
        window."""
        if kind == "oracle":
            if t not in self.forests:
                self.forests[t] = (
                    route_forest(np.c_[sim.truth.i[self.iv], sim.truth.j[self.iv]],
                                 sim.truth.down[self.iv] - t, sim.truth.n)
                    if t == self.t else _up_forest(sim, t))
            return self.forests[t]
        if kind not in self.forests:
            tr = sim.truth
            idx = np.flatnonzero((tr.up < self.next) & (tr.down > self.t))[::-1]
            idx = idx[np.unique(tr.key[idx], return_index=True)[1]]
            self.forests[kind] = route_forest(np.c_[tr.i[idx], tr.j[idx]], tr.down[idx], tr.n)
        return self.forests[kind]


def _up_forest(sim: _Sim, t: float):
    """Forest of the links truly up at t, weighed by their true residual lifetimes."""
    tr = sim.truth
    m = (tr.up <= t) & (tr.down > t)
    return route_forest(np.c_[tr.i[m], tr.j[m]], tr.down[m] - t, tr.n)


def _best(sim: _Sim, tick: _Tick, f: int, t: float):
    """The instant oracle's route for flow f at t: (route, true lifetime) or (None, the
    next instant the flow is connected)."""
    s, d = (int(x) for x in sim.flows[f])
    # the max-min route on the window's superset is the truth's when it is up at t
    # with that value (fewest hops and ids too: the truth's candidates are a subset)
    route, b = tick.route(sim, f)
    life = tick.life(sim, f, route, t) if b > t else 0.0
    if b > t and life != b - t:
        route, life = forest_route(_up_forest(sim, t), s, d)
    return ((route, life) if life > 0
            else (None, views.next_connected(sim.conn, f, t, sim.truth.t_end)))


def _advance(sim: _Sim, tick: _Tick, f: int, fl: ChangeFlow, rows: list):
    """Run flow f under the instant oracle through the Hello window of ``tick`` (module
    doc): it decides at once when a route breaks or one appears; under on_change it also
    re-decides at every trajectory change, switching when a route reaches farther."""
    t_end = sim.truth.t_end
    while True:
        if fl.route is None:
            if fl.t >= tick.next:
                return
            fl.searches += 1
            route, predicted = _best(sim, tick, f, fl.t)
            if route is None:
                fl.t = predicted                    # the retry time
                continue
            life = tick.life(sim, f, route, fl.t)
            censored = life > 0 and fl.t + life >= t_end
            actual = t_end - fl.t if censored else life
            rows.append([f, fl.t, route, predicted, actual, censored, actual, False, None])
            if life > 0:
                fl.route, fl.death, fl.row = route, fl.t + life, len(rows) - 1
            else:                                   # dead on arrival: wait for news
                fl.t = tick.next
            continue
        change = next_change(sim, "oracle", fl.route, fl.t) if sim.on_change else math.inf
        if min(fl.death, change) >= tick.next:
            return
        if fl.death <= change:                      # the route breaks: decide at once
            fl.t = fl.death
            fl.route = None
            continue
        fl.t = change
        # the true max-min value first (no route search): a switch is rare
        s, d = sim.flows[f]
        forest = tick.forest(sim, "oracle", change)
        if float(np.asarray(route_lifetime_between(forest, s, d))) > (fl.death - change
                                                                      + EXPIRY_TOL):
            # switch: decide again at once
            rec = rows[fl.row]
            rec[6], rec[7] = change - rec[1], True
            fl.route = None


def _tick_bounds(sim: _Sim, tick: _Tick, rows: list) -> None:
    """The paired bound (true max-min at the instant) of the records picked at the tick,
    from the oracle's forest of the tick (the same forest the oracle decides on)."""
    at = [r for r in rows if r[1] == tick.t]
    if not at:
        return
    forest = tick.forest(sim, "oracle", tick.t)
    f = np.array([r[0] for r in at], np.int64)
    b = np.asarray(route_lifetime_between(forest, sim.flows[f, 0], sim.flows[f, 1]))
    for r, x in zip(at, b.reshape(-1)):
        r[8] = float(x)


def _block(rows: list) -> Records:
    """The record rows of the Hello-window simulation (lists) as one :class:`Records`."""
    def col(c, dtype):
        return np.asarray([r[c] for r in rows], dtype).reshape(-1)

    return Records(col(0, np.int64), col(1, np.float64), [r[2] for r in rows],
                   col(3, np.float64), col(4, np.float64), col(5, bool), col(6, np.float64),
                   col(7, bool), np.array([np.nan if r[8] is None else r[8] for r in rows],
                                          np.float64))


def _joined(parts) -> RouteRows:
    """RouteRows blocks one after the other."""
    return RouteRows(np.concatenate([x.length for x in parts]),
                     np.concatenate([x.nodes for x in parts]))


def _reordered(routes: RouteRows, order) -> RouteRows:
    """The routes in ``order`` (a permutation of their rows)."""
    start = np.cumsum(routes.length) - routes.length
    length = routes.length[order]
    return RouteRows(length, routes.nodes[spans(start[order], length)])


def _assemble(blocks: dict, policies, flows, t_start, t_end, hello, reroute, n, truth,
              searches, no_route) -> RouteStudy:
    """RouteStudy from the :class:`Records` blocks of each policy (sorted by flow, then
    time), with the paired bound of every record (the true max-min at its instant)."""
    parts, names = [], []
    for p in policies:
        got = blocks[p] or [_block([])]
        cat = Records(*[np.concatenate([getattr(x, f) for x in got]) if f != "routes"
                        else _joined([route_rows(x.routes) for x in got])
                        for f in Records._fields])
        order = np.lexsort((cat.time, cat.flow))
        parts.append(cat._replace(**{f: (getattr(cat, f)[order] if f != "routes"
                                         else _reordered(cat.routes, order))
                                     for f in Records._fields}))
        names += [p] * order.size
    rec = Records(*[np.concatenate([getattr(x, f) for x in parts]) if f != "routes"
                    else _joined([x.routes for x in parts]) for f in Records._fields])
    length = rec.routes.length
    routes = np.full((length.size, max(int(length.max(initial=1)), 1)), -1, np.int32)
    if length.size:
        owner = owner_index(length)
        routes[owner, run_positions(length, owner)] = rec.routes.nodes
    flow, time, bound = rec.flow, rec.time, rec.bound.copy()
    late = np.flatnonzero(np.isnan(bound))      # decided off the Hello ticks
    bound[late] = views.max_min_at(truth, flows[flow[late], 0], flows[flow[late], 1],
                                   time[late])
    bound = np.minimum(bound, t_end - time)
    return RouteStudy(np.asarray(names, f"<U{max(map(len, policies))}"),
                      flow, time, routes, (length - 1).astype(np.int32), rec.predicted,
                      rec.actual, rec.censored, rec.used, rec.switched,
                      bound, searches, np.asarray(no_route, np.float64),
                      flows, tuple(policies), t_start, t_end, hello, reroute, n)


def _change_times(plan: Plan, t_start: float, t_end: float):
    """Trajectory changes strictly inside the window: (times, UAVs) sorted by time, and
    (N, S) each UAV's change times (inf padded)."""
    start = np.asarray(plan.start, np.float64)[:, 1:]
    inside = (start > t_start) & (start < t_end)
    u, s = np.nonzero(inside)
    t = start[u, s + 0]
    order = np.argsort(t, kind="stable")
    return t[order], u[order], np.where(inside, start, np.inf)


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
      hello_interval: s, between Hello ticks (finite > 0).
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
    from ..engine.options import uav_ranges

    policies = check_policies(policies)
    reroute = check_reroute(reroute)
    hello = check_number("hello_interval", hello_interval, low=0, low_open=True, unit="s")
    horizon = check_number("horizon", horizon, low=0, low_open=True, unit="s")
    if not isinstance(plan, Plan):
        raise ValueError(f"plan: expected a llt_jax.Plan, got {type(plan).__name__}")
    n = int(np.shape(plan.start)[0])
    flows = check_flows(flows, n, key)
    # the precision of the plan, as link_intervals uses, so truth and predictions agree
    ranges = np.asarray(uav_ranges(comm_range, n, np.asarray(plan.start).dtype), np.float64)
    # the window as link_intervals takes it, to refuse an unbounded tick count first
    t_lo = float(np.min(np.asarray(plan.start)[:, 0])) if t_start is None else t_start
    t_hi = float(plan.end) if t_end is None else t_end
    try:
        span = float(t_hi) - float(t_lo)
    except (TypeError, ValueError):
        span = math.nan               # link_intervals names the bad window argument
    if span > 0:
        check_ticks(hello, span)
    if intervals is None:
        intervals = link_intervals(plan, comm_range, t_start, t_end, tol=tol)
    elif (t_start is not None and float(t_start) != intervals.t_start) or (
            t_end is not None and float(t_end) != intervals.t_end):
        raise ValueError(f"intervals: computed for [{intervals.t_start}, {intervals.t_end}], "
                         f"not for t_start={t_start}, t_end={t_end}")
    elif intervals.j.size and int(intervals.j.max()) >= n:
        raise ValueError(f"intervals: UAV {int(intervals.j.max())} does not exist in a plan "
                         f"of {n} UAVs")
    if intervals.failed.shape[0]:
        # a failed pair's intervals are missing: it would read as a link never up
        raise SolveError(f"intervals: {intervals.failed.shape[0]} pair(s) failed to solve "
                         "(LinkIntervals.failed); their links are unknown, so no route study "
                         "can be made from them", np.bincount(intervals.failed_status,
                                                              minlength=len(Status)))
    t_s, t_e = float(intervals.t_start), float(intervals.t_end)
    ticks = views.hello_ticks(t_s, t_e, hello)
    truth = views.prepare_truth(intervals, n, ticks)
    sim = _Sim(plan, truth, ranges, ticks, flows, reroute == "on_change", horizon, float(tol),
               *_change_times(plan, t_s, t_e), views.flow_connectivity(truth, flows))
    rows = {p: [] for p in policies}
    # on_break: the tick policies' decisions batched per chunk (study_ticks); on_change:
    # the same policies batched per chunk over ticks and change instants (study_changes);
    # the instant oracle one Hello window at a time
    fast = [p for p in policies if p in TICK_POLICIES] if not sim.on_change else []
    changing = [p for p in policies if p in CHANGE_POLICIES] if sim.on_change else []
    slow = [p for p in policies if p not in fast and p not in changing]
    batched = {p: tick_flows(len(flows)) for p in fast}
    changed = {p: change_flows(len(flows), t_s) for p in changing}
    state = {p: change_flows(len(flows), t_s) for p in slow}
    for k0 in range(0, ticks.size, CHUNK_TICKS):
        k1 = min(k0 + CHUNK_TICKS, ticks.size)
        links = views.chunk_links(plan, sim.truth, ranges, ticks, k0, k1,
                                  llt="llt" in policies, let="let" in policies,
                                  horizon=horizon, tol=float(tol))
        if fast:
            decide_chunk(truth, ticks, flows, links, k0, k1, fast, batched, rows,
                         expiry_tol=EXPIRY_TOL)
        if changing:
            decide_changes(sim, links, k0, k1, changing, changed, rows,
                           expiry_tol=EXPIRY_TOL)
        for k in range(k0, k1) if slow else ():
            tick = _Tick(sim, links, k)
            before = {p: len(rows[p]) for p in slow}
            for p in slow:
                # flows deciding in this window: at the tick, at a break in the window
                waiting = [(f, fl.t if fl.route is None else fl.death)
                           for f, fl in enumerate(state[p])
                           if (fl.t if fl.route is None else fl.death) < tick.next]
                if waiting:
                    tick.routes(sim, *(list(x) for x in zip(*waiting)))
                for f, fl in enumerate(state[p]):
                    _advance(sim, tick, f, fl, rows[p])
            _tick_bounds(sim, tick, [r for p in slow for r in rows[p][before[p]:]])
    searches = np.array([batched[p].searches if p in batched
                         else [fl.searches for fl in (changed | state)[p]]
                         for p in policies], np.int64)
    blocks = {p: rows[p] if p in batched else [_block(rows[p])] for p in policies}
    return _assemble(blocks, policies, flows, t_s, t_e, hello, reroute, n, truth, searches,
                     sim.conn.no_route)


# --------------------------------------------------------------------------- summary

def _stat(fn, x) -> float:
    return float(fn(x)) if x.size else math.nan


def study_summary(study: RouteStudy) -> dict:
    """Per-policy summary of a :class:`RouteStudy`, JSON-ready (NaN for an empty mean).

    For each policy (F flows over a window of T s; flow time F T):

    * ``routes``: records (routes used); ``breaks``: routes that broke while in use
      (dead-on-arrival ones included; not censored, not switched);
      ``breaks_per_flow_hour``: breaks per hour of flow time (F T);
      ``breaks_per_connected_flow_hour``: breaks per hour of time with a route in use
      (route quality, apart from how long the policy was connected);
    * route lifetime distribution, s, of the actual lifetimes of all routes used (a
      route alive at t_end counts with its censored lifetime, a lower bound):
      ``mean_lifetime``, ``median_lifetime``, ``p10_lifetime``, ``p90_lifetime``;
    * ``connected_fraction``: share of flow time with a route in use; the rest is
      outage in two parts, ``outage_no_route`` (no route truly existed: the same for
      every policy) and ``outage_policy`` (a route existed but the policy had none:
      waiting for the next Hello tick, or believing every known route expired); the
      three add up to 1;
    * ``searches`` and ``searches_per_flow_hour``: route searches (decisions made
      without a route in use: a control-overhead proxy, each would be a route
      discovery); ``switches``: routes replaced before they broke (``"on_change"``);
    * paired metric: ``paired_ratio``, the mean over records of actual / bound, and
      ``paired_shortfall``, s, the mean of bound - actual, where the bound is the
      oracle's route lifetime at the same decision instant (``RouteStudy.bound``;
      records with no route at all then are left out): 1 and 0 for the oracle;
    * ``dead_on_arrival`` (a link already down when picked); ``mean_abs_error`` and
      ``median_abs_error``, s, of |predicted - actual| over routes with a finite
      prediction that were not censored (NaN for "hops"; the mean is dominated by the few
      routes predicted to outlive a trajectory change by far); ``unbounded_predictions``
      (predicted +inf); ``mean_hops``.

    Also ``flows``, ``flow_hours``, the window and the options.
    """
    duration = study.t_end - study.t_start
    f = len(study.flows)
    flow_hours = f * duration / 3600.0
    no_route = float(np.sum(study.no_route)) / (f * duration)
    out = {"flows": f, "flow_hours": flow_hours, "t_start": study.t_start,
           "t_end": study.t_end, "hello_interval": study.hello_interval,
           "reroute": study.reroute, "n_uavs": study.n_uavs, "policies": {}}
    for q, p in enumerate(study.policies):
        m = study.policy == p
        actual, pred = study.actual[m], study.predicted[m]
        cens, sw, bound = study.censored[m], study.switched[m], study.bound[m]
        breaks = int(np.count_nonzero(~cens & ~sw))
        finite = np.isfinite(pred) & ~cens
        connected = float(study.used[m].sum() / (f * duration))
        paired = bound > 0
        searches = int(study.searches[q].sum())
        out["policies"][p] = {
            "routes": int(m.sum()), "breaks": breaks,
            "breaks_per_flow_hour": breaks / flow_hours,
            "breaks_per_connected_flow_hour": (breaks / (flow_hours * connected)
                                               if connected > 0 else math.nan),
            "mean_lifetime": _stat(np.mean, actual),
            "median_lifetime": _stat(np.median, actual),
            "p10_lifetime": _stat(lambda x: np.quantile(x, 0.1), actual),
            "p90_lifetime": _stat(lambda x: np.quantile(x, 0.9), actual),
            "connected_fraction": connected,
            "outage_no_route": no_route,
            "outage_policy": max(1.0 - connected - no_route, 0.0),
            "searches": searches, "searches_per_flow_hour": searches / flow_hours,
            "switches": int(np.count_nonzero(sw)),
            "paired_ratio": _stat(np.mean, actual[paired] / bound[paired]),
            "paired_shortfall": _stat(np.mean, bound[paired] - actual[paired]),
            "dead_on_arrival": int(np.count_nonzero(actual == 0)),
            "mean_abs_error": _stat(np.mean, np.abs(pred[finite] - actual[finite])),
            "median_abs_error": _stat(np.median, np.abs(pred[finite] - actual[finite])),
            "unbounded_predictions": int(np.count_nonzero(np.isinf(pred))),
            "mean_hops": _stat(np.mean, study.hops[m].astype(float)),
        }
    return out
