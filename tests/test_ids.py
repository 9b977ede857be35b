"""Ids end to end: lifetime files keep the UAV ids in every format (a ``.npy`` in its
sidecar), ``routes`` answers by id or refuses naming the id, and one tie-break rule gives
the same route from every format. Routes are checked against a brute-force widest path
with networkx on the same matrix."""

import json

import networkx as nx
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import llt_jax
from llt_jax import read_lifetimes, write_matrix, write_pairs
from llt_jax.cli import main
from llt_jax.io.links import upper_links
from llt_jax.io.sidecars import check_side_files, ids_path, read_ids

# ids whose text order differs from the row order, with CSV-hostile characters
IDS = ["u7", "b,1", 'q"2', "u17", "é", "a b", "u3", "#5", "0", "u1"]


def tie_matrix(n=10, seed=3):
    """A symmetric lifetime matrix with many equal values (ties), every UAV linked."""
    rng = np.random.default_rng(seed)
    m = rng.choice([0.0, 0.0, 5.0, 10.0, 10.0, np.inf], size=(n, n))
    m = np.triu(m, 1)
    m = m + m.T
    for k in range(n - 1):                 # a chain keeps every UAV in the pair list
        if m[k, k + 1] == 0:
            m[k, k + 1] = m[k + 1, k] = 5.0
    np.fill_diagonal(m, np.inf)
    return m


def brute_route(m, ids, src, dst):
    """Widest path by brute force: the best threshold t by trying every value, the fewest
    hops over links >= t, then the tie rule: the route read from dst back to src that
    comes first in id order (ids compared as text)."""
    g_all = nx.Graph()
    g_all.add_nodes_from(range(len(m)))
    best = 0.0
    for t in sorted(set(m[np.triu_indices(len(m), 1)]) - {0.0}, reverse=True):
        g = nx.Graph([(i, j) for i, j in zip(*np.nonzero(np.triu(m >= t, 1)))])
        if src in g and dst in g and nx.has_path(g, src, dst):
            best = t
            break
    if best == 0.0:
        return [], 0.0
    paths = list(nx.all_shortest_paths(g, src, dst))
    route = min(paths, key=lambda p: [ids[v] for v in reversed(p)])
    return [ids[v] for v in route], best


def route_cli(capsys, path, src, dst, *extra):
    capsys.readouterr()
    assert main(["routes", str(path), "--src", src, "--dst", dst, *extra]) == 0
    return json.loads(capsys.readouterr().out)


# --------------------------------------------------------------------------- files

def test_npy_keeps_its_ids_in_a_sidecar(tmp_path):
    m = tie_matrix()
    path = tmp_path / "l.npy"
    side = write_matrix(m, path, ids=IDS)
    assert side == tmp_path / "l.npy.ids.csv" == ids_path(path)
    lines = side.read_text(encoding="utf-8").splitlines()
    assert lines[:3] == ["node,id", "0,u7", '1,"b,1"'] and lines[3] == '2,"q""2"'
    back = read_lifetimes(path)
    assert back.ids == tuple(IDS) and np.array_equal(back.matrix, m)
    # rewritten without ids: the stale sidecar goes with the file it described
    assert write_matrix(m, path) is None
    assert not side.exists() and read_lifetimes(path).ids is None
    # an ids sidecar lying there without its .npy is not ours to replace
    orphan = tmp_path / "o.npy.ids.csv"
    orphan.write_text("node,id\n0,x\n")
    with pytest.raises(ValueError, match=r"o.npy.ids.csv: exists, and o.npy does not"):
        write_matrix(m, tmp_path / "o.npy", ids=IDS)
    assert orphan.read_text() == "node,id\n0,x\n" and not (tmp_path / "o.npy").exists()


@pytest.mark.parametrize("text, message", [
    ("id,node\n0,a\n", r"line 1: expected the header node,id"),
    ("node,id\n0,a\n0,b\n", r"line 3: node 0 listed twice \(also line 2\)"),
    ("node,id\n0,a\n7,b\n", r"line 3: node 7 is not in l.npy \(2 UAVs\)"),
    ("node,id\n0,a\n", r"no id for node 1 of l.npy"),
    ("node,id\n0,a\n1,a\n", r"line 3: duplicate id 'a' \(also line 2\)"),
    ("node,id\nx,a\n1,b\n", r"line 2: expected node,id with node a number"),
])
def test_bad_ids_sidecar_is_named(tmp_path, text, message):
    np.save(tmp_path / "l.npy", np.full((2, 2), np.inf))
    (tmp_path / "l.npy.ids.csv").write_text(text)
    with pytest.raises(ValueError, match=r"l.npy.ids.csv: " + message):
        read_lifetimes(tmp_path / "l.npy")


def test_sidecar_given_as_a_lifetime_file_is_named(tmp_path):
    write_matrix(tie_matrix(), tmp_path / "l.npy", ids=IDS)
    with pytest.raises(ValueError, match=r"an ids sidecar \(node,id\), not a lifetime file"):
        read_lifetimes(tmp_path / "l.npy.ids.csv")


def test_side_file_rule(tmp_path):
    (tmp_path / "x.ns_params").write_text("keep")
    with pytest.raises(ValueError, match=r"x.ns_params: exists, and x.tcl does not"):
        check_side_files(tmp_path / "x.tcl", [tmp_path / "x.ns_params"])
    (tmp_path / "x.tcl").write_text("")
    check_side_files(tmp_path / "x.tcl", [tmp_path / "x.ns_params"])          # its own
    (tmp_path / "x.ns_movements").write_text("")
    with pytest.raises(ValueError, match=r"x.ns_params: also belongs to x.ns_movements"):
        check_side_files(tmp_path / "x.tcl", [tmp_path / "x.ns_params"],
                         siblings=[tmp_path / "x.ns_movements"])


ODD_ID = st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=6)


@given(ids=st.lists(ODD_ID, min_size=2, max_size=5),
       suffix=st.sampled_from([".npy", ".csv", ".pairs.csv", ".npz"]))
def test_any_ids_round_trip_or_a_clear_error(tmp_path_factory, ids, suffix):
    """Random ids (commas, quotes, line breaks, unicode, white space, NUL) written in every
    lifetime format read back equal, or the writer refuses with a ValueError naming the
    entry; it never writes ids that read back different."""
    folder = tmp_path_factory.mktemp("ids")
    n = len(ids)
    m = np.full((n, n), 7.5)
    np.fill_diagonal(m, np.inf)
    path = folder / f"l{suffix}"
    bad = (len(set(ids)) < n or any(not u.strip() or u != u.strip() or "\x00" in u
                                    for u in ids))
    if bad:
        with pytest.raises(ValueError, match=r"ids: entry \d+: "):
            if suffix in (".npy", ".csv"):
                write_matrix(m, path, ids=ids)
            else:
                write_pairs(*upper_links(m), ids, path)
        assert list(folder.iterdir()) == []
        return
    if suffix in (".npy", ".csv"):
        write_matrix(m, path, ids=ids)
    else:
        write_pairs(*upper_links(m), ids, path)
    back = read_lifetimes(path)
    assert back.ids == tuple(ids)
    assert np.array_equal(back.matrix, m)
    if suffix == ".npy":
        assert read_ids(path, range(n)) == tuple(ids)


# --------------------------------------------------------------------------- routes

def test_routes_from_npy_are_between_the_asked_ids(tmp_path, capsys):
    """The reported case: ``lifetimes --out l.npy`` then ``routes l.npy --src --dst`` by id
    gives the route between those UAVs (it used to take the ids for row numbers)."""
    ids = [f"u{k}" for k in (7, 3, 17, 1, 20, 5, 9, 11, 0, 2, 4, 6)]
    swarm = llt_jax.standard_swarm(len(ids), key=5, comm_range=800.0)
    llt_jax.write_swarm(swarm, tmp_path / "s.csv", ids=ids)
    assert main(["lifetimes", str(tmp_path / "s.csv"), "--range", "800", "--out",
                 str(tmp_path / "l.npy")]) == 0
    assert "ids in " + str(tmp_path / "l.npy.ids.csv") in capsys.readouterr().out
    m = read_lifetimes(tmp_path / "l.npy").matrix
    for src, dst in (("u7", "u17"), ("u0", "u20"), ("u11", "u3")):
        got = route_cli(capsys, tmp_path / "l.npy", src, dst)
        want, life = brute_route(m, ids, ids.index(src), ids.index(dst))
        assert got["route"] == want
        if want:
            assert got["route"][0] == src and got["route"][-1] == dst
            assert got["hops"] == len(want) - 1
            assert got["lifetime"] == (None if np.isinf(life) else life)


def test_every_format_gives_the_same_route_on_ties(tmp_path, capsys):
    """A matrix full of ties, written with shuffled ids as .csv, .pairs.csv, .npz and .npy:
    one route per query from every file, the brute-force one."""
    m = tie_matrix()
    perm = np.random.default_rng(0).permutation(len(IDS))    # a pair list's own row order
    write_matrix(m, tmp_path / "l.csv", ids=IDS)
    write_matrix(m, tmp_path / "l.npy", ids=IDS)
    pairs, life = upper_links(m[np.ix_(perm, perm)])
    write_pairs(pairs, life, [IDS[k] for k in perm], tmp_path / "l.pairs.csv")
    write_pairs(pairs, life, [IDS[k] for k in perm], tmp_path / "l.npz")
    assert read_lifetimes(tmp_path / "l.pairs.csv").ids != tuple(IDS)   # other row order
    rng = np.random.default_rng(1)
    for _ in range(6):
        s, d = (int(v) for v in rng.choice(len(IDS), 2, replace=False))
        want, best = brute_route(m, IDS, s, d)
        for name in ("l.csv", "l.pairs.csv", "l.npz", "l.npy"):
            got = route_cli(capsys, tmp_path / name, IDS[s], IDS[d])
            assert got["route"] == want, (name, IDS[s], IDS[d])
            assert got["lifetime"] == (None if np.isinf(best) else best)


def test_id_less_files_refuse_queries_by_id(tmp_path, capsys):
    m = tie_matrix()
    np.save(tmp_path / "bare.npy", m)
    capsys.readouterr()
    assert main(["routes", str(tmp_path / "bare.npy"), "--src", "7", "--dst", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "--src: " + str(tmp_path / "bare.npy") + " has no UAV ids (no bare.npy.ids.csv " \
           "beside it)" in err and "--rows" in err
    # --rows says the numbers are rows; the routes list rows, as strings like every id
    rows = [str(k) for k in range(len(m))]
    got = route_cli(capsys, tmp_path / "bare.npy", "7", "1", "--rows")
    by_row = brute_route(m, list(range(len(m))), 7, 1)[0]     # ties: rows as numbers
    assert got["route"] == [str(k) for k in by_row]
    assert got["route"][0] == "7" and got["route"][-1] == "1" and set(got["route"]) <= set(rows)
    write_matrix(m, tmp_path / "l.npy", ids=IDS)
    for argv, words in ((["--src", "u7", "--dst", "u99"], "--dst: unknown UAV id 'u99'"),
                        (["--src", "0", "--dst", "1", "--rows"], "--rows: "),
                        (["--src", "u7", "--dst", "u3", "--rows"], "has UAV ids")):
        assert main(["routes", str(tmp_path / "l.npy"), *argv]) == 2
        assert words in capsys.readouterr().err


def test_routes_out_npy_keeps_ids(tmp_path, capsys):
    m = tie_matrix()
    write_matrix(m, tmp_path / "l.csv", ids=IDS)
    assert main(["routes", str(tmp_path / "l.csv"), "--out", str(tmp_path / "r.npy")]) == 0
    assert "ids in" in capsys.readouterr().out
    back = read_lifetimes(tmp_path / "r.npy")
    assert back.ids == tuple(IDS)
    assert np.array_equal(back.matrix, np.asarray(llt_jax.route_lifetimes(m)))


@given(text=st.text(st.sampled_from(list('node,id01 "\n\r\x00é')), max_size=40))
def test_hostile_ids_sidecar_is_read_or_refused_by_name(tmp_path_factory, text):
    """Any sidecar text: the ids of both rows, or a ValueError naming the sidecar."""
    folder = tmp_path_factory.mktemp("side")
    np.save(folder / "l.npy", np.full((2, 2), np.inf))
    (folder / "l.npy.ids.csv").write_text("node,id\n" + text, encoding="utf-8")
    try:
        ids = read_lifetimes(folder / "l.npy").ids
    except ValueError as e:
        assert str(e).startswith(str(folder / "l.npy.ids.csv"))
        return
    assert len(ids) == 2 and len(set(ids)) == 2 and all(u and u == u.strip() for u in ids)


def test_lifetimes_refuses_a_foreign_sidecar_before_solving(tmp_path, capsys):
    (tmp_path / "s.csv").write_text("id,x,y,z,state,cx,cy,radius,speed,heading_deg\n"
                                    "a,0,0,0,straight,,,,1,0\nb,5,0,0,straight,,,,1,0\n")
    (tmp_path / "l.npy.ids.csv").write_text("node,id\n0,zz\n")
    assert main(["lifetimes", str(tmp_path / "s.csv"), "--range", "800", "--out",
                 str(tmp_path / "l.npy")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "l.npy.ids.csv: exists, and l.npy does not" in err
    assert not (tmp_path / "l.npy").exists()
    assert (tmp_path / "l.npy.ids.csv").read_text() == "node,id\n0,zz\n"
