"""Random pairs for the engine module tests, as reference UAV dicts, and their engine swarm.

The UAVs are the dicts of :mod:`reference` (arcs and straights, centre/angle form) and
:mod:`ellipse_reference` (orbits walked by arc length), so that positions sampled from
them are an independent float64 reference for the engine's motion. :func:`engine_swarm`
is the one conversion to a :class:`~llt_jax.Swarm` the tests use.
"""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

import ellipse_reference as er
import reference as ref
from llt_jax import Ellipse, Swarm
from llt_jax.ellipse import ellipse_swarm, orbit_rows, swarm_terms
from llt_jax.engine.pair import uav_table
from llt_jax.motion import kinematics
from llt_jax.swarm import EllipseAxes

#: Pair kinds: S straight, H hovering (V = 0), A arc, E ellipse; "AA=" two arcs with
#: one turn rate (same speed, radius and direction).
KINDS = ("SS", "SH", "AS", "AA", "AA=", "ES", "EA", "EE")


def engine_swarm(uavs, axes=True):
    """Engine swarm: the ellipse rows from Ellipse.create + ellipse_swarm, the arc and
    straight rows from the reference's engine fields (axes 0). ``axes=False`` (no
    ellipse among ``uavs``): a swarm without :class:`EllipseAxes` at all."""
    n = len(uavs)
    ell = [k for k, u in enumerate(uavs) if er.is_ellipse(u)]
    other = [k for k in range(n) if k not in ell]
    cols = {f: np.zeros(n) for f in ("heading", "speed", "curvature", "climb_rate")}
    position, ax = np.zeros((n, 3)), np.zeros((3, n))
    if ell:
        os_ = [uavs[k] for k in ell]
        e = Ellipse.create(np.array([o["center"] for o in os_]),
                           *[[o[f] for o in os_] for f in ("a", "b", "psi", "direction",
                                                            "speed", "phase", "altitude",
                                                            "climb")])
        s = ellipse_swarm(e)
        position[ell] = np.asarray(s.position)
        for f in cols:
            cols[f][ell] = np.asarray(getattr(s, f))
        ax[:, ell] = np.asarray(s.ellipse)
    if other:
        f = ref.to_engine_fields([uavs[k] for k in other])
        position[other] = f["position"]
        for name in cols:
            cols[name][other] = f[name]
    if not axes and ell:
        raise ValueError("axes=False needs a swarm without ellipses")
    return Swarm.create(position, cols["heading"], cols["speed"], cols["curvature"],
                        cols["climb_rate"], ellipse=EllipseAxes(*ax) if axes else None)


def straight(rng, p, speed=None, climb=0.0):
    v = rng.uniform(5.0, 40.0) if speed is None else speed
    return ref.uav(p, 0, v, heading=rng.uniform(-math.pi, math.pi), climb_rate=climb)


def arc(rng, p, state=None, speed=None, radius=None, climb=0.0, angle=None):
    state = int(rng.choice([-1, 1])) if state is None else state
    v = rng.uniform(5.0, 40.0) if speed is None else speed
    rad = rng.uniform(60.0, 900.0) if radius is None else radius
    th = rng.uniform(-math.pi, math.pi) if angle is None else angle
    return ref.uav(p, state, v, center=(p[0] - rad * math.cos(th), p[1] - rad * math.sin(th)),
                   radius=rad, climb_rate=climb)


#: Thinnest ellipse drawn (b/a) and the largest semi-major axis, m: with
#: :data:`ELLIPSE_TERMS` Fourier terms the engine's ellipse is within 1e-8 m of the exact one.
THINNEST, WIDEST = 0.7, 600.0


def ellipse(rng, p, climb=0.0, thinnest=THINNEST):
    """An orbit whose centre is near ``p``, b/a in [thinnest, 1] (thinner ones need more
    Fourier terms, :func:`terms_for`, and so cost compile time)."""
    a = rng.uniform(100.0, WIDEST)
    return er.ellipse_uav(np.asarray(p[:2]) + rng.uniform(-100.0, 100.0, 2), a,
                          a * rng.uniform(thinnest, 1.0), rng.uniform(-math.pi, math.pi),
                          int(rng.choice([-1, 1])), rng.uniform(5.0, 40.0),
                          rng.uniform(-math.pi, math.pi), p[2], climb)


def random_pair(rng, kind, spread=600.0, climbs=True, thinnest=THINNEST):
    """Two UAVs of ``kind`` (:data:`KINDS`) within about ``spread`` of each other, each
    climbing at up to 2 m/s half of the time when ``climbs``; ellipses down to b/a =
    ``thinnest``."""
    def climb():
        return float(rng.uniform(-2.0, 2.0)) if climbs and rng.random() < 0.5 else 0.0

    p = np.array([0.0, 0.0, 200.0])
    q = p + np.append(rng.uniform(-spread, spread, 2), rng.uniform(-spread, spread) / 4)
    if kind == "AA=":   # one turn rate: same speed, radius and direction
        state, v, rad = int(rng.choice([-1, 1])), rng.uniform(5.0, 40.0), rng.uniform(60, 900)
        vz = climb()
        return (arc(rng, p, state, v, rad, vz), arc(rng, q, state, v, rad, vz))
    make = {"S": straight, "A": arc,
            "E": lambda rng, p, climb=0.0: ellipse(rng, p, climb, thinnest),
            "H": lambda rng, p, climb=0.0: straight(rng, p, 0.0, climb)}
    return make[kind[0]](rng, p, climb=climb()), make[kind[1]](rng, q, climb=climb())



def terms_for(thinnest):
    """Fourier terms for every ellipse :func:`ellipse` draws down to b/a = ``thinnest``
    (1e-8 m at the thinnest and widest)."""
    return swarm_terms(ellipse_swarm(Ellipse.create([[0.0, 0.0]], WIDEST, thinnest * WIDEST,
                                                    0.0, 1, 20.0, 0.0)))


ELLIPSE_TERMS = terms_for(THINNEST)

#: Pairs per table of :func:`pair_table` (one compiled shape for every test module).
BATCH = 64


@functools.partial(jax.jit, static_argnames="terms")
def _table(swarm, ranges, terms):
    orbits = None if swarm.ellipse is None else orbit_rows(swarm, terms)
    return uav_table(kinematics(swarm), ranges, orbits)


def pair_table(pairs, ranges, axes=True, terms=ELLIPSE_TERMS):
    """The (F, 2 BATCH) UAV table (:func:`~llt_jax.engine.pair.uav_table`, ellipse rows
    of ``terms`` Fourier terms with ``axes``) of up to BATCH ``pairs`` as UAVs
    (2k, 2k + 1), padded with copies of the first pair; ``ranges`` m, a scalar or one per
    UAV of ``pairs``."""
    k = len(pairs)
    if not 0 < k <= BATCH:
        raise ValueError(f"pair_table takes 1 to {BATCH} pairs, got {k}")
    pad = BATCH - k
    uavs = [u for p in list(pairs) + [pairs[0]] * pad for u in p]
    ranges = np.broadcast_to(np.asarray(ranges, float), (2 * k,))
    return _table(engine_swarm(uavs, axes=axes),
                  jnp.asarray(np.r_[ranges, [ranges[0]] * 2 * pad]), terms)


def padded(values, k=BATCH):
    """(BATCH,) array of per-pair ``values`` padded with copies of the first."""
    values = np.atleast_1d(np.asarray(values, float))
    return jnp.asarray(np.r_[values, [values[0]] * (k - values.size)])
