"""Trace readers, NumPy side: every check is made by ``parse_trace_file`` (no JAX), so a file
that parses always builds its plan; NaN, inf, numbers above 1e15 (m, s), speeds that would
overflow, CSV rows out of time order and missing files are named with file and line; what
parses is exactly what the file says (checked against the numbers written)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from llt_jax.io.fixes import read_fixes
from llt_jax.io.tables import MAX_MAGNITUDE
from llt_jax.io.trace_common import ParsedTrace, trace_file
from llt_jax.io.traces import parse_trace_file

HOSTILE = settings(suppress_health_check=[HealthCheck.function_scoped_fixture])


def fails(path, *words, **options):
    with pytest.raises(ValueError) as e:
        parse_trace_file(path, **options)
    for w in words:
        assert w in str(e.value), (w, str(e.value))
    return str(e.value)


def test_speed_that_would_overflow(tmp_path):
    """Finite, in-range numbers whose quotient is not: 1e15 m in 1e-300 s."""
    (tmp_path / "f.params").write_text("duration=1\n")
    (tmp_path / "f.movements").write_text("0 0 0 1e-300 1e15 0\n")
    fails(tmp_path / "f.movements", "f.movements: line 1: node 0: waypoint 1", "m/s")
    (tmp_path / "f.csv").write_text("id,t,x,y,z\na,0,0,0,0\na,1e-300,0,1e15,0\n")
    fails(tmp_path / "f.csv", "f.csv: line 3: id 'a'", "m/s")


def test_ns2_arrival_beyond_float_times(tmp_path):
    """A setdest so slow that it would arrive after t = 1e15 s (or at inf)."""
    for speed in ("1e-300", "1e-13"):
        (tmp_path / "s.ns_movements").write_text(
            "$node_(0) set X_ 0\n$node_(0) set Y_ 0\n"
            f'$ns_ at 1.0 "$node_(0) setdest 1000 0 {speed}"\n')
        fails(tmp_path / "s.ns_movements", "s.ns_movements: line 3: node 0: setdest arrives",
              "1e+15")


def test_bare_bonnmotion_name(tmp_path):
    """NAME means NAME.movements.gz, else NAME.movements; a missing one is named."""
    (tmp_path / "b.params").write_text("duration=10\n")
    msg = fails(tmp_path / "b", "b.movements.gz: no such file", "b.movements)",
                format="bonnmotion")
    assert ".params" not in msg
    (tmp_path / "b.movements").write_text("0 1 2 10 3 4\n")
    p = parse_trace_file(tmp_path / "b", format="bonnmotion")
    assert p.times[0].tolist() == [0, 10] and p.positions[0].tolist() == [[1, 2, 0], [3, 4, 0]]


def test_fixes_and_magnitudes(tmp_path):
    (tmp_path / "x.csv").write_text("id,t,x,y,z\n" + "".join(f"a,{t},0,0,0\n" for t in range(3))
                                    + "a,4,2e15,0,0\n")
    with pytest.raises(ValueError, match=r"x.csv: line 5: column x: '2e15' is too large"):
        read_fixes(tmp_path / "x.csv")


def test_bonnmotion_params_duration_too_large(tmp_path):
    (tmp_path / "d.params").write_text("x=1\nduration=1e300\n")
    (tmp_path / "d.movements").write_text("0 0 0\n")
    fails(tmp_path / "d.movements", "d.params: line 2: duration", "too large")


# --------------------------------------------------------------------------- properties

@st.composite
def waypoints(draw):
    """Per node, strictly increasing times in [0, 100] and integer coordinates."""
    n = draw(st.integers(1, 3))
    out = []
    for _ in range(n):
        times = sorted(draw(st.lists(st.integers(0, 100), min_size=1, max_size=4,
                                     unique=True)))
        xyz = [[draw(st.integers(-10**6, 10**6)) for _ in range(3)] for _ in times]
        out.append((np.array(times, float), np.array(xyz, float)))
    return out


def rows(node):
    return node[0].tolist(), node[1].tolist()


def write_all(folder, nodes) -> dict:
    """The same 3-D waypoints as BonnMotion and CSV."""
    (folder / "w.params").write_text("duration=100\nJ=3D\n")
    (folder / "w.movements").write_text("".join(
        " ".join(f"{t!r} {x!r} {y!r} {z!r}" for t, (x, y, z) in zip(*rows(node))) + "\n"
        for node in nodes))
    (folder / "w.csv").write_text("id,t,x,y,z\n" + "".join(
        f"n{k},{t!r},{x!r},{y!r},{z!r}\n" for k, node in enumerate(nodes)
        for t, (x, y, z) in zip(*rows(node))))
    return {"bonnmotion": folder / "w.movements", "csv": folder / "w.csv"}


@HOSTILE
@given(nodes=waypoints())
def test_what_parses_is_what_the_file_says(tmp_path, nodes):
    """Written waypoints come back exactly, ids and spans as written, end as stated."""
    for fmt, path in write_all(tmp_path, nodes).items():
        p = parse_trace_file(path)
        assert isinstance(p, ParsedTrace) and p.format == fmt
        assert len(p.times) == len(nodes)
        for (t, xyz), got_t, got_p in zip(nodes, p.times, p.positions):
            assert np.array_equal(got_t, t) and np.array_equal(got_p, xyz)
        first = min(t[0] for t, _ in nodes)
        assert p.start == (0.0 if fmt == "bonnmotion" else first)
        assert p.end == (100.0 if fmt == "bonnmotion" else max(t[-1] for t, _ in nodes))
        assert np.array_equal(p.spans, [[t[0], t[-1]] for t, _ in nodes])
        assert p.ids == (tuple(range(len(nodes))) if fmt == "bonnmotion"
                         else tuple(f"n{k}" for k in range(len(nodes))))


TOKENS = st.sampled_from(["0", "1", "2.5", "-3", "100", "1e15", "-1e15", "1e16", "nan", "NaN",
                          "inf", "-inf", "1e309", "1e-300", "5e-324", "x", "", "0x10", "1_0",
                          "1e15.5", "--", "#", "\u00e9", "１"])


@st.composite
def hostile_text(draw, fmt):
    """Lines of a trace file of format ``fmt``: mostly well formed, with hostile tokens,
    missing fields, shuffled times and garbage lines."""
    lines = []
    hostile = draw(st.booleans())            # half the files are well formed
    bad = st.integers(0, 5) if hostile else st.just(1)
    for node in range(draw(st.integers(1, 3))):
        k = draw(st.integers(1, 4))
        times = [str(t) for t in sorted(draw(st.lists(st.sampled_from([0, 1, 2.5, 50, 99]),
                                                      min_size=k, max_size=k,
                                                      unique=not hostile)))]
        if hostile and draw(st.booleans()):
            times = draw(st.permutations(times))
        cells = [[t, *(draw(st.one_of(TOKENS, st.integers(-2000, 2000).map(str)))
                       if draw(bad) == 0 else str(draw(st.integers(-2000, 2000)))
                       for _ in range(3))] for t in times]
        if draw(bad) == 0:
            cells[0][0] = draw(TOKENS)
        if draw(bad) == 0:
            cells[-1] = cells[-1][:draw(st.integers(0, 3))]
        if fmt == "bonnmotion":
            lines.append(" ".join(v for c in cells for v in c))
        elif fmt == "csv":
            lines += [",".join([f"u{node}", *c]) for c in cells]
        else:
            x, y = (cells[0] + ["0", "0", "0"])[1:3]
            lines += [f"$node_({node}) set X_ {x}", f"$node_({node}) set Y_ {y}"]
            lines += [f'$ns_ at {c[0] if c else "0"} "$node_({node}) setdest '
                      f'{" ".join(c[1:])} {draw(TOKENS) if hostile else "5"}"' for c in cells]
    if draw(bad) == 0:
        lines.insert(draw(st.integers(0, len(lines))), draw(st.text(max_size=15)))
    return "\n".join(lines) + "\n"


NAMES = {"bonnmotion": "h.movements", "csv": "h.csv", "ns2": "h.ns_movements"}


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture], max_examples=60)
@given(data=st.data(), fmt=st.sampled_from(sorted(NAMES)))
def test_hostile_trace_text(tmp_path, data, fmt):
    """Hostile text: a ValueError naming the file, or a parse whose every value is finite
    and <= 1e15 with times in order, whose plan then builds without another error (all
    checks happen before JAX)."""
    text = data.draw(hostile_text(fmt))
    path = tmp_path / NAMES[fmt]
    (tmp_path / "h.params").write_text("duration=100\nJ=3D\n")
    path.write_text(("id,t,x,y,z\n" if fmt == "csv" else "") + text, encoding="utf-8",
                    errors="replace")
    try:
        p = parse_trace_file(path)
    except ValueError as e:
        assert path.name in str(e) and "\n" not in str(e), str(e)
        event(f"{fmt}: error")
        return
    event(f"{fmt}: parsed")
    assert p.start <= p.end and math.isfinite(p.end) and abs(p.end) <= MAX_MAGNITUDE
    for t, xyz in zip(p.times, p.positions):
        assert np.all(np.abs(t) <= MAX_MAGNITUDE) and np.all(np.abs(xyz) <= MAX_MAGNITUDE)
        assert np.all(np.diff(t) >= 0) and t[0] >= p.start
        if fmt == "csv":
            assert np.all(np.diff(t) > 0)
    plan = trace_file(p).plan
    assert np.all(np.isfinite(np.asarray(plan.segments.speed)))


# --------------------------------------------------------------------------- swarm and fixes

SWARM_ROWS = [["id", "x", "y", "z", "state", "cx", "cy", "radius", "speed", "heading_deg"],
              ["1", "0", "0", "100", "straight", "", "", "", "20", "45"],
              ["2", "100", "0", "100", "ccw", "100", "50", "50", "20", ""],
              ["3", "-40", "30", "120", "cw", "0", "0", "50", "15", ""]]


@HOSTILE
@given(data=st.data())
def test_hostile_swarm_and_fixes_csv(tmp_path, data):
    """Swarm and fixes CSVs with hostile cells: a one-line ValueError naming the file, or
    finite values within 1e15 (fixes: three or more per UAV, times increasing)."""
    from llt_jax.io.swarm_csv import parse_swarm_csv

    rows = [list(r) for r in SWARM_ROWS]
    for _ in range(data.draw(st.integers(0, 3))):
        r, c = data.draw(st.integers(0, 3)), data.draw(st.integers(0, 9))
        rows[r][c] = data.draw(TOKENS)
    path = tmp_path / "s.csv"
    path.write_text("\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")
    try:
        parsed = parse_swarm_csv(path)
    except ValueError as e:
        assert "s.csv" in str(e) and "\n" not in str(e), str(e)
    else:
        for field in ("position", "heading", "speed", "curvature", "climb_rate"):
            value = np.asarray(getattr(parsed.swarm, field))
            assert np.all(np.isfinite(value)) and np.all(np.abs(value) <= MAX_MAGNITUDE)

    lines = ["id,t,x,y,z"] + [f"u{k % 2},{t},{t * 3},{k},0" for k in range(2) for t in range(4)]
    for _ in range(data.draw(st.integers(0, 3))):
        k = data.draw(st.integers(1, len(lines) - 1))
        cells = lines[k].split(",")
        cells[data.draw(st.integers(0, 4))] = data.draw(TOKENS)
        lines[k] = ",".join(cells)
    path = tmp_path / "f.csv"
    body = data.draw(st.permutations(lines[1:])) if data.draw(st.booleans()) else lines[1:]
    path.write_text("\n".join([lines[0], *body]) + "\n", encoding="utf-8")   # any row order
    try:
        fixes = read_fixes(path)
    except ValueError as e:
        assert "f.csv" in str(e) and "\n" not in str(e), str(e)
        return
    for t, p in zip(fixes.times, fixes.positions):
        assert t.size >= 3 and np.all(np.diff(t) > 0)
        assert np.all(np.abs(t) <= MAX_MAGNITUDE) and np.all(np.abs(p) <= MAX_MAGNITUDE)


def test_bonnmotion_tokens_numpy_refuses_but_python_reads(tmp_path, monkeypatch):
    # the fast path converts a node's line with NumPy; where NumPy's parser refuses a
    # token that Python's float() reads (none known today; parsers differ between
    # releases), the values come from the per-token check instead of being left unset
    real = np.array

    def strict(obj, *args, **kwargs):
        if kwargs.get("dtype") is float and isinstance(obj, list) and obj \
                and all(isinstance(x, str) for x in obj):
            raise ValueError("stricter parser")
        return real(obj, *args, **kwargs)

    (tmp_path / "p.params").write_text("duration=20\n")
    (tmp_path / "p.movements").write_text("0 1 2 10 3 4\n0 5 6 20 7.5 8\n")
    monkeypatch.setattr(np, "array", strict)
    try:
        p = parse_trace_file(tmp_path / "p.movements")
    finally:
        monkeypatch.undo()
    assert [t.tolist() for t in p.times] == [[0, 10], [0, 20]]
    assert [x.tolist() for x in p.positions] == [[[1, 2, 0], [3, 4, 0]], [[5, 6, 0], [7.5, 8, 0]]]
