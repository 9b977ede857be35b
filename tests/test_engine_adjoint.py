"""llt_jax.engine.adjoint: the implicit-function JVP of the queue against finite differences.

The derivative of each pair's lifetime with respect to every motion field of its two UAVs
(x, y, z, heading, speed, curvature of an arc, climb rate) and their ranges, forward
(``jacfwd``) and reverse (``grad``) mode, against central differences of the reference
crossing (:mod:`reference` motion, ``brentq`` re-solve near the crossing). Pairs that
never break and pairs stopped at ``max_steps`` get an exact 0 tangent, never NaN.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ellipse_reference as er
import engine_cases as cases
import reference as ref
from llt_jax import Status, Swarm
from llt_jax.engine.adjoint import queue_lifetimes
from llt_jax.engine.pair import uav_table
from llt_jax.motion import kinematics

jax.config.update("jax_enable_x64", True)

R, H, TOL = 800.0, 400.0, 0.01
COLUMNS = ("x", "y", "z", "heading", "speed", "curvature", "climb", "range")
STEP = dict(x=1e-3, y=1e-3, z=1e-3, heading=1e-6, speed=1e-4, curvature=1e-9, climb=1e-4,
            range=1e-3)


def lifetimes(params, max_steps=1 << 16):
    """(P,) lifetimes and, as auxiliary output, (lifetimes, status) of the pairs
    (2k, 2k + 1) of the UAVs whose columns (N, 8) are ``params`` (:data:`COLUMNS`)."""
    n = params.shape[0]
    swarm = Swarm(params[:, :3], params[:, 3], params[:, 4], params[:, 5], params[:, 6])
    table = uav_table(kinematics(swarm), params[:, 7])
    qi = jnp.arange(0, n, 2)
    llt, status, _ = queue_lifetimes(table, qi, qi + 1, n // 2, H, TOL, 2048, max_steps)
    return llt, (llt, status)


_jacfwd = jax.jit(jax.jacfwd(lifetimes, has_aux=True), static_argnums=1)


def jacobian(params, max_steps=1 << 16):
    """(d lifetime_k / d params (P, N, 8), lifetimes, status): one forward pass."""
    jac, (llt, status) = _jacfwd(jnp.asarray(params), max_steps)
    return np.asarray(jac), np.asarray(llt), np.asarray(status)


def columns(pairs):
    """Engine columns of the pairs' UAVs; the second UAV of a pair has the longer range
    (r_ij = R with no tie: the minimum has no derivative at one)."""
    f = ref.to_engine_fields([u for p in pairs for u in p])
    return np.column_stack([f["position"], f["heading"], f["speed"], f["curvature"],
                            f["climb_rate"], R + 50.0 * (np.arange(2 * len(pairs)) % 2)])


def reference_lifetime(params, k, guess):
    """The reference crossing of pair k near ``guess`` for the UAV columns ``params``."""
    a, b = ref.from_engine_fields(params[2 * k:2 * k + 2, :3], *params[2 * k:2 * k + 2, 3:7].T)
    r = min(params[2 * k, 7], params[2 * k + 1, 7])
    return er.crossing_near(a, b, r, guess, width=0.5)


@pytest.fixture(scope="module")
def case():
    """Transversal pairs (arcs, straights, climbs), a pair circling within range (+inf),
    and their Jacobians."""
    rng = np.random.default_rng(21)
    pairs, times = [], []
    for kind in ("SS", "AS", "AA", "AA=", "AS", "AA"):
        while True:     # screened on a 0.5 m grid, then the crossing refined
            a, b = cases.random_pair(rng, kind, spread=400.0)
            c = er.first_crossing(a, b, R, H, spacing=0.5)
            if 5.0 < c.time < H - 5.0 and abs(c.rate) > 1.0 and c.peak < -1.0:
                break
        pairs.append((a, b))
        times.append(er.crossing_near(a, b, R, c.time, width=0.1))
    p = np.array([0.0, 0.0, 100.0])
    pairs.append((cases.arc(rng, p, 1, 20.0, 150.0),
                  cases.arc(rng, p + [80, 0, 0], -1, 25.0, 90.0)))
    times.append(math.inf)
    params = columns(pairs)
    fwd, llt, _ = jacobian(params)
    return params, np.array(times), llt, fwd


def test_lifetimes_match_reference(case):
    _, times, llt, _ = case
    np.testing.assert_allclose(llt, times, rtol=0, atol=1e-9)


def test_jacobian_against_finite_differences(case):
    params, times, _, fwd = case
    checked = 0
    for k in range(len(times) - 1):
        for u in (2 * k, 2 * k + 1):
            for col, name in enumerate(COLUMNS):
                if name == "curvature" and params[u, col] == 0:
                    continue        # a straight made an arc of 1e9 m: no FD reference
                h = STEP[name]
                up, down = params.copy(), params.copy()
                up[u, col] += h
                down[u, col] -= h
                fd = (reference_lifetime(up, k, times[k]) -
                      reference_lifetime(down, k, times[k])) / (2 * h)
                got = fwd[k, u, col]
                assert abs(got - fd) <= 1e-5 * abs(fd) + 1e-6, (k, u, name, got, fd)
                checked += 1
    assert checked > 80
    others = np.ones(fwd.shape, bool)
    for k in range(len(times)):
        others[k, 2 * k:2 * k + 2] = False
    assert np.all(fwd[others] == 0)                  # a pair depends on its UAVs alone
    assert np.all(fwd[-1] == 0)                      # +inf: locally constant


@pytest.mark.slow
def test_reverse_mode_agrees(case):
    params, _, _, fwd = case
    w = np.random.default_rng(3).normal(size=fwd.shape[0])
    grad = jax.jit(jax.grad(lambda q: jnp.dot(lifetimes(q)[0], w)))(jnp.asarray(params))
    grad = np.asarray(grad)
    np.testing.assert_allclose(grad, np.einsum("k,kuc->uc", w, fwd), rtol=1e-12, atol=1e-12)


def test_failed_pairs_get_zero_tangent(case):
    fwd, llt, status = jacobian(case[0], max_steps=3)
    failed = status == Status.MAX_STEPS
    assert 0 < failed.sum() < failed.size and np.all(np.isnan(llt[failed]))
    assert np.all(fwd[failed] == 0)
    np.testing.assert_array_equal(fwd[~failed], case[3][~failed])   # the others unchanged
