"""Command-line errors: one line ``llt-jax CMD: error: ...`` naming the file, line or flag,
exit status 2, no traceback and no usage block, found before JAX is imported; argparse
without prefix matching; flags (never Python argument names) in every message; the
``--max-steps`` / ``--on-failure`` flags the messages suggest. In-process (``main``)
except the one subprocess that checks JAX is not imported on the error path."""

import json
import re
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import llt_jax
from llt_jax.cli import _parser, main
from llt_jax.cli.common import cli_message
from llt_jax.io.swarm_csv import write_swarm
from llt_jax.status import SolveError, check_status

BM_PARAMS = "model=Hand\nduration=100\nnn=2\n"
BM_MOVES = "0 0 0 100 0 0\n0 -1000 300 100 1000 300\n"
NS2 = ("$node_(3) set X_ 0.0\n$node_(3) set Y_ 0.0\n$node_(7) set X_ -1000.0\n"
       "$node_(7) set Y_ 300.0\n" '$ns_ at 0.0 "$node_(7) setdest 1000.0 300.0 20.0"\n')
CSV = "id,t,x,y,z\na,0,0,0,0\nb,0,-1000,300,0\na,100,0,0,0\nb,100,1000,300,0\n"
FIXES = "id,t,x,y,z\n" + "".join(f"u{k},{t},{10 * t + k},{k},0\n" for k in range(2)
                                  for t in range(4))


@pytest.fixture(autouse=True)
def in_tmp(tmp_path, monkeypatch):
    """Every test in its own folder (short relative names in the messages)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "pass.params").write_text(BM_PARAMS)
    (tmp_path / "pass.movements").write_text(BM_MOVES)
    (tmp_path / "sparse.ns_movements").write_text(NS2)
    (tmp_path / "log.csv").write_text(CSV)
    (tmp_path / "fixes.csv").write_text(FIXES)
    write_swarm(llt_jax.standard_swarm(4, key=5, comm_range=800.0), tmp_path / "swarm.csv")
    return tmp_path


def one_error(capsys, argv, command=None) -> str:
    """The one stderr line of a failing command (exit 2, no traceback, no usage)."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    name = argv[0] if command is None else command
    prefix = f"llt-jax {name}".strip() + ": error: "
    assert lines[0].startswith(prefix), lines[0]
    assert "Traceback" not in captured.err and "usage:" not in captured.err
    return lines[0][len(prefix):]


def assert_words(text: str, *words) -> None:
    for w in words:
        assert w in text, (w, text)


# --------------------------------------------------------------------------- argparse

def test_no_prefix_matching_anywhere():
    """allow_abbrev=False on the parser and on every subparser."""
    p = _parser()
    sub = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
    assert p.allow_abbrev is False
    assert sorted(sub.choices) == sorted(["lifetimes", "routes", "estimate", "demo", "intervals",
                                          "stats", "convert", "study"])
    assert all(q.allow_abbrev is False for q in sub.choices.values())


@pytest.mark.parametrize("argv, typo, right", [
    (["intervals", "pass.movements", "--rang", "500", "--out", "l.csv"], "--rang", "--range"),
    (["intervals", "pass.movements", "--range", "500", "--ot", "l.csv"], "--ot", "--out"),
    (["stats", "pass.movements", "--range", "500", "--jsn"], "--jsn", "--json"),
    (["lifetimes", "swarm.csv", "--range", "800", "--out", "x.npy", "--prec", "float32"],
     "--prec", "--precision"),
    (["lifetimes", "swarm.csv", "--range", "800", "--out", "x.npy", "--max-step", "9"],
     "--max-step", "--max-steps"),
    (["routes", "swarm.csv", "--range", "800", "--src=0", "--dts", "1"], "--dts", "--dst"),
    (["study", "--smooth-turn", "4", "--range", "800", "--flow", "3"], "--flow", "--flows"),
    (["estimate", "fixes.csv", "--sigm", "0.1", "--out", "s.csv"], "--sigm", "--sigma"),
    (["convert", "log.csv", "out.csv", "--two_d"], "--two_d", "--two-d"),
    (["demo", "--seeds", "3"], "--seeds", "--seed"),
])
def test_typo_flag_is_named_with_a_suggestion(capsys, argv, typo, right):
    """A misspelt or shortened flag is an error naming it and the closest flag, even
    when a required flag is also missing (the typo is the news)."""
    msg = one_error(capsys, argv)
    assert_words(msg, f"unknown option {typo}", f"did you mean {right}?")


def test_unknown_command_and_leftovers(capsys):
    assert_words(one_error(capsys, ["intervls", "pass.movements"], command=""),
                 "unknown command 'intervls'", "did you mean intervals?")
    assert_words(one_error(capsys, ["intervals", "pass.movements", "x", "--range", "5",
                                    "--out", "l.csv"]), "unexpected argument(s) x")
    assert_words(one_error(capsys, ["intervals", "pass.movements", "--out", "l.csv"]),
                 "required", "--range")
    assert_words(one_error(capsys, ["stats", "pass.movements", "--range", "5",
                                    "--on-failure", "wrn"]), "--on-failure", "'wrn'", "warn")


def test_no_command(capsys):
    assert_words(one_error(capsys, [], command=""), "expected a command", "intervals")
    assert_words(one_error(capsys, ["--range", "5", "intervals"], command=""),
                 "unknown option --range", "expected a command first")


def test_help_still_shows_usage(capsys):
    with pytest.raises(SystemExit) as e:
        main(["intervals", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: llt-jax intervals") and "--max-steps" in out


def test_negative_numbers_are_values_not_flags(capsys):
    """``--start -5`` is a time, not an unknown option (and then outside the trace)."""
    msg = one_error(capsys, ["intervals", "pass.movements", "--range", "500", "--start", "-5",
                             "--out", "l.csv"])
    assert_words(msg, "--start", "-5", "before the trace starts", "t = 0")


# --------------------------------------------------------------------------- values of flags

@pytest.mark.parametrize("argv, flag, words", [
    (["intervals", "pass.movements", "--range", "1e300", "--out", "l.csv"], "--range",
     ("too large", "1e+15")),
    (["intervals", "pass.movements", "--range", "nan", "--out", "l.csv"], "--range",
     ("finite",)),
    (["intervals", "pass.movements", "--range", "-3", "--out", "l.csv"], "--range", ("> 0",)),
    (["intervals", "pass.movements", "--range", "5", "--end", "inf", "--out", "l.csv"],
     "--end", ("finite",)),
    (["stats", "pass.movements", "--range", "5", "--start", "-1e16"], "--start",
     ("too large",)),
    (["stats", "pass.movements", "--range", "5", "--tol", "0"], "--tol", ("> 0",)),
    (["lifetimes", "swarm.csv", "--range", "800", "--horizon", "1e16", "--out", "x.npy"],
     "--horizon", ("too large",)),
    (["lifetimes", "swarm.csv", "--range", "800", "--max-steps", "0", "--out", "x.npy"],
     "--max-steps", ("at least 1",)),
    (["routes", "swarm.csv", "--range", "1e300", "--src", "0"], "--range", ("too large",)),
    (["study", "pass.movements", "--range", "500", "--flows", "2", "--hello", "1e20"],
     "--hello", ("too large",)),
    (["estimate", "fixes.csv", "--sigma", "0.1", "--at", "nan", "--out", "s.csv"], "--at",
     ("finite",)),
    (["demo", "--n", "1"], "--n", ("at least 2",)),
])
def test_bad_values_name_the_flag(capsys, argv, flag, words):
    """Non-finite, out-of-range or too large (> 1e15 m or s) values are rejected by the
    argument parser, naming the flag, before any file is read."""
    msg = one_error(capsys, argv)
    assert_words(msg, f"argument {flag}", *words)
    assert "n_uavs" not in msg


@pytest.mark.parametrize("extra, words", [
    (["--end", "200"], ("--end", "t = 200", "after the trace ends", "t = 100")),
    (["--start", "60", "--end", "10"], ("--start 60", "--end 10", "before its end")),
    (["--start", "100"], ("--start 100", "the trace's end 100")),
])
def test_window_outside_the_trace(capsys, extra, words):
    msg = one_error(capsys, ["intervals", "pass.movements", "--range", "500", "--out", "l.csv",
                             *extra])
    assert_words(msg, *words)


def test_study_duration_past_the_trace(capsys):
    msg = one_error(capsys, ["study", "log.csv", "--range", "500", "--flows", "1",
                             "--duration", "500"])
    assert_words(msg, "--duration", "t = 500", "after the trace ends")


# --------------------------------------------------------------------------- trace files

def test_missing_movements_named_not_params(capsys, in_tmp):
    (in_tmp / "x.params").write_text(BM_PARAMS)
    for argv in (["x.movements.gz"], ["x", "--format", "bonnmotion"]):
        msg = one_error(capsys, ["intervals", *argv, "--range", "5", "--out", "l.csv"])
        assert_words(msg, "x.movements.gz", "no such file")
        assert ".params" not in msg
    (in_tmp / "y.movements").write_text(BM_MOVES)          # now the params are missing
    assert_words(one_error(capsys, ["intervals", "y.movements", "--range", "5", "--out",
                                    "l.csv"]), "y.params", "missing")


def test_one_fix_trace_says_zero_duration(capsys, in_tmp):
    (in_tmp / "one.csv").write_text("id,t,x,y,z\na,5,0,0,0\nb,5,10,0,0\n")
    for cmd in (["intervals", "one.csv", "--range", "50", "--out", "l.csv"],
                ["stats", "one.csv", "--range", "50"],
                ["study", "one.csv", "--range", "50", "--flows", "1"]):
        msg = one_error(capsys, cmd)
        assert_words(msg, "one.csv", "zero duration", "t = 5")
        assert "--start < --end" not in msg


@pytest.mark.parametrize("header, typo, right", [
    ("id,time,x,y,z", "time", "t"), ("uid,t,x,y,z", "uid", "id"), ("id,t,x,y,zz", "zz", "z")])
def test_trace_csv_column_typo_suggests(capsys, in_tmp, header, typo, right):
    (in_tmp / "typo.csv").write_text(header + "\na,0,0,0,0\n")
    msg = one_error(capsys, ["intervals", "typo.csv", "--range", "50", "--out", "l.csv"])
    assert_words(msg, "typo.csv", "line 1", f"unknown column {typo!r}",
                 f"did you mean {right!r}?")


def test_trace_csv_rows_out_of_order(capsys, in_tmp):
    (in_tmp / "order.csv").write_text("id,t,x,y,z\na,0,0,0,0\nb,3,1,1,1\na,10,5,0,0\n"
                                      "b,2,0,0,0\n")
    msg = one_error(capsys, ["stats", "order.csv", "--range", "50"])
    assert_words(msg, "order.csv", "line 5", "'b'", "t = 2.0", "line 3", "time order")


BAD_TOKENS = ["nan", "inf", "-inf", "1e16", "-2e300", "1e309"]


@pytest.mark.parametrize("token", BAD_TOKENS)
def test_bad_numbers_in_every_format(capsys, in_tmp, token):
    """NaN, inf and numbers above 1e15 (m or s) in a coordinate or a time, in each format,
    name the file and line."""
    (in_tmp / "b.params").write_text(BM_PARAMS)
    (in_tmp / "b.movements").write_text(f"0 0 0 100 0 0\n0 -1000 300 100 {token} 300\n")
    (in_tmp / "c.csv").write_text(f"id,t,x,y,z\na,0,0,0,0\na,{token},1,0,0\n")
    (in_tmp / "fast.ns_movements").write_text(
        NS2.replace("setdest 1000.0 300.0 20.0", f"setdest {token} 300.0 20.0"))
    (in_tmp / "slow.ns_movements").write_text(NS2.replace("set Y_ 300.0", f"set Y_ {token}"))
    (in_tmp / "at.ns_movements").write_text(NS2.replace("at 0.0", f"at {token}"))
    for name, line in (("b.movements", 2), ("c.csv", 3), ("fast.ns_movements", 5),
                       ("slow.ns_movements", 4), ("at.ns_movements", 5)):
        msg = one_error(capsys, ["intervals", name, "--range", "50", "--out", "l.csv"])
        assert_words(msg, name, f"line {line}")
        assert ("finite" in msg) or ("too large" in msg and "1e+15" in msg), msg


def test_bad_numbers_in_swarm_and_fixes(capsys, in_tmp):
    text = (in_tmp / "swarm.csv").read_text().splitlines()
    head = text[0].split(",")
    row = text[2].split(",")
    row[head.index("speed")] = "1e20"
    (in_tmp / "big.csv").write_text("\n".join(text[:2] + [",".join(row)] + text[3:]) + "\n")
    assert_words(one_error(capsys, ["lifetimes", "big.csv", "--range", "800", "--out",
                                    "x.npy"]), "big.csv", "line 3", "speed", "too large")
    (in_tmp / "fx.csv").write_text(FIXES.replace("u1,2,", "u1,nan,"))
    assert_words(one_error(capsys, ["estimate", "fx.csv", "--sigma", "1", "--out", "s.csv"]),
                 "fx.csv", "column t", "finite")


# --------------------------------------------------------------------------- no JAX on errors

NO_JAX_CASES = [
    ["intervals", "pass.movements", "--rang", "500", "--out", "l.csv"],
    ["intervals", "x.movements.gz", "--range", "500", "--out", "l.csv"],
    ["intervals", "one.csv", "--range", "500", "--out", "l.csv"],
    ["stats", "order.csv", "--range", "500"],
    ["stats", "nan.ns_movements", "--range", "500"],
    ["study", "huge.movements", "--range", "500", "--flows", "3"],
    ["study", "pass.movements", "--range", "500", "--flows", "3", "--duration", "1000"],
    ["convert", "order.csv", "out.movements"],
    ["convert", "typo.csv", "out.movements"],
    ["intervals", "pass.movements", "--range", "1e300", "--out", "l.csv"],
    ["lifetimes", "typo.csv", "--range", "800", "--out", "x.npy"],
    ["routes", "typo.csv", "--src", "0"],
    ["estimate", "order.csv", "--sigma", "1", "--out", "s.csv"],
    ["demo", "--png", "nofolder/x.png"],
    ["stats", "pass.movements", "--range", "500", "--out", "nofolder/x.json"],
    ["intervals", "pass.movements", "--range", "500", "--out", "nofolder/l.csv"],
]


def test_errors_come_before_jax_is_imported(in_tmp):
    """One fresh process runs every failing command: each exits 2 with one line, and JAX
    is never imported (so an error costs the interpreter and NumPy, not JAX's import)."""
    (in_tmp / "one.csv").write_text("id,t,x,y,z\na,5,0,0,0\n")
    (in_tmp / "order.csv").write_text("id,t,x,y,z\na,5,0,0,0\na,1,0,0,0\n")
    (in_tmp / "typo.csv").write_text("id,tt,x,y,z\n")
    (in_tmp / "nan.ns_movements").write_text(NS2.replace("-1000.0", "nan"))
    (in_tmp / "huge.params").write_text(BM_PARAMS)
    (in_tmp / "huge.movements").write_text(BM_MOVES.replace("-1000", "-1e17"))
    code = ("import io, json, sys, time, contextlib\n"
            "from llt_jax.cli import main\n"
            "out = []\n"
            f"for argv in {NO_JAX_CASES!r}:\n"
            "    err = io.StringIO()\n"
            "    t = time.perf_counter()\n"
            "    with contextlib.redirect_stderr(err):\n"
            "        rc = main(argv)\n"
            "    out.append((rc, err.getvalue(), time.perf_counter() - t))\n"
            "print(json.dumps({'jax': 'jax' in sys.modules, 'runs': out}))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["jax"] is False
    for argv, (rc, err, seconds) in zip(NO_JAX_CASES, result["runs"]):
        assert rc == 2, (argv, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"llt-jax {argv[0]}: error: "), err
        assert seconds < 0.5, (argv, seconds)     # in-process: the parse and the message


def test_parse_trace_file_needs_no_jax():
    """A good trace of each format parses without JAX (the plan is built afterwards)."""
    code = ("import sys\nfrom llt_jax.io.traces import parse_trace_file\n"
            "p = [parse_trace_file(n) for n in ('pass.movements', 'sparse.ns_movements', "
            "'log.csv')]\n"
            "p.append(parse_trace_file('log.csv', arcs=True))\n"
            "assert 'jax' not in sys.modules\n"
            "print([x.ids for x in p], [x.end for x in p])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ("[(0, 1), (3, 7), ('a', 'b'), ('a', 'b')] "
                                "[100.0, 100.0, 100.0, 100.0]")


# --------------------------------------------------------------------------- messages

def test_step_limit_names_the_flags(capsys, in_tmp):
    """A step-limit failure from the CLI suggests --max-steps and --on-failure warn (never
    max_steps= or on_failure=); --on-failure warn writes NaN for the failed pairs and
    one warning line."""
    msg = one_error(capsys, ["lifetimes", "swarm.csv", "--range", "800", "--max-steps", "1",
                             "--out", "x.npy"])
    assert_words(msg, "--max-steps 1", "raise --max-steps", "--on-failure warn")
    assert not re.search(r"max_steps|on_failure", msg)
    assert main(["lifetimes", "swarm.csv", "--range", "800", "--max-steps", "1",
                 "--on-failure", "warn", "--out", "x.npy"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("llt-jax lifetimes: warning: ")
    assert "--on-failure warn" in err[0] and "on_failure" not in err[0]
    m = np.load("x.npy")
    full = np.asarray(llt_jax.lifetime_matrix(
        llt_jax.io.swarm_csv.read_swarm("swarm.csv"), 800.0))
    failed = np.isnan(m)
    assert failed.any() and np.array_equal(m[~failed], full[~failed])   # the rest as solved
    assert main(["lifetimes", "swarm.csv", "--range", "800", "--max-steps", "1",
                 "--on-failure", "ignore", "--out", "x.npy"]) == 0
    assert capsys.readouterr().err == ""


def library_messages() -> dict:
    """Messages the library really raises, with the Python names a CLI user must not see."""
    out = {}
    for code in (1, 2, 3):
        counts = np.zeros(4, int)
        counts[code] = 3
        with pytest.raises(SolveError) as e:
            check_status(counts, "raise", "lifetime_matrix", max_steps=7, capacity=None)
        out[f"status {code}"] = str(e.value)
    with pytest.warns(RuntimeWarning) as w:
        check_status(np.array([0, 2, 0, 0]), "warn", "lifetime_links", max_steps=7)
    out["warn"] = str(w[0].message)
    plan = llt_jax.io.traces.read_trace("log.csv")
    for name, call in (
            ("format", lambda: llt_jax.io.traces.trace_format("noext")),
            ("two_d", lambda: llt_jax.io.traces.write_trace(plan, "o.csv", two_d=False)),
            ("window", lambda: llt_jax.link_intervals(plan, 5.0, 50.0, 10.0)),
            ("max_steps", lambda: llt_jax.link_intervals(plan, 5.0, max_steps=0)),
            ("on_failure", lambda: llt_jax.link_intervals(plan, 5.0, on_failure="no"))):
        with pytest.raises(ValueError) as e:
            call()
        out[name] = str(e.value)
    return out


PYTHON_NAMES = re.compile(r"\b(max_steps|on_failure|t_start|t_end|comm_range|two_d|"
                          r"hello_interval|capacity)\b|\w+='")


def test_library_messages_name_flags(in_tmp):
    """Every message the CLI can pass on names flags: cli_message maps the library's
    SolveError, warning and ValueError texts (taken from the library, not written here)."""
    texts = library_messages()
    assert all(PYTHON_NAMES.search(t) for t in texts.values()), texts    # they did
    said = {k: cli_message(t, "intervals") for k, t in texts.items()}
    for text in said.values():
        assert not PYTHON_NAMES.search(text) and "\n" not in text, text
    assert "raise --max-steps" in said["status 1"] and "--on-failure warn" in said["status 1"]
    assert "please report" in said["status 2"]
    assert "--format bonnmotion, ns2 or csv" in said["format"]
    assert said["two_d"].startswith("--two-d:")
    assert said["max_steps"].startswith("--max-steps:")
    assert said["on_failure"].startswith("--on-failure:")


@pytest.mark.parametrize("text, command, want", [
    ("t_start, t_end: expected t_start < t_end", "intervals",
     "--start, --end: expected --start < --end"),
    ("t_end: x", "study", "--duration: x"),
    ("two_d: a; write 3-D (two_d=False or None)", "convert",
     "--two-d: a; write 3-D (without --two-d)"),
    ("out/t_start.csv: line 2: raise max_steps", None, "out/t_start.csv: line 2: raise "
                                                      "--max-steps"),
    ("pass format='bonnmotion', 'ns2' or 'csv'", "convert",
     "pass --in-format / --out-format bonnmotion, ns2 or csv"),
    ("comm_range: UAV 3\nsecond line", None, "--range: UAV 3 second line"),
    ("area: (0.0, 0.0, 4.85, 4.85) must be wider and taller than 4 * min_radius = 200.0 m",
     "study", "--range, --smooth-turn: the swarm's square (sized for 10 neighbours in range) "
              "would be 4.85 m wide; the smooth-turn model needs more than 200.0 m: raise "
              "--range or --smooth-turn"),
])
def test_cli_message_mapping(text, command, want):
    assert cli_message(text, command) == want


# --------------------------------------------------------------------------- property

SAFE = ["pass.movements", "sparse.ns_movements", "log.csv", "swarm.csv", "fixes.csv",
        "hostile.csv", "hostile.movements", "hostile.ns_movements", "missing.csv", "l.csv",
        "x.npy", "out.movements", "s.csv"]
FLAGS = ["--range", "--start", "--end", "--out", "--format", "--tol", "--max-steps",
         "--on-failure", "--precision", "--horizon", "--src", "--dst", "--flows", "--duration",
         "--hello", "--json", "--sigma", "--window", "--at", "--smooth-turn", "--policies",
         "--rang", "--ou", "-x", "--", "--two-d", "--arcs", "--n", "--pairs"]
VALUES = ["500", "0", "-1", "1e300", "nan", "inf", "-inf", "1e15", "1e16", "50", "100", "3",
          "csv", "ns2", "warn", "raise", "wrn", "float32", "a", "b", "0.5", "", " ", "1,2",
          "llt,hops", "x" * 40, "\u00e9"]
NUMBERS = st.sampled_from(["0", "1", "-3", "1e15", "1e16", "nan", "inf", "-inf", "1e-300",
                           "5e-324", "x", "", "1e309", "3.5", "100", "--", "1 2"])


@st.composite
def hostile_rows(draw):
    """Rows of a trace file: good ones, garbage, NaN/huge tokens, shuffled times and
    missing fields (fields joined by the format's separator later)."""
    n = draw(st.integers(1, 4))
    hostile = draw(st.booleans())          # half the files are clean
    rows = []
    for node in range(n):
        times = sorted(draw(st.lists(st.sampled_from([0.0, 1.0, 2.5, 50.0, 100.0]),
                                     min_size=1, max_size=4, unique=True)))
        if hostile and draw(st.booleans()):
            times = draw(st.permutations(times))
        for t in times:
            row = [str(t), str(draw(st.integers(-1000, 1000))), str(draw(st.integers(0, 9))),
                   "0"]
            if hostile and draw(st.integers(0, 4)) == 0:
                row[draw(st.integers(0, 3))] = draw(NUMBERS)
            if hostile and draw(st.integers(0, 6)) == 0:
                row = row[:draw(st.integers(0, 3))]
            rows.append((node, row))
    if hostile and draw(st.integers(0, 4)) == 0:
        rows.insert(draw(st.integers(0, len(rows))), (0, [draw(st.text(max_size=12))]))
    return rows


def write_hostile(rows) -> None:
    csv_lines = ["id,t,x,y,z"] + [",".join([f"u{node}", *row]) for node, row in rows]
    with open("hostile.csv", "w", encoding="utf-8", errors="replace") as f:
        f.write("\n".join(csv_lines) + "\n")
    nodes = {}
    for node, row in rows:
        nodes.setdefault(node, []).extend(row[:3])
    with open("hostile.movements", "w", encoding="utf-8", errors="replace") as f:
        f.write("".join(" ".join(v) + "\n" for v in nodes.values()))
    with open("hostile.params", "w") as f:
        f.write("duration=100\n")
    ns = []
    for node, row in rows:
        x, y = (row + ["0", "0", "0"])[1:3]
        ns += [f"$node_({node}) set X_ {x}", f"$node_({node}) set Y_ {y}",
               f'$ns_ at {row[0] if row else "0"} "$node_({node}) setdest {y} {x} 5"']
    with open("hostile.ns_movements", "w", encoding="utf-8", errors="replace") as f:
        f.write("\n".join(ns) + "\n")


class Reached(Exception):
    """The command passed every check made before JAX: where the property stops."""


def stop_before_jax(monkeypatch):
    """Make the first JAX stage of every command raise Reached (a full run compiles)."""
    def reached(*args, **kwargs):
        raise Reached

    import llt_jax.cli.demo
    import llt_jax.cli.intervals
    import llt_jax.cli.lifetimes
    import llt_jax.cli.routes
    import llt_jax.cli.study
    import llt_jax.io.traces

    for module in (llt_jax.cli.intervals, llt_jax.cli.study, llt_jax.cli.lifetimes,
                   llt_jax.cli.routes, llt_jax.cli.demo):
        monkeypatch.setattr(module, "setup_jax", reached)
    monkeypatch.setattr(llt_jax.io.traces, "trace_file", reached)     # convert's read


COMMANDS = ["intervals", "stats", "study", "convert", "lifetimes", "routes", "estimate",
            "demo"]
COMMAND_PARSERS = next(a for a in _parser()._actions if a.__class__.__name__ ==
                       "_SubParsersAction").choices
INPUTS = {"intervals": "TRACE", "stats": "TRACE", "study": "TRACE", "convert": "TRACE",
          "lifetimes": "swarm.csv", "routes": "swarm.csv", "estimate": "fixes.csv", "demo": None}
REQUIRED = {"intervals": [("--range", "500"), ("--out", "l.csv")],
            "stats": [("--range", "500")], "study": [("--range", "500"), ("--flows", "2")],
            "convert": [], "lifetimes": [("--range", "800"), ("--out", "x.npy")],
            "routes": [("--src", "0")], "estimate": [("--sigma", "1"), ("--out", "s.csv")],
            "demo": [("--png", "d.png")]}
TRACES = ["hostile.csv", "hostile.movements", "hostile.ns_movements", "hostile", "missing.csv",
          "pass.movements"]


@st.composite
def command_lines(draw):
    """A command, its input (a hostile trace for the trace commands), flags with random
    values, and now and then a stray word."""
    command = draw(st.sampled_from(COMMANDS))
    words = []
    if INPUTS[command] is not None:
        words.append(draw(st.sampled_from(TRACES)) if INPUTS[command] == "TRACE"
                     else INPUTS[command])
    if command == "convert":
        words.append(draw(st.sampled_from(["out.movements", "out.csv", "out.ns2", "o.txt"])))
    for flag, value in REQUIRED[command]:
        if draw(st.integers(0, 9)):
            words += [flag, value]
    own = sorted(o for o in COMMAND_PARSERS[command]._option_string_actions
                 if o not in ("-h", "--help"))
    flags = st.one_of(st.sampled_from(own), st.sampled_from(own), st.sampled_from(own),
                      st.sampled_from(FLAGS))
    for flag, value in draw(st.lists(st.tuples(flags, st.sampled_from(VALUES + ["500"] * 6)),
                                     max_size=3)):
        words += [flag, value] if draw(st.integers(0, 5)) else [flag]
    if draw(st.integers(0, 5)) == 0:
        words.insert(draw(st.integers(0, len(words))), draw(st.sampled_from(SAFE + VALUES)))
    return command, words


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture], max_examples=60)
@given(line=command_lines(), rows=hostile_rows())
def test_hostile_command_lines(line, rows):
    """Random argument lists over hostile files: exit 2 with exactly one ``error:`` line,
    or every check passes (the run then reaches its JAX stage); never a traceback."""

    command, words = line
    write_hostile(rows)
    event(outcome([command, *words])[:50])


def outcome(argv) -> str:
    """Run ``main`` with the JAX stage stubbed; check the error contract; say what came."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    with pytest.MonkeyPatch.context() as mp:
        stop_before_jax(mp)
        err = io.StringIO()
        try:
            with redirect_stderr(err), redirect_stdout(io.StringIO()):
                rc = main(argv)
        except Reached:
            return "reached the JAX stage"
    lines = err.getvalue().strip().splitlines()
    if rc == 0:
        assert not any("error:" in x for x in lines)
        return "done"
    assert rc == 2, (argv, err.getvalue())
    errors = [x for x in lines if "error:" in x]
    assert len(errors) == 1 and lines[-1] == errors[0], lines
    assert errors[0].startswith(f"llt-jax {argv[0]}: error: "), errors[0]
    return "error: " + errors[0].split(": error: ", 1)[1]


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture], max_examples=40)
@given(rows=hostile_rows(), name=st.sampled_from(TRACES[:3]),
       command=st.sampled_from([["intervals", "--range", "500", "--out", "l.csv"],
                                ["stats", "--range", "500", "--json"],
                                ["study", "--range", "500", "--flows", "2"],
                                ["convert", "out.movements"]]))
def test_hostile_trace_files_through_the_cli(rows, name, command):
    """Good flags, hostile trace files (garbage lines, NaN / huge tokens, shuffled times,
    missing fields) in every format: one error line naming the file, or a run that
    passes every check."""
    write_hostile(rows)
    said = outcome([command[0], name, *command[1:]])
    event(said if said.startswith("reached") else "error")
    if said.startswith("error"):
        assert name in said or "--" in said, said


def test_error_timing_in_process():
    """A trace-file error costs milliseconds once the interpreter is up (the 0.5 s target
    is then the interpreter and NumPy; measured in the report)."""
    with open("order.csv", "w") as f:
        f.write("id,t,x,y,z\n" + "".join(f"a,{100 - t},{t},0,0\n" for t in range(100)))
    begin = time.perf_counter()
    assert main(["intervals", "order.csv", "--range", "5", "--out", "l.csv"]) == 2
    assert time.perf_counter() - begin < 0.5
