"""Seams shared by every function: linked means d < r (a pair held at exactly d = r is not
linked), a plan covers [first start, end] and is never extrapolated, and a pair's bits do
not depend on how the swarm is ordered, relabelled or cut.

Every expected value here is a closed form in exactly representable floats (distances of
150 + 10 t, 250 m offsets) or a comparison of two runs that must agree bit for bit.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import llt_jax
from llt_jax import (Swarm, link_intervals, plan_from_segments, plan_from_waypoints,
                     plan_lifetimes, plan_positions, plan_state)

R = 250.0


def waypoints(tracks, end):
    return plan_from_waypoints([np.asarray(t, float) for t, _ in tracks],
                               [np.asarray(p, float) for _, p in tracks], end)


def pair(li, a=0, b=1):
    sel = (li.i == a) & (li.j == b)
    return np.stack([li.up[sel], li.down[sel]], -1)


# --------------------------------------------------------------------------- d == r exactly

def test_pair_held_at_exactly_the_range_is_not_linked_anywhere():
    # side by side at exactly 250 m, flying in parallel and at rest: d == r for all t
    flying = waypoints([([0, 100], [[0, 0, 0], [1000, 0, 0]]),
                        ([0, 100], [[0, 250, 0], [1000, 250, 0]])], 100.0)
    resting = waypoints([([0, 100], [[0, 0, 0], [0, 0, 0]]),
                         ([0, 100], [[0, 0, 250], [0, 0, 250]])], 100.0)
    for plan in (flying, resting):
        li = link_intervals(plan, R)
        assert li.i.size == 0, (li.up, li.down)
        assert float(llt_jax.lifetime_matrix(plan_state(plan, 0.0), R)[0, 1]) == 0.0
        assert plan_lifetimes(plan, R, 0.0, pairs=np.array([[0, 1]]))[0] == 0.0
    # a hair inside the range: linked all along (the same code path decides both)
    inside = waypoints([([0, 100], [[0, 0, 0], [1000, 0, 0]]),
                        ([0, 100], [[0, 249.5, 0], [1000, 249.5, 0]])], 100.0)
    np.testing.assert_array_equal(pair(link_intervals(inside, R)), [[0.0, 100.0]])


def test_arc_pair_held_at_exactly_the_range_is_not_linked():
    # the same circle 250 m apart in altitude: the chord terms cancel exactly, D = (0, 0, -250)
    seg = Swarm(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 250.0]]), np.zeros(2), np.full(2, 20.0),
                np.full(2, 1 / 150.0), np.zeros(2))
    plan = plan_from_segments(np.array([0, 1]), np.zeros(2), seg, 60.0)
    assert np.all(np.asarray(plan.segments.curvature) != 0)        # the certified arc path
    assert link_intervals(plan, R).i.size == 0
    assert float(llt_jax.lifetime_matrix(plan_state(plan, 0.0), R)[0, 1]) == 0.0
    # 1 mm closer: linked for the whole window (the circle is the same for both)
    closer = plan._replace(segments=plan.segments._replace(
        position=plan.segments.position.at[1, 0, 2].set(249.999)))
    np.testing.assert_array_equal(pair(link_intervals(closer, R)), [[0.0, 60.0]])


def test_touching_the_range_from_inside_at_a_change_splits_the_interval():
    # UAV 1 flies out from 150 m at 10 m/s, reaches d = 250 exactly at t = 10, turns back
    plan = waypoints([([0, 20], [[0, 0, 0], [0, 0, 0]]),
                      ([0, 10, 20], [[150, 0, 0], [250, 0, 0], [150, 0, 0]])], 20.0)
    li = link_intervals(plan, R)
    np.testing.assert_array_equal(pair(li), [[0.0, 10.0], [10.0, 20.0]])
    np.testing.assert_array_equal(li.up_censored, [True, False])
    np.testing.assert_array_equal(li.down_censored, [False, True])
    # the lifetimes say the same: the link breaks at 10 (d(10) = r), and is down then
    got = plan_lifetimes(plan, R, np.array([0.0, 10.0, 4.0]), pairs=np.array([[0, 1]] * 3))
    np.testing.assert_array_equal(got, [10.0, 0.0, 6.0])


def test_coming_into_range_from_exactly_the_range_is_not_censored():
    # d(0) = 250 exactly, then closing: up at the window start but not up there
    plan = waypoints([([0, 20], [[0, 0, 0], [0, 0, 0]]),
                      ([0, 20], [[250, 0, 0], [50, 0, 0]])], 20.0)
    li = link_intervals(plan, R)
    np.testing.assert_array_equal(pair(li), [[0.0, 20.0]])
    assert not li.up_censored[0] and li.down_censored[0]
    assert float(llt_jax.lifetime_matrix(plan_state(plan, 0.0), R)[0, 1]) == 0.0


# --------------------------------------------------------------------------- windows

@pytest.fixture(scope="module")
def trace():
    """A BonnMotion-like plan: waypoints from t = 0 to 300 in a 3000 m area."""
    rng = np.random.default_rng(3)
    tracks = []
    for _ in range(5):
        t = np.r_[0.0, np.sort(rng.uniform(1, 299, 3)), 300.0]
        tracks.append((t, rng.uniform([0, 0, 0], [3000, 3000, 0], (5, 3))))
    return waypoints(tracks, 300.0)


@pytest.mark.parametrize("call, words", [
    (lambda p: link_intervals(p, R, t_start=-300.0), r"t_start: -300.0 s lies outside the "
     r"plan's span \[0.0, 300.0\] s; a plan is not extrapolated"),
    (lambda p: link_intervals(p, R, 10.0, 300.5), r"t_end: 300.5 s lies outside"),
    (lambda p: plan_positions(p, np.array([5.0, -1e-9])), r"t: -1e-09 s \(entry 1\) lies "
     r"outside"),
    (lambda p: plan_state(p, 301.0), r"t: 301.0 s lies outside"),
    (lambda p: plan_lifetimes(p, R, -1.0), r"t0: -1.0 s lies outside"),
    (lambda p: plan_lifetimes(p, R, 100.0, 250.0), r"horizon: t0 \+ horizon = 350.0 s reaches "
     r"past the plan's end 300.0 s"),
    (lambda p: plan_lifetimes(p, R, np.array([0.0]), pairs=np.array([[0, 1]]),
                              horizon=np.array([301.0])), r"horizon: .*entry 0"),
])
def test_a_window_outside_the_trace_is_an_error(trace, call, words):
    with pytest.raises(ValueError, match=words):
        call(trace)


def test_the_span_itself_is_accepted_and_not_extrapolated_under_jit(trace):
    li = link_intervals(trace, R, 0.0, 300.0)
    assert np.all(li.up >= 0.0) and np.all(li.down <= 300.0)
    assert plan_lifetimes(trace, R, 0.0, 300.0).shape == (5, 5)
    # under jit the times are traced: outside the span the positions are NaN, not a guess
    got = np.asarray(jax.jit(plan_positions)(trace, jnp.array([-300.0, 0.0, 300.0, 301.0])))
    assert np.isnan(got[[0, 3]]).all() and np.isfinite(got[[1, 2]]).all()
    np.testing.assert_array_equal(got[1], np.asarray(plan_positions(trace, 0.0)))


# --------------------------------------------------------------------------- same bits

def _relabelled(sw, k):
    """The lifetime matrix of ``sw`` (ellipse terms ``k``) and, mapped back to the original
    labels, of the swarm shuffled, of a 16-UAV part, and of a pair list in reverse order
    with every pair flipped."""
    full = np.asarray(llt_jax.lifetime_matrix(sw, 800.0, ellipse_terms=k))
    perm = np.random.default_rng(0).permutation(24)
    shuffled = jax.tree_util.tree_map(lambda a: a[perm], sw)
    m = np.asarray(llt_jax.lifetime_matrix(shuffled, 800.0, ellipse_terms=k))
    back = np.empty_like(m)
    back[np.ix_(perm, perm)] = m
    part = np.flatnonzero(np.arange(24) % 3 != 1)
    sub = jax.tree_util.tree_map(lambda a: a[part], sw)
    m_sub = np.asarray(llt_jax.lifetime_matrix(sub, 800.0, ellipse_terms=k))
    pairs = np.argwhere(np.triu(np.isfinite(full) & (full > 0), 1))
    got = np.asarray(llt_jax.lifetime_pairs(sw, pairs[::-1, ::-1], 800.0,
                                            ellipse_terms=k))[::-1]
    return full, [(back, full), (m_sub, full[np.ix_(part, part)]),
                  (got, full[pairs[:, 0], pairs[:, 1]])]


@pytest.mark.slow
def test_pair_bits_do_not_depend_on_order_labels_or_swarm_size():
    sw = llt_jax.standard_swarm(24, key=11, comm_range=800.0, neighbours=10)
    full, runs = _relabelled(sw, None)
    assert np.isfinite(full).sum() > 60
    for got, want in runs:
        np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_pair_bits_with_ellipses_agree_to_a_few_ulps():
    # the per-round compiled form depends on the other lanes' kinds (README): the bound
    sw = llt_jax.standard_swarm(24, key=11, comm_range=800.0, neighbours=10,
                                ellipse_fraction=0.4)
    assert (np.asarray(sw.ellipse.semi_major) > 0).sum() >= 4
    full, runs = _relabelled(sw, llt_jax.swarm_terms(sw))    # one K for the swarm and its part
    for got, want in runs:
        np.testing.assert_array_equal(np.isfinite(got), np.isfinite(want))
        fin = np.isfinite(want)
        assert np.all(np.abs(got[fin] - want[fin]) <= 1e-12 * np.maximum(1.0, want[fin]))
