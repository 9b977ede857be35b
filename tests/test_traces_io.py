"""Mobility traces (BonnMotion, ns-2, CSV) as plans.

Hand-written files are checked against positions worked out by hand; write-then-read
round trips against the plan (straight segments to rounding, arcs within the stated
chord error against closed-form circles); every malformed input gives a ValueError
that names the file and the line.
"""

import gzip
import math
import os
import re

import jax
import numpy as np
import pytest

import llt_jax
from llt_jax import (Swarm, plan_from_segments, plan_from_waypoints, plan_positions,
                     plan_waypoints, read_trace, read_trace_file, write_trace)


def write(path, text):
    path.write_text(text)
    return path


def at(plan, t):
    return np.asarray(plan_positions(plan, np.asarray(t, float)))


def fails(path, message, where=None, **options):
    """read_trace raises a ValueError naming the file (or folder ``where``), then
    matching ``message``."""
    named = re.escape(str(path if where is None else where))
    with pytest.raises(ValueError, match=named + ".*" + message):
        read_trace(path, **options)


def lerp(times, points, t):
    """Independent reference: per-axis np.interp of one UAV's waypoints."""
    return np.stack([np.interp(t, times, points[:, c]) for c in range(3)], -1)


def circle_plan(radius=200.0, speed=20.0, turns=3.0, climb=1.0, direction=1, centre=(50, -30),
                z0=100.0, t0=0.0):
    """One UAV on a circle, and its closed-form position."""
    omega = direction * speed / radius
    duration = turns * 2 * math.pi / abs(omega)
    a0 = 0.3
    p0 = [centre[0] + radius * math.cos(a0), centre[1] + radius * math.sin(a0), z0]
    seg = Swarm(np.array([p0]), np.array([a0 + direction * math.pi / 2]), np.array([speed]),
                np.array([direction / radius]), np.array([climb]))
    plan = plan_from_segments([0], [t0], seg, t0 + duration)

    def truth(t):
        a = a0 + omega * (t - t0)
        return np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a),
                         z0 + climb * (t - t0)], -1)
    return plan, truth, duration


@pytest.fixture(scope="module")
def smooth():
    return llt_jax.smooth_turn_plan(jax.random.key(3), 3, 240.0)


# --------------------------------------------------------------------------- plans

def test_plan_from_waypoints_is_linear_interpolation():
    rng = np.random.default_rng(0)
    times, points = [], []
    for k in (2, 5, 9):
        t = np.sort(rng.uniform(0, 100, k))
        p = rng.uniform(-1e3, 1e3, (k, 3))
        p[1] = p[0] if k > 2 else p[1]           # a pause
        times.append(t)
        points.append(p)
    plan = plan_from_waypoints(times, points, 120.0, start=-5.0)
    tt = np.linspace(-5, 120, 2001)
    got = at(plan, tt)
    for i in range(3):
        assert np.allclose(got[:, i], lerp(times[i], points[i], tt), rtol=0, atol=1e-9)
    assert float(plan.end) == 120.0 and np.all(np.asarray(plan.start)[:, 0] == -5.0)


def test_plan_from_waypoints_jump_and_bad_input():
    plan = plan_from_waypoints([[0, 10, 10, 20]], [[[0, 0, 0], [10, 0, 0], [50, 0, 0],
                                                    [50, 10, 0]]], 20)
    assert np.allclose(at(plan, [5, 9.999, 10, 15]),
                       [[[5, 0, 0]], [[9.999, 0, 0]], [[50, 0, 0]], [[50, 5, 0]]], atol=1e-12)
    with pytest.raises(ValueError, match="times: UAV 0: waypoint 2 at t = 1.0 comes before"):
        plan_from_waypoints([[0, 2, 1]], [np.zeros((3, 3))], 5)
    with pytest.raises(ValueError, match="positions: UAV 1: waypoint 0: expected finite"):
        plan_from_waypoints([[0], [0]], [[[0, 0, 0]], [[np.nan, 0, 0]]], 5)
    with pytest.raises(ValueError, match="positions: UAV 0: expected 2 waypoints"):
        plan_from_waypoints([[0, 1]], [[[0, 0, 0]]], 5)
    with pytest.raises(ValueError, match="UAV 0 starts at t = 0.0, before start = 1.0"):
        plan_from_waypoints([[0, 1]], [np.zeros((2, 3))], 5, start=1.0)
    with pytest.raises(ValueError, match="end: expected a finite time >= start"):
        plan_from_waypoints([[0, 1]], [np.zeros((2, 3))], math.inf)


def test_plan_from_segments_checks():
    seg = Swarm(np.zeros((2, 3)), np.zeros(2), np.array([1.0, -1.0]), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match=r"segments.speed: entry 1: expected >= 0"):
        plan_from_segments([0, 0], [0, 1], seg, 5)
    ok = seg._replace(speed=np.ones(2))
    with pytest.raises(ValueError, match=r"uav: UAV 1 has no segment"):
        plan_from_segments([0, 2], [0, 1], ok, 5)
    with pytest.raises(ValueError, match=r"uav: expected rows in \[0, 2\) in non-decreasing"):
        plan_from_segments([1, 0], [0, 1], ok, 5)
    with pytest.raises(ValueError, match=r"start: UAV 0: segment start times go backwards"):
        plan_from_segments([0, 0], [1, 0], ok, 5)
    with pytest.raises(ValueError, match=r"start: expected 2 entries \(one per segment\)"):
        plan_from_segments([0, 0], [1], ok, 5)
    plan = plan_from_segments([0, 1, 1], [0, 0, 2], Swarm(
        np.zeros((3, 3)), np.zeros(3), np.array([1.0, 2.0, 3.0]), np.zeros(3), np.zeros(3)), 4)
    assert np.array_equal(np.asarray(plan.start), [[0, np.inf], [0, 2]])
    assert np.array_equal(np.asarray(plan.segments.speed), [[1, 1], [2, 3]])   # padding


def test_plan_waypoints_chord_bound_is_exact():
    """A 3-turn climbing circle: waypoints within the bound of the closed form, and the
    fewest equal pieces with R (1 - cos(theta / 2)) <= bound (brute force)."""
    plan, truth, duration = circle_plan()
    e = 0.1
    (t,), (p,) = plan_waypoints(plan, max_chord_error=e)
    total = 3 * 2 * math.pi
    n, n_fine = (next(k for k in range(1, 10_000) if 200.0 * (1 - math.cos(total / k / 2)) <= b)
                 for b in (e, 1e-3))
    assert len(t) == n + 1 and t[0] == 0 and math.isclose(t[-1], duration)
    tt = np.linspace(0, duration, 200_001)
    err = np.linalg.norm(lerp(t, p, tt) - truth(tt), axis=-1)
    assert err.max() <= e * (1 + 1e-9) and err.max() > 0.9 * e
    with pytest.raises(ValueError, match=f"max_chord_error: 0.001 m needs {n_fine + 1} "
                       "waypoints, more than max_waypoints = 1000"):
        plan_waypoints(plan, max_chord_error=1e-3, max_waypoints=1000)
    with pytest.raises(ValueError, match="max_chord_error: expected a finite number > 0"):
        plan_waypoints(plan, max_chord_error=-1.0)


# --------------------------------------------------------------------------- BonnMotion

BM_2D = """# written by hand
0.0 0.0 0.0 10.0 100.0 0.0 20.0 100.0 0.0 30.0 100.0 50.0
5.0 10.0 10.0 15.0 10.0 10.0 25.0 30.0 10.0
"""
BM_2D_PARAMS = "model=RandomWaypoint\nx=200.0\ny=200.0\nduration=40.0\nnn=2\nJ=2D\n"


def test_bonnmotion_2d_by_hand(tmp_path):
    write(tmp_path / "rw.params", BM_2D_PARAMS)
    tf = read_trace_file(write(tmp_path / "rw.movements", BM_2D), altitude=120.0)
    assert tf.format == "bonnmotion" and tf.ids == (0, 1)
    assert tf.params["model"] == "RandomWaypoint" and float(tf.plan.end) == 40.0
    assert np.array_equal(tf.spans, [[0, 30], [5, 25]])
    # node 0 moves, pauses 10..20, moves, holds; node 1 holds until 15 (also its pause)
    want = {0: [[0, 0], [10, 10]], 5: [[50, 0], [10, 10]], 15: [[100, 0], [10, 10]],
            20: [[100, 0], [20, 10]], 25: [[100, 25], [30, 10]], 35: [[100, 50], [30, 10]],
            40: [[100, 50], [30, 10]]}
    for t, xy in want.items():
        assert np.allclose(at(tf.plan, t), np.column_stack([xy, [120, 120]]), atol=1e-12), t
    # the base name works too
    assert np.array_equal(read_trace(tmp_path / "rw", format="bonnmotion").start,
                          tf.plan.start)


def test_bonnmotion_3d_gz_by_hand(tmp_path):
    (tmp_path / "uav.movements.gz").write_bytes(gzip.compress(
        b"#3D\n0 0 0 0 10 30 40 120\n0 5 5 5 10 5 5 5\n"))
    write(tmp_path / "uav.params", "duration=10\nnn=2\nx=50\ny=50\nz=200\nJ=3D\n")
    plan = read_trace(tmp_path / "uav.movements.gz")
    assert np.allclose(at(plan, 2.5), [[7.5, 10, 30], [5, 5, 5]], atol=1e-12)
    assert np.allclose(at(plan, 10), [[30, 40, 120], [5, 5, 5]], atol=1e-12)


def bm_case(tmp_path, movements, params="duration=40\n", name="bad.movements"):
    write(tmp_path / "bad.params", params)
    return write(tmp_path / name, movements)


@pytest.mark.parametrize("movements,params,message", [
    ("0 0 0 10 x 0\n", "duration=40\n", r"line 1: node 0: waypoint 1 field x: 'x' is not a"),
    ("# c\n0 0 0 10 nan 0\n", "duration=40\n", r"line 2: .* expected a finite number, got 'nan'"),
    ("0 0 0 10 5 inf\n", "duration=40\n", r"line 1: .*field y: expected a finite number"),
    ("0 0 0 10 5 5\n0 0 0 5 1 1 3 2 2\n", "duration=40\n",
     r"line 2: node 1: waypoint 2: time goes backwards \(t = 3.0 after t = 5.0\)"),
    ("0 0 0 10 5\n", "duration=40\n", r"line 1: node 0: 5 numbers; expected whole waypoints"),
    ("0 0 0\n\n1 1 1\n", "duration=40\n", r"line 2: node 1: 0 numbers"),
    ("-1 0 0 10 5 5\n", "duration=40\n", r"line 1: node 0: waypoint 0: t = -1.0; expected t >= 0"),
    ("0 0 0 5 1 1 5 2 2\n", "duration=40\n", r"line 1: node 0: waypoints 1 and 2 are both at"),
    ("# only comments\n", "duration=40\n", r"bad.movements: no node lines"),
    ("", "duration=40\n", r"bad.movements: no node lines"),
    ("0 0 0\n", "duration=40\nnn=3\n", r"1 node lines, but .*bad.params line 2 says nn=3"),
    ("0 0 0\n", "x=1\n", r"bad.params: missing duration="),
    ("0 0 0\n", "duration=soon\n", r"bad.params: line 1: duration: 'soon' is not a number"),
    ("0 0 0\n", "duration=40\nJ=4D\n", r"bad.params: line 2: J: expected 2D or 3D"),
    ("0 0 0\n", "duration=40\nbroken line\n", r"bad.params: line 2: expected key=value"),
    ("#3D\n0 0 0 0\n", "duration=40\nJ=2D\n", r"starts with #3D but .*line 2 says J=2D"),
])
def test_bonnmotion_malformed(tmp_path, movements, params, message):
    fails(bm_case(tmp_path, movements, params), message, where=tmp_path)


def test_bonnmotion_missing_params_and_bad_gzip(tmp_path):
    path = write(tmp_path / "alone.movements", "0 0 0\n")
    with pytest.raises(ValueError, match=re.escape(str(tmp_path / "alone.params")) +
                       ": missing; a BonnMotion movements file needs its .params"):
        read_trace(path)
    whole = gzip.compress(b"0 0 0 10 5 5\n" * 100)
    write(tmp_path / "cut.params", "duration=10\n")
    (tmp_path / "cut.movements.gz").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(ValueError, match=r"cut.movements.gz: truncated or corrupt gzip"):
        read_trace(tmp_path / "cut.movements.gz")
    (tmp_path / "cut.movements.gz").write_bytes(b"not gzip at all")
    with pytest.raises(ValueError, match=r"cut.movements.gz: truncated or corrupt gzip"):
        read_trace(tmp_path / "cut.movements.gz")
    (tmp_path / "cut.movements.gz").write_bytes(gzip.compress(b"0 0 0\n\xff\xfe\n"))
    with pytest.raises(ValueError, match=r"cut.movements.gz: line 2: not UTF-8"):
        read_trace(tmp_path / "cut.movements.gz")


# --------------------------------------------------------------------------- ns-2

NS2 = """# hand-written ns-2 trace: sparse ids 0, 5, 12
$node_(5) set X_ 0.0
$node_(5) set Y_ 0.0
$god_ set-dist 0 1 2
$ns_ at 0.0 "$node_(5) setdest 100.0 0.0 10.0"
$ns_ at 15.0 "$node_(5) setdest 100.0 50.0 5.0"
$ns_ at 20.0 "$node_(5) setdest 0.0 25.0 5.0"
$ns_ at 30.0 "$node_(5) set X_ 500.0"
$ns_ at 30.0 "$god_ set-dist 1 2 3"
$node_(0) set X_ 10.0
$node_(0) set Y_ 20.0
$node_(0) set Z_ 30.0
$ns_ at 5.0 "$node_(0) setdest 10.0 20.0 70.0 4.0"
$ns_ at 2.0 "$node_(12) setdest 3.0 4.0 1.0"   ;# moving when stopped at 4
$node_(12) set X_ 0
$node_(12) set Y_ 0
$ns_ at 4.0 "$node_(12) setdest 2.0 4.0 0.0"
"""


def test_ns2_by_hand(tmp_path):
    tf = read_trace_file(write(tmp_path / "scen.ns_movements", NS2), altitude=100.0)
    assert tf.ids == (0, 5, 12) and tf.format == "ns2" and tf.params == {}
    assert float(tf.plan.end) == 30.0          # the last command or arrival
    assert np.array_equal(tf.spans, [[0, 15], [0, 30], [0, 4]])
    # row 0 = node 0: 3-D setdest at 5, 40 m up at 4 m/s, arrives at 15
    # row 1 = node 5: arrives (100, 0) at 10, pauses to 15, heads for (100, 50) but at 20
    #   turns for (0, 25) from (100, 25); at 30 it is at (50, 25) and jumps to x = 500
    # row 2 = node 12: from (0, 0) to (3, 4) at 1 m/s from 2; speed 0 at 4 stops it
    want = {0: [[10, 20, 30], [0, 0, 100], [0, 0, 100]],
            3: [[10, 20, 30], [30, 0, 100], [0.6, 0.8, 100]],
            10: [[10, 20, 50], [100, 0, 100], [1.2, 1.6, 100]],
            12: [[10, 20, 58], [100, 0, 100], [1.2, 1.6, 100]],
            17: [[10, 20, 70], [100, 10, 100], [1.2, 1.6, 100]],
            20: [[10, 20, 70], [100, 25, 100], [1.2, 1.6, 100]],
            25: [[10, 20, 70], [75, 25, 100], [1.2, 1.6, 100]],
            29.5: [[10, 20, 70], [52.5, 25, 100], [1.2, 1.6, 100]],
            30: [[10, 20, 70], [500, 25, 100], [1.2, 1.6, 100]]}
    for t, xyz in want.items():
        assert np.allclose(at(tf.plan, t), xyz, atol=1e-12), t
    write(tmp_path / "scen.ns_params", "set val(nn) 13\nset val(duration) 50.0\n")
    tf = read_trace_file(tmp_path / "scen.ns_movements")
    assert float(tf.plan.end) == 50.0 and tf.params["nn"] == "13"
    assert float(read_trace(tmp_path / "scen.ns_movements", end=35.0).end) == 35.0
    assert np.allclose(at(tf.plan, 45)[1], [500, 25, 0])     # default altitude 0


@pytest.mark.parametrize("text,message", [
    ('$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$ns_ at 1 "$node_(0) start"\n',
     r"line 3: unknown command '\$node_\(0\) start'"),
    ("$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$node_(0) set W_ 3\n",
     r"line 3: unknown variable 'W_'"),
    ("$node_(0) set X_ 0\nputs hello\n", r"line 2: unknown command 'puts hello'"),
    ('$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$ns_ at 5 "$node_(0) setdest 1 1 1"\n'
     '$ns_ at 4 "$node_(0) setdest 2 2 1"\n',
     r"line 4: node 0: time goes backwards \(t = 4.0 after its command at t = 5.0 on line 3\)"),
    ('$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$ns_ at 1 "$node_(0) setdest 1 one 1"\n',
     r"line 3: setdest y: 'one' is not a number"),
    ('$node_(0) set X_ nan\n', r"line 1: X_: expected a finite number, got 'nan'"),
    ('$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$ns_ at inf "$node_(0) setdest 1 1 1"\n',
     r"line 3: time: expected a finite number, got 'inf'"),
    ('$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$ns_ at -1 "$node_(0) setdest 1 1 1"\n',
     r"line 3: time: expected t >= 0 s"),
    ('$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$ns_ at 1 "$node_(0) setdest 1 1 -2"\n',
     r"line 3: setdest speed: expected >= 0 m/s, got '-2'"),
    ('$node_(0) set X_ 0\n$node_(0) set Y_ 0\n$ns_ at 1 "$node_(0) setdest 1 1"\n',
     r"line 3: setdest: 2 numbers; expected setdest x y speed or setdest x y z speed"),
    ('$node_(a) set X_ 0\n', r"line 1: node id 'a': expected a non-negative integer"),
    ('$node_(0) set X_ 0\n$ns_ at 1 "$node_(4) setdest 1 1 1"\n$node_(4) set X_ 1\n',
     r"node 0 has no initial position \(line 1\): expected `\$node_\(0\) set Y_"),
    ('$node_(3) set Y_ 0\n$ns_ at 1 "$node_(3) setdest 1 1 1"\n',
     r"node 3 has no initial position \(first used on line 2\): expected `\$node_\(3\) set X_"),
    ("# nothing but a comment\n", r"no nodes; expected lines like"),
    ("", r"no nodes"),
])
def test_ns2_malformed(tmp_path, text, message):
    fails(write(tmp_path / "bad.ns2", text), message)


def test_ns2_bad_params_file(tmp_path):
    path = write(tmp_path / "s.ns_movements", "$node_(0) set X_ 0\n$node_(0) set Y_ 0\n")
    write(tmp_path / "s.ns_params", "set val(x) 10\nset val(duration) long\n")
    with pytest.raises(ValueError, match=r"s.ns_params: line 2: set val\(duration\): 'long'"):
        read_trace(path)


# --------------------------------------------------------------------------- CSV

CSV = """id,t,x,y,z
b,20,0,0,50
a,0,0,0,100
a,10,100,0,100

b,30,0,30,80
a,40,100,60,130
"""


def test_csv_spans_by_hand(tmp_path):
    tf = read_trace_file(write(tmp_path / "log.csv", CSV))
    assert tf.ids == ("b", "a") and tf.format == "csv"
    assert np.array_equal(tf.spans, [[20, 30], [0, 40]]) and float(tf.plan.end) == 40
    # b holds its first fix before 20 and its last after 30
    want = {0: [[0, 0, 50], [0, 0, 100]], 5: [[0, 0, 50], [50, 0, 100]],
            25: [[0, 15, 65], [100, 30, 115]], 35: [[0, 30, 80], [100, 50, 125]],
            40: [[0, 30, 80], [100, 60, 130]]}
    for t, xyz in want.items():
        assert np.allclose(at(tf.plan, t), xyz, atol=1e-12), t


def test_csv_arcs_reproduce_circles(tmp_path):
    """Fixes of UAVs on circles (CCW and CW, climbing), at uneven times: the arcs plan
    is the circle at every time; a straight UAV stays straight; two fixes fly
    straight; one fix hovers."""
    times = np.array([0, 3, 7.5, 9, 14, 20, 21.5, 30.0])
    rows, truth = ["id,t,x,y,z"], {}
    for name, c, r, w, vz in (("ccw", (1000, -500), 300, 1 / 12, 2.0),
                              ("cw", (-200, 400), 150, -0.1, -1.0)):
        def pos(t, c=c, r=r, w=w, vz=vz):
            a = 0.4 + w * t
            return np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a), 100 + vz * t], -1)
        truth[name] = pos
        rows += [f"{name},{t!r},{x!r},{y!r},{z!r}" for t, (x, y, z) in
                 zip(times.tolist(), pos(times).tolist())]
    truth["line"] = lambda t: np.stack([5 + 3 * t, 7 - 4 * t, 50 + 0 * t], -1)
    rows += [f"line,{t!r},{5 + 3 * t!r},{7 - 4 * t!r},50" for t in times.tolist()]
    rows += ["two,0,0,0,0", "two,30,30,40,10", "one,12,1,2,3"]
    path = write(tmp_path / "circles.csv", "\n".join(rows) + "\n")
    tf = read_trace_file(path, arcs=True)
    tt = np.linspace(0, 30, 3001)
    got = at(tf.plan, tt)
    for k, name in enumerate(("ccw", "cw", "line")):
        assert np.allclose(got[:, k], truth[name](tt), rtol=0, atol=1e-8), name
    assert np.allclose(got[:, 3], np.outer(tt / 30, [30, 40, 10]), atol=1e-9)
    assert np.allclose(got[:, 4], [1, 2, 3], atol=0)
    linear = at(read_trace(path), tt)
    assert np.abs(linear[:, 0] - truth["ccw"](tt)).max() > 0.5   # chords cut the circle
    with pytest.raises(ValueError, match="collinear_tol: only with arcs=True"):
        read_trace(path, collinear_tol=1.0)


@pytest.mark.parametrize("text,message", [
    ("id,t,x,y,z\na,0,0,0,0\na,1,zero,0,0\n", r"line 3: column x: 'zero' is not a number"),
    ("id,t,x,y,z\na,0,0,0,nan\n", r"line 2: column z: expected a finite number, got 'nan'"),
    ("id,t,x,y,z\na,0,0,0,0\nb,1,0,0,0\na,0,1,1,1\n",
     r"line 4: column t: id 'a' has two fixes at t = 0.0 \(also line 2\)"),
    ("id,t,x,y\na,0,0,0\n", r"line 1: missing column\(s\) z"),
    ("id,t,x,y,z\n", r"no fixes"),
    ("", r"empty file"),
    ("id,t,x,y,z\n,0,0,0,0\n", r"line 2: column id: empty"),
    ("id,t,x,y,z\na,0,0,0\n", r"line 2: expected 5 fields, got 4"),
])
def test_csv_malformed(tmp_path, text, message):
    fails(write(tmp_path / "bad.csv", text), message)


def test_csv_arcs_full_circle_between_fixes(tmp_path):
    path = write(tmp_path / "loop.csv", "id,t,x,y,z\nu,0,0,0,0\nu,1,10,10,0\nu,2,0,0,0\n")
    with pytest.raises(ValueError, match=r"loop.csv: lines 2, 3, 4: id 'u': the first and "
                       "last of three fixes coincide"):
        read_trace(path, arcs=True)


# --------------------------------------------------------------------------- round trips

NAMES = {"bonnmotion": "t.movements.gz", "bonnmotion-plain": "t.movements",
         "ns2": "t.ns_movements", "ns2-2d": "t.tcl", "csv": "t.csv"}


@pytest.mark.parametrize("kind", list(NAMES))
def test_round_trip_straight_plans_exact(tmp_path, kind):
    rng = np.random.default_rng(1)
    times = [np.concatenate([[0], np.sort(rng.uniform(0, 50, 6)), [60]]) for _ in range(4)]
    pts = [rng.uniform(0, 500, (8, 3)) for _ in range(4)]
    for p in pts:
        p[3] = p[2]                                           # pauses
        if kind == "ns2-2d":
            p[:, 2] = 77.0
    plan = plan_from_waypoints(times, pts, 70.0)
    ids = [3, 9, 1, 40] if kind.startswith("ns2") else None
    if kind == "ns2":                  # the 3-D form: on request, with a word about ns-3
        with pytest.warns(UserWarning, match=r"ns-3's Ns2MobilityHelper ignores them"):
            write_trace(plan, tmp_path / NAMES[kind], ids=ids, two_d=False)
    else:
        write_trace(plan, tmp_path / NAMES[kind], ids=ids)
    tf = read_trace_file(tmp_path / NAMES[kind])
    tt = np.linspace(0, 70, 1401)
    order = np.argsort(ids) if ids else np.arange(4)         # ns-2 rows: ids ascending
    want = at(plan, tt)[:, order]
    assert np.allclose(at(tf.plan, tt), want, rtol=0, atol=1e-9)
    assert float(tf.plan.end) == 70.0
    if ids:
        assert tf.ids == tuple(sorted(ids))


def write_3d(plan, path, **options):
    """write_trace keeping z in every format (ns-2: the 3-D form, with its ns-3 warning)."""
    if path.suffix == ".ns_movements":
        with pytest.warns(UserWarning, match=r"ns-3's Ns2MobilityHelper ignores them"):
            return write_trace(plan, path, two_d=False, **options)
    return write_trace(plan, path, **options)


@pytest.mark.parametrize("name", ["c.movements.gz", "c.ns_movements", "c.csv"])
def test_round_trip_arcs_within_chord_error(tmp_path, name):
    """A climbing circle written with a 5 cm bound reads back within 5 cm of its closed
    form, and no more waypoints than needed (the error comes close to the bound)."""
    plan, truth, duration = circle_plan(radius=120.0, speed=30.0, turns=2.5, climb=-0.5,
                                        direction=-1, t0=10.0)
    write_3d(plan, tmp_path / name, max_chord_error=0.05)
    tt = np.linspace(10.0, 10.0 + duration, 100_001)
    err = np.linalg.norm(at(read_trace(tmp_path / name), tt)[:, 0] - truth(tt), axis=-1)
    assert 0.9 * 0.05 < err.max() <= 0.05 * (1 + 1e-9)


def test_round_trip_smooth_turn_plans(tmp_path, smooth):
    tt = np.linspace(0, 240, 24001)
    want = at(smooth, tt)
    for name in ("s.movements.gz", "s.ns_movements", "s.csv"):
        write_3d(smooth, tmp_path / name, max_chord_error=0.2)
        err = np.linalg.norm(at(read_trace(tmp_path / name), tt) - want, axis=-1)
        assert err.max() <= 0.2 * (1 + 1e-9), name


def test_bonnmotion_dimensions(tmp_path):
    flat = plan_from_waypoints([[0, 10], [0, 10]], [[[0, 0, 80], [10, 0, 80]],
                                                    [[5, 5, 80], [5, 9, 80]]], 10)
    write_trace(flat, tmp_path / "g.movements")          # level flight at 80 m is 3-D
    assert (tmp_path / "g.movements").read_text().startswith("#3D\n")
    assert "J=3D" in (tmp_path / "g.params").read_text()
    assert np.allclose(at(read_trace(tmp_path / "g.movements"), [3.0]), at(flat, [3.0]))
    # 2-D only on request, and the lost altitude is said
    with pytest.warns(UserWarning, match=r"the common altitude z = 80 m is not in it"):
        write_trace(flat, tmp_path / "f.movements", two_d=True)
    text = (tmp_path / "f.movements").read_text()
    assert not text.startswith("#3D") and len(text.split("\n")[0].split()) == 6
    assert "J=2D" in (tmp_path / "f.params").read_text()
    assert np.allclose(at(read_trace(tmp_path / "f.movements", altitude=80), [0, 5, 10]),
                       at(flat, [0, 5, 10]), atol=1e-12)
    climbing = plan_from_waypoints([[0, 10]], [[[0, 0, 80], [10, 0, 90]]], 10)
    with pytest.raises(ValueError, match=r"two_d=True: altitudes vary \(80.0 to 90.0 m\)"):
        write_trace(climbing, tmp_path / "h.movements", two_d=True)


def test_ns2_jumps_and_ids_round_trip(tmp_path):
    plan = plan_from_waypoints([[0, 10, 10, 20, 30]],
                               [[[0, 0, 5], [10, 0, 5], [60, 40, 9], [60, 50, 9], [60, 50, 9]]],
                               30)
    with pytest.warns(UserWarning, match=r"ns-3's Ns2MobilityHelper ignores them"):
        write_trace(plan, tmp_path / "j.ns_movements", ids=["7"], two_d=False)
    text = (tmp_path / "j.ns_movements").read_text()
    assert '$ns_ at 10.0 "$node_(7) set X_ 60.0"' in text
    tf = read_trace_file(tmp_path / "j.ns_movements")
    assert tf.ids == (7,)
    tt = np.array([0, 5, 9.99, 10, 15, 25, 30])
    assert np.allclose(at(tf.plan, tt), at(plan, tt), atol=1e-9)
    for name, fmt_name in (("j.movements", "BonnMotion"), ("j.csv", "CSV")):
        with pytest.raises(ValueError, match=rf"plan: UAV 0 jumps 64.1561 m at t = 10.0 s; "
                           rf"{fmt_name} waypoints cannot hold a jump"):
            write_trace(plan, tmp_path / name)
        assert not (tmp_path / name).exists()
    with pytest.warns(UserWarning, match=r"the altitude changes of UAV 7 \(5 to 9 m\) are "
                      r"lost; two_d=False writes 3-D setdest"):
        write_trace(plan, tmp_path / "k.ns_movements", ids=[7])
    assert np.allclose(at(read_trace(tmp_path / "k.ns_movements"), tt)[:, 0, 2], 5.0)


def test_writer_refusals_leave_nothing(tmp_path):
    plan = plan_from_waypoints([[-5, 10]], [[[0, 0, 0], [10, 0, 0]]], 10)
    for name in ("n.movements.gz", "n.ns_movements"):
        with pytest.raises(ValueError, match=r"plan: starts at t = -5.0 s; .* times start at 0"):
            write_trace(plan, tmp_path / name)
    write_trace(plan, tmp_path / "n.csv", ids=["uav one"])
    assert read_trace_file(tmp_path / "n.csv").ids == ("uav one",)
    with pytest.raises(ValueError, match=r"ids: expected 1 ids"):
        write_trace(plan, tmp_path / "m.csv", ids=["a", "b"])
    with pytest.raises(ValueError, match=r"ids: entry 0: ' a' has surrounding white space"):
        write_trace(plan, tmp_path / "m.csv", ids=[" a"])
    with pytest.raises(ValueError, match=r"cannot tell the trace format from the name"):
        write_trace(plan, tmp_path / "m.txt")
    with pytest.raises(ValueError, match=r"two_d: not an option of the csv format"):
        write_trace(plan, tmp_path / "m.csv", two_d=True)
    broken = plan._replace(segments=plan.segments._replace(
        speed=plan.segments.speed.at[0, 0].set(np.nan)))
    with pytest.raises(ValueError, match=r"plan.segments.speed: UAV 0 segment 0: expected "
                                         r"finite numbers, got nan"):
        write_trace(broken, tmp_path / "m.csv")
    assert sorted(os.listdir(tmp_path)) == ["n.csv"]          # no temporary files left


def test_read_options_checked(tmp_path):
    path = write(tmp_path / "o.csv", "id,t,x,y,z\na,0,0,0,0\n")
    with pytest.raises(ValueError, match=r"altitude: not an option of the csv format"):
        read_trace(path, altitude=3.0)
    with pytest.raises(ValueError, match=r"format: expected one of bonnmotion, ns2, csv"):
        read_trace(path, format="gpx")
    with pytest.raises(ValueError, match=r"end: expected a finite time >= 0.0 s"):
        read_trace(path, end=-1.0)
    ns = write(tmp_path / "o.ns2", "$node_(0) set X_ 0\n$node_(0) set Y_ 0\n")
    with pytest.raises(ValueError, match=r"arcs: not an option of the ns2 format"):
        read_trace(ns, arcs=True)
    with pytest.raises(ValueError, match=r"altitude: expected a finite number"):
        read_trace(ns, altitude=math.nan)
    one = read_trace(path)                                   # one fix: a hover at t = 0
    assert float(one.end) == 0.0 and np.allclose(at(one, 0.0), [[0, 0, 0]])
    with pytest.raises(ValueError, match=r"t: 5.0 s lies outside the plan's span \[0.0, 0.0\]"):
        at(one, 5.0)                                         # not extrapolated


def test_float32_plans(tmp_path, float32):
    path = write(tmp_path / "f.csv", CSV)
    plan = read_trace(path)
    assert plan.start.dtype == np.float32
    assert np.allclose(at(plan, 25.0), [[0, 15, 65], [100, 30, 115]], atol=1e-4)
    arcs = read_trace(path, arcs=True)                    # through the fixes of a
    assert arcs.start.dtype == np.float32
    assert np.allclose(at(arcs, [10.0, 40.0])[:, 1], [[100, 0, 100], [100, 60, 130]],
                       atol=1e-3)
