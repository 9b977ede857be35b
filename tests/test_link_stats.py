"""Link statistics: hand-worked cases, and every statistic against a brute force that
builds the graph with networkx on every piece between link events (where it is
constant) on small random traces."""

import math
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

import llt_jax

from llt_jax import format_link_statistics, link_intervals, link_statistics
from llt_jax.connectivity import MERGE, SPLIT, component_events
from waypoint_traces import random_waypoint_plan


def intervals(rows, t_start, t_end):
    rows = np.array(rows, float).reshape(-1, 4)
    return SimpleNamespace(i=rows[:, 0].astype(int), j=rows[:, 1].astype(int), up=rows[:, 2],
                           down=rows[:, 3], t_start=t_start, t_end=t_end)


def brute_force(li, n):
    """Every statistic from its definition, with networkx graphs on each constant piece."""
    t_s, t_e = li.t_start, li.t_end
    big_t = t_e - t_s
    dur = li.down - li.up
    cuts = np.unique(np.r_[t_s, t_e, li.up, li.down])
    comps = parts = 0.0
    ever, degree = {}, []
    for a, b in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (a + b)
        g = nx.Graph()
        g.add_nodes_from(range(n))
        on = (li.up < mid) & (li.down > mid)
        g.add_edges_from(zip(li.i[on].tolist(), li.j[on].tolist()))
        cc = list(nx.connected_components(g))
        comps += len(cc) * (b - a)
        parts += sum(len(c) * (n - len(c)) for c in cc) * (b - a)
        degree.append((a, 2 * g.number_of_edges() / n, len(cc)))
        for c in cc:
            c = sorted(c)
            for x in range(len(c)):
                for y in range(x + 1, len(c)):
                    ever[(c[x], c[y])] = ever.get((c[x], c[y]), 0.0) + (b - a)
    breaks = dur[(li.up > t_s) & (li.down < t_e)]
    pairs = len(set(zip(li.i.tolist(), li.j.tolist())))
    return dict(
        links=len(dur), mean_link_duration=dur.mean() if dur.size else math.nan,
        link_breaks=len(breaks), mean_time_to_break=breaks.mean() if breaks.size else math.nan,
        std_time_to_break=breaks.std(ddof=1) if breaks.size > 1 else math.nan,
        mean_degree=2 * dur.sum() / (n * big_t), linked_pairs=pairs,
        link_changes=len(dur) / pairs if pairs else math.nan,
        mean_partitions=comps / big_t, partitioning_degree=parts / (big_t * n * (n - 1)),
        connected_pairs=len(ever),
        path_availability=sum(ever.values()) / (len(ever) * big_t) if ever else math.nan,
        steps=degree)


def check_against_brute_force(st, li, n):
    want = brute_force(li, n)
    steps = want.pop("steps")
    for name, value in want.items():
        got = getattr(st, name)
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(got), name
        else:
            assert got == pytest.approx(value, rel=1e-12, abs=1e-12), name
    # the step functions: value after each distinct event time (the brute force also has
    # pieces where nothing changed; compare at each of its piece starts)
    k = np.searchsorted(st.times, [s[0] for s in steps], side="right") - 1
    np.testing.assert_allclose(st.degree[k], [s[1] for s in steps], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(st.components[k], [s[2] for s in steps])


def test_hand_worked_three_nodes():
    # (0,1) up on [0, 10], (1,2) on [5, 15], window [0, 20]
    li = intervals([[0, 1, 0, 10], [1, 2, 5, 15]], 0.0, 20.0)
    st = link_statistics(li, 3)
    assert st.links == 2 and st.mean_link_duration == 10.0
    assert st.link_breaks == 1 and st.mean_time_to_break == 10.0       # (0,1) starts at t_s
    assert math.isnan(st.std_time_to_break)                            # n - 1 = 0
    assert st.mean_degree == pytest.approx(2 * 20 / (3 * 20))
    assert st.link_changes == 1.0
    # components 2, 1, 2, 3 on the four 5 s pieces
    assert st.mean_partitions == pytest.approx((2 + 1 + 2 + 3) * 5 / 20)
    # unconnected ordered pairs 4, 0, 4, 6 of 6
    assert st.partitioning_degree == pytest.approx((4 + 0 + 4 + 6) / 6 * 5 / 20)
    # (0,1) connected 10 s, (1,2) 10 s, (0,2) 5 s: all three pairs ever connected
    assert st.connected_pairs == 3
    assert st.path_availability == pytest.approx((10 + 10 + 5) / (3 * 20))
    np.testing.assert_array_equal(st.times, [0, 5, 10, 15])
    np.testing.assert_array_equal(st.components, [2, 1, 2, 3])
    np.testing.assert_allclose(st.degree, [2 / 3, 4 / 3, 2 / 3, 0])
    assert "mean_partitions" in format_link_statistics(st)


def test_same_instant_hand_over_does_not_connect():
    # (0,1) goes down at t = 5 exactly when (1,2) comes up: 0 and 2 never share a component
    li = intervals([[0, 1, 0, 5], [1, 2, 5, 10]], 0.0, 10.0)
    st = link_statistics(li, 3)
    assert st.connected_pairs == 2
    assert st.mean_partitions == pytest.approx(2.0)
    check_against_brute_force(st, li, 3)


def test_split_of_a_bridge_in_a_longer_chain():
    # a path 0-1-2-3-4 whose middle link breaks while the ends stay: two components
    li = intervals([[0, 1, 0, 30], [1, 2, 0, 30], [2, 3, 0, 10], [3, 4, 0, 30],
                    [1, 3, 20, 30]], 0.0, 30.0)
    st = link_statistics(li, 6)                 # node 5 never links
    check_against_brute_force(st, li, 6)
    np.testing.assert_array_equal(st.components, [2, 3, 2])


def test_no_links():
    st = link_statistics(intervals([], 0.0, 50.0), 4)
    assert st.links == 0 and math.isnan(st.mean_link_duration)
    assert st.mean_partitions == 4 and st.partitioning_degree == 1.0
    assert st.connected_pairs == 0 and math.isnan(st.path_availability)
    assert math.isnan(st.link_changes) and st.mean_degree == 0.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_traces_against_brute_force(seed):
    n = 12
    plan = random_waypoint_plan(seed, n, 300.0, [1800, 1800, 100], (10, 40))
    li = link_intervals(plan, 450.0, 20.0, 280.0)
    assert li.i.size > 20
    st = link_statistics(li, n)
    check_against_brute_force(st, li, n)
    assert 1 < st.mean_partitions < n


def test_component_events_against_networkx():
    # random edge churn on 30 nodes; the change codes and sizes at every event
    rng = np.random.default_rng(5)
    n = 30
    alive, events = set(), []
    for _ in range(600):
        a, b = sorted(rng.choice(n, 2, replace=False).tolist())
        if (a, b) in alive:
            alive.discard((a, b))
            events.append((False, a, b))
        elif rng.random() < 0.6:
            alive.add((a, b))
            events.append((True, a, b))
    ins, u, v = (np.array(x) for x in zip(*events))
    res = component_events(n, ins, u, v)
    g = nx.Graph()
    g.add_nodes_from(range(n))
    for k, (add, a, b) in enumerate(events):
        before = {frozenset(c) for c in nx.connected_components(g)}
        (g.add_edge if add else g.remove_edge)(a, b)
        after = {frozenset(c) for c in nx.connected_components(g)}
        if after == before:
            assert res.change[k] == 0
        else:
            assert res.change[k] == (MERGE if add else SPLIT)
            gone = before - after if add else after - before
            assert sorted((res.a[k], res.b[k])) == sorted(len(c) for c in gone)


def test_bad_intervals_name_the_problem():
    with pytest.raises(ValueError, match="n_uavs"):
        link_statistics(intervals([], 0.0, 1.0), 0)
    with pytest.raises(ValueError, match="interval 0: expected 0 <= i < j"):
        link_statistics(intervals([[2, 1, 0, 1]], 0.0, 5.0), 3)
    with pytest.raises(ValueError, match="interval 0: expected 0 <= i < j"):
        link_statistics(intervals([[0, 3, 0, 1]], 0.0, 5.0), 3)
    with pytest.raises(ValueError, match="interval 1: expected t_start <= up < down"):
        link_statistics(intervals([[0, 1, 0, 1], [0, 2, 4, 6]], 0.0, 5.0), 3)
    with pytest.raises(ValueError, match="interval 0: expected t_start <= up < down"):
        link_statistics(intervals([[0, 1, np.nan, 1]], 0.0, 5.0), 3)
    with pytest.raises(ValueError, match="overlaps"):
        link_statistics(intervals([[0, 1, 0, 3], [0, 1, 2, 4]], 0.0, 5.0), 3)
    with pytest.raises(ValueError, match="t_start < t_end"):
        link_statistics(intervals([], 5.0, 5.0), 3)
    with pytest.raises(ValueError, match="LinkIntervals"):
        link_statistics(object(), 3)


def test_intervals_with_failed_pairs_give_no_statistics():
    li = SimpleNamespace(i=np.array([0]), j=np.array([1]), up=np.array([0.0]),
                         down=np.array([5.0]), t_start=0.0, t_end=10.0,
                         failed=np.array([[0, 2]]), failed_status=np.array([1], np.int8))
    with pytest.raises(llt_jax.SolveError, match="1 pair\\(s\\) failed"):
        link_statistics(li, 3)
    complete = link_statistics(SimpleNamespace(**{**vars(li), "failed": np.zeros((0, 2))}), 3)
    assert complete.links == 1
