"""llt_jax.engine.bounds.orbit_reach / orbit_bound: the one-off "never out of range"
certificate of two UAVs on closed orbits, against independent references.

* reach: the largest horizontal distance over every pair of phases, sampled densely on
  a (theta_i, theta_j) grid of both reference orbits (circles in centre/angle form,
  ellipses c + a cos E u + b sin E v): the certified value is never below it (float64
  and a float32 table) and within a few metres of it;
* lifetime_matrix on mixed swarms of nearby orbits against the dense-sampling
  reference (:func:`ellipse_reference.first_crossings`): every lifetime agrees, the
  certified pairs are truly never out of range, and they cost no distance evaluation
  where the step bounds alone would have stepped.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ellipse_reference as er
import engine_cases as cases
import reference as ref
from engine_cases import engine_swarm
from llt_jax import lifetime_matrix
from llt_jax.engine.bounds import orbit_bound, orbit_reach, step_bound
from llt_jax.engine.pair import initial_state, pair_of

jax.config.update("jax_enable_x64", True)

PHASES = 720         # samples per orbit of the dense (theta_i, theta_j) grid
R, H, N = 800.0, 600.0, 15
THINNEST = 0.4      # b/a of the thinnest ellipse drawn here
TERMS = cases.terms_for(THINNEST)


def orbit_points(u, k=PHASES):
    """(k, 2) points of a reference UAV's closed orbit (its circle or ellipse)."""
    th = np.arange(k) * (2 * np.pi / k)
    if er.is_ellipse(u):
        c, s = np.cos(u["psi"]), np.sin(u["psi"])
        x, y = u["a"] * np.cos(th), u["b"] * np.sin(th)
        return np.asarray(u["center"]) + np.c_[c * x - s * y, s * x + c * y]
    return np.asarray(u["center"]) + u["radius"] * np.c_[np.cos(th), np.sin(th)]


def sampled_reach(a, b):
    """Largest sampled horizontal distance between a point of a's orbit and one of b's."""
    p, q = orbit_points(a), orbit_points(b)
    return float(np.sqrt(((p[:, None, :] - q[None, :, :]) ** 2).sum(-1).max()))


@jax.jit
def reach_of(table):
    i = jnp.arange(0, table.shape[1], 2)
    c = pair_of(table, i, i + 1, H)
    reach, closed = orbit_reach(c)
    return reach, closed, orbit_bound(c, c.r), step_bound(initial_state(c), c, c.r)


def closed_pair(rng, kind):
    """Two orbits ("EE", "EA", "AA") with centres within 500 m, thin ellipses included."""
    p = np.array([0.0, 0.0, 200.0])
    q = p + np.append(rng.uniform(-500, 500, 2), 0.0)
    make = {"E": lambda p: cases.ellipse(rng, p, thinnest=THINNEST),
            "A": lambda p: cases.arc(rng, p)}
    return make[kind[0]](p), make[kind[1]](q)


@given(st.integers(0, 2 ** 32 - 1))
def test_reach_bounds_the_sampled_maximum(seed):
    rng = np.random.default_rng(seed)
    pairs = [closed_pair(rng, k) for k in ("EE", "EA", "AE", "AA")]
    table = cases.pair_table(pairs, R, terms=TERMS)
    for dtype, tight in ((jnp.float64, 3.0), (jnp.float32, 3.1)):
        reach, closed, _, _ = (np.asarray(v) for v in reach_of(table.astype(dtype)))
        for k, (a, b) in enumerate(pairs):
            want = sampled_reach(a, b)
            assert closed[k]
            # rounding of the float32 table's inputs (1e-4 m) is inside the margin
            assert reach[k] >= want, (dtype, k, reach[k], want)
            assert reach[k] <= want + tight, (dtype, k, reach[k], want)


def test_open_orbits_are_not_closed():
    rng = np.random.default_rng(3)
    p = np.array([0.0, 0.0, 200.0])
    pairs = [(cases.straight(rng, p), cases.ellipse(rng, p)),
             (cases.ellipse(rng, p), cases.straight(rng, p, speed=0.0)),
             (cases.arc(rng, p), cases.straight(rng, p))]
    table = cases.pair_table(pairs, 1e6, terms=TERMS)
    _, closed, never, _ = (np.asarray(v) for v in reach_of(table))
    assert not np.any(closed[:3]) and not np.any(never[:3])


def test_climb_limits_the_certificate():
    """Same orbits, climbs apart: the vertical separation at the horizon decides."""
    a, b = closed_pair(np.random.default_rng(5), "EE")
    far = sampled_reach(a, b)
    r = far + 50.0
    # the certified reach lies in [far, far + 3]: room for |dz(H)| in [lo, hi]
    lo, hi = math.sqrt(r * r - (far + 3.0) ** 2), math.sqrt(r * r - far * far)
    pairs = [(a, dict(b, altitude=a["altitude"], climb=a["climb"] + dz / H))
             for dz in (0.0, 0.5 * lo, -0.5 * lo, 1.5 * hi)]
    _, _, never, _ = (np.asarray(v) for v in reach_of(cases.pair_table(pairs, r, terms=TERMS)))
    assert list(never[:4]) == [True, True, True, False]


# --------------------------------------------------------------------------- lifetimes

def nearby_orbits(seed):
    """N UAVs: ellipses (b/a 0.4-0.95) and circles with centres in a 500 m box, so that
    many pairs' discs of radius a reach past the range while the orbits stay within it;
    three straights; a few equal climbs."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(8):
        a = rng.uniform(150.0, 400.0)
        out.append(er.ellipse_uav(rng.uniform(0.0, 500.0, 2), a, a * rng.uniform(THINNEST, 0.95),
                                  rng.uniform(-math.pi, math.pi), int(rng.choice([-1, 1])),
                                  rng.uniform(10.0, 40.0), rng.uniform(-math.pi, math.pi),
                                  rng.uniform(150.0, 250.0), 0.3 if k < 2 else 0.0))
    for _ in range(4):
        p = (*rng.uniform(0.0, 500.0, 2), rng.uniform(150.0, 250.0))
        rad, th = rng.uniform(80.0, 350.0), rng.uniform(-math.pi, math.pi)
        out.append(ref.uav(p, int(rng.choice([-1, 1])), rng.uniform(10.0, 40.0),
                           center=(p[0] - rad * math.cos(th), p[1] - rad * math.sin(th)),
                           radius=rad))
    for _ in range(3):
        p = (*rng.uniform(0.0, 500.0, 2), rng.uniform(150.0, 250.0))
        out.append(ref.uav(p, 0, rng.uniform(10.0, 40.0), heading=rng.uniform(-math.pi, math.pi)))
    return [out[k] for k in rng.permutation(len(out))]


def pair_values(uavs, pairs, terms):
    """(certified, first step) of each pair of ``uavs``: :func:`orbit_bound` and the step
    bounds' first step from t = 0 (without the certificate: +inf only from the disc
    bound), in tables of up to BATCH pairs."""
    out = []
    for k in range(0, len(pairs), cases.BATCH):
        chunk = pairs[k:k + cases.BATCH]
        v = reach_of(cases.pair_table([(uavs[i], uavs[j]) for i, j in chunk], R, terms=terms))
        out.append(np.stack([np.asarray(v[2])[:len(chunk)], np.asarray(v[3])[:len(chunk)]]))
    certified, first = np.concatenate(out, axis=1)
    return certified.astype(bool), first


@pytest.mark.parametrize("seed", [0, 1])
def test_lifetimes_with_certified_pairs(seed):
    uavs = nearby_orbits(seed)
    swarm = engine_swarm(uavs)
    terms = TERMS
    llt, evals = (np.asarray(v) for v in lifetime_matrix(
        swarm, R, H, ellipse_terms=terms, return_evaluations=True, capacity=N * (N - 1) // 2))
    crossings = er.first_crossings(uavs, R, H)
    certified, first = pair_values(uavs, list(crossings), terms)
    saved = checked = 0
    for k, ((i, j), c) in enumerate(crossings.items()):
        got = llt[i, j]
        if c.time == 0:
            assert got == 0, (i, j, got)
            continue
        if certified[k]:
            # truly never out of range: the dense reference stays below r, with room
            assert math.isinf(c.time) and c.peak < 0, (i, j, c)
            assert math.isinf(got) and evals[i, j] == 0, (i, j, got, evals[i, j])
            saved += first[k] < H     # the step bounds alone would have stepped on
            continue
        assert evals[i, j] >= 1, (i, j)
        if abs(c.peak) < 0.05 or (math.isfinite(c.time) and abs(c.rate) < 0.05):
            continue                  # a graze the reference cannot resolve to 1e-6 s
        checked += 1
        if math.isinf(c.time):
            assert math.isinf(got), (i, j, got, c)
        else:
            assert abs(got - c.time) <= 1e-6, (i, j, got, c)
    assert saved >= 3 and checked >= 20, (saved, checked)
