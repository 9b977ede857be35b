"""``convert`` and ``write_trace`` drop nothing silently: z, ids, the area, exact zeros,
the waypoint count, other files' side files; and the ns-2 default is the file ns-3 reads.

Positions read back are checked against an independent NumPy evaluation of the input's
waypoints (per-axis ``np.interp``), not against the writer's own code.
"""

import gzip
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from llt_jax import plan_from_waypoints, read_trace_file, write_trace
from llt_jax.cli import main

CSV = ("id,t,x,y,z\n"
       "uav-a,0,0,0,100\nuav-a,10,100,0,100\nuav-a,20,100,50,100\n"
       "uav-b,0,10,10,100\nuav-b,15,0.3,0.1,100\n")


def lerp(times, points, t):
    """Per-axis linear interpolation of one UAV's waypoints, held outside them."""
    return np.stack([np.interp(t, times, points[:, c]) for c in range(3)], -1)


def plan_at(plan, t):
    """A waypoint plan's positions by NumPy: each segment's start plus velocity * dt."""
    start = np.asarray(plan.start, float)
    seg = plan.segments
    p0, h, v, c = (np.asarray(a, float) for a in (seg.position, seg.heading, seg.speed,
                                                   seg.climb_rate))
    out = np.empty((len(t), start.shape[0], 3))
    for i in range(start.shape[0]):
        k = np.clip(np.searchsorted(start[i], t, side="right") - 1, 0, None)
        dt = t - start[i, k]
        vel = np.stack([v[i, k] * np.cos(h[i, k]), v[i, k] * np.sin(h[i, k]), c[i, k]], -1)
        out[:, i] = p0[i, k] + vel * dt[:, None]
    return out


def movements(path):
    data = path.read_bytes()
    return (gzip.decompress(data) if path.name.endswith(".gz") else data).decode()


def params(path):
    return dict(line.split("=", 1) for line in path.read_text().splitlines())


@pytest.fixture
def csv_trace(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(CSV)
    return path


def fixes():
    """The CSV's fixes per id, as arrays."""
    rows = [r.split(",") for r in CSV.splitlines()[1:]]
    out = {}
    for uid, *vals in rows:
        out.setdefault(uid, []).append([float(v) for v in vals])
    return {k: np.array(v) for k, v in out.items()}


# --------------------------------------------------------------------------- z, ids, area

def test_csv_at_constant_altitude_stays_3d_with_its_ids(csv_trace, tmp_path, capsys):
    out = tmp_path / "t.movements.gz"
    assert main(["convert", str(csv_trace), str(out)]) == 0
    said = capsys.readouterr().out
    text = movements(out)
    assert text.startswith("#3D\n")
    assert text.splitlines()[1] == "0.0 0.0 0.0 100.0 10.0 100.0 0.0 100.0 20.0 100.0 50.0 100.0"
    par = params(tmp_path / "t.params")
    assert par["J"] == "3D" and par["z"] == "100.0" and par["nn"] == "2"
    assert par["llt_jax_area"] == "extent" and "llt_jax" not in par["model"].split()[0]
    assert "not a BonnMotion model" in par["model"]
    assert "area: x=100 y=50 z=100 (the waypoints' extent: the input has no area" in said
    assert (tmp_path / "t.movements.gz.ids.csv").read_text() == "node,id\n0,uav-a\n1,uav-b\n"
    back = read_trace_file(out)
    assert back.ids == ("uav-a", "uav-b")
    tt = np.linspace(0, 20, 81)
    got = plan_at(back.plan, tt)
    for row, (uid, f) in enumerate(fixes().items()):
        assert np.allclose(got[:, row], lerp(f[:, 0], f[:, 1:], tt), rtol=0, atol=1e-12), uid


def test_two_d_only_on_request_and_said(csv_trace, tmp_path, capsys):
    out = tmp_path / "f.movements"
    assert main(["convert", str(csv_trace), str(out), "--two-d"]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "z = 100 m is not in it" in err and "--two-d" in err
    assert "two_d=" not in err                     # CLI users read CLI flags
    assert params(tmp_path / "f.params")["J"] == "2D"
    assert len(movements(out).splitlines()[0].split()) == 9    # t x y, three waypoints


def test_area_from_the_input_or_given(csv_trace, tmp_path, capsys):
    first = tmp_path / "a.movements.gz"
    assert main(["convert", str(csv_trace), str(first), "--area", "3000", "2000", "500"]) == 0
    par = params(tmp_path / "a.params")
    assert (par["x"], par["y"], par["z"], par["llt_jax_area"]) == ("3000.0", "2000.0",
                                                                  "500.0", "given")
    second = tmp_path / "b.movements.gz"
    assert main(["convert", str(first), str(second)]) == 0
    assert "area: x=3000 y=2000 z=500 (the input's .params)" in capsys.readouterr().out
    par2 = params(tmp_path / "b.params")
    assert (par2["x"], par2["y"], par2["z"], par2["model"]) == ("3000.0", "2000.0", "500.0",
                                                               par["model"])
    ns = tmp_path / "b.ns_movements"
    assert main(["convert", str(first), str(ns)]) == 0
    text = (tmp_path / "b.ns_params").read_text()
    assert "# area: given\nset val(x) 3000.0\nset val(y) 2000.0\n" in text
    assert main(["convert", str(csv_trace), str(tmp_path / "c.movements"), "--area",
                 "1"]) == 2
    assert "--area: expected 2 or 3 numbers" in capsys.readouterr().err


# --------------------------------------------------------------------------- exactness

def test_zeros_and_waypoint_counts_survive(tmp_path, capsys):
    """BonnMotion in, BonnMotion out: the same text. Main used to write the end waypoint as
    the last segment advanced (3.57e-16 for 0, 7.900000000000001 for 7.9) and a 6th
    waypoint for the node that stops before the end."""
    (tmp_path / "z.params").write_text("model=RandomWaypoint\nx=50\ny=50\nduration=7.7\nnn=2\n"
                                       "J=2D\n")
    rows = "0.0 3.3 1.1 7.7 0.0 7.9\n0.0 0.1 0.2 2.5 0.7 0.3 6.0 0.0 0.0\n"
    (tmp_path / "z.movements").write_text(rows)
    assert main(["convert", str(tmp_path / "z.movements"), str(tmp_path / "o.movements")]) == 0
    said = capsys.readouterr().out
    assert movements(tmp_path / "o.movements") == rows
    assert "2 nodes, 5 segments" in said and ": 5 waypoints;" in said
    assert main(["convert", str(tmp_path / "z.movements"), str(tmp_path / "o.csv")]) == 0
    assert (tmp_path / "o.csv").read_text().splitlines()[2] == "0,7.7,0.0,7.9,0.0"


def test_a_pause_to_the_end_is_kept_when_the_input_had_it(tmp_path):
    """A waypoint the input has at the end (after a pause) is a segment boundary: kept; a
    node standing still from its last waypoint needs none (every format holds it)."""
    plan = plan_from_waypoints([[0, 4, 10], [0, 4]],
                               [[[0, 0, 0], [8, 0, 0], [8, 0, 0]], [[1, 1, 1], [2, 2, 2]]],
                               10.0)
    done = write_trace(plan, tmp_path / "p.movements")
    assert done.waypoints == 5
    lines = movements(tmp_path / "p.movements").splitlines()
    assert lines[1] == "0.0 0.0 0.0 0.0 4.0 8.0 0.0 0.0 10.0 8.0 0.0 0.0"
    assert lines[2] == "0.0 1.0 1.0 1.0 4.0 2.0 2.0 2.0"
    # CSV has no duration: a final pause stays where no node reaches the end otherwise
    short = plan_from_waypoints([[0, 4]], [[[0, 0, 0], [8, 0, 0]]], 10.0)
    write_trace(short, tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_text().splitlines()[-1] == "0,10.0,8.0,0.0,0.0"
    assert float(read_trace_file(tmp_path / "s.csv").plan.end) == 10.0


# --------------------------------------------------------------------------- side files

def test_no_side_file_replaced_that_is_not_the_outputs(csv_trace, tmp_path, capsys):
    (tmp_path / "x.ns_params").write_text("keep\n")
    assert main(["convert", str(csv_trace), str(tmp_path / "x.tcl")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "x.ns_params: exists, and x.tcl does not" in err
    assert (tmp_path / "x.ns_params").read_text() == "keep\n"
    assert not (tmp_path / "x.tcl").exists() and not (tmp_path / "x.tcl.ids.csv").exists()
    # the output's own side files go with it when it is rewritten
    assert main(["convert", str(csv_trace), str(tmp_path / "y.tcl")]) == 0
    assert main(["convert", str(csv_trace), str(tmp_path / "y.tcl")]) == 0
    # ... but not when another trace shares them
    (tmp_path / "y.ns_movements").write_text("")
    assert main(["convert", str(csv_trace), str(tmp_path / "y.tcl")]) == 2
    assert "y.ns_params: also belongs to y.ns_movements" in capsys.readouterr().err
    (tmp_path / "w.params").write_text("duration=1\n")
    with pytest.raises(ValueError, match=r"w.params: exists, and w.movements.gz does not"):
        write_trace(read_trace_file(csv_trace).plan, tmp_path / "w.movements.gz")


# --------------------------------------------------------------------------- ns-2 and ns-3

def test_ns2_default_is_what_ns3_reads(csv_trace, tmp_path, capsys):
    out = tmp_path / "n.ns_movements"
    assert main(["convert", str(csv_trace), str(out)]) == 0
    assert "warning" not in capsys.readouterr().err          # level flight: nothing lost
    lines = out.read_text().splitlines()
    assert lines[0].startswith("# ns-2 movements by llt_jax: 2 nodes, setdest x y speed "
                               "(2-D, altitude by set Z_)")
    assert lines[1:6] == ["$node_(0) set X_ 0.0", "$node_(0) set Y_ 0.0",
                          "$node_(0) set Z_ 100.0",
                          '$ns_ at 0.0 "$node_(0) setdest 100.0 0.0 10.0"',
                          '$ns_ at 10.0 "$node_(0) setdest 100.0 50.0 5.0"']
    speed = float(np.hypot(10 - 0.3, 10 - 0.1) / 15)
    assert lines[9] == f'$ns_ at 0.0 "$node_(1) setdest 0.3 0.1 {speed!r}"'
    back = read_trace_file(out)
    assert back.ids == ("uav-a", "uav-b")                    # from n.ns_movements.ids.csv
    tt = np.linspace(0, 20, 41)
    for row, f in enumerate(fixes().values()):
        assert np.allclose(plan_at(back.plan, tt)[:, row], lerp(f[:, 0], f[:, 1:], tt),
                           rtol=0, atol=1e-12)


def test_ns2_3d_on_request_and_altitude_loss_said(tmp_path, capsys):
    climbing = tmp_path / "c.csv"
    climbing.write_text("id,t,x,y,z\n4,0,0,0,100\n4,10,100,0,140\n")
    assert main(["convert", str(climbing), str(tmp_path / "c2.ns_movements")]) == 0
    err = capsys.readouterr().err
    assert re.search(r"warning: .*altitude changes of UAV '4' \(100 to 140 m\) are lost; "
                     r"--three-d writes 3-D setdest \(which ns-3 ignores\), and BonnMotion "
                     r"output \(.movements.gz\) keeps them", err)
    assert "two_d=" not in err
    text = (tmp_path / "c2.ns_movements").read_text()
    assert '$ns_ at 0.0 "$node_(4) setdest 100.0 0.0 10.0"' in text     # native id 4
    assert main(["convert", str(climbing), str(tmp_path / "c3.ns_movements"),
                 "--three-d"]) == 0
    err = capsys.readouterr().err
    assert "ns-3's Ns2MobilityHelper ignores them" in err and "two_d=" not in err
    text = (tmp_path / "c3.ns_movements").read_text()
    speed = float(np.hypot(100, 40) / 10)
    assert f'$ns_ at 0.0 "$node_(4) setdest 100.0 0.0 140.0 {speed!r}"' in text
    back = read_trace_file(tmp_path / "c3.ns_movements")
    assert back.ids == (4,)
    assert np.allclose(plan_at(back.plan, np.array([5.0]))[0, 0], [50, 0, 120], atol=1e-12)
    for flag in ("--three-d", "--area"):
        extra = [flag] if flag == "--three-d" else [flag, "1", "2"]
        assert main(["convert", str(climbing), str(tmp_path / "c4.csv"), *extra]) == 2
        assert f"{flag}: not an option of the csv output" in capsys.readouterr().err


# --------------------------------------------------------------------------- properties

ID = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
             min_size=1, max_size=5).filter(lambda s: s == s.strip())


@st.composite
def waypoint_plans(draw):
    n = draw(st.integers(1, 3))
    times, points = [], []
    coord = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False, width=64)
    for _ in range(n):
        k = draw(st.integers(1, 4))
        t = np.cumsum([0.0] + draw(st.lists(st.floats(0.5, 50), min_size=k - 1,
                                            max_size=k - 1)))
        p = np.array(draw(st.lists(st.tuples(coord, coord, coord), min_size=k, max_size=k)))
        if draw(st.booleans()):
            p[:, 2] = p[0, 2]                          # level flight, incl. exact zeros
        times.append(t)
        points.append(p)
    ids = draw(st.lists(ID, min_size=n, max_size=n, unique=True))
    return times, points, ids


@given(case=waypoint_plans(), name=st.sampled_from(["w.movements.gz", "w.ns_movements",
                                                     "w.csv"]))
def test_write_read_round_trip(tmp_path_factory, case, name):
    """Random small waypoint plans with odd ids (commas, quotes, line breaks, unicode):
    written and read back, the positions at sampled times equal the input's waypoints
    interpolated (z included), the ids come back, and no more waypoints than given."""
    import warnings

    times, points, ids = case
    folder = tmp_path_factory.mktemp("rt")
    end = max(t[-1] for t in times)
    plan = plan_from_waypoints(times, points, end, start=0.0)
    path = folder / name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                # the ns-3 note on the 3-D form
        done = write_trace(plan, path, ids=ids, two_d=False if "ns_" in name else None)
    assert done.waypoints <= sum(len(t) for t in times)
    back = read_trace_file(path)
    rows = list(range(len(ids)))
    if name.endswith(".ns_movements") and done.ids_file is None:
        rows = sorted(rows, key=lambda k: int(ids[k]))  # ns-2: rows by node number
    assert [str(u) for u in back.ids] == [ids[k] for k in rows]
    tt = np.linspace(0, end, 23)
    got = plan_at(back.plan, tt)
    for r, k in enumerate(rows):
        want = lerp(times[k], points[k], tt)
        assert np.allclose(got[:, r], want, rtol=1e-12, atol=1e-9)


def test_a_jump_is_refused_in_cli_words(tmp_path, capsys):
    ns = tmp_path / "j.ns2"
    ns.write_text('$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$ns_ at 5.0 "$node_(0) set X_ 50"\n')
    assert main(["convert", str(ns), str(tmp_path / "j.csv")]) == 2
    err = capsys.readouterr().err
    assert "plan: UAV 0 jumps 50 m at t = 5.0 s; CSV waypoints cannot hold a jump (ns-2 " \
           "can: an .ns_movements output)" in err and "format=" not in err
    assert not (tmp_path / "j.csv").exists()


@pytest.mark.slow
def test_ns3_reads_the_default_ns2_file(tmp_path):
    """ns-3's own reader (``-m slow``: importing ns-3 takes about 100 s on 2 cores; skipped
    without the ``ns3`` package): the default file moves level flights exactly, z included
    (set Z_); a climbing node keeps its first z, as the warning says; the 3-D form,
    written on request, does not move in ns-3 at all."""
    ns = pytest.importorskip("ns").ns
    import warnings

    times = [[0, 10, 20, 30], [0, 15, 30], [0, 30]]
    pts = [[[0, 0, 100], [100, 0, 100], [100, 50, 100], [0, 50, 100]],
           [[10, 10, 250], [300, 10, 250], [300, 200, 250]],
           [[5, 5, 60], [5, 400, 140]]]
    plan = plan_from_waypoints(times, pts, 30.0, start=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_trace(plan, tmp_path / "d2.ns_movements")
        write_trace(plan, tmp_path / "d3.ns_movements", two_d=False)
    tt = [0.0, 5.0, 12.5, 20.0, 27.0, 30.0]
    want = np.array([[lerp(np.array(times[i], float), np.array(pts[i], float), t)
                      for i in range(3)] for t in tt])

    def replay(name):
        nodes = ns.NodeContainer()
        nodes.Create(3)
        ns.Ns2MobilityHelper(str(tmp_path / name)).Install(nodes.Begin(), nodes.End())
        got = []
        for t in tt:
            ns.Simulator.Stop(ns.Seconds(t - ns.Simulator.Now().GetSeconds()))
            ns.Simulator.Run()
            got.append([[p.x, p.y, p.z] for p in (
                nodes.Get(i).GetObject[ns.MobilityModel]().GetPosition() for i in range(3))])
        ns.Simulator.Destroy()
        return np.array(got)

    got = replay("d2.ns_movements")
    assert np.allclose(got[:, :2], want[:, :2], atol=1e-6)          # level: exact, with z
    assert np.allclose(got[:, 2, :2], want[:, 2, :2], atol=1e-6)    # climbing: x, y right
    assert np.all(got[:, 2, 2] == 60.0)                             # ... z stays (warned)
    still = replay("d3.ns_movements")
    assert np.allclose(still, still[:1], atol=0)                     # ns-3 ignores 3-D setdest
