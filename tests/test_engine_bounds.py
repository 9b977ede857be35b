"""llt_jax.engine.bounds: every certified step is an upper bound on the true distance.

The true distance comes from the reference motions (:mod:`reference`: arcs in
centre/angle form; :mod:`ellipse_reference`: ellipses walked by arc length with SciPy's
elliptic integrals), sampled densely on [t0, t0 + h] from a state at t0: no sample may
exceed L. The roots of :func:`quadratic_interval` are checked against ``numpy.roots``
and, where the textbook formula cancels, against mpmath at 50 digits.
"""

import math

import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import ellipse_reference as er
import engine_cases as cases
import reference as ref
from llt_jax.engine.bounds import arc_bound, quadratic_interval, step_bound
from llt_jax.engine.pair import pair_of, state_at

jax.config.update("jax_enable_x64", True)

INF_WINDOW = 3000.0    # s sampled after a step of +inf
SAMPLES = 4001




@jax.jit
def bounds_at(table, L, t0):
    """Pairs (2k, 2k + 1) of a UAV table at times t0 (P,) and levels L (P,): the engine's
    distance and its bounds (plain and the arc/disc bound alone; without ellipse rows
    also with arcs, by a Python and by a traced flag, which must agree)."""
    i = jnp.arange(0, table.shape[1], 2)
    c = pair_of(table, i, i + 1, jnp.inf)
    s = state_at(c, t0)
    out = dict(d=jnp.sqrt(s.dx ** 2 + s.dy ** 2 + s.dz ** 2), plain=step_bound(s, c, L),
               arc=arc_bound(s, c, L))
    if c.oi is None:
        out.update(arcs=step_bound(s, c, L, True), traced=step_bound(s, c, L, jnp.asarray(True)))
    return out


def evaluate(pairs, t0, L, axes=True, terms=cases.ELLIPSE_TERMS):
    """:func:`bounds_at` on up to BATCH pairs."""
    out = bounds_at(cases.pair_table(pairs, 1e9, axes, terms), cases.padded(L),
                    cases.padded(t0))
    return {name: np.asarray(v)[:len(pairs)] for name, v in out.items()}


def sampled_max(a, b, t0, h):
    """Largest reference distance on [t0, t0 + h] (or INF_WINDOW s when h = inf)."""
    t = t0 + np.linspace(0.0, INF_WINDOW if math.isinf(h) else h, SAMPLES)
    return float(er.distance(a, b, t).max())


def slack(a, b, L):
    """Rounding allowed above L: the series' 1e-8 m position error on an ellipse."""
    return 1e-12 * L + (2e-7 if er.is_ellipse(a) or er.is_ellipse(b) else 1e-9)


def check_upper(pairs, t0, L, v):
    """Every bound of every pair holds on its sampled window; returns how many were
    finite and positive (so that a caller can see the check had something to check)."""
    informative = 0
    names = [k for k in ("plain", "arcs", "arc") if k in v]
    for k, (a, b) in enumerate(pairs):
        d0 = float(er.distance(a, b, [t0[k]])[0])
        assert abs(v["d"][k] - d0) < 1e-6, (k, v["d"][k], d0)     # same motion, same state
        first = (L[k] - d0) / (er.speed_bound(a) + er.speed_bound(b))
        assert v["plain"][k] >= first * (1 - 1e-12), (k, v["plain"][k], first)
        if "arcs" in v:
            assert v["arcs"][k] == max(v["plain"][k], v["arc"][k])
            assert v["traced"][k] == v["arcs"][k]
        for name in names:
            h = float(v[name][k])
            assert h >= 0, (k, name, h)
            top = sampled_max(a, b, t0[k], h)
            assert top <= L[k] + slack(a, b, L[k]), (k, name, h, top - L[k], a, b)
            informative += 0 < h < math.inf
    return informative


def random_pairs(seed, kinds, per_kind, thinnest=cases.THINNEST):
    rng = np.random.default_rng(seed)
    pairs = [cases.random_pair(rng, kind, spread=rng.uniform(30.0, 700.0), thinnest=thinnest)
             for kind in kinds for _ in range(per_kind)]
    t0 = rng.uniform(0.0, 200.0, len(pairs))
    d0 = np.array([er.distance(a, b, [t])[0] for (a, b), t in zip(pairs, t0)])
    return pairs, t0, d0 + rng.uniform(1.0, 500.0, len(pairs))


@pytest.mark.parametrize("kinds,axes", [(cases.KINDS, True),
                                        (("SS", "SH", "AS", "AA", "AA="), False)])
def test_bounds_are_upper_bounds(kinds, axes):
    pairs, t0, L = random_pairs(1 + axes, kinds, 6)
    assert check_upper(pairs, t0, L, evaluate(pairs, t0, L, axes)) >= len(pairs)


@pytest.mark.slow
def test_bounds_hold_for_thin_ellipses():
    """Ellipses down to b/a = 0.3 (acceleration bound V^2 a / b^2 up to 11 V^2 / a)."""
    pairs, t0, L = random_pairs(4, ("ES", "EA", "EE"), 20, thinnest=0.3)
    out = evaluate(pairs, t0, L, terms=cases.terms_for(0.3))
    assert check_upper(pairs, t0, L, out) >= len(pairs)


def test_straight_pairs_are_exact():
    """Two straight UAVs: the second-order bound is the exact time |D| reaches L."""
    pairs, t0, L = random_pairs(5, ("SS", "SH"), 8)
    h = evaluate(pairs, t0, L, axes=False)["plain"]
    for k, (a, b) in enumerate(pairs):
        want = ref.straight_pair_break(er.advanced(a, t0[k]), er.advanced(b, t0[k]), L[k])
        assert abs(h[k] - want) <= 1e-10 * max(want, 1.0), (k, h[k], want)


def test_pairs_circling_within_range_never_reach_it():
    """Circles (or ellipses) whose discs stay within L, both at one height: +inf at once;
    one turn rate with a small relative circle: +inf even for circles far larger than L."""
    rng = np.random.default_rng(7)
    p = np.array([0.0, 0.0, 150.0])
    pairs = [
        (cases.arc(rng, p, 1, 20.0, 150.0), cases.arc(rng, p + [200, 50, 0], -1, 30.0, 100.0)),
        (cases.arc(rng, p, -1, 25.0, 120.0), cases.straight(rng, p + [30, 0, 0], 0.0)),
        # one rate, one phase: D is constant although each circle is 2 km across
        (cases.arc(rng, p, 1, 30.0, 1000.0, angle=0.3),
         cases.arc(rng, p + [80, -40, 20], 1, 30.0, 1000.0, angle=0.3)),
        (er.ellipse_uav((0.0, 0.0), 200.0, 120.0, 0.4, 1, 25.0, 1.0, 150.0),
         er.ellipse_uav((150.0, 40.0), 150.0, 90.0, -1.0, -1, 35.0, 2.0, 150.0)),
    ]
    L = np.array([800.0, 300.0, 300.0, 800.0])
    t0 = np.array([0.0, 12.0, 40.0, 7.5])
    out = evaluate(pairs, t0, L)
    assert np.all(np.isinf(out["plain"])), out["plain"]
    check_upper(pairs, t0, L, out)


@given(kind=st.sampled_from(cases.KINDS), seed=st.integers(0, 2 ** 31 - 1),
       spread=st.floats(5.0, 1500.0), margin=st.floats(0.01, 600.0), t0=st.floats(0.0, 600.0))
def test_bound_property(kind, seed, spread, margin, t0):
    a, b = cases.random_pair(np.random.default_rng(seed), kind, spread)
    L = float(er.distance(a, b, [t0])[0]) + margin
    check_upper([(a, b)], [t0], [L], evaluate([(a, b)], [t0], [L]))


# --------------------------------------------------------------------------- the quadratic

def interval(c2, c1, c0):
    lo, hi = quadratic_interval(jnp.float64(c2), jnp.float64(c1), jnp.float64(c0))
    return float(lo), float(hi)


def exact_roots(c2, c1, c0):
    """Roots of c2 h^2 + 2 c1 h + c0 at 50 digits (None when complex)."""
    with mpmath.workdps(50):
        c2, c1, c0 = mpmath.mpf(c2), mpmath.mpf(c1), mpmath.mpf(c0)
        disc = c1 * c1 - c2 * c0
        if disc < 0:
            return None
        sd = mpmath.sqrt(disc)
        return float((-c1 - sd) / c2), float((-c1 + sd) / c2)


def test_quadratic_interval_matches_numpy_roots():
    rng = np.random.default_rng(11)
    c2 = rng.uniform(0.1, 10.0, 400)
    c1, c0 = rng.uniform(-10.0, 10.0, (2, 400))
    lo, hi = (np.asarray(x) for x in quadratic_interval(c2, c1, c0))
    for k in range(400):
        roots = np.roots([c2[k], 2 * c1[k], c0[k]])
        if np.any(roots.imag != 0):
            assert (lo[k], hi[k]) == (math.inf, -math.inf)
        else:
            np.testing.assert_allclose([lo[k], hi[k]], np.sort(roots.real), rtol=1e-9,
                                       atol=1e-12)
    assert 50 < np.sum(np.isfinite(lo)) < 350      # both kinds drawn


@pytest.mark.parametrize("c2,c1,c0", [
    (1.0, 1e8, 1.0), (1.0, -1e8, 1.0), (1e-10, 3e4, -2.0), (1e-10, -3e4, -2.0),
    (2.5, 7e7, -3e-3), (1e6, 1e9, 1e-4), (4.0, -6e10, 9.0)])
def test_quadratic_interval_without_cancellation(c2, c1, c0):
    """|c1| >> sqrt(c2 c0): the textbook small root loses every digit; the engine's
    keeps them (each endpoint to a few ulps of the 50-digit root)."""
    lo, hi = interval(c2, c1, c0)
    want = exact_roots(c2, c1, c0)
    np.testing.assert_allclose([lo, hi], want, rtol=4e-16 * 4)
    textbook = (-c1 + math.sqrt(c1 * c1 - c2 * c0)) / c2 if c1 > 0 else \
        (-c1 - math.sqrt(c1 * c1 - c2 * c0)) / c2
    small = want[1] if c1 > 0 else want[0]
    assert abs(textbook - small) > 1e-6 * abs(small)      # the case does cancel


def test_quadratic_interval_constant_and_empty():
    assert interval(0.0, 0.0, -1.0) == (-math.inf, math.inf)
    assert interval(0.0, 0.0, 0.0) == (-math.inf, math.inf)
    assert interval(0.0, 0.0, 2.0) == (math.inf, -math.inf)
    assert interval(1.0, 0.0, 1.0) == (math.inf, -math.inf)     # no real root
    assert interval(1.0, 1.0, 1.0) == (-1.0, -1.0)              # double root


@given(e2=st.floats(-12, 12), e1=st.floats(-12, 12), e0=st.floats(-12, 12),
       s1=st.sampled_from([-1.0, 1.0]), s0=st.sampled_from([-1.0, 1.0]))
def test_quadratic_interval_property(e2, e1, e0, s1, s0):
    c2, c1, c0 = 10.0 ** e2, s1 * 10.0 ** e1, s0 * 10.0 ** e0
    disc = c1 * c1 - c2 * c0
    # a near-double root is ill-conditioned in any form: keep the discriminant clear of 0
    assume(abs(disc) > 1e-6 * (c1 * c1 + abs(c2 * c0)))
    lo, hi = interval(c2, c1, c0)
    want = exact_roots(c2, c1, c0)
    if want is None:
        assert (lo, hi) == (math.inf, -math.inf)
    else:
        np.testing.assert_allclose([lo, hi], want, rtol=1e-13)
