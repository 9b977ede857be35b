"""``llt-jax intervals | stats | convert`` on hand-written trace files: intervals worked out
by hand, node ids as in the file (sparse ns-2 ids), JSON fields, conversions that keep
the intervals, arcs written as waypoints within the stated bound, and bad input giving
one line naming the file or option and exit status 2, with no output left behind."""

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import llt_jax
from llt_jax.cli import main
from llt_jax.link_stats import SCALARS


def bonnmotion(tmp_path, name="pass"):
    """Node 0 hovers at (0, 0); node 1 flies (-1000, 300) -> (1000, 300) over [0, 100] s;
    node 2 hovers far away. Range 500: in range while |x| < 400, t in [30, 70]."""
    (tmp_path / f"{name}.params").write_text("model=Hand\nduration=100\nnn=3\nx=3000\ny=3000\n")
    (tmp_path / f"{name}.movements").write_text(
        "0 0 0 100 0 0\n"
        "0 -1000 300 100 1000 300\n"
        "0 2500 2500\n")
    return tmp_path / f"{name}.movements"


def ns2(tmp_path):
    """Sparse ids 3, 17, 42: node 17 passes node 3 like node 1 above (speed 20 m/s from
    t = 0); node 42 hovers far away. Range 500: [30, 70] s for the pair (3, 17)."""
    path = tmp_path / "sparse.ns_movements"
    path.write_text(
        "$node_(3) set X_ 0.0\n$node_(3) set Y_ 0.0\n"
        "$node_(17) set X_ -1000.0\n$node_(17) set Y_ 300.0\n"
        "$node_(42) set X_ 2500.0\n$node_(42) set Y_ 2500.0\n"
        '$ns_ at 0.0 "$node_(17) setdest 1000.0 300.0 20.0"\n'
        '$ns_ at 100.0 "$node_(42) setdest 2500.0 2500.0 0.0"\n')
    return path


def rows(path):
    with open(path) as f:
        return list(csv.reader(f))


def test_intervals_bonnmotion_by_hand(tmp_path, capsys):
    out = tmp_path / "links.csv"
    assert main(["intervals", str(bonnmotion(tmp_path)), "--range", "500", "--out",
                 str(out)]) == 0
    assert "intervals: 1" in capsys.readouterr().out
    table = rows(out)
    assert table[0] == ["i", "j", "up", "down", "up_censored", "down_censored"]
    assert len(table) == 2
    i, j, up, down, cu, cd = table[1]
    assert (i, j, cu, cd) == ("0", "1", "0", "0")
    assert float(up) == pytest.approx(30.0, abs=1e-9)
    assert float(down) == pytest.approx(70.0, abs=1e-9)


def test_intervals_keep_sparse_ns2_ids_and_censor_the_window(tmp_path, capsys):
    out = tmp_path / "links.csv"
    assert main(["intervals", str(ns2(tmp_path)), "--range", "500", "--start", "40",
                 "--end", "60", "--out", str(out)]) == 0
    table = rows(out)
    assert table[1][:2] == ["3", "17"] and table[1][4:] == ["1", "1"]
    assert (float(table[1][2]), float(table[1][3])) == (40.0, 60.0)


def test_stats_json_and_table(tmp_path, capsys):
    path = bonnmotion(tmp_path)
    assert main(["stats", str(path), "--range", "500", "--json", "--timeline"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert set(SCALARS) <= set(got) and {"times", "degree", "components"} <= set(got)
    assert got["n_uavs"] == 3 and got["links"] == 1 and got["link_breaks"] == 1
    assert got["mean_link_duration"] == pytest.approx(40.0)
    assert got["std_time_to_break"] is None                 # one break: undefined, null
    assert got["mean_partitions"] == pytest.approx((3 * 60 + 2 * 40) / 100)
    assert got["components"] == [3, 2, 3]
    np.testing.assert_allclose(got["times"], [0, 30, 70])
    assert main(["stats", str(path), "--range", "500"]) == 0
    table = capsys.readouterr().out
    assert all(name in table for name in SCALARS)
    out = tmp_path / "stats.json"
    assert main(["stats", str(path), "--range", "500", "--json", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["links"] == 1


@pytest.mark.slow
def test_convert_between_formats_keeps_the_intervals(tmp_path, capsys):
    model = llt_jax.SmoothTurn(area=(0, 0, 2000, 2000))
    plan = llt_jax.smooth_turn_plan(3, 5, 120.0, model)
    first = tmp_path / "st.movements.gz"
    llt_jax.write_trace(plan, first)
    second, third = tmp_path / "st.ns_movements", tmp_path / "st.csv"
    assert main(["convert", str(first), str(second)]) == 0
    assert "straight segments: exact" in capsys.readouterr().out
    assert main(["convert", str(second), str(third)]) == 0
    results = []
    for path in (first, second, third):
        out = tmp_path / f"{path.name}.links.csv"
        assert main(["intervals", str(path), "--range", "600", "--out", str(out)]) == 0
        results.append(np.array([[float(x) for x in r[2:4]] for r in rows(out)[1:]]))
    assert results[0].shape[0] > 2
    for other in results[1:]:
        np.testing.assert_allclose(other, results[0], rtol=0, atol=1e-9)


def test_convert_arcs_to_waypoints_within_the_stated_bound(tmp_path, capsys):
    # fixes every 10 s on a circle (R = 300 m, 20 m/s); read as arcs, written as waypoints
    radius, speed, bound = 300.0, 20.0, 0.05
    t = np.arange(0.0, 121.0, 10.0)
    angle = speed / radius * t
    fixes = tmp_path / "fixes.csv"
    fixes.write_text("id,t,x,y,z\n" + "".join(
        f"a,{tt!r},{radius * math.cos(q)!r},{radius * math.sin(q)!r},100.0\n"
        for tt, q in zip(t.tolist(), angle.tolist())))
    out = tmp_path / "circle.movements.gz"
    assert main(["convert", str(fixes), "--arcs", str(out), "--max-chord-error",
                 str(bound)]) == 0
    assert f"within {bound:g} m" in capsys.readouterr().out
    back = llt_jax.read_trace(out, altitude=100.0)       # constant z: written as 2-D
    tt = np.linspace(0.0, 120.0, 4001)
    pos = np.asarray(llt_jax.plan_positions(back, tt))[:, 0]
    truth = np.stack([radius * np.cos(speed / radius * tt), radius * np.sin(speed / radius * tt),
                      np.full(tt.shape, 100.0)], -1)
    err = np.linalg.norm(pos - truth, axis=-1)
    assert err.max() <= bound + 1e-6 and err.max() > bound / 10   # bounded, and not trivially


@pytest.mark.parametrize("argv, where", [
    (["intervals", "{d}/missing.movements", "--range", "500", "--out", "{d}/o.csv"],
     "missing.movements: no such file"),     # the file that is missing, not its .params
    (["intervals", "{d}/missing.ns_movements", "--range", "500", "--out", "{d}/o.csv"],
     "missing.ns_movements"),
    (["intervals", "{p}", "--range", "500", "--out", "{d}/o.txt"], "--out"),
    (["intervals", "{p}", "--range", "500", "--start", "80", "--end", "20", "--out",
      "{d}/o.csv"], "--start"),
    (["intervals", "{p}", "--range", "500", "--out", "{d}/no/such/folder/o.csv"], "folder"),
    (["stats", "{d}/bad.movements", "--range", "500"], "bad.movements: line 2"),
    (["convert", "{p}", "{d}/o.ns_movements", "--arcs"], "--arcs"),
    (["convert", "{p}", "{d}/o.unknown"], "o.unknown"),
])
def test_bad_input_one_line_and_exit_2(tmp_path, capsys, argv, where):
    path = bonnmotion(tmp_path)
    (tmp_path / "bad.params").write_text("duration=100\n")
    (tmp_path / "bad.movements").write_text("0 0 0\n0 1 x 3\n")
    assert main([a.format(d=tmp_path, p=path) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and where in err[0]
    assert not (tmp_path / "o.csv").exists() and not (tmp_path / "o.ns_movements").exists()


@pytest.mark.parametrize("option", [["--range", "-3"], ["--range", "nan"], ["--tol", "0"]])
def test_bad_numbers_are_refused_by_the_parser(tmp_path, capsys, option):
    argv = ["intervals", str(bonnmotion(tmp_path)), "--range", "500", *option, "--out",
            str(tmp_path / "o.csv")]
    assert main(argv) == 2
    assert option[0] in capsys.readouterr().err
    assert not (tmp_path / "o.csv").exists()


def test_intervals_in_a_fresh_process_are_float64(tmp_path):
    # far from the origin float32 spacing is ~6 cm: a float32 solve would be off by ms
    (tmp_path / "far.params").write_text("model=Hand\nduration=100\nnn=2\nx=3e6\ny=3e6\n")
    (tmp_path / "far.movements").write_text(
        "0 1000000.0 1000000.0 100 1000000.0 1000000.0\n"
        "0 999000.123 1000300.0 100 1001000.123 1000300.0\n")
    out = tmp_path / "links.csv"
    r = subprocess.run([sys.executable, "-m", "llt_jax", "intervals",
                        str(tmp_path / "far.movements"), "--range", "500", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    (_, _, up, down, _, _), = rows(out)[1:]
    # x(t) = -999.877 + 20 t relative to node 0; |x| < 400 while t in (29.99385, 69.99385)
    assert abs(float(up) - (1000 - 0.123 - 400) / 20) < 1e-6
    assert abs(float(down) - (1000 - 0.123 + 400) / 20) < 1e-6
