"""Bad input gets a clear error naming the field, row or argument; files are atomic."""

import math
import os
import stat
import subprocess
import sys
import warnings

import numpy as np
import pytest

import llt_jax
import llt_jax.scenarios
from llt_jax import Swarm, lifetime_matrix, lifetime_pairs
from llt_jax import load_array, read_swarm, read_swarm_file, save_array, write_swarm
from llt_jax.io import links
from llt_jax.io.atomic import atomic_write
from llt_jax.io.fixes import natural_key, read_fixes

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
    write_swarm(big, tmp_path / "big.csv")
    back = read_swarm(tmp_path / "big.csv")
    for a, b in zip(big[:5], back[:5]):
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
    save_array(m, tmp_path / "m.npy")
    save_array(m, tmp_path / "m.csv")
    assert np.array_equal(load_array(tmp_path / "m.npy"), m)
    assert np.array_equal(load_array(tmp_path / "m.csv"), m)
    with pytest.raises(ValueError, match="suffix"):
        save_array(m, tmp_path / "m.txt")
    with pytest.raises(ValueError, match="does not exist"):
        save_array(m, tmp_path / "nope" / "m.npy")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "m.npy"]   # no temp files
    (tmp_path / "bad.npy").write_bytes(b"not numpy")
    with pytest.raises(ValueError, match="bad.npy"):
        load_array(tmp_path / "bad.npy")
    (tmp_path / "empty.csv").write_text("")
    with warnings.catch_warnings():
        warnings.simplefilter("error")        # NumPy's own warning must not reach the user
        with pytest.raises(ValueError, match="empty.csv: empty file"):
            load_array(tmp_path / "empty.csv")


# --------------------------------------------------------------------------- columns, ids, range

@pytest.mark.parametrize("header, bad, hint", [
    (HEADER.replace("climb_rate", "climb_rte"), "climb_rte", "climb_rate"),
    (HEADER.replace("heading_deg", "heading"), "heading", "heading_deg"),
    (HEADER.replace("climb_rate", "colour"), "colour", None),
])
def test_unknown_column_named_with_closest(tmp_path, header, bad, hint):
    with pytest.raises(ValueError) as e:
        read_swarm(write(tmp_path, header + "".join(GOOD)))
    msg = str(e.value)
    assert f"unknown column {bad!r}" in msg and "line 1" in msg
    assert (f"did you mean {hint!r}" in msg) if hint else "did you mean" not in msg


def test_repeated_column_and_bom(tmp_path):
    with pytest.raises(ValueError, match="'speed' appears twice"):
        read_swarm(write(tmp_path, HEADER.replace("climb_rate", "speed") + "".join(GOOD)))
    s = read_swarm(write(tmp_path, "\ufeff" + HEADER + "".join(GOOD), "bom.csv"))  # Excel
    assert s.size == 3


def test_ids_and_range_column(tmp_path):
    text = HEADER.replace("climb_rate", "climb_rate,range") + "".join(
        g.replace("\n", f",{r}\n") for g, r in zip(GOOD, (800, 650.5, 900)))
    f = read_swarm_file(write(tmp_path, text))
    assert f.ids == ("1", "2", "3")
    assert f.comm_range.tolist() == [800.0, 650.5, 900.0]
    assert read_swarm_file(write(tmp_path, HEADER + "".join(GOOD), "plain.csv")).comm_range is None
    # the range column changes the lifetimes exactly as per-UAV ranges do
    want = np.asarray(lifetime_matrix(f.swarm, np.array([800.0, 650.5, 900.0])))
    assert np.array_equal(np.asarray(lifetime_matrix(f.swarm, f.comm_range)), want)
    # round trip through write_swarm keeps ids, ranges and every field
    write_swarm(f.swarm, tmp_path / "back.csv", ids=["a,b", "c", "d"], comm_range=f.comm_range)
    g = read_swarm_file(tmp_path / "back.csv")
    assert g.ids == ("a,b", "c", "d") and g.comm_range.tolist() == f.comm_range.tolist()
    for a, b in zip(f.swarm[:5], g.swarm[:5]):
        assert np.allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("cell, words", [("0", "expected > 0"), ("-5", "expected > 0"),
                                         ("", "empty"), ("nan", "finite"), ("far", "number")])
def test_range_column_rejects(tmp_path, cell, words):
    text = HEADER.replace("climb_rate", "climb_rate,range") + GOOD[0].replace("\n", ",800\n") \
        + GOOD[1].replace("\n", f",{cell}\n")
    with pytest.raises(ValueError) as e:
        read_swarm_file(write(tmp_path, text))
    assert "line 3" in str(e.value) and "range" in str(e.value) and words in str(e.value)


def test_write_swarm_rejects():
    s = llt_jax.scenarios.standard_swarm(3)
    with pytest.raises(ValueError, match="expected 3 ids"):
        write_swarm(s, "x.csv", ids=["a", "b"])
    with pytest.raises(ValueError, match="duplicate id 'a'"):
        write_swarm(s, "x.csv", ids=["a", "b", "a"])
    with pytest.raises(ValueError, match="comm_range: UAV 1"):
        write_swarm(s, "x.csv", comm_range=[800.0, 0.0, 800.0])


def parsed_without_jax(src, show: str) -> str:
    """stdout of parsing ``src`` in a fresh process that must not import JAX, printing the
    expression ``show`` of the parsed file ``f``."""
    code = ("import sys; from llt_jax.io.swarm_csv import parse_swarm_csv; "
            f"f = parse_swarm_csv({str(src)!r}); "
            f"assert 'jax' not in sys.modules, 'jax imported'; print({show})")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_parse_swarm_csv_needs_no_jax(tmp_path):
    """The command line checks files before importing JAX: the NumPy parse never imports it."""
    out = parsed_without_jax(write(tmp_path, HEADER + "".join(GOOD)), "f.ids, f.swarm.curvature")
    assert "('1', '2', '3') [ 0.01  0.   -0.01]" in out


def test_fixes_unknown_column_and_stable_order(tmp_path):
    p = tmp_path / "fixes.csv"
    p.write_text("id,t,x,y,z,speed\n")
    with pytest.raises(ValueError, match="unknown column 'speed'"):
        read_fixes(p)
    rows = [f"{u},{t},{t},0,0" for u in ("uav10", "uav2", "b", "uav1") for t in (0, 1, 2)]
    orders = []
    for seed in (0, 1):
        np.random.default_rng(seed).shuffle(rows)
        p.write_text("id,t,x,y,z\n" + "\n".join(rows) + "\n")
        f = read_fixes(p)
        orders.append(f.ids)
        assert all(np.array_equal(t, [0.0, 1.0, 2.0]) for t in f.times)
    assert orders[0] == orders[1] == ("b", "uav1", "uav2", "uav10")
    assert sorted(["x10y2", "x2y10", "x2y9"], key=natural_key) == ["x2y9", "x2y10", "x10y2"]


# --------------------------------------------------------------------------- lifetime files

M3 = np.array([[np.inf, 1.5, 0.0], [1.5, np.inf, np.inf], [0.0, np.inf, np.inf]])


@pytest.mark.parametrize("name", ["m.csv", "m.npy", "m.pairs.csv", "m.npz"])
def test_lifetime_files_round_trip(tmp_path, name):
    path = tmp_path / name
    ids = ("a", "b,c", "d\"q")
    if links.is_pairs_path(path):
        pairs, life = links.upper_links(M3)
        assert pairs.tolist() == [[0, 1], [1, 2]] and life.tolist() == [1.5, np.inf]
        links.write_pairs(pairs[::-1], life[::-1], ids, path)      # any order in, sorted out
    else:
        links.write_matrix(M3, path, ids=None if name.endswith(".npy") else ids)
    back = links.read_lifetimes(path)
    assert np.array_equal(back.matrix, M3)
    assert back.ids == (None if name.endswith(".npy") else ids)
    if name == "m.pairs.csv":
        assert path.read_text().splitlines() == ['id_i,id_j,llt', 'a,"b,c",1.5',
                                                 '"b,c","d""q",inf']
    if name == "m.csv":
        assert path.read_text().splitlines()[:2] == ['id,a,"b,c","d""q"', "a,inf,1.5,0"]


def test_lifetime_files_reject(tmp_path):
    def fails(text, match, name="x.csv"):
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError, match=match) as e:
            links.read_lifetimes(tmp_path / name)
        assert str(e.value).startswith(str(tmp_path / name))

    fails("id_i,id_j,llt\na,b,1\nb,a,2\n", "line 3: pair 'b', 'a' listed twice")
    fails("id_i,id_j,llt\na,a,1\n", "line 2: a pair of 'a' with itself")
    fails("id_i,id_j,llt\na,b,-1\n", "line 2: column llt: expected >= 0")
    fails("id_i,id_j,llt\na,b,nan\n", "line 2: column llt")
    fails("id,a,b\nb,inf,1\na,1,inf\n", "line 2: row id 'b', expected 'a'")
    fails("id,a,b\na,inf,x\nb,1,inf\n", "line 2: 'x' is not a number")
    fails(HEADER + GOOD[0], "a swarm CSV")
    fails("", "empty file")
    np.savez(tmp_path / "bad.npz", ids=np.array(["a", "b"]), i=np.array([0]), j=np.array([5]),
             llt=np.array([1.0]))
    with pytest.raises(ValueError, match="bad.npz: pair indices"):
        links.read_lifetimes(tmp_path / "bad.npz")


# --------------------------------------------------------------------------- file permissions

@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_outputs_honour_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        atomic_write(tmp_path / "new.bin", b"x")
        write_swarm(llt_jax.scenarios.standard_swarm(2), tmp_path / "s.csv")
    finally:
        os.umask(old)
    for name in ("new.bin", "s.csv"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == mode, name
    (tmp_path / "keep.bin").write_bytes(b"")
    os.chmod(tmp_path / "keep.bin", 0o640)
    atomic_write(tmp_path / "keep.bin", b"y")          # a replaced file keeps its mode
    assert stat.S_IMODE((tmp_path / "keep.bin").stat().st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.bin", "new.bin", "s.csv"]


# --------------------------------------------------------------------------- ellipse rows

E_HEADER = HEADER.rstrip("\n") + ",semi_minor,orientation_deg\n"
A, B, PSI_DEG, E0 = 400.0, 200.0, 30.0, 1.0


def on_ellipse(e=E0, c=(50.0, -20.0), a=A, b=B, psi_deg=PSI_DEG):
    psi = math.radians(psi_deg)
    u, v = np.array([math.cos(psi), math.sin(psi)]), np.array([-math.sin(psi), math.cos(psi)])
    return np.asarray(c) + a * math.cos(e) * u + b * math.sin(e) * v


def ellipse_row(uid="4", state="ccw", xy=None, minor=B, deg=PSI_DEG, a=A):
    x, y = (float(v) for v in (on_ellipse() if xy is None else xy))
    return f"{uid},{x!r},{y!r},150,{state},50,-20,{a},25,,0,{minor},{deg}\n"


def test_read_swarm_ellipse_rows(tmp_path):
    rows = [r.rstrip("\n") + ",,\n" for r in GOOD] + [ellipse_row(), ellipse_row("5", "cw")]
    s = read_swarm(write(tmp_path, E_HEADER + "".join(rows)))
    assert s.ellipse is not None
    assert np.allclose(np.asarray(s.ellipse.semi_major), [0, 0, 0, A, A])
    assert np.allclose(np.asarray(s.ellipse.semi_minor)[3:], [B, B])
    assert np.allclose(np.asarray(s.ellipse.orientation)[3:], math.radians(PSI_DEG))
    # heading and curvature from the parametric ellipse by central differences in E
    h = 1e-5
    d1 = (on_ellipse(E0 + h) - on_ellipse(E0 - h)) / (2 * h)
    d2 = (on_ellipse(E0 + h) - 2 * on_ellipse(E0) + on_ellipse(E0 - h)) / h ** 2
    kappa = (d1[0] * d2[1] - d1[1] * d2[0]) / np.hypot(*d1) ** 3
    for k, sign in ((3, 1.0), (4, -1.0)):
        heading = math.atan2(sign * d1[1], sign * d1[0])
        assert abs(math.remainder(float(s.heading[k]) - heading, 2 * math.pi)) < 1e-9
        assert math.isclose(float(s.curvature[k]), sign * kappa, rel_tol=1e-6)
    # the arcs and straights are read as before
    assert np.allclose(np.asarray(s.curvature)[:3], [0.01, 0.0, -0.01])


@pytest.mark.parametrize("minor", ["", repr(A)])
def test_ellipse_columns_empty_or_round_are_circles(tmp_path, minor):
    xy = (50.0 + A, -20.0)
    s = read_swarm(write(tmp_path, E_HEADER + ellipse_row(xy=xy, minor=minor, deg="")))
    assert s.ellipse is None
    assert math.isclose(float(s.curvature[0]), 1 / A)


@pytest.mark.parametrize("row, words", [
    (ellipse_row(xy=on_ellipse() + [1.0, 0.0]), ["line 2 (id 4)", "not on its ellipse",
                                                "semi_major"]),
    (ellipse_row(minor=500.0), ["line 2", "column semi_minor", "<= radius"]),
    (ellipse_row(minor=-5.0), ["line 2", "column semi_minor", "0 < semi_minor"]),
    (ellipse_row(minor="nan"), ["line 2", "semi_minor", "finite"]),
    (ellipse_row(deg="east"), ["line 2", "orientation_deg", "east"]),
])
def test_read_swarm_rejects_bad_ellipse_rows(tmp_path, row, words):
    with pytest.raises(ValueError) as e:
        read_swarm(write(tmp_path, E_HEADER + row))
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_ellipse_swarm_write_read_round_trip(tmp_path):
    big = llt_jax.scenarios.standard_swarm(40, key=3, climb_rate=1.0, ellipse_fraction=1 / 3)
    assert int(np.sum(np.asarray(big.ellipse.semi_major) > 0)) >= 8
    write_swarm(big, tmp_path / "big.csv")
    assert "semi_minor,orientation_deg" in (tmp_path / "big.csv").read_text().splitlines()[0]
    back = read_swarm(tmp_path / "big.csv")
    for a, b in zip(jax_leaves(big), jax_leaves(back)):
        assert np.allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-9)


def test_parse_ellipse_csv_needs_no_jax(tmp_path):
    out = parsed_without_jax(write(tmp_path, E_HEADER + ellipse_row()),
                             "f.swarm.ellipse.semi_minor")
    assert "[200.]" in out


def test_cli_lifetimes_of_an_ellipse_file(tmp_path, capsys):
    from llt_jax.cli import main

    rows = [r.rstrip("\n") + ",,\n" for r in GOOD] + [ellipse_row(),
                                                      ellipse_row("5", "cw", on_ellipse(2.0))]
    src = write(tmp_path, E_HEADER + "".join(rows))
    out = tmp_path / "llt.csv"
    assert main(["lifetimes", str(src), "--range", "600", "--out", str(out)]) == 0
    want = np.asarray(lifetime_matrix(read_swarm(src), 600.0))
    back = llt_jax.read_lifetimes(out)
    assert np.array_equal(back.matrix, want)
    assert np.isfinite(want[3, 4]) and want[3, 4] > 0   # the two ellipses' link breaks


def jax_leaves(tree):
    import jax

    return jax.tree_util.tree_leaves(tree)
