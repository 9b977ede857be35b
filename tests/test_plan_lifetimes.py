"""Ground truth along plans, link detection and the recomputation experiment.

The reference is dense sampling of the piecewise trajectories written in the
report's centre/angle form (``reference.positions`` per segment), with the
first crossing refined by ``brentq``.
"""

import math

import jax
import numpy as np
import pytest
from scipy.optimize import brentq

import reference as ref
from llt_jax import Swarm, lifetime_pairs
from llt_jax import Plan, SmoothTurn, plan_state, smooth_turn_plan
from llt_jax import plan_lifetimes
from llt_jax.experiments.recompute import (plan_links, recompute_lifetimes, recomputation_table,
                               format_recomputation_table)

R = 800.0
MODEL = SmoothTurn(area=(0.0, 0.0, 3000.0, 3000.0), min_wait=8.0, max_wait=25.0,
                   straight_prob=0.4, min_straight=3.0, climb_prob=0.2, max_climb_rate=2.0)


class Piecewise:
    """One UAV of a plan as reference segments (start, end, UAV dict)."""

    def __init__(self, plan, i):
        start = np.asarray(plan.start)[i]
        k_n = int(np.sum(np.isfinite(start)))
        f = {k: np.asarray(v)[i, :k_n] for k, v in plan.segments._asdict().items() if v is not None}
        self.uavs = ref.from_engine_fields(f["position"], f["heading"], f["speed"],
                                           f["curvature"], f["climb_rate"])
        self.start = start[:k_n]
        self.vmax = float(np.max(np.hypot(f["speed"], f["climb_rate"])))

    def positions(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        k = np.clip(np.searchsorted(self.start, t, side="right") - 1, 0, None)
        out = np.empty((t.size, 3))
        for s in np.unique(k):
            m = k == s
            out[m] = ref.positions(self.uavs[s], t[m] - self.start[s])
        return out


def ref_break(a: Piecewise, b: Piecewise, r, t0, t_end, spacing=0.02):
    """First t >= t0 with |p_a - p_b| >= r by dense sampling (the distance moves <= spacing
    between samples), refined by brentq; inf if none before t_end."""
    def gap(t):
        return float(np.linalg.norm(a.positions(t) - b.positions(t))) - r

    if gap(t0) >= 0:
        return t0
    dt = spacing / (a.vmax + b.vmax)
    chunk = 200_000
    lo = t0
    while lo < t_end:
        t = np.minimum(lo + dt * np.arange(1, chunk + 1), t_end)
        d = np.linalg.norm(a.positions(t) - b.positions(t), axis=1)
        out = np.flatnonzero(d >= r)
        if out.size:
            k = out[0]
            left = lo if k == 0 else t[k - 1]
            return brentq(gap, left, t[k], xtol=1e-12, rtol=1e-15)
        lo = t[-1]
    return math.inf


@pytest.fixture(scope="module")
def plan():
    return smooth_turn_plan(jax.random.key(21), 24, 600.0, MODEL)


def test_against_dense_sampling_across_boundaries(plan):
    t0 = 100.0
    m, intervals = plan_lifetimes(plan, R, t0, return_intervals=True)
    assert np.array_equal(m, m.T) and np.all(np.isinf(np.diag(m)))
    uavs = [Piecewise(plan, i) for i in range(24)]
    p0 = np.stack([u.positions(t0)[0] for u in uavs])
    d0 = np.linalg.norm(p0[:, None] - p0[None], axis=-1)
    iu = np.triu_indices(24, 1)
    assert np.array_equal(m[iu] == 0, d0[iu] >= R)      # linked at t0 exactly when in range
    linked = [(i, j) for i, j in zip(*iu) if m[i, j] > 0]
    # the pairs crossing the most trajectory changes first
    linked.sort(key=lambda p: -intervals[p])
    checked = 0
    for i, j in linked[:12]:
        want = ref_break(uavs[i], uavs[j], R, t0, 600.0, spacing=0.05) - t0
        if math.isinf(want):
            assert math.isinf(m[i, j])
        else:
            assert abs(m[i, j] - want) < 1e-6, (i, j, m[i, j], want)
        checked += 1
    assert checked == 12 and intervals[linked[0]] >= 6


def build_plan(starts, states, end):
    """A plan from per-UAV lists of segment starts and (position, heading, speed, kappa, vz)."""
    n, s = len(starts), max(len(x) for x in starts)
    start = np.full((n, s), np.inf)
    pos = np.zeros((n, s, 3))
    rest = np.zeros((4, n, s))
    for i in range(n):
        for k in range(s):
            kk = min(k, len(starts[i]) - 1)
            if k < len(starts[i]):
                start[i, k] = starts[i][k]
            p, h, v, kap, vz = states[i][kk]
            pos[i, k] = p
            rest[:, i, k] = h, v, kap, vz
    return Plan(np.asarray(start), Swarm(pos, *rest), np.asarray(float(end)))


def test_grazing_excursion_just_after_a_change():
    """A brief shallow excursion in the second segment is the first break; extrapolating
    the first segment's motion would predict a different break."""
    a, b, t_exit = ref.grazing_pair(depth=0.02, duration=0.2, seed=3)
    t1 = 4.0   # before t1, UAV a flies straight along its tangent at t1
    ha = a["heading"]
    ua = np.array([math.cos(ha), math.sin(ha), 0.0])
    a0 = a["position"] - a["speed"] * t1 * ua
    kap = a["state"] / a["radius"]
    hb = b["heading"]
    b0 = b["position"] - b["speed"] * t1 * np.array([math.cos(hb), math.sin(hb), 0.0])
    plan = build_plan([[0.0, t1], [0.0]],
                      [[(a0, ha, a["speed"], 0.0, 0.0), (a["position"], ha, a["speed"], kap, 0.0)],
                       [(b0, hb, b["speed"], 0.0, 0.0)]], end=t1 + t_exit + 100.0)
    pa, pb = Piecewise(plan, 0), Piecewise(plan, 1)
    t = np.linspace(0, t1, 2001)
    assert np.all(np.linalg.norm(pa.positions(t) - pb.positions(t), axis=1) < R)
    got = plan_lifetimes(plan, R, 0.0, pairs=np.array([[0, 1]]))[0]
    assert abs(got - (t1 + t_exit)) < 1e-6
    # the state at 0 extrapolated (no change) breaks elsewhere: the boundary mattered
    naive = float(lifetime_pairs(plan_state(plan, 0.0), np.array([[0, 1]]), R, 1e4)[0])
    assert abs(naive - got) > 1.0


def test_pairs_horizon_ranges_and_bad_input(plan):
    rng = np.random.default_rng(0)
    pairs = np.array([[i, j] for i in range(24) for j in range(24)])
    ranges = rng.uniform(500, 900, 24)
    t0 = rng.uniform(0, 400, pairs.shape[0])
    got = plan_lifetimes(plan, ranges, t0, pairs=pairs)
    assert np.all(np.isinf(got[pairs[:, 0] == pairs[:, 1]]))
    uavs = [Piecewise(plan, i) for i in range(24)]
    sel = np.flatnonzero((got > 0) & np.isfinite(got) & (pairs[:, 0] < pairs[:, 1]))[::8]
    assert sel.size >= 3
    for k in sel:
        i, j = pairs[k]
        want = ref_break(uavs[i], uavs[j], min(ranges[i], ranges[j]), t0[k], 600.0,
                         spacing=0.05) - t0[k]
        assert abs(got[k] - want) < 1e-6
    short = plan_lifetimes(plan, ranges, t0, 30.0, pairs=pairs)
    assert np.array_equal(short, np.where(got > 30.0, np.inf, got))
    with pytest.raises(ValueError, match="t0"):
        plan_lifetimes(plan, R, 600.0)
    with pytest.raises(ValueError, match="comm_range"):
        plan_lifetimes(plan, np.ones(3) * R)
    with pytest.raises(ValueError, match="pairs"):
        plan_lifetimes(plan, R, pairs=np.array([[0, 24]]))
    with pytest.raises(ValueError, match="horizon"):
        plan_lifetimes(plan, R, 0.0, -1.0)


def brute_force_links(plan, r, dt, end):
    """Hello-tick link state machine per pair, with breaks from the dense reference."""
    n = plan.start.shape[0]
    uavs = [Piecewise(plan, i) for i in range(n)]
    ticks = np.arange(0.0, end, dt)
    pos = np.stack([u.positions(ticks) for u in uavs], 1)           # (K, N, 3)
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            inside = np.linalg.norm(pos[:, i] - pos[:, j], axis=1) < r
            k = 0
            while k < ticks.size:
                if inside[k]:
                    tb = ref_break(uavs[i], uavs[j], r, ticks[k], end)
                    out.append((ticks[k], i, j, tb))
                    if math.isinf(tb):
                        break
                    k = int(math.floor(tb / dt)) + 1
                else:
                    k += 1
    return sorted(out)


@pytest.mark.slow
def test_links_against_brute_force(plan):
    links = plan_links(plan, 600.0, 2.0, t_end=150.0)
    want = brute_force_links(plan, 600.0, 2.0, 150.0)
    assert len(want) >= 8
    got = sorted(zip(links.established, links.pairs[:, 0], links.pairs[:, 1],
                     links.terminated))
    assert [g[:3] for g in got] == [w[:3] for w in want]
    for g, w in zip(got, want):
        assert (math.isinf(g[3]) and math.isinf(w[3])) or abs(g[3] - w[3]) < 1e-6


@pytest.mark.slow
def test_recomputation_with_no_later_change_is_the_ground_truth(plan):
    run = plan
    links = plan_links(run, R)
    preds = recompute_lifetimes(run, links, R)
    done = np.isfinite(links.terminated)
    assert np.array_equal(np.unique(preds.link), np.flatnonzero(done))
    last = preds.remaining == 0
    assert np.sum(last) == done.sum()                           # one per link
    assert np.max(np.abs(preds.error[last])) < 1e-9
    assert np.all(preds.remaining == preds.changes - preds.order)
    # recomputations happen exactly at the changes of either UAV in (established, break]
    start = np.asarray(run.start)
    for k in np.flatnonzero(done)[::17]:
        (i, j), te, tb = links.pairs[k], links.established[k], links.terminated[k]
        times = np.unique(np.r_[start[i], start[j]])
        times = times[(times > te) & (times <= tb)]
        mine = preds.link == k
        assert np.array_equal(preds.time[mine], np.r_[te, times])
    # a prediction is the first crossing of the current states' constant-curvature motion
    # (the independent reference), and it is wrong only when changes are still to come
    first = preds.order == 0
    for row in np.flatnonzero(first & (preds.changes >= 2))[:4]:
        (i, j), t = links.pairs[preds.link[row]], preds.time[row]
        s = plan_state(run, t, np.array([i, j]))
        a, b = ref.from_engine_fields(*[np.asarray(f) for f in s[:5]])
        assert abs(t + ref.first_break(a, b, R, 3600.0) - preds.predicted[row]) < 1e-6
    no_change = preds.changes[first] == 0
    assert np.max(np.abs(preds.error[first][no_change])) < 1e-9
    assert np.median(np.abs(preds.error[first][preds.changes[first] >= 2])) > 1.0
    table = recomputation_table(preds)
    assert sum(r["links"] for r in table["by_changes"]) == done.sum()
    assert table["by_remaining"][0]["median"] < 1e-9
    assert "by changes" in format_recomputation_table(table)
