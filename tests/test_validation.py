"""Every field of every input checked (values, order, magnitudes the float format holds),
zero (never NaN) gradients for failed rows under jit, and front ends that say in one
sentence when they cannot run under jit.

Hostile values go through hypothesis: each call either raises a ValueError naming the
field, or answers with pairs i < j only, no duplicates, and lifetimes that match the
dense-sampling reference (tests/reference.py).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import reference as ref
import llt_jax
from llt_jax import (Swarm, link_intervals, plan_from_waypoints, plan_lifetimes,
                     standard_swarm)

R = 250.0


def line_plan(big=0.0):
    """Four UAVs flying east on parallel lines 100 m apart, offset by ``big`` m."""
    t = [np.array([0.0, 50.0, 100.0])] * 4
    p = [np.array([[big, 100.0 * k, 0], [big + 400, 100.0 * k + 30 * k, 0],
                   [big + 900, 100.0 * k, 0]]) for k in range(4)]
    return plan_from_waypoints(t, p, 100.0)


# --------------------------------------------------------------------------- plans

def test_nan_inside_plan_start_is_named():
    plan = line_plan()
    bad = plan._replace(start=plan.start.at[2, 1].set(jnp.nan))
    for call in (lambda: link_intervals(bad, R), lambda: plan_lifetimes(bad, R),
                 lambda: llt_jax.plan_positions(bad, 1.0)):
        with pytest.raises(ValueError, match=r"plan.start: UAV 2 segment 1: expected a finite "
                                             r"start time .*got nan"):
            call()
    back = plan._replace(start=plan.start.at[1, 1].set(-5.0))
    with pytest.raises(ValueError, match=r"plan.start: UAV 1 segment 1: expected start times "
                                         r"in non-decreasing order, got -5.0 after 0.0"):
        link_intervals(back, R)
    gap = plan._replace(start=plan.start.at[0, 1].set(jnp.inf))      # padding, then a time
    with pytest.raises(ValueError, match=r"plan.start: UAV 0 segment 2"):
        link_intervals(gap, R)
    neg = plan._replace(segments=plan.segments._replace(
        speed=plan.segments.speed.at[3, 0].set(-1.0)))
    with pytest.raises(ValueError, match=r"plan.segments.speed: UAV 3 segment 0: expected a "
                                         r"speed >= 0"):
        plan_lifetimes(neg, R)


def test_huge_coordinates_are_refused_and_the_bound_itself_works():
    with pytest.raises(ValueError, match=r"segments.position: .*expected \|value\| <= 1e\+15 m"):
        link_intervals(line_plan(1e200), R)
    near = link_intervals(line_plan(9e14), R)    # within the float64 bound: a real answer
    base = link_intervals(line_plan(), R)
    assert np.all(near.i < near.j)
    assert len(set(zip(near.i, near.j, near.up))) == near.i.size
    np.testing.assert_array_equal(np.c_[near.i, near.j], np.c_[base.i, base.j])
    # positions are held to 0.125 m at 9e14 m: the times move by about that over 30 m/s
    np.testing.assert_allclose(near.up, base.up, atol=0.05)
    np.testing.assert_allclose(near.down, base.down, atol=0.05)


@pytest.mark.parametrize("kwargs, words", [
    (dict(ellipse_fraction=-0.5), r"ellipse_fraction: expected a finite number in \[0, 1\]"),
    (dict(ellipse_fraction=math.nan), r"ellipse_fraction: .*got nan"),
    (dict(straight_fraction=1.5), r"straight_fraction: "),
    (dict(comm_range=math.inf), r"comm_range: expected a finite number > 0 m"),
    (dict(neighbours=0.0), r"neighbours: "),
    (dict(speed=(-1.0, 3.0)), r"speed\[0\]: "),
    (dict(speed=(30.0, 10.0)), r"speed: expected low <= high"),
    (dict(radius=(0.0, 10.0)), r"radius\[0\]: "),
    (dict(altitude=(0.0, 1e300)), r"altitude\[1\]: .*\|value\| <= 1e\+15"),
    (dict(climb_rate=-2.0), r"climb_rate: "),
    (dict(axis_ratio=(0.5, 1.5)), r"axis_ratio\[1\]: "),
])
def test_standard_swarm_arguments_are_checked(kwargs, words):
    with pytest.raises(ValueError, match=words):
        standard_swarm(8, **kwargs)


def test_ranges_and_horizons_the_float_format_cannot_hold():
    sw = standard_swarm(8, key=2)
    with pytest.raises(ValueError, match=r"^comm_range: expected \|value\| <= 1e\+15 m"):
        llt_jax.lifetime_matrix(sw, 1e300)
    with pytest.raises(ValueError, match=r"^horizon: expected \|value\| <= 1e\+15 s"):
        llt_jax.lifetime_matrix(sw, 800.0, 1e20)
    with pytest.raises(ValueError, match=r"swarm.position: UAV 3: expected \|value\| <= 1e\+15"):
        llt_jax.lifetime_matrix(sw._replace(position=sw.position.at[3, 0].set(1e16)), 800.0)


def test_float32_bound(float32):
    pos = np.array([[0.0, 0.0, 100.0], [2e6, 0.0, 100.0]])
    with pytest.raises(ValueError, match=r"position: UAV 1: expected \|value\| <= 1e\+06 m "
                                         r"\(the float32 spacing there is 0.062 m; shift the "
                                         r"origin; compute in float64\)"):
        Swarm.create(pos, np.zeros(2), np.full(2, 10.0))


# --------------------------------------------------------------------------- gradients under jit

def _finite_sum(swarm, k):
    m, s = llt_jax.lifetime_matrix(swarm, 800.0, 600.0, ellipse_terms=k, on_failure="ignore",
                                   return_status=True)
    return jnp.sum(jnp.where(jnp.isfinite(m) & (s == 0), m, 0.0))


@pytest.fixture(scope="module")
def ellipse_swarm():
    sw = standard_swarm(16, key=3, comm_range=800.0, neighbours=8, ellipse_fraction=0.4)
    return sw, llt_jax.swarm_terms(sw)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["semi_minor", "heading"])
def test_bad_row_gradients_are_zero_under_jit(ellipse_swarm, which):
    sw, k = ellipse_swarm
    row = int(np.flatnonzero(np.asarray(sw.ellipse.semi_major) > 0)[0])
    if which == "semi_minor":      # an optimiser step too far
        bad = sw._replace(ellipse=sw.ellipse._replace(
            semi_minor=sw.ellipse.semi_minor.at[row].set(-3.0)))
    else:
        bad = sw._replace(heading=sw.heading.at[row].set(jnp.nan))
    grad = jax.jit(jax.grad(_finite_sum, argnums=0), static_argnums=1)
    g = grad(bad, k)
    for leaf in jax.tree_util.tree_leaves(g):
        assert np.all(np.isfinite(np.asarray(leaf)))
    keep = np.flatnonzero(np.arange(16) != row)
    for leaf in jax.tree_util.tree_leaves(g):
        assert np.all(np.asarray(leaf)[row] == 0.0)
    # the other rows: the gradient of the swarm without the bad row (same pairs, same K)
    sub = jax.tree_util.tree_map(lambda a: a[keep], sw)
    want = jax.grad(_finite_sum)(sub, k)
    for got, exp in zip(jax.tree_util.tree_leaves(g), jax.tree_util.tree_leaves(want)):
        np.testing.assert_allclose(np.asarray(got)[keep], np.asarray(exp), rtol=1e-9,
                                   atol=1e-9)
    # and the largest entry against central differences on the swarm without the bad row
    s_u = int(np.argmax(np.abs(np.asarray(g.position)[keep, 0])))
    h = 1e-3

    def shifted(dx):
        return float(_finite_sum(sub._replace(position=sub.position.at[s_u, 0].add(dx)), k))
    fd = (shifted(h) - shifted(-h)) / (2 * h)
    assert abs(float(g.position[keep[s_u], 0]) - fd) <= 1e-4 * max(1.0, abs(fd))


# --------------------------------------------------------------------------- jit front ends

def test_host_front_ends_say_so_under_jit(ellipse_swarm):
    sw, _ = ellipse_swarm
    pairs = np.array([[0, 1]])
    calls = {
        "lifetime_links": lambda s: llt_jax.lifetime_links(s, 800.0)[1].sum(),
        "lifetime_pairs_sharded": lambda s: llt_jax.lifetime_pairs_sharded(s, pairs, 800.0),
        "lifetime_links_distributed": lambda s: llt_jax.lifetime_links_distributed(s, 800.0)[1],
        "linked_pairs": lambda s: llt_jax.linked_pairs(s, 800.0),
    }
    for name, f in calls.items():
        with pytest.raises(TypeError, match=rf"^{name} needs concrete arrays \(.*\); under jit "
                                            r"use lifetime_pairs"):
            jax.jit(f)(sw)


@pytest.mark.slow
def test_jit_over_a_closure_holding_a_swarm_with_ellipses(ellipse_swarm):
    sw, _ = ellipse_swarm
    eager = np.asarray(llt_jax.lifetime_matrix(sw, 800.0))
    # axes concrete in the closure, positions traced: K is read off the axes
    got = jax.jit(lambda x: llt_jax.lifetime_matrix(sw._replace(position=x), 800.0))(sw.position)
    np.testing.assert_array_equal(np.asarray(got), eager)
    # axes traced: one sentence saying what to pass
    with pytest.raises(ValueError, match=r"pass ellipse_terms=K \(K = llt_jax.swarm_terms"):
        jax.jit(lambda s: llt_jax.lifetime_matrix(s, 800.0))(sw)


def test_too_thin_ellipse_says_what_helps():
    s = Swarm.from_hello(np.array([[500.0, 0, 100], [0, 0, 100]]), ["ccw", "straight"],
                         np.zeros((2, 2)), np.array([500.0, 1.0]), np.array([20.0, 10.0]),
                         np.zeros(2), semi_minor=np.array([5.0, np.nan]))
    with pytest.raises(ValueError) as e:
        llt_jax.lifetime_matrix(s, 800.0)
    msg = str(e.value)
    assert "tol does not change this" in msg and "ellipse_terms=K" in msg and "arcs" in msg
    limit = float(msg.split("b/a >= about ")[1].split()[0])
    # the stated limit fits: (4/pi^2) (a/b)^2 ln(a / 1e-8 m) terms at b/a = limit
    assert (4 / math.pi ** 2) * math.log(500 / 1e-8) / limit ** 2 <= 1024 * 1.01


# --------------------------------------------------------------------------- hostile values

HOSTILE = [math.nan, math.inf, -math.inf, 1e200, -1e16, -1.0, 0.0, 3.5]
FIELDS = ["position", "heading", "speed", "curvature", "climb_rate"]


def _straight_swarm():
    pos = np.array([[0.0, 0.0, 100.0], [150.0, 40.0, 110.0], [60.0, 200.0, 90.0],
                    [900.0, 0.0, 100.0]])
    return dict(position=pos, heading=np.array([0.3, 2.0, -1.2, 0.0]),
                speed=np.array([12.0, 20.0, 8.0, 5.0]), curvature=np.zeros(4),
                climb_rate=np.array([0.0, 1.0, -0.5, 0.0]))


@given(field=st.sampled_from(FIELDS), row=st.integers(0, 3), value=st.sampled_from(HOSTILE))
def test_hostile_swarm_values(field, row, value):
    f = _straight_swarm()
    if field == "position":
        f[field][row, 1] = value
    else:
        f[field][row] = value
    sw = Swarm(*(jnp.asarray(f[k]) for k in FIELDS))
    try:
        pairs, llt = llt_jax.lifetime_links(sw, R, 120.0)
    except ValueError as e:
        assert str(e).startswith(f"swarm.{field}: UAV {row}: expected"), e
        return
    pairs, llt = np.asarray(pairs), np.asarray(llt)
    assert np.all(pairs[:, 0] < pairs[:, 1])
    assert len({tuple(p) for p in pairs}) == len(pairs)
    uavs = [ref.uav(f["position"][k], 0, f["speed"][k], heading=f["heading"][k],
                    climb_rate=f["climb_rate"][k]) if f["curvature"][k] == 0 else None
            for k in range(4)]
    for (a, b), t in zip(pairs, llt):
        if uavs[a] is not None and uavs[b] is not None:
            want = ref.straight_pair_break(uavs[a], uavs[b], R)
            want = math.inf if want > 120.0 else want
            assert (math.isinf(want) and math.isinf(t)) or abs(t - want) < 1e-6, (a, b, t, want)


@given(row=st.integers(0, 3), col=st.integers(1, 2),
       value=st.sampled_from([math.nan, -math.inf, -10.0, 1e200, 200.0, 25.0]))
def test_hostile_plan_start_times(row, col, value):
    plan = line_plan()
    bad = plan._replace(start=plan.start.at[row, col].set(value))
    try:
        li = link_intervals(bad, R)
    except ValueError as e:
        assert str(e).startswith(f"plan.start: UAV {row} segment "), e
        return
    assert np.all(li.i < li.j)
    # intervals of one pair are disjoint and in order: no duplicates
    for a, b in set(zip(li.i, li.j)):
        sel = (li.i == a) & (li.j == b)
        up, down = li.up[sel], li.down[sel]
        assert np.all(up <= down) and np.all(down[:-1] <= up[1:])
    # dense sampling of the plan's own positions agrees with every interval's inside (not
    # at t = end, where a moved start time can leave a jump to the last hold)
    t = np.linspace(0.0, 100.0, 2001)[:-1]
    p = np.asarray(llt_jax.plan_positions(bad, t))
    for a, b in ((0, 1), (1, 2), (2, 3)):
        d = np.linalg.norm(p[:, a] - p[:, b], axis=-1)
        sel = (li.i == a) & (li.j == b)
        inside = np.zeros(t.shape, bool)
        for u, w in zip(li.up[sel], li.down[sel]):
            inside |= (t > u + 1e-6) & (t < w - 1e-6)
        edge = np.zeros(t.shape, bool)
        for u in np.r_[li.up[sel], li.down[sel]]:
            edge |= np.abs(t - u) <= 1e-6
        assert np.all((d < R)[inside]) and np.all((d >= R - 1e-6)[~inside & ~edge])


@given(value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10),
                       st.booleans(), st.text(max_size=3), st.none()),
       low=st.sampled_from([-np.inf, 0.0, 1.0]), low_open=st.booleans(),
       high=st.sampled_from([np.inf, 2.0]), allow_inf=st.booleans())
def test_check_number_takes_exactly_the_stated_numbers(value, low, low_open, high, allow_inf):
    """The one scalar check: a value comes back as the same float exactly when it is a
    real number (no bool, text or None) inside the stated interval, finite unless inf is
    allowed and within the magnitude limit; otherwise the error names the argument and
    says what was expected."""
    from llt_jax.limits import check_number, max_magnitude
    real = isinstance(value, (int, float)) and not isinstance(value, bool)
    x = float(value) if real else math.nan
    inside = (x > low if low_open else x >= low) and x <= high
    finite_ok = math.isfinite(x) and abs(x) <= max_magnitude(np.float64)
    want_ok = real and inside and (finite_ok or (allow_inf and x == math.inf))
    try:
        got = check_number("arg", value, low=low, high=high, low_open=low_open,
                           allow_inf=allow_inf, unit="s")
    except ValueError as e:
        assert not want_ok, (value, e)
        assert str(e).startswith("arg: expected "), e
        return
    assert want_ok and got == x, (value, got)


def _scalar_calls():
    """(name, call taking the bad value) of scalar arguments the front ends check with
    the one scalar check before any computation."""
    plan = line_plan()
    sw = llt_jax.standard_swarm(4, key=0)
    fix = np.zeros((2, 3))
    return [
        ("horizon", lambda v: llt_jax.let_matrix(sw, 800.0, horizon=v)),
        ("hello_interval", lambda v: llt_jax.plan_links(plan, 800.0, hello_interval=v)),
        ("hello_interval", lambda v: llt_jax.route_study(plan, 800.0, [[0, 3]],
                                                         hello_interval=v)),
        ("window", lambda v: link_intervals(plan, 800.0, window=v)),
        ("max_chord_error", lambda v: llt_jax.plan_waypoints(plan, max_chord_error=v)),
        ("collinear_tol", lambda v: llt_jax.estimate_swarm(fix, fix + 1, fix + 2, 1.0,
                                                           collinear_tol=v)),
        ("duration", lambda v: llt_jax.smooth_turn_plan(jax.random.key(0), 2, v)),
    ]


@pytest.mark.parametrize("value", [math.nan, -math.inf, -1.0, "ten", True, None])
def test_bad_scalar_arguments_are_named(value):
    for name, call in _scalar_calls():
        if value is None and name == "window":
            continue                     # None is link_intervals' default window
        with pytest.raises(ValueError, match=rf"^{name}: expected a"):
            call(value)
            raise AssertionError(f"{name}={value!r} was accepted")
