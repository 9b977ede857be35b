"""llt_jax.engine.pair: the lanes' scalar motion against the reference motion.

``state_at`` (relative position, both horizontal velocities, the anchors an ellipse
carries) for every pair kind at random times, against positions of :mod:`reference` /
:mod:`ellipse_reference` and their central differences; ``initial_state`` is the state
at t = 0; ``distance_rate`` is the derivative of the sampled distance.
"""

import jax
import jax.numpy as jnp
import numpy as np

import ellipse_reference as er
import engine_cases as cases
from llt_jax.engine.pair import distance_rate, initial_state, pair_of, state_at

jax.config.update("jax_enable_x64", True)

DT = 1e-4    # s, central differences of the reference positions


@jax.jit
def states(table, t):
    i = jnp.arange(0, table.shape[1], 2)
    c = pair_of(table, i, i + 1, jnp.inf)
    s = state_at(c, t)
    return s, initial_state(c), state_at(c, jnp.zeros_like(t)), distance_rate(s, c)


def test_state_at_matches_reference_motion():
    rng = np.random.default_rng(2)
    pairs = [cases.random_pair(rng, kind) for kind in cases.KINDS for _ in range(6)]
    t = rng.uniform(0.0, 900.0, len(pairs))
    s, s0, at0, (d, rate) = states(cases.pair_table(pairs, 1e9), cases.padded(t))
    k = len(pairs)
    for e, (a, b) in enumerate(pairs):
        tt = t[e] + np.array([-DT, 0.0, DT])
        pa, pb = er.positions(a, tt), er.positions(b, tt)
        va, vb = (pa[2] - pa[0]) / (2 * DT), (pb[2] - pb[0]) / (2 * DT)
        got = np.array([s.dx[e], s.dy[e], s.dz[e]])
        np.testing.assert_allclose(got, pa[1] - pb[1], rtol=0, atol=1e-7)
        np.testing.assert_allclose([s.vix[e], s.viy[e], s.vjx[e], s.vjy[e]],
                                   [*va[:2], *vb[:2]], rtol=0, atol=1e-5)
        dd = np.linalg.norm(pa - pb, axis=1)
        np.testing.assert_allclose(float(d[e]), dd[1], rtol=0, atol=1e-7)
        np.testing.assert_allclose(float(rate[e]), (dd[2] - dd[0]) / (2 * DT), atol=1e-5)
        for u, p, ox, oy in ((a, pa[1], s.oix[e], s.oiy[e]), (b, pb[1], s.ojx[e], s.ojy[e])):
            # the anchor: from the UAV to the centre of its ellipse or circle, 0 straight
            straight = not er.is_ellipse(u) and u["state"] == 0
            want = np.zeros(2) if straight else u["center"] - p[:2]
            np.testing.assert_allclose([ox, oy], want, rtol=0, atol=1e-7)
    for field in s0._fields:          # the state at 0, read off the constants
        np.testing.assert_allclose(np.asarray(getattr(s0, field))[:k],
                                   np.asarray(getattr(at0, field))[:k], rtol=0, atol=1e-9)


def _sums_of_series(hlo: str, terms: int) -> int:
    """How many computations of an optimised HLO module slice at least ``terms`` rows one
    by one: each is one evaluation of a K-term sum per lane (the coefficients are rows
    of the lane's table columns)."""
    blocks = hlo.split("\n\n")
    return sum(1 for b in blocks if b.count(" slice(") >= terms)


def test_series_summed_once_per_ellipse_side():
    """XLA copies cheap producers into every consumer's loop: a step's K-term sum feeds
    the position, velocity and anchor of a lane and was summed 7 times per ellipse side
    (a step of 32 lanes at K = 64 measured 12.7 us against 5.3 us with it summed once,
    AMD EPYC). orbit_point's divide by a traced 1 keeps it to one sum per side."""
    from llt_jax.engine.step import advance, initial_lane

    rng = np.random.default_rng(4)
    pairs = [cases.random_pair(rng, "EE") for _ in range(4)]
    table = cases.pair_table(pairs, 1e9)
    i = jnp.arange(0, table.shape[1], 2)

    def run(table):
        c = pair_of(table, i, i + 1, 1e9)
        return jax.lax.fori_loop(0, 8, lambda _, lane: advance(lane, c, 1e-2)[0],
                                 initial_lane(c)).t_lo

    hlo = jax.jit(run).lower(table).compile().as_text()
    assert _sums_of_series(hlo, cases.ELLIPSE_TERMS) == 2, "the series is summed more than " \
        "once per ellipse side and step"
