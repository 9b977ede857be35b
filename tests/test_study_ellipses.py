"""The route study on a plan with loitering ellipse relays beside smooth-turn UAVs.

Every record's actual route lifetime is checked against dense sampling of the
independent reference motion (tests/ellipse_reference.py for ellipse segments,
tests/reference.py for arcs and straights; no Fourier series), refined by brentq; the
oracle's route at each decision outlives every other policy's at the same instant
(paired ratio <= 1)."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import llt_jax
from llt_jax.scenarios import area_side
from test_intervals import segments_of, track_positions

R = 800.0
T_END = 150.0
STEP = 0.01


@pytest.fixture(scope="module")
def case():
    side = area_side(16, R, 8.0)
    model = llt_jax.SmoothTurn(area=(0.0, 0.0, side, side), min_wait=10.0, max_wait=30.0)
    smooth = llt_jax.smooth_turn_plan(4, 16, T_END, model)
    relays = llt_jax.ellipse_orbit([[0.3 * side, 0.5 * side], [0.7 * side, 0.4 * side],
                                    [0.5 * side, 0.7 * side]], 500.0, [250.0, 300.0, 400.0],
                                   25.0, T_END, direction=[1, -1, 1], altitude=150.0,
                                   phase=[0.0, 0.3, 0.6])
    plan = llt_jax.join_plans(smooth, relays)
    refs = [segments_of(plan, u) for u in range(plan.start.shape[0])]
    grid = np.arange(0.0, T_END, STEP)
    pos = np.stack([track_positions(*r, grid) for r in refs], 1)       # (T, N, 3)
    studies = {}

    def study(rr):      # on_change (the slow tier) only when a test asks for it
        if rr not in studies:
            studies[rr] = llt_jax.route_study(plan, R, 8, key=2, reroute=rr)
        return studies[rr]
    return plan, refs, grid, pos, study


def _dense_break(refs, grid, pos, route, t0):
    a, b = route[:-1], route[1:]

    def dist(t):      # the route's UAVs only
        p = {u: track_positions(*refs[u], np.atleast_1d(t)) for u in set(route.tolist())}
        return np.linalg.norm(np.stack([p[u] - p[v] for u, v in zip(a, b)], 1), axis=-1)

    k = np.searchsorted(grid, t0 + 1e-7, side="right")
    times = np.r_[t0 + 1e-7, grid[k:], T_END]
    d = np.r_[dist(t0 + 1e-7), np.linalg.norm(pos[k:, a] - pos[k:, b], axis=-1), dist(T_END)]
    out = np.any(d >= R, axis=1)
    if out[0]:
        return t0
    if not out.any():
        return math.inf
    i = int(np.argmax(out))
    link = int(np.argmax(d[i] >= R))
    return brentq(lambda t: dist(t)[0, link] - R, times[i - 1], times[i], xtol=1e-12)


@pytest.mark.parametrize("reroute", ["on_break", pytest.param("on_change",
                                                               marks=pytest.mark.slow)])
def test_actual_lifetimes_against_the_reference(case, reroute):
    plan, refs, grid, pos, study = case
    st = study(reroute)
    n = plan.start.shape[0]
    relay = np.isin(st.routes, np.arange(n - 3, n))
    assert relay.any(), "no route uses an ellipse relay: the scenario tests nothing new"
    assert st.policy.size > 10
    for q in range(st.policy.size):
        route = st.routes[q, :st.hops[q] + 1]
        ref = _dense_break(refs, grid, pos, route, st.time[q])
        if st.censored[q]:
            assert ref == math.inf
        else:
            assert st.time[q] + st.actual[q] == pytest.approx(ref, abs=1e-6), q


def test_oracle_bounds_the_policies_on_ellipses(case):
    st = case[4]("on_break")
    summary = llt_jax.study_summary(st)["policies"]
    assert summary["oracle"]["paired_ratio"] == 1.0
    for p in ("llt", "let", "hops"):
        assert summary[p]["paired_ratio"] <= 1.0 + 1e-12
