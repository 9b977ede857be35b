"""Contact plans: the ION file parsed back against the intervals, the networkx graphs
against distances computed from plan positions."""

import math
import re
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from llt_jax import link_intervals, plan_positions
from llt_jax.contacts import contact_multigraph, graph_at
from llt_jax.io.contacts import ion_contact_plan, node_map_csv, write_ion_contact_plan
from waypoint_traces import random_waypoint_plan

LINE = re.compile(r"^a (contact|range) \+(\d+) \+(\d+) (\d+) (\d+) (\d+)$")


def parse_ion(text):
    """(contacts, ranges, node map) of an ionadmin file: sets of (start, stop, from, to,
    value) and {node: id}."""
    contacts, ranges, nodes = [], [], {}
    for line in text.splitlines():
        if line.startswith("# node ") and line.split()[2].isdigit():
            _, _, number, name = line.split(" ", 3)
            nodes[int(number)] = name
            continue
        if line.startswith("#"):
            continue
        m = LINE.match(line)
        assert m, line
        row = tuple(int(x) for x in m.groups()[1:])
        (contacts if m.group(1) == "contact" else ranges).append(row)
    return contacts, ranges, nodes


def waypoint_plan(seed):
    return random_waypoint_plan(seed, 8, 300.0, [900, 900, 80], (5, 30))


def test_ion_file_has_every_interval_both_ways(tmp_path):
    plan = waypoint_plan(0)
    li = link_intervals(plan, 300.0, 10.0, 290.0)
    assert li.i.size > 10
    ids = [f"uav-{k}" for k in range(8)]
    out = tmp_path / "plan.ionrc"
    cp = write_ion_contact_plan(out, li, 8, 125000, ids=ids, comm_range=300.0, epoch=5.0)
    contacts, ranges, nodes = parse_ion(out.read_text())
    assert nodes == {k + 1: ids[k] for k in range(8)}
    want_c, want_r, dropped = [], [], 0
    for a, b, u, d in zip(li.i, li.j, li.up, li.down):
        s0, s1 = math.ceil(u - 5.0), math.floor(d - 5.0)
        if s1 <= s0:
            dropped += 1
            continue
        assert s0 >= u - 5.0 and s1 <= d - 5.0          # inward: never while down
        want_c += [(s0, s1, a + 1, b + 1, 125000), (s0, s1, b + 1, a + 1, 125000)]
        want_r += [(s0, s1, a + 1, b + 1, 1), (s0, s1, b + 1, a + 1, 1)]
    assert sorted(contacts) == sorted(want_c) and sorted(ranges) == sorted(want_r)
    assert cp.contacts == len(want_c) // 2 and cp.dropped == dropped and cp.owlt == 1
    assert [c[0] for c in contacts] == sorted(c[0] for c in contacts)    # time order
    # the censored start is +5 (the window start, 5 s after the epoch)
    assert min(c[0] for c in contacts) == 5 and li.up_censored.any()


def test_ion_text_hand_worked():
    li = SimpleNamespace(i=np.array([0, 1]), j=np.array([2, 2]), up=np.array([0.0, 12.25]),
                         down=np.array([7.5, 12.75]), t_start=0.0, t_end=20.0)
    cp = ion_contact_plan(li, 3, 1000, owlt=0, first_node=10)
    body = [x for x in cp.text.splitlines() if not x.startswith("#")]
    assert body == ["a contact +0 +7 10 12 1000", "a contact +0 +7 12 10 1000",
                    "a range +0 +7 10 12 0", "a range +0 +7 12 10 0"]
    assert cp.dropped == 1 and "# node 11 1" in cp.text
    assert node_map_csv(["a", "b,c"], 10) == 'node,id\n10,a\n11,"b,c"\n'
    # owlt from a range of 1e9 m: 3.34 light seconds, rounded up
    assert ion_contact_plan(li, 3, 1, comm_range=1e9).owlt == 4


def test_ion_bad_arguments(tmp_path):
    li = SimpleNamespace(i=np.array([0]), j=np.array([1]), up=np.array([2.0]),
                         down=np.array([9.0]), t_start=0.0, t_end=10.0)
    for rate in (0, 1.5, math.nan, "x", True):
        with pytest.raises(ValueError, match="rate"):
            ion_contact_plan(li, 2, rate, owlt=1)
    with pytest.raises(ValueError, match="owlt: give"):
        ion_contact_plan(li, 2, 10)
    with pytest.raises(ValueError, match="owlt"):
        ion_contact_plan(li, 2, 10, owlt=-1)
    with pytest.raises(ValueError, match="epoch"):
        ion_contact_plan(li, 2, 10, owlt=1, epoch=3.0)
    with pytest.raises(ValueError, match="ids"):
        ion_contact_plan(li, 2, 10, owlt=1, ids=["a"])
    with pytest.raises(ValueError, match="first_node"):
        ion_contact_plan(li, 2, 10, owlt=1, first_node=0)
    with pytest.raises(ValueError, match="does not exist"):
        write_ion_contact_plan(tmp_path / "no" / "x.ionrc", li, 2, 10, owlt=1)
    assert not (tmp_path / "no").exists()


def test_graph_at_sampled_times_matches_plan_distances():
    plan = waypoint_plan(1)
    r = 300.0
    li = link_intervals(plan, r)
    ids = [f"n{k}" for k in range(8)]
    times = np.random.default_rng(2).uniform(0.0, 300.0, 40)
    pos = np.asarray(plan_positions(plan, times))
    for t, p in zip(times, pos):
        d = np.linalg.norm(p[:, None] - p[None, :], axis=-1)
        want = {(ids[a], ids[b]) for a in range(8) for b in range(a + 1, 8) if d[a, b] < r}
        g = graph_at(li, 8, t, ids)
        assert set(g.nodes) == set(ids)
        assert {tuple(sorted(e)) for e in g.edges} == want, t
    # at the window ends: censored links are up there
    g0 = graph_at(li, 8, 0.0)
    d0 = np.linalg.norm(np.asarray(plan_positions(plan, 0.0))[:, None]
                        - np.asarray(plan_positions(plan, 0.0))[None, :], axis=-1)
    assert g0.number_of_edges() == int(np.sum(np.triu(d0 < r, 1)))


def test_multigraph_holds_every_interval():
    plan = waypoint_plan(3)
    li = link_intervals(plan, 250.0)
    g = contact_multigraph(li, 8)
    assert g.number_of_nodes() == 8 and g.number_of_edges() == li.i.size
    got = sorted((min(a, b), max(a, b), e["up"], e["down"], e["up_censored"],
                  e["down_censored"]) for a, b, e in g.edges(data=True))
    want = sorted(zip(li.i.tolist(), li.j.tolist(), li.up.tolist(), li.down.tolist(),
                      li.up_censored.tolist(), li.down_censored.tolist()))
    assert got == want
    assert g.graph == {"t_start": li.t_start, "t_end": li.t_end}
    with pytest.raises(ValueError, match="t: expected a time in the window"):
        graph_at(li, 8, 301.0)
    with pytest.raises(ValueError, match="distinct ids"):
        contact_multigraph(li, 8, ids=[0] * 8)


def test_without_networkx_the_error_says_how_to_install(monkeypatch):
    li = SimpleNamespace(i=np.zeros(0, int), j=np.zeros(0, int), up=np.zeros(0),
                         down=np.zeros(0), t_start=0.0, t_end=1.0)
    monkeypatch.setitem(sys.modules, "networkx", None)
    with pytest.raises(ImportError, match="pip install networkx"):
        graph_at(li, 2, 0.5)


def test_intervals_command_writes_an_ion_plan(tmp_path, capsys):
    from llt_jax.cli import main

    # node 0 hovers at (0, 0), node 1 passes at 20 m/s 300 m off: within 500 m on [30, 70]
    (tmp_path / "p.params").write_text("model=Hand\nduration=100\nnn=2\nx=3000\ny=3000\n")
    (tmp_path / "p.movements").write_text("0 0 0 100 0 0\n0 -1000 300 100 1000 300\n")
    out, nodes = tmp_path / "p.ionrc", tmp_path / "nodes.csv"
    assert main(["intervals", str(tmp_path / "p.movements"), "--range", "500", "--out",
                 str(out), "--rate", "1000", "--epoch", "-10", "--node-map", str(nodes)]) == 0
    contacts, ranges, names = parse_ion(out.read_text())
    # up 30 and down 70 (float64 roots, within 1e-9 s) after the epoch -10: +40, +80 rounded
    # inward: a root a hair past 30 gives +41, one a hair before 70 gives +79
    (s0, s1, a, b, rate), back = sorted(contacts)
    assert s0 in (40, 41) and s1 in (79, 80) and (a, b, rate) == (1, 2, 1000)
    assert back == (s0, s1, 2, 1, 1000)
    assert {r[4] for r in ranges} == {1} and names == {1: "0", 2: "1"}
    assert nodes.read_text() == "node,id\n1,0\n2,1\n"
    for extra, message in ((["--rate", "2.5"], "--rate: expected a whole number"),
                           ([], "--rate: required"), (["--rate", "5", "--owlt", "0.5"], "--owlt")):
        bad = tmp_path / "bad.ionrc"
        assert main(["intervals", str(tmp_path / "p.movements"), "--range", "500", "--out",
                     str(bad)] + extra) == 2
        assert message in capsys.readouterr().err and not bad.exists()


@given(st.lists(st.tuples(st.integers(0, 4), st.integers(0, 4), st.floats(0, 50),
                          st.floats(0.0, 20.0)), max_size=12),
       st.floats(0, 30), st.integers(1, 10 ** 9), st.integers(1, 5))
def test_ion_rounding_property(rows, back, rate, first):
    # random intervals of distinct pairs, an epoch before them all: every written contact
    # lies inside its interval, and every interval of at least 2 s is written
    seen, clean = set(), []
    for a, b, up, length in rows:
        if a != b and (min(a, b), max(a, b)) not in seen:
            seen.add((min(a, b), max(a, b)))
            clean.append((min(a, b), max(a, b), up, up + length + 1e-3))
    arr = np.array(clean, float).reshape(-1, 4)
    li = SimpleNamespace(i=arr[:, 0].astype(int), j=arr[:, 1].astype(int), up=arr[:, 2],
                         down=arr[:, 3], t_start=0.0, t_end=80.0)
    epoch = -back
    cp = ion_contact_plan(li, 5, rate, owlt=0, epoch=epoch, first_node=first)
    contacts, ranges, nodes = parse_ion(cp.text)
    assert len(contacts) == len(ranges) == 2 * cp.contacts
    assert cp.contacts + cp.dropped == len(clean) and sorted(nodes) == list(range(first,
                                                                                 first + 5))
    spans = {(a, b): (u - epoch, d - epoch) for a, b, u, d in clean}
    for s0, s1, x, y, r in contacts:
        u, d = spans[(min(x, y) - first, max(x, y) - first)]
        assert u <= s0 < s1 <= d and r == rate
    assert sum(1 for u, d in spans.values() if d - u >= 2) <= cp.contacts
