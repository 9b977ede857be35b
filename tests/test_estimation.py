"""States from GPS fixes: the three-fix closed form (exact without noise, first-order
noise propagation), the least-squares window fit (exact without noise, the optimum
scipy finds in another parameterisation, straight stays straight at 1 cm noise, the
chi^2 tests' error rates), LLT degradation with noise, and the ``estimate`` command."""

import argparse
import math

import jax
import numpy as np
import pytest
from conftest import random_uavs, swarm_of

import reference as ref
from llt_jax.cli import estimate as estimate_cli
from llt_jax.ground_truth import solve_states
from llt_jax.estimation import chi2_quantile, estimate_swarm, fit_swarm
from llt_jax import read_swarm, read_swarm_file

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


@pytest.mark.slow
def test_llt_degrades_with_gps_noise():
    rng = np.random.default_rng(1)
    uavs = random_uavs(rng, 150, 3500)
    true = swarm_of(uavs)
    p = np.asarray(true.position)
    pi, pj = np.nonzero(np.triu(np.linalg.norm(p[:, None] - p[None], axis=-1) < 800.0, 1))
    r = np.full(pi.size, 800.0)

    def llt(s):   # the engine on pairs of rows, through one compiled fixed-size kernel
        rows = lambda idx: jax.tree_util.tree_map(lambda f: np.asarray(f)[idx], s)   # noqa: E731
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
    out = tmp_path / "swarm.csv"
    fixes = tmp_path / "fixes.csv"
    texts = []
    for seed in (2, 3):          # two row orders give one output, in id order
        np.random.default_rng(seed).shuffle(rows)
        fixes.write_text("id,t,x,y,z\n" + "\n".join(rows) + "\n")
        assert run_cli([str(fixes), "--sigma", "1e-6", "--out", str(out)]) == 0
        texts.append(out.read_text())
    assert texts[0] == texts[1]
    assert "estimated 3 UAVs at t = 12 s (1 straight, 1 ccw, 1 cw) from up to 4 fixes" in \
        capsys.readouterr().out
    f = read_swarm_file(out)
    assert f.ids == ("uav0", "uav1", "uav2")
    for k, uid in enumerate(f.ids):   # every UAV moved on to the newest fix, t = 12 s
        u = UAVS[int(uid[3:])]
        p, h, kappa, v, vz = truth_at(u, 12.0)
        assert np.allclose(np.asarray(f.swarm.position[k]), p, rtol=0, atol=1e-6)
        assert abs(wrap(float(f.swarm.heading[k]) - h)) < 1e-9
        assert abs(float(f.swarm.curvature[k]) - kappa) < 1e-9
        assert abs(float(f.swarm.speed[k]) - v) < 1e-9
    assert run_cli([str(fixes), "--sigma", "1e-6", "--out", str(out), "--at", "20"]) == 0
    p, *_ = truth_at(UAVS[0], 20.0)
    assert np.allclose(np.asarray(read_swarm(out).position[0]), p, rtol=0, atol=1e-6)

    def fails(text, match):
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(ValueError, match=match):
            run_cli([str(bad), "--sigma", "0.01", "--out", str(out)])

    fails("id,t,x,y\n", "missing column")
    fails("id,t,x,y,z,vx\n", "unknown column 'vx'")
    fails("id,t,x,y,z\na,0,0,0,0\na,1,1,0,0\n", "id 'a': 2 fix")
    fails("id,t,x,y,z\na,0,0,0,0\na,1,1,0,0\na,1,2,0,0\n", "line 4: column t")
    fails("id,t,x,y,z\na,0,0,0,0\na,1,1,zz,0\n", "line 3: column y")
    with pytest.raises(ValueError, match="--out"):
        run_cli([str(fixes), "--sigma", "0.01", "--out", str(tmp_path / "x.npy")])
    with pytest.raises(SystemExit):      # --sigma is required: no silent noise assumption
        run_cli([str(fixes), "--out", str(out)])


def test_estimate_command_names_inconsistent_uavs(tmp_path, capsys):
    """A UAV that turns inside the window does not fit one motion at the stated noise."""
    straight = ref.uav((0, 0, 100), 0, 20.0, heading=0.0)
    arc = ref.uav((200, 0, 100), 1, 20.0, center=(200, 100), radius=100.0)
    rows = [f"s,{t},{ref.positions(straight, t)[0][0]},0,100" for t in range(6)]
    rows += [f"turn,{t},{t * 20.0},0,100" for t in range(-10, 1)]          # straight, then
    rows += [f"turn,{t},{x},{y},{z}" for t in range(1, 6)                  # into an arc
             for x, y, z in [ref.positions(arc, t * 1.0)[0]]]
    (tmp_path / "fixes.csv").write_text("id,t,x,y,z\n" + "\n".join(rows) + "\n")
    assert run_cli([str(tmp_path / "fixes.csv"), "--sigma", "0.01", "--out",
                    str(tmp_path / "s.csv")]) == 0
    err = capsys.readouterr().err
    assert "1 UAV(s) do not fit one constant-curvature motion with --sigma 0.01 m: turn" in err
    assert run_cli([str(tmp_path / "fixes.csv"), "--sigma", "0.01", "--window", "5", "--out",
                    str(tmp_path / "s.csv")]) == 0             # the arc alone fits
    assert capsys.readouterr().err == ""


# --------------------------------------------------------------------------- least squares

def test_fit_exact_without_noise():
    times = [np.array([0.0, 0.4, 2.5, 3.0, 4.6]) + 0.3 * k for k in range(len(UAVS))]
    fixes = [ref.positions(u, t) for u, t in zip(UAVS, times)]
    fit = fit_swarm(times, fixes, 1e-6, at=6.0)
    s = fit.swarm
    for k, u in enumerate(UAVS):
        p, h, kappa, v, vz = truth_at(u, 6.0)
        assert np.allclose(s.position[k], p, rtol=0, atol=1e-8), k
        assert abs(s.speed[k] - v) < 1e-9 and abs(s.climb_rate[k] - vz) < 1e-9
        assert abs(s.curvature[k] - kappa) < 1e-12, k
        if v > 0:
            assert abs(wrap(s.heading[k] - h)) < 1e-9, k
    assert fit.straight.tolist() == [False, False, True, True, False, True]
    assert fit.consistent.all() and fit.used.tolist() == [5] * 6


def test_fit_is_the_least_squares_optimum():
    """Against scipy's least_squares in the report's centre/angle form (another model
    parameterisation, another optimiser): the same optimum."""
    from scipy.optimize import least_squares

    rng = np.random.default_rng(4)
    u = ref.uav((100, 0, 100), -1, 25.0, center=(100, 250), radius=250.0)
    t = np.sort(rng.uniform(0, 12, 9))
    obs = ref.positions(u, t) + 0.5 * rng.normal(size=(t.size, 3))

    def resid(q):       # centre cx, cy, radius R, angle at t = 0, angular rate
        cx, cy, r, a0, w = q
        return np.concatenate([cx + r * np.cos(a0 + w * t) - obs[:, 0],
                               cy + r * np.sin(a0 + w * t) - obs[:, 1]])

    sol = least_squares(resid, [100, 250, 250, -np.pi / 2, -0.1], xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    cx, cy, r, a0, w = sol.x
    fit = fit_swarm([t], [obs], 0.5, at=t[-1])
    assert not fit.straight[0]
    a = a0 + w * t[-1]
    assert np.allclose(fit.swarm.position[0, :2], [cx + r * np.cos(a), cy + r * np.sin(a)],
                       rtol=0, atol=1e-6)
    assert fit.swarm.curvature[0] == pytest.approx(np.sign(w) / r, rel=1e-7)
    assert fit.swarm.speed[0] == pytest.approx(abs(w) * r, rel=1e-7)
    assert abs(wrap(fit.swarm.heading[0] - (a + np.sign(w) * np.pi / 2))) < 1e-7
    rss_horizontal = np.sum(sol.fun ** 2)
    z = np.polyfit(t, obs[:, 2], 1)
    rss_z = np.sum((np.polyval(z, t) - obs[:, 2]) ** 2)
    assert fit.rms[0] ** 2 * 3 * t.size == pytest.approx(rss_horizontal + rss_z, rel=1e-9)


def test_straight_flights_stay_straight_at_1cm():
    """The issue's case: 12 straight UAVs, 1 cm noise. The three-fix method turns most of
    them into arcs of tens of km radius; the window fit keeps them straight, and the
    LLT errors stay small."""
    rng = np.random.default_rng(7)
    uavs = random_uavs(rng, 12, 2500, states=(0,)) + random_uavs(rng, 12, 2500, states=(-1, 1))
    times = [np.arange(-9.0, 1.0)] * len(uavs)
    noisy = [ref.positions(u, t) + 0.01 * rng.normal(size=(10, 3)) for u, t in zip(uavs, times)]
    fit = fit_swarm(times, noisy, 0.01, at=0.0)
    assert fit.straight.tolist() == [True] * 12 + [False] * 12
    assert np.all(fit.swarm.curvature[:12] == 0)
    three = estimate_swarm(*[np.stack([f[k] for f in noisy]) for k in (7, 8, 9)], 1.0)
    assert np.sum(np.asarray(three.curvature)[:12] == 0) <= 3    # the old failure, shown

    true = swarm_of(uavs)
    p = np.asarray(true.position)
    pi, pj = np.nonzero(np.triu(np.linalg.norm(p[:, None] - p[None], axis=-1) < 800.0, 1))
    r = np.full(pi.size, 800.0)

    def llt(s):
        rows = lambda idx: jax.tree_util.tree_map(lambda f: np.asarray(f)[idx], s)   # noqa: E731
        return solve_states(rows(pi), rows(pj), r, r, np.full(pi.size, 3600.0))

    want, got, got3 = llt(true), llt(fit.swarm), llt(three)
    both_straight = (pi < 12) & (pj < 12)
    assert np.isinf(want).sum() >= 1 and np.isinf(got3).sum() < np.isinf(want).sum()
    assert np.array_equal(np.isinf(got), np.isinf(want))     # unbroken links stay unbroken
    keep = np.isfinite(want)
    assert keep.sum() > 50
    err_fit = np.abs(got[keep] - want[keep])
    sel = keep & both_straight
    assert np.abs(got[sel] - want[sel]).max() < 0.05
    assert np.median(err_fit) < 0.01 and np.quantile(err_fit, 0.9) < 0.1
    # (long-lived arc/arc pairs are the sensitive ones: up to a few % of their LLT)
    assert np.all(err_fit <= 0.01 + 0.06 * want[keep])
    assert np.median(err_fit) < np.median(np.abs(got3[keep] - want[keep])) / 5


@pytest.mark.slow
def test_arc_test_error_rates():
    """chi^2 tests at their stated level: about 0.1 % false arcs on straight flights,
    and residual checks that pass about 99.9 % of consistent UAVs."""
    rng = np.random.default_rng(11)
    n = 3000
    t = np.arange(8.0)
    v = rng.uniform(10, 40, (n, 1))
    psi = rng.uniform(-np.pi, np.pi, (n, 1))
    clean = np.stack([v * t * np.cos(psi), v * t * np.sin(psi), 100 + 0 * t + 0 * v], -1)
    sigma = 0.3
    fit = fit_swarm([t] * n, clean + sigma * rng.normal(size=clean.shape), sigma)
    false_arcs = int(np.sum(~fit.straight))
    assert false_arcs <= 12          # expected 3 (P(Binomial(3000, 1e-3) > 12) < 1e-5)
    assert int(np.sum(~fit.consistent)) <= 12
    assert np.median(fit.rms) / sigma == pytest.approx(np.sqrt((24 - 6) / 24), rel=0.05)


def test_chi2_quantile_against_scipy():
    from scipy.stats import chi2

    dof = np.array([1, 2, 3, 4, 7, 10, 29, 30, 100])
    for p in (1e-3, 0.05, 0.5):
        assert np.allclose(chi2_quantile(p, dof), chi2.isf(p, dof), rtol=1e-12)


def test_fit_bad_input():
    t, p = np.arange(4.0), np.zeros((4, 3))
    for args, kw, match in [
        (([t], [p], 0.0), {}, "sigma: UAV 0"),
        (([t], [p], np.nan), {}, "sigma"),
        (([t[:2]], [p[:2]], 1.0), {}, "need at least 3"),
        (([t[::-1]], [p], 1.0), {}, "increasing"),
        (([t], [p[:3]], 1.0), {}, "shape"),
        (([t], [np.full((4, 3), np.inf)], 1.0), {}, "finite"),
        (([t], [p], 1.0), dict(window=2), "window"),
        (([t], [p], 1.0), dict(at=np.inf), "at"),
        (([t, t], [p], 1.0), {}, "one entry per UAV"),
    ]:
        with pytest.raises(ValueError, match=match):
            fit_swarm(*args, **kw)
