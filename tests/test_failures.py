"""No silent wrong answers: the adversarial cases of the silent-answers issue.

Each scenario here returned a plausible but wrong number before the fix (a lower bound
at the step limit, +inf for a crossing inside the last step, 0 or padding for an
unchecked Swarm). The references are closed forms: the envelope of concentric circles,
distances linear in time, the geometric bound on two circles' distance.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reference as ref
import llt_jax
from llt_jax import Plan, SolveError, Status, Swarm, lifetime_matrix, lifetime_pairs

R = 800.0
TOL = 0.01


def two(a, b):
    """Swarm of two reference UAV dicts (engine form through the Hello fields)."""
    f = ref.to_engine_fields([a, b])
    return Swarm.create(**f)


def concentric(radius, speed, gap, climb):
    """Two UAVs on concentric circles of one radius, flown in opposite directions, the
    upper one climbing away at ``climb``: |D_xy| <= 2 R, D_z = gap + climb t."""
    a = ref.uav((radius, 0.0, 100.0 + gap), 1, speed, center=(0.0, 0.0), radius=radius,
                climb_rate=climb)
    b = ref.uav((0.0, radius, 100.0), -1, speed, center=(0.0, 0.0), radius=radius)
    return a, b


@pytest.mark.parametrize("radius, speed, gap, climb", [
    (1.0, 1000.0, 798.5, 0.01),                                   # the first case
    (1.0, 100.0, math.sqrt(R * R - 4.0) - 0.001 * 3000.0, 0.001),  # break near 3000 s
    (5.0, 200.0, math.sqrt(R * R - 100.0) - 0.004 * 3000.0, 0.004),
])
def test_fast_concentric_circles_climbing_apart(radius, speed, gap, climb):
    a, b = concentric(radius, speed, gap, climb)
    llt, evals = lifetime_pairs(two(a, b), [[0, 1]], R, return_evaluations=True)
    t = float(llt[0])
    # no crossing before the envelope sqrt((2R)^2 + D_z^2) reaches r; every peak after the
    # envelope reaches r + tol is an excursion deeper than tol, which must not be skipped
    t_env = (math.sqrt(R * R - 4 * radius ** 2) - gap) / climb
    t_tol = (math.sqrt((R + TOL) ** 2 - 4 * radius ** 2) - gap) / climb
    period = 2 * math.pi * radius / (2 * speed)
    assert t_env - 1e-6 <= t <= t_tol + period, (t, t_env, t_tol)
    assert abs(float(ref.distance(a, b, t)[0]) - R) < 1e-6      # a crossing
    assert int(evals[0]) <= 200, int(evals[0])


@pytest.mark.parametrize("climb_b", [1e-6, 0.0])
def test_circles_that_can_never_separate_are_inf(climb_b):
    # |D| <= sqrt((100 + 100 + 150)^2 + (600 + 1 m)^2) < 800 for all t <= 1e6 s
    a = ref.uav((100.0, 0.0, 700.0), 1, 10.0, center=(0.0, 0.0), radius=100.0)
    b = ref.uav((250.0, 0.0, 100.0), -1, 30.0, center=(100.0, 0.0), radius=150.0,
                climb_rate=-climb_b)
    llt, evals = lifetime_pairs(two(a, b), [[0, 1]], R, 1e6, return_evaluations=True)
    assert math.isinf(float(llt[0]))
    assert int(evals[0]) <= 5, int(evals[0])


@pytest.mark.slow
def test_step_limit_is_loud_nan_and_has_no_gradient():
    a = ref.uav((0.0, 0.0, 100.0), 1, 30.0, center=(0.0, 200.0), radius=200.0)
    b = ref.uav((300.0, 0.0, 120.0), 0, 25.0, heading=0.5)
    s = two(a, b)
    full = float(lifetime_pairs(s, [[0, 1]], R)[0])
    assert 0 < full < math.inf
    with pytest.raises(SolveError, match="max_steps=2"):
        lifetime_pairs(s, [[0, 1]], R, max_steps=2)
    llt, status = lifetime_pairs(s, [[0, 1]], R, max_steps=2, on_failure="ignore",
                                 return_status=True)
    assert math.isnan(float(llt[0])) and int(status[0]) == Status.MAX_STEPS

    def f(pos):
        return lifetime_pairs(s._replace(position=pos), [[0, 1]], R, max_steps=2,
                              on_failure="ignore")[0]
    g = jax.grad(f)(s.position)
    assert np.all(np.asarray(g) == 0)
    # under jit the status comes back instead of an exception
    llt, status = jax.jit(lambda s: lifetime_pairs(s, [[0, 1]], R, max_steps=2,
                                                   return_status=True))(s)
    assert math.isnan(float(llt[0])) and int(status[0]) == Status.MAX_STEPS
    with pytest.raises(SolveError, match="max_steps"):
        lifetime_matrix(s, R, max_steps=2)


def straight_pair(d0, rate):
    """d(t) = d0 + rate t exactly: one UAV flies straight away from a hovering one."""
    a = ref.uav((d0, 0.0, 100.0), 0, rate, heading=0.0)
    b = ref.uav((0.0, 0.0, 100.0), 0, 0.0, heading=0.0)
    return a, b


@pytest.mark.parametrize("d0, rate, horizons", [
    (100.0, 10.0, (70.0001, 70.0004, 70.0006, 70.1)),
    (799.9, 0.01, (10.2, 10.4, 10.49, 11.0)),
])
def test_crossing_inside_the_last_step_is_found(d0, rate, horizons):
    a, b = straight_pair(d0, rate)
    want = ref.straight_pair_break(a, b, R)
    s = two(a, b)
    for h in horizons:
        got = float(lifetime_pairs(s, [[0, 1]], R, h)[0])
        assert abs(got - want) < 1e-9, (h, got, want)
        got = float(lifetime_matrix(s, R, h)[0, 1])
        assert abs(got - want) < 1e-9, (h, got, want)
    assert math.isinf(float(lifetime_pairs(s, [[0, 1]], R, want - 1e-6)[0]))


@pytest.mark.slow
def test_horizon_just_past_every_break_of_a_swarm():
    swarm = llt_jax.standard_swarm(300, key=5)
    m = np.asarray(lifetime_matrix(swarm, R, 600.0))
    i, j = np.nonzero(np.triu(np.isfinite(m) & (m > 0), 1))
    pairs = np.c_[i, j]
    t = m[i, j]
    assert len(t) > 500
    after = np.asarray(lifetime_pairs(swarm, pairs, R, t + 1e-6))
    assert np.all(np.isfinite(after))
    assert np.max(np.abs(after - t)) < 1e-7
    before = np.asarray(lifetime_pairs(swarm, pairs, R, t - 1e-6))
    assert np.all(np.isinf(before))


def test_plan_change_just_after_a_crossing():
    # d = 799.9 + 0.01 t crosses 800 at 10.0 s; UAV a turns onto a new straight at 10.3 s
    a, b = straight_pair(799.9, 0.01)
    f = ref.to_engine_fields([a, b])
    at = ref.positions(a, 10.3)[0]
    seg0 = {k: np.asarray(v) for k, v in f.items()}
    seg1 = {k: v.copy() for k, v in seg0.items()}
    seg1["position"][0] = at
    seg1["heading"][0] = 1.0
    segments = Swarm(*[jnp.asarray(np.stack([seg0[k], seg1[k]], 1)) for k in seg0])
    plan = Plan(jnp.asarray([[0.0, 10.3], [0.0, np.inf]]), segments, jnp.asarray(20.0))
    got = float(llt_jax.plan_lifetimes(plan, R, pairs=np.array([[0, 1]]))[0])
    assert abs(got - ref.straight_pair_break(a, b, R)) < 1e-9


def test_failed_solve_along_a_plan_is_an_error_not_a_later_break():
    # the ground-truth walk solves each interval under jit, where nothing can raise; a
    # failed interval (here a NaN range) used to read as "no break here" and the pair
    # walked on to +inf or a later break
    from llt_jax.ground_truth import break_times, solve_states

    a, b = straight_pair(100.0, 10.0)
    f = ref.to_engine_fields([a, b])
    segments = Swarm(*[jnp.asarray(np.asarray(f[k])[:, None]) for k in f])
    plan = Plan(jnp.asarray([[0.0], [0.0]]), segments, jnp.asarray(100.0))
    args = (np.array([0]), np.array([1]), np.array([0.0]), np.array([100.0]))
    assert abs(float(break_times(plan, [R, R], *args)[0]) - 70.0) < 1e-9
    with pytest.raises(SolveError, match="solve_states|plan_lifetimes"):
        break_times(plan, [np.nan, R], *args)
    one = lambda k: Swarm(*[jnp.asarray(np.asarray(f[n])[k:k + 1]) for n in f])
    assert abs(float(solve_states(one(0), one(1), [R], [R], [100.0])[0]) - 70.0) < 1e-9
    with pytest.raises(SolveError, match="solve_states"):
        solve_states(one(0), one(1), [np.nan], [R], [100.0])


def test_swarm_built_directly_is_checked():
    s = llt_jax.standard_swarm(3)
    bad_x = s._replace(position=s.position.at[1, 0].set(jnp.nan))
    with pytest.raises(ValueError, match="position: UAV 1"):
        lifetime_matrix(bad_x, R)
    with pytest.raises(ValueError, match=r"speed: expected shape \(3,\)"):
        lifetime_matrix(s._replace(speed=s.speed[:2]), R)
    with pytest.raises(ValueError, match="speed: UAV 2"):
        lifetime_pairs(s._replace(speed=s.speed.at[2].set(-1.0)), [[0, 2]], R)
    with pytest.raises(ValueError, match="expected a llt_jax.Swarm"):
        lifetime_matrix(tuple(s), R)


@pytest.mark.slow
def test_bad_values_under_jit_are_nan_with_status():
    swarm = llt_jax.standard_swarm(40, key=3)
    good = np.asarray(lifetime_matrix(swarm, R))

    @jax.jit
    def solve(s, r, h):
        return lifetime_matrix(s, r, h, return_status=True)

    for r, h in ((-1.0, 3600.0), (jnp.nan, 3600.0), (R, 0.0), (R, jnp.nan)):
        m, st = solve(swarm, r, h)
        assert np.all(np.isnan(np.asarray(m))), (r, h)
        assert np.all(np.asarray(st) == Status.BAD_INPUT)
    m, st = solve(swarm._replace(position=swarm.position.at[7, 2].set(jnp.inf)), R, 3600.0)
    m, st = np.asarray(m), np.asarray(st)
    assert np.all(np.isnan(m[7])) and np.all(np.isnan(m[:, 7]))
    assert np.all(st[7] == Status.BAD_INPUT)
    keep = np.arange(40) != 7
    assert np.array_equal(m[np.ix_(keep, keep)] > 0, good[np.ix_(keep, keep)] > 0)
    # pair lists too, with a negative speed
    pairs = np.array([[0, 1], [1, 2], [2, 3]])
    llt, st = jax.jit(lambda s: lifetime_pairs(s, pairs, R, return_status=True))(
        swarm._replace(speed=swarm.speed.at[1].set(-3.0)))
    assert np.isnan(np.asarray(llt)[:2]).all() and list(np.asarray(st)) == [3, 3, 0]


@pytest.mark.parametrize("kwargs, words", [
    (dict(lanes=0), "lanes"), (dict(lanes=-4), "lanes"), (dict(lanes=2.0), "lanes"),
    (dict(max_steps=0), "max_steps"), (dict(capacity=0), "capacity"),
    (dict(on_failure="maybe"), "on_failure"), (dict(tol=-0.01), "tol"),
])
def test_bad_options_rejected(kwargs, words):
    s = llt_jax.standard_swarm(5)
    with pytest.raises(ValueError, match=words):
        lifetime_matrix(s, R, **kwargs)


@pytest.mark.slow
def test_one_step_limit_never_returns_a_lower_bound():
    a, b = straight_pair(100.0, 10.0)
    c = ref.uav((0.0, 300.0, 100.0), 1, 30.0, center=(0.0, 200.0), radius=100.0)
    s = Swarm.create(**ref.to_engine_fields([a, b, c]))
    llt, status = lifetime_pairs(s, [[0, 1], [1, 2]], R, max_steps=1, on_failure="ignore",
                                 return_status=True)
    llt, status = np.asarray(llt), np.asarray(status)
    ok = status == Status.OK
    assert np.all(np.isnan(llt[~ok]))
    want = np.array([ref.straight_pair_break(a, b, R), ref.first_break(b, c, R, 3600.0)])
    assert np.allclose(llt[ok], want[ok], atol=1e-9)


@pytest.mark.slow
def test_small_api_edges():
    s = llt_jax.standard_swarm(6)
    assert lifetime_pairs(s, np.zeros((0, 2), int), R).shape == (0,)
    empty = Swarm.create(np.zeros((0, 3)), [], [])
    assert llt_jax.linked_pairs(empty, R).shape == (0, 2)
    assert lifetime_matrix(empty, R).shape == (0, 0)
    with pytest.raises(ValueError, match="horizon: expected a scalar"):
        lifetime_matrix(s, R, np.full(6, 100.0))
    with pytest.raises(ValueError, match="state"):
        Swarm.from_hello([[0, 0, 0]], [True], [[0, 1]], [1.0], [1.0])
    with pytest.raises(ValueError, match="speed"):
        Swarm.create([[0, 0, 0]], [0.0], ["a"])
    # float32 positions with float64 fields compute in one precision
    mixed = s._replace(position=s.position.astype(jnp.float32))
    wide = s._replace(position=mixed.position.astype(jnp.float64))
    assert np.array_equal(np.asarray(lifetime_matrix(mixed, R)),
                          np.asarray(lifetime_matrix(wide, R)))
