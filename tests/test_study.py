"""Route study (llt_jax.route_study): hand-made answers, every actual lifetime against
dense sampling of the plan positions refined with brentq, the oracle against networkx
max-min routes on the true link state, llt == let on straight flight, inputs."""

import math

import networkx as nx
import numpy as np
import pytest
from scipy.optimize import brentq

import llt_jax
from llt_jax import Swarm
from llt_jax.intervals import link_intervals
from llt_jax.plans import plan_from_segments, plan_from_waypoints, plan_positions
from llt_jax.routing.let import expiration_time, let_matrix, let_pairs
from llt_jax.scenarios import area_side

R = 800.0
ALL = ("llt", "let", "hops", "oracle", "oracle_instant")


def _smooth_plan(n, duration, seed):
    side = area_side(n, R, 8.0)
    model = llt_jax.SmoothTurn(area=(0.0, 0.0, side, side), min_wait=10.0, max_wait=30.0)
    return llt_jax.smooth_turn_plan(seed, n, duration, model)


@pytest.fixture(scope="module")
def smooth():
    plan = _smooth_plan(24, 150.0, 3)
    li = link_intervals(plan, R)
    studies = {rr: llt_jax.route_study(plan, R, 8, key=5, reroute=rr, intervals=li,
                                       policies=ALL)
               for rr in ("on_break", "on_change")}
    return plan, li, studies


def _positions(plan, t):
    """(T, N, 3) plan positions by our own NumPy closed forms (arc or straight, climb)."""
    start = np.asarray(plan.start)
    seg = {f: np.asarray(getattr(plan.segments, f)) for f in plan.segments._fields}
    t = np.atleast_1d(np.asarray(t, np.float64))
    k = np.maximum(np.stack([np.searchsorted(row, t, side="right") - 1 for row in start], 1), 0)
    u = np.arange(start.shape[0])[None, :]
    dt = t[:, None] - start[u, k]
    p0, psi, v = seg["position"][u, k], seg["heading"][u, k], seg["speed"][u, k]
    kap, climb = seg["curvature"][u, k], seg["climb_rate"][u, k]
    turn = np.abs(kap) > 0
    kk = np.where(turn, kap, 1.0)
    x = np.where(turn, (np.sin(psi + kap * v * dt) - np.sin(psi)) / kk, v * dt * np.cos(psi))
    y = np.where(turn, (np.cos(psi) - np.cos(psi + kap * v * dt)) / kk, v * dt * np.sin(psi))
    return p0 + np.stack([x, y, climb * dt], -1)


_GRIDS = {}


def _dense_break(plan, route, t0, t_end, step=0.01, r=R):
    """First time >= t0 at which a link of the route reaches the range: dense samples of
    our own position evaluation, the crossing refined with brentq (inf: none before t_end;
    t0 when a link is out of range just after t0: at t0 itself a link going down or
    coming up then is at the range exactly)."""
    a, b = route[:-1], route[1:]

    def dist(t):
        p = _positions(plan, t)
        return np.linalg.norm(p[:, a] - p[:, b], axis=-1)

    key = (id(plan), t_end, step)
    if key not in _GRIDS:                     # one dense grid per plan, sliced per route
        g = np.arange(0.0, t_end, step)
        _GRIDS[key] = g, _positions(plan, g)
    g, p = _GRIDS[key]
    k = np.searchsorted(g, t0 + 1e-7, side="right")
    grid = np.r_[t0 + 1e-7, g[k:], t_end]
    d = np.r_[dist([t0 + 1e-7]), np.linalg.norm(p[k:, a] - p[k:, b], axis=-1), dist([t_end])]
    out = np.any(d >= r, axis=1)
    if out[0]:                  # out of range right after t0: dead on arrival
        return t0
    if not out.any():
        return math.inf
    i = int(np.argmax(out))
    link = int(np.argmax(d[i] >= r))
    return brentq(lambda t: dist(t)[0, link] - r, grid[i - 1], grid[i], xtol=1e-12)


def test_own_positions_match_the_plan(smooth):
    plan = smooth[0]
    t = np.linspace(0.0, 150.0, 301)
    np.testing.assert_allclose(_positions(plan, t), np.asarray(plan_positions(plan, t)),
                               atol=1e-6)


@pytest.mark.parametrize("reroute", ["on_break", "on_change"])
def test_actual_lifetimes_against_dense_sampling(smooth, reroute):
    plan, _, studies = smooth
    st = studies[reroute]
    assert st.policy.size > 20 and not np.all(st.censored)
    for q in range(st.policy.size):
        route = st.routes[q, :st.hops[q] + 1]
        assert np.all(st.routes[q, st.hops[q] + 1:] == -1)
        assert route[0] == st.flows[st.flow[q], 0] and route[-1] == st.flows[st.flow[q], 1]
        ref = _dense_break(plan, route, st.time[q], st.t_end)
        if st.censored[q]:
            assert ref == math.inf
            assert st.actual[q] == pytest.approx(st.t_end - st.time[q], abs=1e-12)
        else:
            assert st.time[q] + st.actual[q] == pytest.approx(ref, abs=1e-6)
        if st.switched[q]:
            assert 0 < st.used[q] < st.actual[q]
        else:
            assert st.used[q] == st.actual[q]
    if reroute == "on_break":
        assert not st.switched.any()
    else:
        assert st.switched[st.policy == "llt"].any()
        assert not st.switched[st.policy == "hops"].any()


def _true_best(li, s, d, t):
    """Max-min true residual lifetime from s to d over the links up at t (networkx)."""
    up = (li.up <= t) & (li.down > t)
    g = nx.Graph()
    g.add_weighted_edges_from(zip(li.i[up], li.j[up], li.down[up] - t))
    if s not in g or d not in g or not nx.has_path(g, s, d):
        return 0.0
    tree = nx.maximum_spanning_tree(g)
    path = nx.shortest_path(tree, s, d)
    return min(tree[u][v]["weight"] for u, v in zip(path[:-1], path[1:]))


@pytest.mark.parametrize("reroute", ["on_break", "on_change"])
def test_oracle_is_the_max_min_on_the_truth_and_beats_every_policy(smooth, reroute):
    # the oracles' records are the networkx max-min at their instants; every record's
    # paired bound is that max-min (censored at t_end) and no record outlives it
    _, li, studies = smooth
    st = studies[reroute]
    ticks = np.arange(st.t_start, st.t_end, st.hello_interval)
    for q in range(st.policy.size):
        s, d = st.flows[st.flow[q]]
        best = min(_true_best(li, s, d, st.time[q]), st.t_end - st.time[q])
        assert st.bound[q] == pytest.approx(best, abs=1e-9)
        if st.policy[q].startswith("oracle"):
            assert best > 0
            assert st.actual[q] == pytest.approx(best, abs=1e-9)
            assert st.predicted[q] == pytest.approx(best, abs=1e-9) or st.censored[q]
        else:
            assert st.actual[q] <= best + 1e-9
        if reroute == "on_break" and st.policy[q] != "oracle_instant":
            assert np.min(np.abs(ticks - st.time[q])) < 1e-9    # decisions at Hello ticks
    gaps = 0
    for f in range(len(st.flows)):
        # the instant oracle is down only while no route truly exists and reconnects at
        # once: its outage is the flow's no-route time
        rec = np.flatnonzero((st.policy == "oracle_instant") & (st.flow == f))
        ends = np.r_[st.t_start, st.time[rec] + st.used[rec]]
        starts = np.r_[st.time[rec], st.t_end]
        for a, b in zip(ends, starts):
            assert b >= a - 1e-9
            if b > a + 1e-9:
                gaps += 1
                for tau in np.linspace(a, b, 12)[1:-1]:
                    assert _true_best(li, *st.flows[f], tau) == 0.0
                if b < st.t_end:
                    assert _true_best(li, *st.flows[f], b) > 0
                    assert _true_best(li, *st.flows[f], b - 1e-6) == 0.0
        assert st.no_route[f] == pytest.approx(np.sum(np.maximum(starts - ends, 0)), abs=1e-9)
        # the oracle, down, tries at every tick: none has a route until the one it takes
        rec = np.flatnonzero((st.policy == "oracle") & (st.flow == f))
        ends = np.r_[st.t_start, st.time[rec] + st.used[rec]]
        for a, b in zip(ends, np.r_[st.time[rec], st.t_end]):
            for tau in ticks[(ticks >= a - 1e-9) & (ticks < b - 1e-9)]:
                assert _true_best(li, *st.flows[f], tau) == 0.0
    assert gaps > 0
    # at the same decision instant of one flow, the oracle's route outlives every other's
    oracle = {(st.flow[q], st.time[q]): st.actual[q] for q in np.flatnonzero(st.policy == "oracle")}
    shared = 0
    for q in np.flatnonzero(st.policy != "oracle"):
        if (st.flow[q], st.time[q]) in oracle:
            shared += 1
            assert st.actual[q] <= oracle[st.flow[q], st.time[q]] + 1e-9
    assert shared >= 4 * len(st.flows)            # t_start at least, for every policy
    summary = llt_jax.study_summary(st)["policies"]
    assert summary["oracle"]["paired_ratio"] == pytest.approx(1.0)
    assert summary["oracle_instant"]["outage_policy"] == pytest.approx(0.0, abs=1e-12)
    for p in st.policies:
        s = summary[p]
        assert s["connected_fraction"] + s["outage_no_route"] + s["outage_policy"] == \
            pytest.approx(1.0)
        assert s["paired_ratio"] <= 1.0 + 1e-12


def test_no_route_time_against_sampling(smooth):
    # the flows' no-route time against networkx connectivity on a 0.05 s grid: each
    # change of connectivity costs at most one grid step
    _, li, studies = smooth
    st = studies["on_break"]
    grid = np.arange(st.t_start, st.t_end, 0.05) + 0.025
    off = np.zeros((grid.size, len(st.flows)), bool)
    for k, t in enumerate(grid):
        up = (li.up <= t) & (li.down > t)
        g = nx.Graph()
        g.add_nodes_from(range(24))
        g.add_edges_from(zip(li.i[up], li.j[up]))
        comp = {v: c for c, part in enumerate(nx.connected_components(g)) for v in part}
        off[k] = [comp[s] != comp[d] for s, d in st.flows]
    changes = np.sum(off[1:] != off[:-1], axis=0) + 1
    np.testing.assert_array_less(np.abs(off.sum(0) * 0.05 - st.no_route), changes * 0.05)
    assert st.no_route.max() > 1.0 and st.no_route.min() == 0.0


def _random_live_route(li, s, d, t, rng):
    """A random live route from s to d at t (networkx: a shortest path under random
    weights over the links up at t) and its first break, or (None, None)."""
    up = (li.up <= t) & (li.down > t)
    g = nx.Graph()
    for a, b, down in zip(li.i[up], li.j[up], li.down[up]):
        g.add_edge(a, b, down=down, w=rng.uniform(0.1, 1.0))
    if s not in g or d not in g or not nx.has_path(g, s, d):
        return None, None
    path = nx.shortest_path(g, s, d, weight="w")
    return path, min(g[a][b]["down"] for a, b in zip(path[:-1], path[1:]))


def _break_times(li, s, d, ticks, t_end, rng, changes=None):
    """Break instants of a reference policy deciding at Hello ticks that takes a random
    live route whenever one exists; the next decision at the first tick at or after a
    break. With ``changes`` (per UAV, its trajectory change times) it also switches, at
    each change of a UAV on its route before the route breaks, to a random live route
    with probability 1/2 (a switch is not a break)."""
    out, t = [], ticks[0]
    while t < t_end:
        path, death = _random_live_route(li, s, d, t, rng)
        if path is None:
            later = ticks[ticks > t]
        else:
            now = t
            while changes is not None:
                c = min((x for u in path for x in changes[u] if now < x), default=math.inf)
                if c >= death:
                    break
                now = c
                if rng.uniform() < 0.5:
                    path, death = _random_live_route(li, s, d, c, rng)
            if death >= t_end:
                break
            out.append(death)
            later = ticks[ticks >= death]
        if not later.size:
            break
        t = later[0]
    return np.array(out)


@pytest.mark.parametrize("scenario", ["smooth-1", "smooth-2", "waypoints"])
def test_oracle_breaks_least_interval_cover(scenario):
    # the oracle's k-th break comes no earlier than the k-th of any policy that takes a
    # live route whenever one exists at its Hello ticks: random-route references, and
    # "hops" (its known links are the links up at the tick), so none breaks less
    _check_interval_cover(scenario, "on_break")


@pytest.mark.parametrize("scenario", ["smooth-3", "waypoints"])
def test_oracle_breaks_least_interval_cover_on_change(scenario):
    # on_change: the oracle also re-decides at every trajectory change (switching to a
    # route that reaches farther), a superset of any policy's switch instants, so the
    # cover argument still holds, also against references that switch at random at the
    # changes of their route's UAVs (switches are not breaks)
    _check_interval_cover(scenario, "on_change")


def _check_interval_cover(scenario, reroute):
    kind, _, seed = scenario.partition("-")
    rng = np.random.default_rng(int(seed or 7))
    plan = (_smooth_plan(16, 120.0, int(seed)) if kind == "smooth"
            else _waypoint_plan(14, 120.0, 7))
    hello = float(rng.choice([1.0, 2.5]))
    li = link_intervals(plan, R)
    st = llt_jax.route_study(plan, R, 6, key=int(seed or 7), hello_interval=hello,
                             intervals=li, policies=("hops", "oracle"), reroute=reroute)
    ticks = np.arange(st.t_start, st.t_end, hello)
    start = np.asarray(plan.start)
    changes = [row[(row > st.t_start) & (row < st.t_end)] for row in start[:, 1:]]
    compared = switched = 0
    for f, (s, d) in enumerate(st.flows):
        def broke(p):
            m = (st.policy == p) & (st.flow == f) & ~st.censored & ~st.switched
            return np.sort(st.time[m] + st.actual[m])
        oracle = broke("oracle")
        others = [broke("hops")] + [_break_times(li, s, d, ticks, st.t_end, rng)
                                    for _ in range(2)]
        if reroute == "on_change":
            others += [_break_times(li, s, d, ticks, st.t_end, rng, changes)
                       for _ in range(2)]
        for other in others:
            assert oracle.size <= other.size
            assert np.all(oracle >= other[:oracle.size] - 1e-9)
            compared += other.size
        switched += int(np.sum(st.switched & (st.policy == "oracle") & (st.flow == f)))
    assert compared > 10
    assert (switched > 0) == (reroute == "on_change")


def test_hand_made_turn_away():
    # S=0 and D=3 1600 m apart (range 1000 m), all flying east at 20 m/s; relay 1 drifts
    # north slowly (LET = LLT = 740 s), relay 2 flies momentarily parallel but on an arc
    # of radius 400 m turning away: LET sees a parallel velocity (+inf), LLT the turn
    pos = np.array([[0, 0, 100], [800, 300, 100], [800, -300, 100], [1600, 0, 100.]])
    sw = Swarm(pos, np.array([0, 0.02, 0, 0]), np.full(4, 20.0), np.array([0, 0, -1 / 400, 0]),
               np.zeros(4))
    plan = plan_from_segments(np.arange(4), np.zeros(4), sw, 120.0)
    st = llt_jax.route_study(plan, 1000.0, np.array([[0, 3]]), t_end=120.0)
    rec = {p: np.flatnonzero(st.policy == p) for p in st.policies}
    # llt: through relay 1, never breaks in the window
    (q,) = rec["llt"]
    assert st.routes[q, :3].tolist() == [0, 1, 3] and st.censored[q]
    # relay 1 drifts at 20 (cos .02 - 1, sin .02) m/s from (800, 300) relative to S / D
    w = 20 * np.array([math.cos(0.02) - 1, math.sin(0.02)])
    e = [max(np.roots([w @ w, 2 * np.array(d) @ w, 800 ** 2 + 300 ** 2 - 1e6]).real)
         for d in ([800, 300], [-800, 300])]
    assert st.predicted[q] == pytest.approx(min(e), rel=1e-6)
    # let: through relay 2 (predicted +inf), which breaks; then relay 1
    q0, q1 = rec["let"]
    assert st.routes[q0, :3].tolist() == [0, 2, 3] and st.predicted[q0] == math.inf
    assert not st.censored[q0]
    assert st.actual[q0] == pytest.approx(_dense_break(plan, np.array([0, 2, 3]), 0.0, 120.0,
                                                        r=1000.0),
                                          abs=1e-6)
    assert st.actual[q0] < 60.0
    # a policy decides at Hello ticks: the first tick at or after the break (1 s apart)
    assert st.time[q1] == math.ceil(st.actual[q0]) and st.routes[q1, :3].tolist() == [0, 1, 3]
    assert st.censored[q1]
    # hops: a tie of two 2-hop routes, to the lowest ids
    (q,) = rec["hops"]
    assert st.routes[q, :3].tolist() == [0, 1, 3] and math.isnan(st.predicted[q])
    summary = llt_jax.study_summary(st)["policies"]
    assert summary["let"]["breaks"] == 1 and summary["llt"]["breaks"] == 0
    assert summary["llt"]["connected_fraction"] == pytest.approx(1.0)
    gap = math.ceil(st.actual[q0]) - st.actual[q0]     # "let" waits for the next tick
    assert summary["let"]["mean_lifetime"] == pytest.approx((120.0 - gap) / 2)
    assert summary["let"]["connected_fraction"] == pytest.approx(1.0 - gap / 120.0)
    assert summary["let"]["outage_policy"] == pytest.approx(gap / 120.0)   # S-1-D stayed up
    assert summary["let"]["outage_no_route"] == 0.0
    assert summary["let"]["searches"] == 2 and summary["llt"]["searches"] == 1
    assert summary["let"]["breaks_per_flow_hour"] == pytest.approx(30.0)  # 1 per 2 min


def _waypoint_plan(n, duration, seed):
    rng = np.random.default_rng(seed)
    side = area_side(n, R, 8.0)
    times, positions = [], []
    for _ in range(n):
        t = np.r_[0.0, np.sort(rng.uniform(0, duration, 4)), duration]
        times.append(t)
        positions.append(np.c_[rng.uniform(0, side, (t.size, 2)), rng.uniform(100, 200, t.size)])
    return plan_from_waypoints(times, positions, duration)


def test_llt_equals_let_on_straight_flight():
    plan = _waypoint_plan(16, 120.0, 1)
    st = llt_jax.route_study(plan, R, 6, key=2, policies=("llt", "let"))
    a, b = st.policy == "llt", st.policy == "let"
    assert a.sum() == b.sum() > 6 and not np.all(st.censored)
    np.testing.assert_array_equal(st.routes[a], st.routes[b])
    np.testing.assert_array_equal(st.time[a], st.time[b])
    np.testing.assert_array_equal(st.actual[a], st.actual[b])
    np.testing.assert_allclose(st.predicted[a], st.predicted[b], rtol=1e-6, atol=1e-6)


def test_reproducible_with_one_key(smooth):
    plan, li, studies = smooth
    again = llt_jax.route_study(plan, R, 8, key=5, intervals=li, policies=ALL)
    st = studies["on_break"]
    for name in ("policy", "flow", "time", "routes", "predicted", "actual", "flows"):
        np.testing.assert_array_equal(getattr(again, name), getattr(st, name))
    f = st.flows
    assert len({tuple(x) for x in f}) == 8 and np.all(f[:, 0] != f[:, 1])
    other = llt_jax.route_study(plan, R, 8, key=6, intervals=li, policies=("hops",))
    assert not np.array_equal(other.flows, f)


@pytest.mark.parametrize("kwargs, match", [
    (dict(flows=np.array([[0, 24]])), "flows"),
    (dict(flows=np.array([[-1, 2]])), "flows"),
    (dict(flows=np.array([[3, 3]])), "flows.*itself"),
    (dict(flows=np.array([[0.0, 1.0]])), "flows"),
    (dict(flows=0, key=1), "flows"),
    (dict(flows=3), "key"),
    (dict(policies=("llt", "aodv")), "policies"),
    (dict(policies=()), "policies"),
    (dict(reroute="sometimes"), "reroute"),
    (dict(hello_interval=math.nan), "hello_interval"),
    (dict(hello_interval=-1.0), "hello_interval"),
    (dict(hello_interval=0.0), "hello_interval"),
    (dict(hello_interval=1e-6), "hello_interval: 1e-06 s gives 1.5e\\+08 Hello ticks"),
    (dict(flows=200_000, key=1), "flows: 200000 flows exceed the limit"),
    (dict(flows=np.zeros((200_000, 2), np.int64)), "flows: 200000 flows exceed"),
    (dict(t_start=50.0, t_end=50.0), "t_end"),
    (dict(t_start=60.0, t_end=20.0), "t_end"),
])
def test_bad_inputs(smooth, kwargs, match):
    plan = smooth[0]
    args = dict(flows=np.array([[0, 1]]))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        llt_jax.route_study(plan, R, args.pop("flows"), **args)


def test_let_closed_form_against_np_roots():
    rng = np.random.default_rng(0)
    n = 30
    sw = Swarm(np.c_[rng.uniform(0, 1500, (n, 2)), rng.uniform(0, 300, n)],
               rng.uniform(-math.pi, math.pi, n), rng.uniform(5, 40, n),
               rng.uniform(-0.01, 0.01, n), rng.uniform(-2, 2, n))
    m = let_matrix(sw, 700.0)
    v = np.c_[sw.speed * np.cos(sw.heading), sw.speed * np.sin(sw.heading), sw.climb_rate]
    checked = 0
    for i in range(n):
        for j in range(n):
            d, w = sw.position[i] - sw.position[j], v[i] - v[j]
            if i == j:
                assert m[i, j] == math.inf
            elif d @ d >= 700.0 ** 2:
                assert m[i, j] == 0.0
            else:
                t = max(np.roots([w @ w, 2 * d @ w, d @ d - 700.0 ** 2]).real)
                assert m[i, j] == pytest.approx(t, rel=1e-9)
                checked += 1
    assert checked > 20
    pairs = np.array([[0, 1], [2, 5], [7, 7]])
    np.testing.assert_array_equal(let_pairs(sw, pairs, 700.0), m[pairs[:, 0], pairs[:, 1]])
    assert expiration_time(np.array([10.0, 0, 0]), np.zeros(3), 50.0) == math.inf
    assert expiration_time(np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), 50.0, 10.0) == math.inf
    with pytest.raises(ValueError, match="comm_range"):
        let_matrix(sw, math.nan)
    with pytest.raises(ValueError, match="pairs"):
        let_pairs(sw, np.array([[0, n]]), 700.0)


def test_tick_predictions_against_direct_solves(smooth):
    # chunk_links shares one LLT solve per (interval, next trajectory change); the direct
    # path solves every (tick, link) from the two Hello states. LET: np.roots on the
    # Hello positions and velocity vectors of our own NumPy evaluation
    from llt_jax.experiments import study_views as views

    plan, li, _ = smooth
    ticks = views.hello_ticks(0.0, 150.0, 1.0)
    truth = views.prepare_truth(li, 24, ticks)
    r = np.full(24, R)
    links = views.chunk_links(plan, truth, r, ticks, 10, 40, llt=True, let=True,
                              horizon=3600.0, tol=0.01)
    i, j, t = truth.i[links.iv], truth.j[links.iv], ticks[links.k]
    assert np.all((truth.up[links.iv] <= t) & (truth.down[links.iv] > t)) and i.size > 200
    llt = views.predict_at(plan, r, i, j, t, "llt", horizon=3600.0, tol=0.01)
    np.testing.assert_allclose(links.e_llt, llt, rtol=0, atol=1e-6)
    start = np.asarray(plan.start)
    seg = plan.segments
    for q in range(0, i.size, max(1, i.size // 150)):
        pv = []
        for u in (i[q], j[q]):
            k = np.searchsorted(start[u], t[q], side="right") - 1
            dt = t[q] - start[u, k]
            v = float(seg.speed[u, k])
            psi = float(seg.heading[u, k]) + float(seg.curvature[u, k]) * v * dt
            pv.append((_positions(plan, t[q])[0, u],
                       np.array([v * np.cos(psi), v * np.sin(psi), float(seg.climb_rate[u, k])])))
        d, w = pv[0][0] - pv[1][0], pv[0][1] - pv[1][1]
        e = max(np.roots([w @ w, 2 * d @ w, d @ d - R * R]).real)
        assert links.e_let[q] - t[q] == pytest.approx(e, rel=1e-9, abs=1e-9)


def test_host_states_are_the_device_states(smooth):
    # the study's plan states (segment index on the host) against plans.states_at (index
    # found on the device), bit for bit, at random times and exactly at changes (a change
    # at t counts as made), before the first change and on the last segment
    from llt_jax.experiments import study_views as views
    from llt_jax.plans import states_at

    plan = smooth[0]
    start = np.asarray(plan.start)
    rng = np.random.default_rng(4)
    uav = rng.integers(0, 24, 64)
    t = rng.uniform(0.0, 150.0, 64)
    inner = np.isfinite(start[uav, 1:]) & (start[uav, 1:] < 150.0)
    at = np.flatnonzero(inner.any(axis=1))[:20]
    t[at] = start[uav[at], 1 + np.argmax(inner[at], axis=1)]      # exactly at a change
    t[:3] = 0.0
    got = views._host_states(plan, uav, t)
    want = states_at(plan, uav, t)
    assert at.size >= 10
    for f in ("position", "heading", "speed", "curvature", "climb_rate"):
        np.testing.assert_array_equal(getattr(got, f), np.asarray(getattr(want, f), np.float64))


def test_cli_study(tmp_path, capsys):
    import json

    from llt_jax.cli import main
    from llt_jax.experiments.study_report import format_study_table, study_plan

    out = tmp_path / "study.json"
    assert main(["study", "--smooth-turn", "20", "--range", "800", "--flows", "3",
                 "--duration", "60", "--seed", "4", "--json", "--out", str(out)]) == 0
    got = json.loads(out.read_text())
    st = llt_jax.route_study(study_plan(4, 20, 60.0, 800.0), 800.0, 3, key=4)
    want = llt_jax.study_summary(st)
    assert got["flows"] == 3 and got["t_end"] == 60.0
    for p in st.policies:
        for k in ("routes", "breaks", "mean_lifetime", "connected_fraction"):
            assert got["policies"][p][k] == pytest.approx(want["policies"][p][k])
    assert got["policies"]["hops"]["mean_abs_error"] is None
    table = format_study_table(want)
    assert table.splitlines()[1].split()[0] == "policy" and len(table.splitlines()) == 6
    capsys.readouterr()
    for argv, message in [(["--range", "800", "--flows", "3"], "TRACE or --smooth-turn"),
                          (["--smooth-turn", "20", "--range", "800", "--flows", "3",
                            "--policies", "llt,ospf"], "--policies"),
                          (["--smooth-turn", "5", "--range", "800", "--flows", "30",
                            "--duration", "10"], "--flows"),
                          (["--smooth-turn", "20", "--range", "800", "--flows", "3",
                            "--png", str(tmp_path / "x.jpg")], "--png")]:
        assert main(["study"] + argv) == 2
        assert message in capsys.readouterr().err


@pytest.mark.parametrize("weights", ["lifetimes", "ones", "hops"])
def test_forest_routes_equal_forest_route(smooth, weights):
    # "hops": fewest_hops on the lifetime forest gives the routes of the unit forest
    from llt_jax.experiments.study_routes import forest_routes

    _, li, _ = smooth
    up = (li.up <= 70.0) & (li.down > 70.0)
    w = li.down[up] - 70.0 if weights != "ones" else np.ones(int(up.sum()))
    forest = llt_jax.route_forest(np.c_[li.i[up], li.j[up]], w, 24)
    ones = llt_jax.route_forest(np.c_[li.i[up], li.j[up]], np.ones(int(up.sum())), 24)
    rng = np.random.default_rng(1)
    src, dst = rng.integers(0, 24, 300), rng.integers(0, 24, 300)
    keep = src != dst
    routes, b = forest_routes(forest, src[keep], dst[keep], fewest_hops=weights == "hops")
    none = 0
    for r, v, s, d in zip(routes, b, src[keep], dst[keep]):
        want, value = llt_jax.forest_route(ones if weights == "hops" else forest, int(s), int(d))
        np.testing.assert_array_equal(r, want)
        assert v == value
        none += not want.size
    assert 0 < none < keep.sum()


@pytest.mark.parametrize("argv, words", [
    (["--range", "800", "--flows", "3"], "TRACE or --smooth-turn"),
    (["--smooth-turn", "20", "--range", "800", "--flows", "3", "--policies", "x"], "policies"),
    (["--smooth-turn", "20", "--range", "800", "--flows", "3", "--png", "a.jpg"], "--png"),
    (["--smooth-turn", "20", "--range", "800", "--flows", "3", "--records", "a.txt"],
     "--records"),
    (["--smooth-turn", "20", "--range", "800", "--flows", "3", "--hello", "1e-6",
      "--duration", "900"], "--hello: 1e-06 s gives 9e+08 Hello ticks"),
    (["--smooth-turn", "20", "--range", "800", "--flows", "2000000"],
     "--flows: 2000000 flows exceed the limit"),
])
def test_cli_study_usage_errors_come_before_jax(tmp_path, argv, words):
    from test_cli import subprocess_cli

    r = subprocess_cli(["study"] + argv, tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and words in lines[0] and lines[-1] == "NO-JAX", r.stderr
    assert len(lines) == 2                       # one line, then the test's own marker


def test_cli_study_on_a_trace(tmp_path, capsys):
    # a straight-only waypoint plan written as a CSV trace reads back equal (to rounding):
    # the command's table is the library's on the plan read back
    from llt_jax.cli import main
    from llt_jax.experiments.study_report import format_study_table

    trace = tmp_path / "run.csv"
    llt_jax.write_trace(_waypoint_plan(12, 80.0, 3), trace)
    assert main(["study", str(trace), "--range", "800", "--flows", "4", "--seed", "2",
                 "--duration", "60", "--policies", "llt,hops"]) == 0
    out = capsys.readouterr().out
    plan = llt_jax.read_trace_file(trace).plan
    st = llt_jax.route_study(plan, 800.0, 4, key=2, t_end=60.0, policies=("llt", "hops"))
    assert out.startswith(format_study_table(llt_jax.study_summary(st)) + "\n")


def test_figure_has_one_cloud_per_predicting_policy(smooth, monkeypatch):
    pytest.importorskip("matplotlib")
    import llt_jax.plotting as plotting
    from llt_jax.experiments.study_report import plot_study

    drawn = {}
    monkeypatch.setattr(plotting, "save_figure", lambda fig, path: drawn.update(fig=fig))
    st = smooth[2]["on_break"]
    plot_study(st, "study.png")
    fig = drawn["fig"]
    assert len(fig.axes) == 3            # the CDF, then "llt" and "let" on their own axes
    cdf = fig.axes[0].get_lines()
    assert len(cdf) == len(st.policies)
    for ax, policy in zip(fig.axes[1:], ("llt", "let")):
        m = ((st.policy == policy) & ~st.censored & np.isfinite(st.predicted)
             & (st.actual > 0))
        xy = ax.collections[0].get_offsets()
        np.testing.assert_array_equal(np.asarray(xy), np.c_[st.actual[m], st.predicted[m]])
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()   # every point inside the axes
        assert x0 < xy[:, 0].min() and xy[:, 0].max() < x1
        assert y0 < xy[:, 1].min() and xy[:, 1].max() < y1
    import matplotlib.pyplot as plt
    plt.close(fig)


def test_intervals_with_failed_pairs_or_other_uavs_are_refused(smooth):
    plan, li, _ = smooth
    failed = li._replace(failed=np.array([[0, 1]]), failed_status=np.array([1], np.int8))
    with pytest.raises(llt_jax.SolveError, match="failed to solve"):
        llt_jax.route_study(plan, R, 8, key=5, intervals=failed)
    j = li.j.copy()
    j[-1] = 24                                   # the plan has UAVs 0..23
    with pytest.raises(ValueError, match="intervals: UAV 24"):
        llt_jax.route_study(plan, R, 8, key=5, intervals=li._replace(j=j))


def test_records_table_csv_and_json(smooth, tmp_path):
    # the files hold every record field for field (CSV read back with the csv module,
    # JSON with json), and the per-flow no-route time and searches
    import csv
    import json

    from llt_jax.experiments.study_records import RECORD_FIELDS, write_records

    st = smooth[2]["on_change"]
    write_records(st, tmp_path / "r.csv")
    write_records(st, tmp_path / "r.json")
    with open(tmp_path / "r.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    body = json.loads((tmp_path / "r.json").read_text())
    assert list(rows[0]) == [name for name, _, _ in RECORD_FIELDS] == list(body["fields"])
    assert len(rows) == len(body["records"]) == st.policy.size
    for q, (row, rec) in enumerate(zip(rows, body["records"])):
        route = st.routes[q, :st.hops[q] + 1].tolist()
        assert row["route"] == "-".join(map(str, route)) and rec["route"] == route
        assert row["policy"] == rec["policy"] == st.policy[q]
        assert int(row["flow"]) == rec["flow"] == st.flow[q]
        assert [int(row["source"]), int(row["destination"])] == st.flows[st.flow[q]].tolist()
        for name in ("time", "actual", "used", "bound", "predicted"):
            want = float(getattr(st, name)[q])
            assert float(row[name]) == want or (math.isnan(want) and row[name] == "nan")
            got = rec[name]
            assert (got == want or (got is None and math.isnan(want))
                    or (got == "inf" and want == math.inf))
        for name in ("censored", "switched"):
            assert int(row[name]) == int(rec[name]) == int(getattr(st, name)[q])
        assert int(row["hops"]) == rec["hops"] == len(route) - 1
    assert any(r["predicted"] == "inf" for r in body["records"])
    assert any(r["predicted"] is None for r in body["records"])
    for f, flow in enumerate(body["flows"]):
        assert flow["no_route"] == st.no_route[f]
        assert flow["searches"] == {p: int(st.searches[k, f]) for k, p in enumerate(st.policies)}
    with pytest.raises(ValueError, match="r.txt: expected a records file"):
        write_records(st, tmp_path / "r.txt")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["r.csv", "r.json"]   # no temp left


def test_cli_study_records(tmp_path, capsys):
    from llt_jax.cli import main
    from llt_jax.experiments.study_report import study_plan

    out = tmp_path / "routes.csv"
    assert main(["study", "--smooth-turn", "20", "--range", "800", "--flows", "3",
                 "--duration", "60", "--seed", "4", "--policies", "hops,oracle",
                 "--records", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    st = llt_jax.route_study(study_plan(4, 20, 60.0, 800.0), 800.0, 3, key=4,
                             policies=("hops", "oracle"))
    lines = out.read_text().splitlines()
    assert len(lines) == 1 + st.policy.size
    assert [x.split(",")[6] for x in lines[1:]] == [str(h) for h in st.hops]
    assert not (tmp_path / "routes.csv.ids.csv").exists()   # rows 0..N-1 are the ids


def test_cli_study_records_keep_a_traces_ids(tmp_path, capsys):
    """Records name UAVs by plan row; a trace's own ids travel in the ids sidecar."""
    from llt_jax.cli import main
    from llt_jax.io.sidecars import read_ids
    from llt_jax.experiments.study_report import study_plan

    ids = [f"uav-{k}" for k in (7, 3, 11, 0, 5, 9, 2, 8)]
    trace = tmp_path / "fleet.csv"
    llt_jax.write_trace(study_plan(2, 8, 60.0, 800.0), trace, ids=ids)
    out = tmp_path / "routes.json"
    assert main(["study", str(trace), "--range", "800", "--flows", "3", "--seed", "1",
                 "--policies", "hops", "--records", str(out)]) == 0
    capsys.readouterr()
    rows = llt_jax.read_trace_file(trace).ids
    assert list(read_ids(out, range(len(rows)))) == [str(x) for x in rows]
    assert sorted(rows) == sorted(ids)


def test_t_interval_against_scipy():
    from scipy import stats

    from llt_jax.experiments.study_replicates import mean_interval, t_quantile

    rng = np.random.default_rng(3)
    for dof in (1, 2, 3, 4, 7, 10, 31, 120):
        assert t_quantile(0.975, dof) == pytest.approx(stats.t.ppf(0.975, dof), rel=1e-11)
        assert t_quantile(0.9, dof) == pytest.approx(stats.t.ppf(0.9, dof), rel=1e-11)
    for n in (2, 3, 5, 10, 40):
        x = rng.gamma(2.0, 10.0, n)
        got = mean_interval(list(x) + [math.nan, None])       # undefined values left out
        low, high = stats.t.interval(0.95, n - 1, loc=x.mean(), scale=stats.sem(x))
        assert got["n"] == n and got["mean"] == pytest.approx(x.mean(), rel=1e-13)
        assert got["low"] == pytest.approx(low, rel=1e-11)
        assert got["high"] == pytest.approx(high, rel=1e-11)
        assert got["std"] == pytest.approx(x.std(ddof=1), rel=1e-12)
    one = mean_interval([4.0])
    assert one["mean"] == 4.0 and math.isnan(one["low"]) and one["n"] == 1
    assert mean_interval([math.nan])["n"] == 0
    with pytest.raises(ValueError, match="t_quantile"):
        t_quantile(0.975, 0)


def test_cli_study_replicates(tmp_path, capsys):
    # three seeds of the smooth-turn model: the table's means and intervals are numpy's
    # and scipy's over the three studies run one by one
    import csv
    import json

    from scipy import stats

    from llt_jax.cli import main
    from llt_jax.experiments.study_replicates import format_replicates, replicate_summary
    from llt_jax.experiments.study_report import study_plan

    out, png = tmp_path / "ci.json", tmp_path / "ci.png"
    argv = ["study", "--smooth-turn", "20", "--range", "800", "--flows", "3",
            "--duration", "60", "--seed", "4", "--policies", "hops,oracle", "--replicates", "3"]
    assert main(argv + ["--out", str(out), "--png", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    got = json.loads(out.read_text())
    sums = [llt_jax.study_summary(llt_jax.route_study(study_plan(s, 20, 60.0, 800.0), 800.0,
                                                      3, key=s, policies=("hops", "oracle")))
            for s in (4, 5, 6)]
    assert got["replicates"] == 3
    for p in ("hops", "oracle"):
        for m in ("breaks_per_flow_hour", "mean_lifetime", "connected_fraction"):
            x = np.array([s["policies"][p][m] for s in sums])
            c = got["policies"][p][m]
            assert c["mean"] == pytest.approx(x.mean(), rel=1e-12) and c["n"] == 3
            if x.std() > 0:
                lo, hi = stats.t.interval(0.95, 2, loc=x.mean(), scale=stats.sem(x))
                assert (c["low"], c["high"]) == (pytest.approx(lo), pytest.approx(hi))
    rep = replicate_summary(sums)
    # the figure's bars and error bars: numpy's means and scipy's t intervals
    from llt_jax.experiments.study_report import REPLICATE_PANELS, plot_replicates
    drawn = plot_replicates(rep, tmp_path / "again.png")
    assert set(drawn) == {m for m, _ in REPLICATE_PANELS}
    for m, bars in drawn.items():
        for p, (mean, low, high) in bars.items():
            x = np.array([s["policies"][p][m] for s in sums])
            assert mean == pytest.approx(x.mean(), rel=1e-12)
            if x.std() > 0:
                lo, hi = stats.t.interval(0.95, 2, loc=x.mean(), scale=stats.sem(x))
                assert (low, high) == (pytest.approx(lo), pytest.approx(hi))
    rows = list(csv.DictReader(format_replicates(rep, "csv").splitlines()))
    assert {(r["policy"], r["metric"]) for r in rows} == {
        (p, m) for p in ("hops", "oracle") for m in got["policies"][p]}
    md = format_replicates(rep, "markdown").splitlines()
    assert md[2].startswith("| policy | breaks_per_flow_hour") and len(md) == 6
    capsys.readouterr()
    assert main(argv + ["--records", str(tmp_path / "r.csv")]) == 2
    assert "--records" in capsys.readouterr().err


@pytest.mark.parametrize("n, m", [(1, 0), (7, 3), (40, 30), (120, 400), (300, 250)])
def test_component_labels_against_networkx(n, m):
    from llt_jax.connectivity import component_labels

    rng = np.random.default_rng(n + m)
    i, j = rng.integers(0, n, m), rng.integers(0, n, m)
    lab = component_labels(i, j, n)
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from(zip(i.tolist(), j.tolist()))
    for part in nx.connected_components(g):
        assert {int(lab[x]) for x in part} == {min(part)}


def test_replicate_studies_are_the_single_studies(smooth):
    from llt_jax.experiments.study_replicates import replicate_studies

    plan, li, _ = smooth
    got = replicate_studies([plan, plan], R, 3, seeds=[1, 2], policies=("hops",),
                            intervals=li)
    for st, seed in zip(got, (1, 2)):
        want = llt_jax.route_study(plan, R, 3, key=seed, policies=("hops",), intervals=li)
        np.testing.assert_array_equal(st.flows, want.flows)
        np.testing.assert_array_equal(st.actual, want.actual)
    assert not np.array_equal(got[0].flows, got[1].flows)
    with pytest.raises(ValueError, match="seeds: expected one per plan"):
        replicate_studies([plan], R, 3, seeds=[1, 2])


def test_cli_study_hello_on_a_trace_refused_before_jax(tmp_path):
    # the trace is parsed with NumPy: its window gives the tick count before JAX
    from test_cli import subprocess_cli

    trace = tmp_path / "run.csv"
    llt_jax.write_trace(_waypoint_plan(6, 80.0, 3), trace)
    r = subprocess_cli(["study", str(trace), "--range", "800", "--flows", "2", "--hello",
                        "1e-6"], tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and lines[-1] == "NO-JAX" and len(lines) == 2, r.stderr
    assert "--hello: 1e-06 s gives 8e+07 Hello ticks in the 80 s window" in lines[0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lifted_bottlenecks_against_networkx(seed):
    # the study's bottleneck queries (Boruvka forest, binary lifting) against networkx's
    # max-min (a maximum spanning tree's path minimum: the value is unique even where
    # ties make the tree not), with tied and infinite lifetimes and isolated nodes
    from llt_jax.routing.forest import (lifted_lifetime_between, maximum_forest,
                                        merge_order, tree_lifts)

    rng = np.random.default_rng(seed)
    n = 60
    key = np.unique(rng.integers(0, n, 150) * n + rng.integers(0, n, 150))
    i, j = key // n, key % n
    keep = i < j
    i, j = i[keep], j[keep]
    w = rng.choice([1.0, 2.5, 7.0, math.inf], i.size) if seed else rng.uniform(0, 50, i.size)
    rank = merge_order(w)
    tree = maximum_forest(i[rank], j[rank], n)
    lifts = tree_lifts(np.c_[i[rank][tree], j[rank][tree]], w[rank][tree], n)
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_weighted_edges_from(zip(i.tolist(), j.tolist(), w.tolist()))
    t = nx.maximum_spanning_tree(g)
    src, dst = np.meshgrid(np.arange(n), np.arange(n))
    got = lifted_lifetime_between(lifts, src.ravel(), dst.ravel())
    connected = 0
    for s, d, b in zip(src.ravel(), dst.ravel(), got):
        if s == d:
            assert b == math.inf
        elif nx.has_path(t, s, d):
            path = nx.shortest_path(t, s, d)
            assert b == min(t[u][v]["weight"] for u, v in zip(path[:-1], path[1:]))
            connected += 1
        else:
            assert b == 0.0
    assert 0 < connected < n * (n - 1)


def _straight_expiry(plan, i, j, t, r=R, horizon=3600.0):
    """Absolute straight-line expiry of links (i, j) from both UAVs' states at times t:
    our own positions, tangent velocities from the segments, the quadratic's larger
    root (t when out of range then; +inf past the horizon)."""
    start = np.asarray(plan.start)
    seg = {f: np.asarray(getattr(plan.segments, f)) for f in plan.segments._fields}

    def velocity(u):
        k = np.maximum(np.array([np.searchsorted(start[x], y, side="right") - 1
                                 for x, y in zip(u, t)]), 0)
        dt = t - start[u, k]
        v, kap = seg["speed"][u, k], seg["curvature"][u, k]
        psi = seg["heading"][u, k] + kap * v * dt
        return np.c_[v * np.cos(psi), v * np.sin(psi), seg["climb_rate"][u, k]]

    p = np.stack([_positions(plan, x)[0] for x in t])
    rows = np.arange(t.size)
    d = p[rows, i] - p[rows, j]
    w = velocity(i) - velocity(j)
    a, b, c = np.sum(w * w, 1), 2 * np.sum(d * w, 1), np.sum(d * d, 1) - r * r
    with np.errstate(divide="ignore", invalid="ignore"):
        life = np.where(a > 0, (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a), np.inf)
    life = np.where(c >= 0, 0.0, life)
    return np.where(life > horizon, np.inf, t + life)


def _known_view(plan, li, ticks, changes_t, changes_u, x):
    """What "let" knows at instant x under on_change: the links known at the latest tick
    t_k <= x and their expiries, re-made at the latest announcement of either end in
    (t_k, x] (our own states and closed form)."""
    t_k = ticks[np.searchsorted(ticks, x, side="right") - 1]
    known = (li.up <= t_k) & (li.down > t_k)
    i, j = li.i[known], li.j[known]
    last = np.full(plan.start.shape[0], -np.inf)
    said = (changes_t > t_k) & (changes_t <= x)
    np.maximum.at(last, changes_u[said], changes_t[said])
    at = np.maximum(last[i], last[j])
    at = np.where(at > -np.inf, at, t_k)
    return t_k, {(int(a), int(b)): e for a, b, e in zip(i, j, _straight_expiry(plan, i, j, at))}


def _believed_best(expiry, t_k, s, d, x):
    """networkx max-min over the known links weighed max(E - t_k, 0), minus x - t_k."""
    g = nx.Graph()
    g.add_weighted_edges_from((a, b, max(e - t_k, 0.0)) for (a, b), e in expiry.items()
                              if e - t_k > 0)
    if s not in g or d not in g or not nx.has_path(g, s, d):
        return -math.inf
    tree = nx.maximum_spanning_tree(g)
    path = nx.shortest_path(tree, s, d)
    return min(tree[u][v]["weight"] for u, v in zip(path[:-1], path[1:])) - (x - t_k)


def test_on_change_switches_against_a_reference(smooth):
    # every on_change record of "let" against its rule with our own predictions: at
    # each trajectory change of a UAV on the route in use (before it breaks) the route's
    # predicted lifetime (least re-made expiry, a link not known at the tick: 0) is
    # compared with the best believed route (networkx max-min); the flow switches at the
    # first change where the best is alive and longer, and decides at once there
    plan, li, studies = smooth
    st = studies["on_change"]
    ticks = np.arange(st.t_start, st.t_end, st.hello_interval)
    start = np.asarray(plan.start)[:, 1:]
    inside = (start > st.t_start) & (start < st.t_end)
    changes_u, changes_t = np.nonzero(inside)[0], start[inside]
    tol, checked, switches = 1e-9, 0, 0
    for q in np.flatnonzero(st.policy == "let"):
        route = st.routes[q, :st.hops[q] + 1]
        s, d = (int(v) for v in st.flows[st.flow[q]])
        t0, end = st.time[q], st.time[q] + st.used[q]
        on_route = np.isin(changes_u, route)
        instants = np.unique(changes_t[on_route & (changes_t > t0)
                                       & ((changes_t <= end) if st.switched[q]
                                          else (changes_t < end))])
        if st.switched[q]:
            assert instants.size and instants[-1] == end       # a switch is at a change
        for x in instants:
            t_k, expiry = _known_view(plan, li, ticks, changes_t, changes_u, x)
            best = _believed_best(expiry, t_k, s, d, x)
            now = min(expiry.get((min(a, b), max(a, b)), x)
                      for a, b in zip(route[:-1], route[1:])) - x
            if st.switched[q] and x == end:
                assert best > tol and now < best + 1e-6
                nxt = q + 1                   # decided again at once, on that best route
                assert st.flow[nxt] == st.flow[q] and st.time[nxt] == x
                assert st.predicted[nxt] == pytest.approx(best, abs=1e-6)
                switches += 1
            else:
                assert not (best > tol + 1e-6 and now < best - 1e-6)
            checked += 1
    assert switches > 3 and checked > switches


def test_hops_is_the_same_under_both_reroute_rules(smooth):
    # "hops" predicts nothing and never switches, so re-evaluating at trajectory changes
    # changes none of its records. on_change takes on_break's decisions for it
    # (study_ticks.decide_chunk) through its own flow state, rounds and record assembly:
    # this checks that conversion, not a second route search (the searches are checked
    # against networkx in test_block_searches_against_networkx)
    _, _, studies = smooth
    a, b = (studies[rr] for rr in ("on_break", "on_change"))
    ma, mb = a.policy == "hops", b.policy == "hops"
    assert ma.sum() == mb.sum() > 8
    for field in ("flow", "time", "routes", "actual", "used", "bound", "censored"):
        np.testing.assert_array_equal(getattr(a, field)[ma], getattr(b, field)[mb])
    assert np.all(np.isnan(b.predicted[mb])) and not b.switched[mb].any()
    q = a.policies.index("hops")
    np.testing.assert_array_equal(a.searches[q], b.searches[b.policies.index("hops")])


def _lowest_id_route(g, s, d):
    """Reference fewest-hop route on a networkx graph: distances from s, then back from d
    to the lowest-id neighbour one hop closer (the study's tie-break); [] when none."""
    dist = nx.single_source_shortest_path_length(g, s)
    if d not in dist:
        return []
    route = [d]
    while route[-1] != s:
        v = route[-1]
        route.append(min(u for u in g[v] if dist.get(u) == dist[v] - 1))
    return route[::-1]


@pytest.mark.parametrize("width, seed", [pytest.param(64, 0, marks=pytest.mark.slow), (70, 1),
                                         pytest.param(130, 2, marks=pytest.mark.slow)])
def test_block_searches_against_networkx(width, seed):
    # blocks of random geometric graphs side by side: block_search (thresholds) and
    # hop_search (bit masks, every link) against a plain BFS with the lowest-id rule
    from llt_jax.experiments.study_routes import adjacency_bits, block_search, hop_search
    from llt_jax.routing.forest import LinkAdjacency, adjacency_entries

    rng = np.random.default_rng(seed)
    blocks = 4
    pairs, life = [], []
    for k in range(blocks):
        p = rng.uniform(0, 1, (width, 2))
        i, j = np.triu_indices(width, 1)
        near = np.hypot(*(p[i] - p[j]).T) < 2.2 / np.sqrt(width)
        pairs.append(np.c_[i[near], j[near]] + k * width)
        life.append(rng.choice([1.0, 2.0, 3.0, 5.0], near.sum()))   # many ties
    pairs, life = np.concatenate(pairs), np.concatenate(life)
    n = blocks * width
    indptr, neighbour, link = adjacency_entries(pairs[:, 0], pairs[:, 1], n)
    links = LinkAdjacency(indptr, neighbour, life[link])
    q = 300
    block = rng.integers(0, blocks, q) * width
    src = rng.integers(0, width, q) + block
    dst = (src - block + rng.integers(1, width, q)) % width + block
    b = rng.choice([0.0, 1.0, 2.0, 3.0, 5.0], q)
    hops, walk, used = block_search(links, src, dst, b, block, width)
    all_hops, all_walk = hop_search(adjacency_bits(links, width, n), src, dst, block, width)
    row = np.repeat(np.arange(n), np.diff(indptr))
    found = 0
    for k in range(q):
        for t, (h, w) in [(b[k], (hops[k], walk[k])), (1.0, (all_hops[k], all_walk[k]))]:
            g = nx.Graph()
            g.add_nodes_from(range(n))
            g.add_edges_from(pairs[life >= t].tolist())
            want = _lowest_id_route(g, int(src[k]), int(dst[k])) if t > 0 else []
            got = (w[h::-1] + block[k]).tolist() if h else []
            assert got == want, (k, t)
            found += bool(want)
        if hops[k]:      # each entry is the link from the node one hop closer
            e = used[k, :hops[k]]
            np.testing.assert_array_equal(neighbour[e], walk[k, :hops[k]] + block[k])
            np.testing.assert_array_equal(row[e], walk[k, 1:hops[k] + 1] + block[k])
            assert np.all(links.lifetime[e] >= b[k])
            assert np.all(used[k, hops[k]:] == -1)
    assert 0.3 * q < found < 2 * q          # routes and no-routes both exercised


def test_hops_and_oracle_when_whole_chunks_have_no_route():
    # two UAVs linked until UAV 1 flies off at 490 m/s from t = 50 s: one route each,
    # then three chunks of Hello ticks (64 each) in which no flow has a route
    p0 = np.zeros((2, 3))
    p1 = np.array([[100.0, 0, 0], [100.0, 0, 0], [5000.0, 0, 0], [5000.0, 0, 0]])
    plan = plan_from_waypoints([np.array([0.0, 200.0]), np.array([0.0, 50.0, 60.0, 200.0])],
                               [p0, p1], 200.0)
    st = llt_jax.route_study(plan, R, [[0, 1], [1, 0]], policies=("hops", "oracle"))
    down = 50.0 + (R - 100.0) / 490.0              # closed form: the range crossing
    assert st.routes.shape[0] == 4                 # 2 flows x 2 policies, one route each
    np.testing.assert_array_equal(st.time, 0.0)
    np.testing.assert_allclose(st.actual, down, rtol=1e-9)
    np.testing.assert_array_equal(st.hops, 1)
    # t_start, then every tick from the first at or after the break to the last
    np.testing.assert_array_equal(st.searches, 1 + 200 - math.ceil(down))


def test_on_change_switches_only_to_routes_that_outlive_the_one_in_use(smooth):
    # a switch needs the new route to end more than EXPIRY_TOL after the route in use
    # (the oracle: true lifetimes; llt and let: their own predictions), so two routes
    # through one bottleneck link, which end together up to rounding, never trade places
    from llt_jax.experiments.study import EXPIRY_TOL

    st = smooth[2]["on_change"]
    seen = 0
    for q in np.flatnonzero(st.switched):
        nxt = q + 1
        assert st.flow[nxt] == st.flow[q] and st.time[nxt] == st.time[q] + st.used[q]
        if st.policy[q] == "oracle":
            old_end = st.time[q] + st.actual[q]
            new_end = st.time[nxt] + st.actual[nxt]
            assert new_end > old_end + EXPIRY_TOL - 1e-12, (q, new_end - old_end)
            seen += 1
    assert seen >= 3
