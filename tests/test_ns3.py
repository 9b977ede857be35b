"""llt_jax.ns3: plans flown in ns-3 and link timelines as ns-3 events.

The ns-3 tests need ns-3's Python bindings (``pip install "llt_jax[ns3]"``) and are
skipped without them; ``ns`` is imported by a fixture, so a run that deselects or skips
them never pays its ~30 s import. References: positions read from ns-3 itself
(``GetPosition`` after ``Simulator::Stop`` at each sample time, not through this
module's scheduling) against the waypoints' own linear interpolation (straight plans)
and :func:`llt_jax.plan_positions` (arcs); link states and crossings found from those
sampled positions against :func:`llt_jax.link_intervals`; the clock of ns-3 at each hook
call. The pure parts (waypoints, event order, errors) run without ns-3.
"""

import sys

import numpy as np
import pytest

import llt_jax
from llt_jax import LinkIntervals, plan_from_waypoints, plan_positions
from llt_jax import ns3 as lns

STRAIGHT_TOL = 1e-6      # m, the bar on straight segments
CHORD = 0.1              # m, the chord error the arcs are flown with
RANGE = 400.0            # m
NS = 1_000_000_000       # ns-3 ticks per s


# --------------------------------------------------------------------------- plans

def waypoint_tracks():
    """Three UAVs on 3-D straight legs with climb, a pause, a jump and a late start."""
    return [
        (np.array([0.0, 10.0, 25.0, 40.0, 60.0]),
         np.array([[0, 0, 100], [300, 50, 180], [300, 50, 180], [-100, 400, 120],
                   [50, 450, 300]], float)),
        (np.array([0.0, 12.5, 12.5, 30.0, 60.0]),            # a jump at 12.5 s
         np.array([[500, 0, 200], [400, 200, 250], [900, 900, 50], [700, 600, 150],
                   [650, 620, 150]], float)),
        (np.array([5.0, 33.3, 60.0]),                         # holds until 5 s
         np.array([[-200, -200, 80], [200, 100, 260], [-50, 300, 90]], float)),
    ]


def lerp_reference(times, points, t):
    """Position at t on the linear interpolation of waypoints (held outside; at a jump
    the later waypoint counts), written without the library."""
    k = np.searchsorted(times, t, side="right") - 1
    if k < 0:
        return points[0]
    if k >= len(times) - 1:
        return points[-1]
    w = (t - times[k]) / (times[k + 1] - times[k])
    return points[k] + w * (points[k + 1] - points[k])


def smooth_plan(n=8, duration=200.0, seed=3):
    """Smooth-turn UAVs in a 1.5 km square, half the segments climbing: arcs in 3-D."""
    model = llt_jax.SmoothTurn(area=(0.0, 0.0, 1500.0, 1500.0), climb_prob=0.5,
                               max_climb_rate=4.0, min_wait=10.0, max_wait=40.0)
    return llt_jax.smooth_turn_plan(seed, n, duration, model)


# --------------------------------------------------------------------------- ns-3 helpers

@pytest.fixture(scope="module")
def ns():
    pytest.importorskip("ns", reason='ns-3 Python bindings not installed: pip install '
                                     '"llt_jax[ns3]"')
    return lns.import_ns()


@pytest.fixture
def sim(ns):
    """ns-3 with a fresh simulator and node list, destroyed after the test."""
    ns.Simulator.Destroy()
    yield ns
    ns.Simulator.Destroy()


def sampled_positions(ns, nodes, times):
    """(T, N, 3) positions ns-3 reports at each time (ascending, s): the simulator is
    stopped at each one and every node's mobility model asked."""
    models = [nodes.Get(k).GetObject[ns.MobilityModel]() for k in range(nodes.GetN())]
    out = np.empty((len(times), len(models), 3))
    for a, t in enumerate(times):
        ns.Simulator.Stop(ns.NanoSeconds(int(round(t * NS))) - ns.Simulator.Now())
        ns.Simulator.Run()
        for k, m in enumerate(models):
            p = m.GetPosition()
            out[a, k] = (p.x, p.y, p.z)
    return out


# --------------------------------------------------------------------------- without ns-3

def test_ns3_waypoints_ticks_and_jump():
    tracks = waypoint_tracks()
    plan = plan_from_waypoints([t for t, _ in tracks], [p for _, p in tracks], 60.0)
    ticks, points = lns.ns3_waypoints(plan, time_offset=2.0)
    assert all(np.all(np.diff(k) > 0) for k in ticks)
    # UAV 1: waypoints at 0, 12.5 (twice: the jump), 30, 60 s -> the jump takes 1 ns
    np.testing.assert_array_equal(ticks[1], np.array([2.0, 14.5, 14.5, 32.0, 62.0]) * NS
                                  + np.array([0, 0, 1, 0, 0]))
    np.testing.assert_array_equal(points[1], tracks[1][1])
    # UAV 2 starts late: a hold from the plan's start (0 s) to its first waypoint
    np.testing.assert_array_equal(ticks[2], np.array([2.0, 7.0, 35.3, 62.0]) * NS)
    np.testing.assert_array_equal(points[2][0], tracks[2][1][0])


def test_ns3_waypoints_before_time_zero():
    tracks = waypoint_tracks()
    plan = plan_from_waypoints([t - 3.0 for t, _ in tracks], [p for _, p in tracks], 57.0)
    with pytest.raises(ValueError, match="before ns-3's time 0; pass a larger time_offset"):
        lns.ns3_waypoints(plan)
    assert lns.ns3_waypoints(plan, time_offset=3.0)[0][0][0] == 0
    with pytest.raises(ValueError, match="time_offset: expected a finite time"):
        lns.ns3_waypoints(plan, time_offset=float("nan"))


def toy_intervals():
    """Hand-made intervals over [0, 10] s with ties: an up and a down at 4 s."""
    i, j = np.array([0, 0, 1, 2]), np.array([1, 2, 2, 3])
    up, down = np.array([0.0, 4.0, 2.0, 6.0]), np.array([4.0, 10.0, 4.0, 7.5])
    return LinkIntervals(i, j, up, down, up == 0.0, down == 10.0, 0.0, 10.0,
                         np.zeros((0, 2), np.int64), np.zeros(0, np.int8))


def test_link_events_order():
    ev = lns.link_events(toy_intervals())
    got = list(zip(ev.time.tolist(), ev.up.tolist(), ev.i.tolist(), ev.j.tolist(),
                   ev.censored.tolist()))
    assert got == [(0.0, True, 0, 1, True), (2.0, True, 1, 2, False),
                   (4.0, False, 0, 1, False), (4.0, False, 1, 2, False),
                   (4.0, True, 0, 2, False), (6.0, True, 2, 3, False),
                   (7.5, False, 2, 3, False), (10.0, False, 0, 2, True)]
    assert ev.event(4) == lns.LinkEvent(4.0, True, 0, 2, False)
    bare = lns.link_events(toy_intervals(), censored=False)
    assert bare.time.tolist() == [2.0, 4.0, 4.0, 4.0, 6.0, 7.5]
    with pytest.raises(ValueError, match="expected a llt_jax.LinkIntervals"):
        lns.link_events((1, 2))


def test_clear_errors_without_ns(monkeypatch):
    tracks = waypoint_tracks()
    plan = plan_from_waypoints([t for t, _ in tracks], [p for _, p in tracks], 60.0)
    with pytest.raises(ValueError, match="ids: expected 3 ids"):
        lns.install_plan(plan, ids=[1, 2])
    with pytest.raises(ValueError, match="ids: expected distinct ids, 7 appears"):
        lns.install_plan(plan, ids=[7, 1, 7])
    with pytest.raises(ValueError, match="plan: expected a llt_jax.Plan or a TraceFile"):
        lns.install_plan(np.zeros(3))
    with pytest.raises(ValueError, match="hook: expected a callable"):
        lns.schedule_link_events(toy_intervals(), None)
    monkeypatch.setitem(sys.modules, "ns", None)          # as if ns-3 were not installed
    monkeypatch.setattr(lns, "_compiled", [])
    with pytest.raises(ImportError, match=r'pip install "llt_jax\[ns3\]"'):
        lns.install_plan(plan)


# --------------------------------------------------------------------------- in ns-3

@pytest.mark.slow   # imports ns-3 (~30 s): the ns-3 CI step runs every case
def test_straight_plan_exact_in_ns3(sim):
    ns = sim
    tracks = waypoint_tracks()
    plan = plan_from_waypoints([t for t, _ in tracks], [p for _, p in tracks], 60.0)
    placed = lns.install_plan(plan)
    rng = np.random.default_rng(0)
    corners = np.concatenate([t for t, _ in tracks])
    times = np.unique(np.concatenate([rng.uniform(0.0, 60.0, 300), corners,
                                      [12.5 + 2e-9, 12.5 + 1e-6]]))
    times = times[(times < 12.5) | (times > 12.5 + 1e-9)]   # the 1 ns the jump takes
    got = sampled_positions(ns, placed.nodes, times)
    want = np.array([[lerp_reference(t, p, s) for t, p in tracks] for s in times])
    np.testing.assert_allclose(got, want, rtol=0, atol=STRAIGHT_TOL)
    np.testing.assert_allclose(got, np.asarray(plan_positions(plan, times)), rtol=0,
                               atol=STRAIGHT_TOL)
    assert placed.waypoints.tolist() == [5, 5, 4]


@pytest.mark.slow   # imports ns-3 (~30 s): the ns-3 CI step runs every case
def test_arcs_within_chord_error_in_ns3(sim):
    ns = sim
    plan = smooth_plan()
    fine = lns.install_plan(plan, max_chord_error=CHORD)
    coarse = lns.install_plan(plan, max_chord_error=10 * CHORD)
    times = np.sort(np.random.default_rng(1).uniform(0.0, 200.0, 500))
    want = np.asarray(plan_positions(plan, times))
    both = sampled_positions(ns, ns.NodeContainer(fine.nodes, coarse.nodes), times)
    for got, bound in ((both[:, :8], CHORD), (both[:, 8:], 10 * CHORD)):
        err = np.linalg.norm(got - want, axis=-1)
        assert err.max() <= bound + STRAIGHT_TOL
        assert err.max() > 0.3 * bound       # the bound asked for is the one flown
    assert np.all(coarse.waypoints < fine.waypoints)


@pytest.mark.slow   # imports ns-3 (~30 s): the ns-3 CI step runs every case
def test_ids_map_to_nodes(sim, tmp_path):
    ns = sim
    tracks = waypoint_tracks()
    flat = [p * np.array([1.0, 1.0, 0.0]) + np.array([0.0, 0.0, 50.0 * (u + 1)])
            for u, (_, p) in enumerate(tracks)]              # one altitude per node
    plan = plan_from_waypoints([t for t, _ in tracks], flat, 60.0)
    written = [9, 2, 4]                                      # UAV u has id written[u]
    path = tmp_path / "sparse.ns_movements"
    llt_jax.write_trace(plan, path, ids=written, two_d=True)
    trace = llt_jax.read_trace_file(path)
    assert trace.ids == (2, 4, 9)                            # rows: ids in ascending order
    others = ns.NodeContainer()
    others.Create(3)                                         # ns-3 ids 0-2 are taken
    others.Get(0).AggregateObject(ns.CreateObject[ns.ConstantPositionMobilityModel]())
    with pytest.raises(ValueError, match="node 0 .* already has a mobility model"):
        lns.install_plan(plan, others)
    with pytest.raises(ValueError, match="expected a NodeContainer of 3 nodes"):
        lns.install_plan(plan, ns.NodeContainer(others.Get(1)))
    placed = lns.install_plan(trace)
    assert placed.ids == (2, 4, 9)
    assert placed.node_ids.tolist() == [3, 4, 5]
    assert placed.node_of == {2: 3, 4: 4, 9: 5} and placed.row_of == {2: 0, 4: 1, 9: 2}
    times = np.array([0.0, 7.0, 12.0, 33.0, 59.0])
    got = sampled_positions(ns, placed.nodes, times)
    for u, node_id in enumerate(written):
        node = ns.NodeList.GetNode(placed.node_of[node_id])
        assert node.GetId() == placed.node_ids[placed.row_of[node_id]]
        want = [lerp_reference(tracks[u][0], flat[u], s) for s in times]
        np.testing.assert_allclose(got[:, placed.row_of[node_id]], want, atol=STRAIGHT_TOL)
    with pytest.raises(ValueError, match="before now"):
        lns.install_plan(plan)                               # the simulator has run


def crossings(d, times, r):
    """(time, up) of every range crossing of sampled distances d (T,): linear
    interpolation between the two samples around a change of d < r."""
    inside = d < r
    k = np.flatnonzero(inside[1:] != inside[:-1])
    w = (r - d[k]) / (d[k + 1] - d[k])
    return times[k] + w * (times[k + 1] - times[k]), inside[k + 1]


@pytest.mark.slow   # imports ns-3 (~30 s): the ns-3 CI step runs every case
def test_link_intervals_from_ns3_positions(sim):
    ns = sim
    plan = smooth_plan()
    li = llt_jax.link_intervals(plan, RANGE)
    placed = lns.install_plan(plan, max_chord_error=CHORD)
    dt = 0.05
    times = np.arange(0.0, 200.0 + dt / 2, dt)
    got = sampled_positions(ns, placed.nodes, times)
    exact = np.asarray(plan_positions(plan, times))
    assert li.i.size > 20 and np.count_nonzero(~li.up_censored) > 10
    n = got.shape[1]
    for a in range(n):
        for b in range(a + 1, n):
            d_ns = np.linalg.norm(got[:, a] - got[:, b], axis=-1)
            d_plan = np.linalg.norm(exact[:, a] - exact[:, b], axis=-1)
            sel = (li.i == a) & (li.j == b)
            up, down = li.up[sel], li.down[sel]
            linked = np.any((times[:, None] >= up) & (times[:, None] <= down), axis=1)
            # where ns-3 and the timeline disagree, the pair is within 2 chord errors of range
            differ = linked != (d_ns < RANGE)
            assert np.all(np.abs(d_plan[differ] - RANGE) <= 2 * CHORD + STRAIGHT_TOL)
            # every crossing of one is a crossing of the other, within the sampling step
            # and the time the chord error can move a crossing (2 e / |range rate|, the
            # slowest rate of the plan's distance over the step around it)
            rate = np.abs(np.gradient(d_plan, dt))
            slow = np.minimum(rate, np.minimum(np.roll(rate, 1), np.roll(rate, -1)))
            t_ns, up_ns = crossings(d_ns, times, RANGE)
            t_li = np.concatenate([up[~li.up_censored[sel]], down[~li.down_censored[sel]]])
            up_li = np.concatenate([np.ones(np.count_nonzero(~li.up_censored[sel]), bool),
                                    np.zeros(np.count_nonzero(~li.down_censored[sel]), bool)])
            for ta, ua, tb, ub in ((t_li, up_li, t_ns, up_ns), (t_ns, up_ns, t_li, up_li)):
                for s, kind in zip(ta, ua):
                    k = min(int(round(s / dt)), len(times) - 1)
                    tol = dt + 2 * CHORD / max(float(slow[k]), 1e-9)
                    assert np.any((ub == kind) & (np.abs(tb - s) <= tol)), (a, b, s, kind)


@pytest.mark.slow   # imports ns-3 (~30 s): the ns-3 CI step runs every case
def test_link_events_fire_at_interval_times(sim):
    ns = sim
    plan = smooth_plan()
    li = llt_jax.link_intervals(plan, RANGE)
    offset = 5.0
    placed = lns.install_plan(plan, time_offset=offset)
    models = [placed.nodes.Get(k).GetObject[ns.MobilityModel]() for k in range(8)]
    fired = []

    def hook(event):
        pa, pb = models[event.i].GetPosition(), models[event.j].GetPosition()
        d = np.linalg.norm([pa.x - pb.x, pa.y - pb.y, pa.z - pb.z])
        fired.append((int(ns.Simulator.Now().GetNanoSeconds()), event, d))
    events = lns.schedule_link_events(li, hook, time_offset=offset)
    ns.Simulator.Run()
    assert len(fired) == 2 * li.i.size == len(events.time)
    ticks = np.array([f[0] for f in fired])
    # each at its interval end, ns-3 clock = plan time + offset to the ns, in time order
    assert np.all(np.diff(ticks) >= 0)
    want = sorted([(float(u), True, int(i), int(j)) for i, j, u in zip(li.i, li.j, li.up)]
                  + [(float(d), False, int(i), int(j)) for i, j, d in zip(li.i, li.j, li.down)])
    assert [(e.time, e.up, e.i, e.j) for _, e, _ in fired] == want     # downs first at ties
    np.testing.assert_array_equal(ticks, np.rint((np.array([w[0] for w in want]) + offset)
                                                 * NS).astype(np.int64))
    # at a real link change ns-3's nodes are at range, up to twice the chord error
    changes = [d for _, e, d in fired if not e.censored]
    assert changes and np.all(np.abs(np.array(changes) - RANGE) <= 2 * CHORD + 1e-6)
    assert [e.censored for _, e, _ in fired] == events.censored.tolist()


@pytest.mark.slow   # imports ns-3 (~30 s): the ns-3 CI step runs every case
def test_hook_errors_reach_the_caller(sim):
    ns = sim

    def hook(event):
        raise RuntimeError(f"hook saw {event.i}-{event.j}")
    lns.schedule_link_events(toy_intervals(), hook, censored=False)
    with pytest.raises(Exception, match="hook saw 1-2"):
        ns.Simulator.Run()
    assert ns.Simulator.Now().GetSeconds() == 2.0
    with pytest.raises(ValueError, match="before now"):
        lns.schedule_link_events(toy_intervals(), hook)
