"""States from three GPS fixes: exact without noise, first-order noise propagation,
LLT degradation with noise, and the ``estimate`` command."""

import argparse
import math

import numpy as np
import pytest
from conftest import random_uavs, swarm_of

import reference as ref
from llt_jax import Swarm
from llt_jax.cli import estimate as estimate_cli
from llt_jax.ground_truth import solve_states
from llt_jax.estimation import estimate_swarm
from llt_jax import read_swarm

UAVS = [ref.uav((1e5 + 100, -2e5 + 200, 150), 1, 20.0, center=(1e5 + 100, -2e5 + 500),
                radius=300.0, climb_rate=1.5),                               # CCW, climbing
        ref.uav((40, 50, 120), -1, 35.0, center=(40, -10), radius=60.0),      # CW, tight
        ref.uav((-300, 10, 200), 0, 25.0, heading=2.5, climb_rate=-1.0),       # straight
        ref.uav((0, 0, 90), 0, 28.0, heading=-math.pi + 1e-3),                 # straight, -x
        ref.uav((7, 8, 100), 1, 12.0, center=(7, 8 + 5000), radius=5000.0),    # huge radius
        ref.uav((5, 5, 50), 0, 0.0, heading=0.0)]                              # hovering


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def truth_at(u, t):
    """(position, heading, curvature, speed, climb) of reference UAV u at time t."""
    p = ref.positions(u, t)[0]
    if u["state"] == 0:
        return p, u["heading"], 0.0, u["speed"], u["climb_rate"]
    c = u["center"]
    h = math.atan2(p[1] - c[1], p[0] - c[0]) + u["state"] * math.pi / 2
    return p, h, u["state"] / u["radius"], u["speed"], u["climb_rate"]


@pytest.mark.parametrize("times", [(0.0, 1.0, 2.0), (0.0, 0.4, 2.5), (3.0, 6.5, 7.0)],
                         ids=["even", "uneven", "uneven-late"])
def test_exact_without_noise(times):
    fixes = [np.stack([ref.positions(u, t)[0] for u in UAVS]) for t in times]
    dt = (times[1] - times[0], times[2] - times[1])
    if dt[0] == dt[1]:
        dt = dt[0]
    s = estimate_swarm(*fixes, dt)
    for k, u in enumerate(UAVS):
        p, h, kappa, v, vz = truth_at(u, times[2])
        assert np.allclose(np.asarray(s.position[k]), p, rtol=0, atol=1e-9)
        assert abs(float(s.speed[k]) - v) < 1e-9
        assert abs(float(s.climb_rate[k]) - vz) < 1e-9
        assert abs(float(s.curvature[k]) - kappa) < 1e-9 * max(abs(kappa), 1e-3)
        if v > 0:
            assert abs(wrap(float(s.heading[k]) - h)) < 1e-9, k
    assert np.sign(np.asarray(s.curvature)).tolist() == [1, -1, 0, 0, 1, 0]


def test_large_turn_between_fixes():
    """An arc a -> c of more than half a circle (inscribed angles still apply)."""
    u = ref.uav((0, 0, 100), -1, 30.0, center=(0, -50), radius=50.0)   # omega = 0.6 rad/s
    times = (0.0, 2.5, 4.8)                                             # 2.9 rad in all
    s = estimate_swarm(*[ref.positions(u, t) for t in times], (2.5, 2.3))
    p, h, kappa, v, _ = truth_at(u, 4.8)
    assert abs(float(s.curvature[0]) - kappa) < 1e-12 and abs(float(s.speed[0]) - v) < 1e-9
    assert abs(wrap(float(s.heading[0]) - h)) < 1e-12


def test_noise_matches_first_order_propagation():
    rng = np.random.default_rng(0)
    u = ref.uav((0, 0, 100), 1, 20.0, center=(0, 300), radius=300.0)
    clean = [ref.positions(u, t)[0] for t in (0.0, 1.0, 2.0)]
    m, sigma, chord = 20000, 1e-3, 20.0
    noisy = [np.tile(c, (m, 1)) + sigma * rng.normal(size=(m, 3)) for c in clean]
    s = estimate_swarm(*noisy, 1.0)
    _, h, kappa, v, _ = truth_at(u, 2.0)
    sd = lambda x: float(np.std(x))   # noqa: E731
    assert sd(np.asarray(s.curvature) - kappa) == pytest.approx(
        math.sqrt(6) * sigma / chord ** 2, rel=0.05)
    assert sd(wrap(np.asarray(s.heading) - h)) == pytest.approx(
        math.sqrt(6.5) * sigma / chord, rel=0.05)
    assert sd(np.asarray(s.speed) - v) == pytest.approx(sigma / math.sqrt(2), rel=0.05)


def test_llt_degrades_with_gps_noise():
    rng = np.random.default_rng(1)
    uavs = random_uavs(rng, 150, 3500)
    true = swarm_of(uavs)
    p = np.asarray(true.position)
    pi, pj = np.nonzero(np.triu(np.linalg.norm(p[:, None] - p[None], axis=-1) < 800.0, 1))
    r = np.full(pi.size, 800.0)

    def llt(s):   # the engine on pairs of rows, through one compiled fixed-size kernel
        rows = lambda idx: Swarm(*[np.asarray(f)[idx] for f in s])   # noqa: E731
        return solve_states(rows(pi), rows(pj), r, r, np.full(pi.size, 3600.0))

    want = llt(true)
    keep = np.isfinite(want)
    assert keep.sum() > 200
    fixes = [np.stack([ref.positions(u, t)[0] for u in uavs]) for t in (-2.0, -1.0, 0.0)]
    medians = []
    for sigma in (0.0, 0.01, 0.1, 1.0):
        noisy = [f + sigma * rng.normal(size=f.shape) for f in fixes]
        got = llt(estimate_swarm(*noisy, 1.0, collinear_tol=max(1e-3, 3 * sigma)))
        medians.append(float(np.median(np.abs(got[keep] - want[keep]))))
    assert medians[0] < 1e-9
    assert medians[1] < medians[2] < medians[3]
    assert medians[1] < 0.2 and medians[3] > 1.0    # cm fixes are fine, metre fixes are not


def test_bad_input():
    a = np.zeros((2, 3))
    b = np.array([[1.0, 0, 0], [1.0, 1.0, 0]])
    with pytest.raises(ValueError, match="dt"):
        estimate_swarm(a, b, 2 * b, 0.0)
    with pytest.raises(ValueError, match="dt_bc"):
        estimate_swarm(a, b, 2 * b, (1.0, -1.0))
    with pytest.raises(ValueError, match="fix_b"):
        estimate_swarm(a, b[:1], 2 * b, 1.0)
    with pytest.raises(ValueError, match="fix_c: UAV 1"):
        estimate_swarm(a, b, np.array([[2.0, 0, 0], [np.nan, 0, 0]]), 1.0)
    with pytest.raises(ValueError, match="UAV 1: the first and last fixes coincide"):
        estimate_swarm(a, b, np.array([[2.0, 0, 0], [0.0, 0, 0]]), 1.0)


def run_cli(argv):
    p = argparse.ArgumentParser()
    estimate_cli.add_parser(p.add_subparsers(dest="command"))
    args = p.parse_args(["estimate", *argv])
    return args.func(args)


def test_estimate_command(tmp_path, capsys):
    rows = []
    times = {0: (10.0, 10.5, 11.0, 12.0), 1: (9.0, 10.0, 11.2, 11.5), 2: (8.0, 9.0, 10.0, 11.0)}
    for k, u in enumerate(UAVS[:3]):
        for t in times[k]:
            p = ref.positions(u, t)[0]
            rows.append(f"uav{k},{t!r}," + ",".join(repr(float(x)) for x in p))
    rng = np.random.default_rng(2)
    rng.shuffle(rows)
    fixes = tmp_path / "fixes.csv"
    fixes.write_text("id,t,x,y,z\n" + "\n".join(rows) + "\n")
    out = tmp_path / "swarm.csv"
    assert run_cli([str(fixes), "--out", str(out)]) == 0
    assert "estimated 3 UAVs at t = 12 s" in capsys.readouterr().out
    s = read_swarm(out)
    ids = [line.split(",")[0] for line in out.read_text().splitlines()[1:]]
    assert sorted(ids) == ["uav0", "uav1", "uav2"]
    for k, uid in enumerate(ids):   # every UAV moved on to the newest fix, t = 12 s
        u = UAVS[int(uid[3:])]
        p, h, kappa, v, vz = truth_at(u, 12.0)
        assert np.allclose(np.asarray(s.position[k]), p, rtol=0, atol=1e-6)
        assert abs(wrap(float(s.heading[k]) - h)) < 1e-9
        assert abs(float(s.curvature[k]) - kappa) < 1e-9 and abs(float(s.speed[k]) - v) < 1e-9
    assert run_cli([str(fixes), "--out", str(out), "--at", "20"]) == 0
    p, *_ = truth_at(UAVS[0], 20.0)
    assert np.allclose(np.asarray(read_swarm(out).position[ids.index("uav0")]), p, rtol=0,
                       atol=1e-6)

    def fails(text, match):
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(ValueError, match=match):
            run_cli([str(bad), "--out", str(out)])

    fails("id,t,x,y\n", "missing column")
    fails("id,t,x,y,z\na,0,0,0,0\na,1,1,0,0\n", "id 'a': 2 fix")
    fails("id,t,x,y,z\na,0,0,0,0\na,1,1,0,0\na,1,2,0,0\n", "line 4: column t")
    fails("id,t,x,y,z\na,0,0,0,0\na,1,1,zz,0\n", "line 3: column y")
    fails("id,t,x,y,z\na,0,0,0,0\na,1,1,1,0\na,2,0,0,0\n", "id 'a': the first and last")
    with pytest.raises(ValueError, match="--out"):
        run_cli([str(fixes), "--out", str(tmp_path / "x.npy")])
