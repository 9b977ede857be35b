"""Bad input gets a clear error naming the field, row or argument; files are atomic."""

import math
import subprocess
import sys

import numpy as np
import pytest

import llt_jax
import llt_jax.scenarios
from llt_jax import Swarm, lifetime_matrix, lifetime_pairs
from llt_jax.cli import main
from llt_jax import load_array, read_swarm, save_array, write_swarm

HEADER = "id,x,y,z,state,cx,cy,radius,speed,heading_deg,climb_rate\n"
GOOD = ["1,100,0,100,ccw,0,0,100,20,,0\n", "2,0,300,120,straight,,,,15,90,0.5\n",
        "3,500,0,100,cw,600,0,100,30,,\n"]


def hello(**over):
    fields = dict(position=[[100.0, 0, 100], [0, 300, 120]], state=["ccw", "straight"],
                  center=[[0.0, 0], [np.nan, np.nan]], radius=[100.0, np.nan],
                  speed=[20.0, 15.0], heading=[0.0, 1.0], climb_rate=[0.0, 0.0])
    fields.update(over)
    return Swarm.from_hello(**fields)


def test_from_hello_heading_is_the_tangent():
    s = hello(state=["cw", "straight"])
    assert math.isclose(float(s.heading[0]), -math.pi / 2, abs_tol=1e-12)   # CW at angle 0
    assert math.isclose(float(s.curvature[0]), -0.01)
    s = hello()
    assert math.isclose(float(s.heading[0]), math.pi / 2, abs_tol=1e-12)
    assert math.isclose(float(s.curvature[0]), 0.01) and float(s.curvature[1]) == 0.0
    assert np.allclose(np.asarray(llt_jax.turn_centers(s))[0], [0.0, 0.0], atol=1e-9)
    numeric = hello(state=[1, 0])
    assert np.array_equal(np.asarray(numeric.curvature), np.asarray(s.curvature))


@pytest.mark.parametrize("over, words", [
    (dict(position=[[105.0, 0, 100], [0, 300, 120]]), ["UAV 0", "not on its circle", "105", "100"]),
    (dict(state=["spiral", "straight"]), ["state", "UAV 0", "spiral"]),
    (dict(state=[2, 0]), ["state", "UAV 0"]),
    (dict(speed=[-1.0, 15.0]), ["speed", "UAV 0", ">= 0"]),
    (dict(speed=[np.nan, 15.0]), ["speed", "UAV 0", "finite"]),
    (dict(radius=[-100.0, np.nan]), ["radius", "UAV 0", "> 0"]),
    (dict(position=[[100.0, 0, np.inf], [0, 300, 120]]), ["position", "UAV 0", "finite"]),
    (dict(heading=[0.0, np.nan]), ["heading", "UAV 1", "straight"]),
    (dict(climb_rate=[0.0, np.inf]), ["climb_rate", "UAV 1"]),
    (dict(center=[[np.nan, 0.0], [0, 0]]), ["center", "UAV 0"]),
    (dict(position=[[100.0, 0], [0, 300]]), ["position", "(N, 3)"]),
    (dict(speed=[20.0]), ["speed", "shape"]),
])
def test_from_hello_rejects(over, words):
    with pytest.raises(ValueError) as e:
        hello(**over)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_create_and_engine_arguments_rejected():
    with pytest.raises(ValueError, match="speed: UAV 1"):
        Swarm.create([[0, 0, 0], [1, 1, 1]], [0, 0], [1, -2])
    with pytest.raises(ValueError, match="heading: UAV 0"):
        Swarm.create([[0, 0, 0]], [np.nan], [1])
    s = llt_jax.scenarios.standard_swarm(5)
    with pytest.raises(ValueError, match="comm_range"):
        lifetime_matrix(s, [800.0, 700.0])
    with pytest.raises(ValueError, match="comm_range: UAV 0"):
        lifetime_matrix(s, -800.0)
    with pytest.raises(ValueError, match="comm_range"):
        lifetime_matrix(s, np.nan)
    with pytest.raises(ValueError, match="horizon"):
        lifetime_matrix(s, 800.0, -1.0)
    with pytest.raises(ValueError, match="horizon"):
        lifetime_matrix(s, 800.0, math.inf)
    with pytest.raises(ValueError, match="pairs"):
        lifetime_pairs(s, [[0, 5]], 800.0)
    with pytest.raises(ValueError, match="pairs"):
        lifetime_pairs(s, [[0.0, 1.0]], 800.0)


def write(tmp_path, text, name="swarm.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_read_swarm_good_and_roundtrip(tmp_path):
    s = read_swarm(write(tmp_path, HEADER + "".join(GOOD)))
    assert s.size == 3
    assert np.allclose(np.asarray(s.curvature), [0.01, 0.0, -0.01])
    assert math.isclose(float(s.heading[1]), math.pi / 2)
    assert float(s.climb_rate[2]) == 0.0 and float(s.climb_rate[1]) == 0.5
    # no climb_rate column at all
    old = HEADER.replace(",climb_rate", "")
    rows = [",".join(r.split(",")[:-1]) + "\n" for r in GOOD]
    assert read_swarm(write(tmp_path, old + "".join(rows), "old.csv")).size == 3
    big = llt_jax.scenarios.standard_swarm(40, key=3, climb_rate=1.0)
    write_swarm(tmp_path / "big.csv", big)
    back = read_swarm(tmp_path / "big.csv")
    for a, b in zip(big, back):
        assert np.allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("rows, words", [
    ([GOOD[0].replace("ccw", "loop")], ["line 2", "state", "loop"]),
    ([GOOD[0], GOOD[1].replace(",15,", ",fast,")], ["line 3", "speed", "fast"]),
    ([GOOD[0].replace(",20,", ",-20,")], ["line 2", "speed", ">= 0"]),
    ([GOOD[0].replace(",100,20", ",-100,20")], ["line 2", "radius", "> 0"]),
    ([GOOD[0].replace("1,100,0", "1,nan,0")], ["line 2", "x", "finite"]),
    ([GOOD[0].replace("1,100,0", "1,120,0")], ["line 2", "not on its circle"]),
    ([GOOD[1].replace(",90,", ",,")], ["line 2", "heading_deg", "empty"]),
    ([GOOD[0], GOOD[0]], ["line 3", "duplicate id"]),
    ([GOOD[0].replace(",0\n", "\n")], ["line 2", "fields"]),
    ([], ["no UAV rows"]),
])
def test_read_swarm_rejects(tmp_path, rows, words):
    with pytest.raises(ValueError) as e:
        read_swarm(write(tmp_path, HEADER + "".join(rows)))
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_read_swarm_rejects_bad_files(tmp_path):
    with pytest.raises(ValueError, match="missing column.*radius"):
        read_swarm(write(tmp_path, HEADER.replace("radius,", "") + "1,0,0,0,straight,,,1,0,0\n"))
    with pytest.raises(ValueError, match="empty file"):
        read_swarm(write(tmp_path, ""))
    with pytest.raises(ValueError, match="cannot read"):
        read_swarm(tmp_path / "absent.csv")


def test_arrays_atomic(tmp_path):
    m = np.array([[np.inf, 1.5], [1.5, np.inf]])
    save_array(tmp_path / "m.npy", m)
    save_array(tmp_path / "m.csv", m)
    assert np.array_equal(load_array(tmp_path / "m.npy"), m)
    assert np.array_equal(load_array(tmp_path / "m.csv"), m)
    with pytest.raises(ValueError, match="suffix"):
        save_array(tmp_path / "m.txt", m)
    with pytest.raises(ValueError, match="does not exist"):
        save_array(tmp_path / "nope" / "m.npy", m)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "m.npy"]   # no temp files
    (tmp_path / "bad.npy").write_bytes(b"not numpy")
    with pytest.raises(ValueError, match="bad.npy"):
        load_array(tmp_path / "bad.npy")


def test_cli_lifetimes(tmp_path, capsys):
    src = write(tmp_path, HEADER + "".join(GOOD))
    out = tmp_path / "llt.npy"
    assert main(["lifetimes", str(src), "--range", "800", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "UAVs: 3" in text and "linked pairs: 3" in text and "median LLT" in text
    m = np.load(out)
    assert m.shape == (3, 3) and np.array_equal(m, m.T) and np.all(np.isinf(np.diag(m)))
    want = np.asarray(lifetime_matrix(read_swarm(src), 800.0))
    assert np.array_equal(m, want)
    assert main(["lifetimes", str(src), "--range", "800", "--out", str(tmp_path / "l.csv")]) == 0
    assert np.array_equal(load_array(tmp_path / "l.csv"), want)


def test_cli_errors_exit_2_and_write_nothing(tmp_path, capsys):
    bad = write(tmp_path, HEADER + GOOD[0].replace("ccw", "loop"))
    out = tmp_path / "llt.npy"
    assert main(["lifetimes", str(bad), "--range", "800", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "line 2" in err[0] and "loop" in err[0]
    assert not out.exists()
    good = write(tmp_path, HEADER + "".join(GOOD), "good.csv")
    assert main(["lifetimes", str(good), "--range", "800", "--out", str(tmp_path / "x.txt")]) == 2
    assert main(["lifetimes", str(tmp_path / "none.csv"), "--range", "800",
                 "--out", str(out)]) == 2
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.csv", "swarm.csv"]
    # argparse rejects a bad --range with status 2 too
    r = subprocess.run([sys.executable, "-m", "llt_jax", "lifetimes", str(good), "--range",
                        "-5", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and "--range" in r.stderr


def test_cli_demo(tmp_path, capsys):
    png = tmp_path / "demo.png"
    assert main(["demo", "--n", "60", "--png", str(png)]) == 0
    text = capsys.readouterr().out
    assert "UAVs: 60" in text and "wrote" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import re
    found = re.search(r"best route .*lifetime ([0-9.]+|inf) s; shortest-hop route: .*lifetime "
                      r"([0-9.]+|inf) s", text)
    assert found, text
    assert float(found.group(1)) >= float(found.group(2))   # max-min beats fewest hops


def test_cli_float32(tmp_path, capsys):
    import jax
    src = write(tmp_path, HEADER + "".join(GOOD))
    out = tmp_path / "llt32.npy"
    try:
        assert main(["lifetimes", str(src), "--range", "800", "--precision", "float32",
                     "--out", str(out)]) == 0
    finally:
        jax.config.update("jax_enable_x64", True)
    m32 = np.load(out)
    assert m32.dtype == np.float32
    want = np.asarray(lifetime_matrix(read_swarm(src), 800.0))
    fin = np.isfinite(want)
    assert np.allclose(m32[fin], want[fin], atol=1e-3)
