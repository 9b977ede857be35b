"""The command line as a user meets it: ids end to end, pair lists, errors before JAX is
imported, warnings, progress, timing, the compile cache, --version and the demo."""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import llt_jax
from llt_jax import lifetime_links, lifetime_matrix, read_lifetimes, read_swarm_file, write_swarm
from llt_jax.cli import common, main
from llt_jax.cli import lifetimes as lifetimes_cli

IDS = [f"uav{k}" for k in (3, 1, 20, 7, 11, 0, 5, 9)]     # not in row order, on purpose
#: a child process: this session's environment, so it shares the compile cache
ENV = dict(os.environ)


@pytest.fixture
def swarm_csv(tmp_path):
    swarm = llt_jax.standard_swarm(len(IDS), key=5, comm_range=800.0)
    path = tmp_path / "swarm.csv"
    write_swarm(swarm, path, ids=IDS)
    return path


def subprocess_cli(argv, cwd, env=ENV):
    """The command in a fresh process; also reports whether JAX got imported."""
    code = ("import sys; from llt_jax.cli import main; rc = main(sys.argv[1:]); "
            "print('JAX-IMPORTED' if 'jax' in sys.modules else 'NO-JAX', file=sys.stderr); "
            "sys.exit(rc)")
    return subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                          cwd=cwd, env=env)


# --------------------------------------------------------------------------- lifetimes

def test_lifetimes_dense_csv_carries_ids(swarm_csv, tmp_path, capsys):
    out = tmp_path / "llt.csv"
    assert main(["lifetimes", str(swarm_csv), "--range", "800", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert re.search(r"UAVs: 8  linked pairs: \d+ .* time: [0-9.]+ s compute \+ [0-9.]+ s "
                     r"compile", text), text
    assert f"wrote {out}: 8 x 8 matrix" in text
    lines = out.read_text().splitlines()
    assert lines[0] == "id," + ",".join(IDS)
    assert [row.split(",")[0] for row in lines[1:]] == IDS
    want = np.asarray(lifetime_matrix(read_swarm_file(swarm_csv).swarm, 800.0))
    back = read_lifetimes(out)
    assert back.ids == tuple(IDS) and np.array_equal(back.matrix, want)


@pytest.mark.parametrize("name, flag", [("llt.pairs.csv", []), ("llt.npz", []),
                                        ("llt.csv", ["--pairs"])])
def test_lifetimes_pair_list(swarm_csv, tmp_path, capsys, name, flag):
    out = tmp_path / name
    assert main(["lifetimes", str(swarm_csv), "--range", "800", "--out", str(out), *flag]) == 0
    assert "pair list of" in capsys.readouterr().out
    swarm = read_swarm_file(swarm_csv).swarm
    pairs, life = (np.asarray(a) for a in lifetime_links(swarm, 800.0))
    want = {(IDS[i], IDS[j]): x for (i, j), x in zip(pairs.tolist(), life.tolist())}
    if name.endswith(".npz"):
        z = np.load(out)
        assert z["ids"].tolist() == IDS
        got = {(IDS[i], IDS[j]): x for i, j, x in zip(z["i"], z["j"], z["llt"])}
        assert np.all(z["i"] < z["j"])
    else:
        rows = out.read_text().splitlines()
        assert rows[0] == "id_i,id_j,llt"
        got = {(a, b): float(x) for a, b, x in (r.split(",") for r in rows[1:])}
        index = [(IDS.index(a), IDS.index(b)) for a, b in got]
        assert index == sorted(index) and all(i < j for i, j in index)   # file order
    assert got == want and len(got) > 3
    back = read_lifetimes(out)                          # read back as a matrix, by id
    for (a, b), x in want.items():
        assert back.matrix[back.ids.index(a), back.ids.index(b)] == x


def test_lifetimes_picks_pair_list_above_the_stated_size(swarm_csv, tmp_path, capsys,
                                                         monkeypatch):
    monkeypatch.setattr(lifetimes_cli, "DENSE_CSV_LIMIT", 5)
    out = tmp_path / "llt.csv"
    assert main(["lifetimes", str(swarm_csv), "--range", "800", "--out", str(out)]) == 0
    assert "more than 5 UAVs; --dense for the matrix" in capsys.readouterr().out
    assert out.read_text().startswith("id_i,id_j,llt\n")
    assert main(["lifetimes", str(swarm_csv), "--range", "800", "--out", str(out),
                 "--dense"]) == 0
    assert out.read_text().startswith("id,uav3,")


def test_lifetimes_range_column(tmp_path, capsys):
    swarm = llt_jax.standard_swarm(8, key=5, comm_range=800.0)
    ranges = np.array([800.0, 600, 900, 700, 800, 500, 1000, 750])
    write_swarm(swarm, tmp_path / "s.csv", ids=IDS, comm_range=ranges)
    out = tmp_path / "llt.npy"
    assert main(["lifetimes", str(tmp_path / "s.csv"), "--out", str(out)]) == 0
    swarm = read_swarm_file(tmp_path / "s.csv").swarm          # as the file rounds it
    assert np.array_equal(np.load(out), np.asarray(lifetime_matrix(swarm, ranges)))
    assert main(["lifetimes", str(tmp_path / "s.csv"), "--range", "800", "--out", str(out)]) == 0
    assert "--range 800 m overrides the range column" in capsys.readouterr().err
    assert np.array_equal(np.load(out), np.asarray(lifetime_matrix(swarm, 800.0)))


@pytest.mark.parametrize("argv, words", [
    (["--out", "x.txt"], "--out: expected a path ending .npy or .csv or .npz"),
    (["--out", "nodir/x.csv"], "--out: nodir/x.csv: folder nodir does not exist"),
    (["--out", "x.pairs.csv", "--dense"], "--dense"),
    (["--out", "x.npy", "--pairs"], "--pairs"),
])
def test_lifetimes_bad_arguments(swarm_csv, tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    assert main(["lifetimes", str(swarm_csv), "--range", "800", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["swarm.csv"]


def test_lifetimes_without_range(swarm_csv, tmp_path, capsys):
    assert main(["lifetimes", str(swarm_csv), "--out", str(tmp_path / "x.npy")]) == 2
    assert "--range: required" in capsys.readouterr().err


def test_cli_errors_exit_2_and_write_nothing(swarm_csv, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text(swarm_csv.read_text().replace(",cw,", ",loop,", 1))
    out = tmp_path / "llt.npy"
    assert main(["lifetimes", str(bad), "--range", "800", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "line " in err[0] and "loop" in err[0]
    assert main(["lifetimes", str(tmp_path / "none.csv"), "--range", "800",
                 "--out", str(out)]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "swarm.csv"]


@pytest.mark.slow
def test_cli_float32(swarm_csv, tmp_path):
    import jax
    out = tmp_path / "llt32.npy"
    try:
        assert main(["lifetimes", str(swarm_csv), "--range", "800", "--precision", "float32",
                     "--out", str(out)]) == 0
    finally:
        jax.config.update("jax_enable_x64", True)
    m32 = np.load(out)
    assert m32.dtype == np.float32
    want = np.asarray(lifetime_matrix(read_swarm_file(swarm_csv).swarm, 800.0))
    fin = np.isfinite(want)
    assert np.allclose(m32[fin], want[fin], atol=1e-3)


# --------------------------------------------------------------------------- routes with ids

@pytest.mark.parametrize("name", ["llt.csv", "llt.pairs.csv", "llt.npz", "swarm"])
def test_routes_take_and_print_ids(swarm_csv, tmp_path, capsys, name):
    from llt_jax import widest_route

    swarm = read_swarm_file(swarm_csv).swarm
    dense = np.asarray(lifetime_matrix(swarm, 800.0))
    if name == "swarm":
        source = [str(swarm_csv), "--range", "800"]
    else:
        assert main(["lifetimes", str(swarm_csv), "--range", "800", "--out",
                     str(tmp_path / name)]) == 0
        source = [str(tmp_path / name)]
    capsys.readouterr()
    # a linked pair of rows far apart in the id list
    i, j = max(zip(*np.nonzero(np.triu(dense > 0, 1))), key=lambda p: abs(p[0] - p[1]))
    order = sorted(range(len(IDS)), key=IDS.__getitem__)     # ties go by id order
    place = {k: r for r, k in enumerate(order)}
    route, life = widest_route(dense[np.ix_(order, order)], place[int(i)], place[int(j)])
    assert main(["routes", *source, "--src", IDS[i], "--dst", IDS[j]]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got == {"route": [IDS[order[k]] for k in route], "lifetime": None if np.isinf(life)
                   else life, "hops": len(route) - 1}
    assert main(["routes", *source, "--src", IDS[i]]) == 0
    many = json.loads(capsys.readouterr().out)
    assert many["src"] == IDS[i]
    assert {r["dst"] for r in many["routes"]} <= set(IDS)
    assert main(["routes", *source, "--src", "uav99"]) == 2
    assert "--src: unknown UAV id 'uav99'" in capsys.readouterr().err


def test_routes_out_csv_has_ids(swarm_csv, tmp_path, capsys):
    from llt_jax import route_lifetimes

    out = tmp_path / "routes.csv"
    assert main(["routes", str(swarm_csv), "--range", "800", "--out", str(out)]) == 0
    back = read_lifetimes(out)
    assert back.ids == tuple(IDS)
    dense = lifetime_matrix(read_swarm_file(swarm_csv).swarm, 800.0)
    assert np.array_equal(back.matrix, np.asarray(route_lifetimes(dense)))


def test_routes_empty_file_is_one_line_no_warning(tmp_path, capsys):
    (tmp_path / "empty.csv").write_text("")
    assert main(["routes", str(tmp_path / "empty.csv"), "--src", "0", "--dst", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "empty file" in err and "Warning" not in err


def test_library_warnings_become_one_line(tmp_path, capsys, monkeypatch):
    import warnings

    def noisy(args):
        warnings.warn("something odd", UserWarning)
        return 0

    monkeypatch.setattr(lifetimes_cli, "run", noisy)
    assert main(["lifetimes", "x.csv", "--out", "x.npy"]) == 0
    assert capsys.readouterr().err == "llt-jax lifetimes: warning: something odd\n"


def test_a_failed_solve_is_one_line_and_status_2(capsys, monkeypatch):
    from llt_jax import SolveError

    def fails(args):
        raise SolveError("lifetime_matrix: 3 pair(s) hit max_steps=65536", None)

    monkeypatch.setattr(lifetimes_cli, "run", fails)
    assert main(["lifetimes", "x.csv", "--out", "x.npy"]) == 2
    # in the flags' words (cli_message), not the Python arguments'
    assert capsys.readouterr().err == ("llt-jax lifetimes: error: 3 pair(s) hit --max-steps "
                                       "65536\n")


# --------------------------------------------------------------------------- before JAX

@pytest.mark.parametrize("argv, words", [
    (["lifetimes", "nope.csv", "--range", "800", "--out", "x.npy"], "cannot read swarm file"),
    (["lifetimes", "typo.csv", "--range", "800", "--out", "x.npy"],
     "unknown column 'climb_rte' (did you mean 'climb_rate'?)"),
    (["lifetimes", "typo.csv", "--range", "800", "--out", "x.txt"], "--out"),
    (["routes", "typo.csv", "--range", "800", "--src", "a"], "unknown column"),
    (["routes", "nope.npy", "--src", "0"], "nope.npy"),
    (["demo", "--png", "nodir/x.png"], "--png: nodir/x.png: folder nodir does not exist"),
    (["demo", "--png", "d.txt"], "--png: expected a path ending .png"),
    (["estimate", "nope.csv", "--sigma", "0.01", "--out", "s.csv"], "cannot read fixes file"),
])
def test_usage_errors_come_before_jax(tmp_path, argv, words):
    (tmp_path / "typo.csv").write_text("id,x,y,z,state,cx,cy,radius,speed,heading_deg,climb_rte\n"
                                       "a,0,0,0,straight,,,,1,0,0\n")
    r = subprocess_cli(argv, tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 2 and words in lines[0] and lines[1] == "NO-JAX", r.stderr
    assert not (tmp_path / "d.txt").exists()


def test_estimate_never_imports_jax(tmp_path):
    rows = [f"u{k},{t},{10.0 * t + k},{k * 50.0},100" for k in range(3) for t in range(4)]
    (tmp_path / "fixes.csv").write_text("id,t,x,y,z\n" + "\n".join(rows) + "\n")
    r = subprocess_cli(["estimate", "fixes.csv", "--sigma", "0.01", "--out", "s.csv"], tmp_path)
    assert r.returncode == 0 and r.stderr.strip() == "NO-JAX", r.stderr
    assert "3 straight" in r.stdout


def test_demo_checks_matplotlib_first(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "matplotlib" else real(name, *a))
    assert main(["demo", "--png", str(tmp_path / "d.png")]) == 2
    assert "pip install 'llt_jax[plot]'" in capsys.readouterr().err
    assert not (tmp_path / "d.png").exists()


def test_version_and_module_entry(capsys):
    r = subprocess.run([sys.executable, "-m", "llt_jax", "--version"], capture_output=True,
                       text=True, env=ENV)
    assert r.returncode == 0 and r.stdout.strip() == f"llt-jax {llt_jax.__version__}"
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("llt-jax ")


# --------------------------------------------------------------------------- progress, timing

class _Terminal:
    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_only_on_a_terminal(monkeypatch):
    import io
    import time

    pytest.importorskip("tqdm")
    quiet = io.StringIO()
    with common.progress("lifetimes", stream=quiet, delay=0.0) as stage:
        stage("solving 8 UAVs")
        time.sleep(0.1)
    assert quiet.getvalue() == ""                       # not a terminal: nothing at all
    term = _Terminal()
    with common.progress("lifetimes", stream=term, delay=0.0) as stage:
        stage("solving 8 UAVs")
        time.sleep(0.7)
    assert "llt-jax lifetimes: solving 8 UAVs [00:00]" in term.text
    late = _Terminal()
    with common.progress("lifetimes", stream=late, delay=30.0) as stage:
        time.sleep(0.6)
    assert late.text == ""                              # short runs show no progress


def test_clock_splits_compile_from_compute():
    import jax
    import jax.numpy as jnp

    @jax.jit
    def f(x):
        return jnp.sin(x) @ jnp.cos(x).T

    x = jnp.ones((300, 300))
    with common.Clock() as first:
        f(x).block_until_ready()
    with common.Clock() as second:
        f(x).block_until_ready()
    assert 0 < first.compile <= first.total and first.compute >= 0
    assert second.compile == 0.0 and second.total == pytest.approx(second.compute)
    assert first.line().startswith("time: ") and "s compile" in first.line()


# --------------------------------------------------------------------------- compile cache

_CACHE_PROBE = """
import json, sys
if sys.argv[1] == "jax-first":      # the jax.config path; else the environment path
    import jax
import llt_jax                      # turns the cache on
import jax, jax.numpy as jnp, jax.monitoring
hits = []
jax.monitoring.register_event_listener(
    lambda event, **kw: hits.append(event) if event.endswith("cache_hits") else None)
jax.jit(lambda x: jnp.tanh(x) * 3.0 + jnp.arange(7.0))(1.0).block_until_ready()
print(json.dumps(dict(dir=jax.config.jax_compilation_cache_dir, hits=len(hits))))
"""

_ENV_PROBE = """
import json, os
from llt_jax.cache import enable_compile_cache
print(json.dumps([str(enable_compile_cache()), os.environ.get("JAX_COMPILATION_CACHE_DIR")]))
"""


def _probe(code, env, *argv):
    r = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                       env=env)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_compile_cache_entries_and_hits(tmp_path):
    """Cache on by default: the first process writes entries, the second loads them."""
    folder = tmp_path / "xla"
    env = dict(_clean_env(), LLT_JAX_CACHE=str(folder))
    assert _probe(_CACHE_PROBE, env, "jax-first") == {"dir": str(folder), "hits": 0}
    assert any(folder.iterdir())
    second = _probe(_CACHE_PROBE, env, "llt-first")
    assert second["dir"] == str(folder) and second["hits"] >= 1


def _clean_env():
    return {k: v for k, v in os.environ.items()
            if k not in ("JAX_COMPILATION_CACHE_DIR", "LLT_JAX_CACHE", "LLT_JAX_CACHE_AUTO")}


@pytest.mark.parametrize("over, want", [
    (dict(HOME="{tmp}"), ["{tmp}/.cache/llt_jax/xla"] * 2),              # the default
    (dict(LLT_JAX_CACHE="{tmp}/x"), ["{tmp}/x"] * 2),                   # moved
    (dict(LLT_JAX_CACHE=""), ["None", None]),                            # off
    (dict(LLT_JAX_CACHE="/proc/llt_jax_cache"), ["None", None]),         # cannot be made
    (dict(LLT_JAX_CACHE="{tmp}/x", JAX_COMPILATION_CACHE_DIR="{tmp}/mine"),
     ["None", "{tmp}/mine"]),                                            # the user's own wins
    # a child of an llt_jax process inherits its setting but follows its own LLT_JAX_CACHE
    (dict(LLT_JAX_CACHE="", JAX_COMPILATION_CACHE_DIR="{tmp}/p", LLT_JAX_CACHE_AUTO="{tmp}/p"),
     ["None", None]),
])
def test_compile_cache_settings(tmp_path, over, want):
    env = dict(_clean_env(), **{k: v.format(tmp=tmp_path) for k, v in over.items()})
    got = _probe(_ENV_PROBE, env)
    assert got == [w if w is None else w.format(tmp=tmp_path) for w in want]


# --------------------------------------------------------------------------- demo

@pytest.mark.slow
def test_cli_demo(tmp_path, capsys):
    png = tmp_path / "demo.png"
    assert main(["demo", "--n", "40", "--png", str(png)]) == 0
    text = capsys.readouterr().out
    assert "demo swarm: 40 UAVs (seed 7), range 800 m" in text and "wrote" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    found = re.search(r"best route (\d+) -> (\d+): .*lifetime ([0-9.]+|inf) s; shortest-hop "
                      r"route: .*lifetime ([0-9.]+|inf) s", text)
    assert found, text
    assert float(found.group(3)) >= float(found.group(4))   # max-min beats fewest hops
