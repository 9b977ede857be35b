"""Sensitivity of link and route lifetimes: per-pair gradients, GPS-noise uncertainty,
gradients of max-min routes.

Every derivative here is the engine's own: :func:`llt_jax.lifetime_matrix`,
:func:`llt_jax.lifetime_pairs` and :func:`llt_jax.pair_lifetime` carry a
custom JVP on the solve from the implicit function theorem. At the first
crossing t* of g(t, theta) = |p_i(t) - p_j(t)| - r_ij = 0,

    dt*/dtheta = -(dg/dtheta) / d'(t*),    d'(t*) = D.W / |D| at t*,

with D = p_i - p_j and W = v_i - v_j. ``jax.jvp``, ``jax.grad``,
``jax.jacfwd`` and ``jax.vmap`` of them all work; this module adds the
compositions people need for sensitivity studies and does not copy the
solver.

**Zero, not NaN.** Pairs at 0 (not linked now), +inf (no break within the
horizon, the diagonal) have zero gradient: the lifetime is locally constant
there (an open condition in the inputs), except on the boundary d(0) = r
where it jumps.

**Grazing crossings.** Since dg/dr = -1, the range derivative is
dLLT/dr = 1 / d'(t*): it is the reciprocal of the rate at which the pair
separates at the break (:attr:`PairGradients.comm_range` reads it off). As the
crossing becomes tangential (d'(t*) -> 0+), every derivative grows like
1 / d'(t*): large, finite and exact for infinitesimal changes, but valid only
in a shrinking neighbourhood. Example: two straight UAVs whose closest
approach d_min barely stays below r have d'(t*) = |W| sqrt(r^2 - d_min^2) / r,
so dLLT/dr = r / (|W| sqrt(r^2 - d_min^2)) ~ (r - d_min)^(-1/2). At an exactly
tangential crossing (d'(t*) <= 0 within rounding) the lifetime is
discontinuous - a tiny change makes the excursion miss the range and the
break jumps to a later crossing - and the engine's JVP returns 0 there
(never inf or NaN).

**Near misses and shallow excursions.** The lifetime also jumps where the
distance has a local maximum just below r before t* (a perturbation can turn
it into an earlier break) or where the excursion beyond r after t* is shallow
(a perturbation can remove it, and the break moves to a later crossing). The
derivative at t* is still exact, but a linearisation holds only for changes
smaller than those margins, whatever d'(t*). So: linearised uncertainties
(:func:`lifetime_uncertainty`) mean little for pairs with a large
``comm_range`` derivative or such a margin within a few sigma (compare with
its Monte-Carlo estimate, which sees the jumps; ``examples/gps_noise.py``),
and an optimiser can stall at a jump (it sees the true objective: the engine
certifies every excursion deeper than ``tol``, 1 cm).

**Ellipses.** A UAV on an elliptical orbit (``Swarm.ellipse``) is differentiated
in its engine form, as the engine reads it: its position and heading fix its centre
and phase (:func:`llt_jax.ellipse.swarm_orbits`), its speed its rate along the
ellipse. So dLLT/dx of an ellipse row moves the whole orbit (the centre moves with
the position, the phase stays); dLLT/dheading keeps the UAV where it is and moves its
phase to the point of the ellipse whose tangent is the new heading (the centre moves
so that this point is the UAV's position); dLLT/d(semi_major, semi_minor, orientation)
change the ellipse about the UAV with position and heading fixed (again the centre
follows). The
magnitude of an ellipse row's curvature is not used (only its sign, the direction), so
its curvature derivative is 0; the axes' derivatives of an arc or straight row are 0.
Derivatives use the series of ``ellipse_terms`` Fourier terms
(:func:`llt_jax.swarm_terms`, chosen once from the whole swarm's axes), whose position
error is <= min(1e-8 m, tol / 8).

**Routes.** :mod:`llt_jax.routing.gradients` (route lifetimes with gradients through
the bottleneck link of a best route; a subgradient at ties).

Units: metres, seconds, radians; gradients in s per unit of the field
(s/m for positions, range and ellipse axes, s/rad for heading and orientation,
s/(m/s) for speeds, s*m for curvature, which is in 1/m).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .ellipse import swarm_terms
from .engine.options import DEFAULT_HORIZON, DEFAULT_TOL, check_pairs, uav_ranges
from .lifetimes import lifetime_matrix, lifetime_pairs, linked_pairs
from .keys import as_key
from .routing.gradients import differentiable_route_lifetimes
from .swarm import EllipseAxes, Swarm, check_swarm, float_dtype

__all__ = ["PairGradients", "pair_gradients", "LifetimeUncertainty", "lifetime_uncertainty",
           "best_route_lifetime"]

_MC_LANES = 1 << 18    # pairs x samples per Monte-Carlo call (memory bound)


# --------------------------------------------------------------------------- helpers

def _pair_swarm(swarm: Swarm, pairs) -> Swarm:
    """Swarm of 2P rows: row 2p is UAV pairs[p, 0], row 2p + 1 is UAV pairs[p, 1]
    (their ellipse axes with them)."""
    idx = jnp.asarray(pairs).reshape(-1)
    return jax.tree_util.tree_map(lambda f: jnp.asarray(f)[idx], swarm)


def _terms(swarm: Swarm, ellipse_terms, tol):
    """The Fourier terms K of the swarm's ellipses (None without): ``ellipse_terms`` when
    given, else chosen once from the whole swarm's concrete axes, so that every solve on a
    subset or a perturbed copy of it uses the same series."""
    if swarm.ellipse is None or ellipse_terms is not None:
        return ellipse_terms
    return swarm_terms(swarm, tol)


#: Differentiated fields of one UAV, in :class:`PairGradients` order: x, y, z, heading,
#: speed, curvature, climb_rate, then (with ellipses) semi_major, semi_minor, orientation.
_BASE = 7


def _as_swarm(cols, ellipse: bool) -> Swarm:
    """A Swarm from (..., F) columns in the order of :data:`_BASE` (+ the 3 axes)."""
    axes = EllipseAxes(cols[..., 7], cols[..., 8], cols[..., 9]) if ellipse else None
    return Swarm(cols[..., :3], cols[..., 3], cols[..., 4], cols[..., 5], cols[..., 6],
                 ellipse=axes)


# --------------------------------------------------------------------------- pair gradients

class PairGradients(NamedTuple):
    """Lifetimes of a list of pairs and their gradients with respect to both UAVs.

    Attributes:
      pairs: (P, 2) int UAV indices (i, j).
      lifetime: (P,) LLT_ij, s.
      a: gradients of LLT_ij with respect to UAV i's fields, as a Swarm of
        arrays with a leading pair axis: position (P, 3) s/m, heading (P,)
        s/rad, speed (P,) s/(m/s), curvature (P,) s*m, climb_rate (P,) s/(m/s);
        ``ellipse`` None for a swarm without ellipses, else an
        :class:`~llt_jax.swarm.EllipseAxes` of (P,) gradients: semi_major and
        semi_minor s/m, orientation s/rad (0 where UAV i flies an arc or a
        straight; its curvature gradient is 0 where it flies an ellipse).
      b: the same with respect to UAV j's fields.
      comm_range: (P,) dLLT_ij / dr_ij, s/m, with r_ij = min(r_i, r_j). Equal
        to 1 / d'(t*), the separation rate at the break: a large value flags
        a grazing crossing (see the module docstring).
    """

    pairs: jax.Array
    lifetime: jax.Array
    a: Swarm
    b: Swarm
    comm_range: jax.Array


def pair_gradients(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *, pairs=None,
                   tol=DEFAULT_TOL, ellipse_terms: int | None = None) -> PairGradients:
    """Per-pair gradients of link lifetimes with respect to both UAVs' fields and the range.

    LLT_ij depends only on UAVs i and j, so its full Jacobian is 15 numbers per
    pair (21 when the swarm carries ellipses: each side's three axes too). They
    come from one linearisation of the engine (forward mode) on a swarm of 2P
    rows, (UAV i, UAV j) for each pair, pushed along the 15 (21) unit
    directions at once (``jax.linearize`` + ``jax.vmap``): one solve, cheap
    tangent evaluations. For an ellipse row the fields are its engine form:
    moving its position moves its orbit's centre, turning its heading moves its
    phase (module docstring, "Ellipses").

    Args:
      swarm: the swarm at t0 (m, rad, m/s, 1/m, m/s; ellipses as in ``lifetime_matrix``).
      comm_range: m, a scalar or one per UAV (r_ij = min(r_i, r_j)).
      pairs: (P, 2) int UAV indices; default all pairs i < j linked at t0
        (computed on the host; pass ``pairs`` to use this under ``jax.jit``).
      horizon: s, a scalar or one per pair; lifetimes beyond it are +inf.
      tol: m, the solver's certification tolerance (see ``lifetime_matrix``).
      ellipse_terms: Fourier terms K of the ellipses (static; see ``lifetime_matrix``):
        default chosen from the whole swarm's axes (:func:`llt_jax.swarm_terms`), so the
        lifetimes equal ``lifetime_pairs(swarm, pairs, ...)``; required under ``jit``.

    Returns:
      :class:`PairGradients`: dLLT_ij/dtheta = -(dg/dtheta) / d'(t*) for each
      field theta of UAV i and j and for r_ij; zero for pairs at 0 or +inf and
      for i == j.
    """
    swarm = check_swarm(swarm)
    terms = _terms(swarm, ellipse_terms, tol)
    n = swarm.position.shape[0]
    dtype = float_dtype(swarm)
    ellipse = swarm.ellipse is not None
    f = _BASE + 3 * ellipse                          # fields per UAV
    pairs = (jnp.asarray(linked_pairs(swarm, comm_range)) if pairs is None
             else check_pairs(pairs, n))
    p = pairs.shape[0]
    ranges = uav_ranges(comm_range, n, dtype)
    r_pair = jnp.minimum(ranges[pairs[:, 0]], ranges[pairs[:, 1]])
    rows = _pair_swarm(swarm, pairs)
    local = np.arange(2 * p).reshape(p, 2)

    def llt_of(sw, r):
        return lifetime_pairs(sw, local, r, horizon, tol=tol, ellipse_terms=terms)

    if p == 0:
        z = jnp.zeros((0,), dtype)
        g = _as_swarm(jnp.zeros((0, f), dtype), ellipse)
        return PairGradients(pairs, z, g, g, z)
    llt, lin = jax.linearize(llt_of, rows, jnp.repeat(r_pair, 2))
    # 2F + 1 unit directions: F fields x 2 sides, then the range
    eye = np.zeros((2 * f + 1, 2 * p, f))
    for side in range(2):
        for c in range(f):
            eye[f * side + c, side::2, c] = 1.0
    t_range = jnp.zeros((2 * f + 1, 2 * p), dtype).at[2 * f].set(1.0)
    jac = jax.vmap(lin)(_as_swarm(jnp.asarray(eye, dtype), ellipse), t_range)   # (2F+1, P)

    def side(s):
        g = jac[f * s:f * s + f].T                  # (P, F)
        if ellipse:
            # a > 0 would turn an arc or straight row into an ellipse: no derivative there
            on = rows.ellipse.semi_major[s::2] > 0
            g = g.at[:, _BASE:].set(jnp.where(on[:, None], g[:, _BASE:], 0.0))
        return _as_swarm(g, ellipse)

    return PairGradients(pairs, llt, side(0), side(1), jac[2 * f])


# --------------------------------------------------------------------------- uncertainty

class LifetimeUncertainty(NamedTuple):
    """Spread of link lifetimes under noisy UAV states, per pair (COO).

    Attributes:
      pairs: (P, 2) int UAV indices.
      lifetime: (P,) nominal LLT, s.
      linear_std: (P,) first-order standard deviation, s (0 for pairs at
        +inf; meaningless near grazing crossings, see the module docstring).
      mc_mean: (P,) Monte-Carlo mean over the samples where the pair is linked
        and breaks within the horizon (0 < LLT < inf), s; NaN if none.
      mc_std: (P,) Monte-Carlo standard deviation over the same samples
        (ddof = 1), s; NaN with fewer than two.
      mc_count: (P,) int, the number of those samples.
      range_gradient: (P,) dLLT/dr = 1 / d'(t*), s/m: large values flag
        grazing crossings.
    """

    pairs: jax.Array
    lifetime: jax.Array
    linear_std: jax.Array
    mc_mean: jax.Array
    mc_std: jax.Array
    mc_count: jax.Array
    range_gradient: jax.Array

    def matrix(self, field: str, n: int, fill: float = 0.0) -> jax.Array:
        """One per-pair field as a symmetric (n, n) matrix, ``fill`` elsewhere."""
        v = getattr(self, field)
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        m = jnp.full((n, n), fill, jnp.result_type(v.dtype, float))
        return m.at[i, j].set(v).at[j, i].set(v)


def _sigmas(swarm: Swarm, position_sigma, speed_sigma, heading_sigma, curvature_sigma,
            climb_sigma, dtype) -> Swarm:
    """Per-UAV noise standard deviations as a Swarm of arrays (N, 3), (N,) x 4."""
    n = swarm.position.shape[0]
    ps = jnp.asarray(position_sigma, dtype)
    if ps.ndim == 2 and ps.shape[1] == 1:
        ps = jnp.broadcast_to(ps, (n, 3))
    try:
        ps = jnp.broadcast_to(ps, (n, 3))
    except ValueError:
        raise ValueError("position_sigma: expected a scalar, (3,) per axis, or (N, 3) / (N, 1) "
                         f"per UAV, got shape {ps.shape}") from None
    out = [ps]
    for name, s in (("heading_sigma", heading_sigma), ("speed_sigma", speed_sigma),
                    ("curvature_sigma", curvature_sigma), ("climb_sigma", climb_sigma)):
        s = jnp.asarray(s, dtype)
        if s.ndim not in (0, 1) or (s.ndim == 1 and s.shape != (n,)):
            raise ValueError(f"{name}: expected a scalar or one per UAV ({n},), got {s.shape}")
        out.append(jnp.broadcast_to(s, (n,)))
    for name, s in zip(("position_sigma", "heading_sigma", "speed_sigma", "curvature_sigma",
                        "climb_sigma"), out):
        if not isinstance(s, jax.core.Tracer) and not bool(jnp.all(s >= 0)):
            raise ValueError(f"{name}: expected standard deviations >= 0")
    return Swarm(*out)


def _noisy(key, swarm: Swarm, sigma: Swarm) -> Swarm:
    """One draw of the swarm with independent Gaussian noise on every engine-form field
    (the ellipse axes, if any, kept)."""
    keys = jax.random.split(key, 5)
    return swarm._replace(**{name: jnp.asarray(f) + s * jax.random.normal(k, jnp.shape(f),
                                                                           s.dtype)
                             for name, f, s, k in zip(Swarm._fields, swarm[:5], sigma[:5],
                                                      keys)})


@functools.partial(jax.jit, static_argnames=("terms",))
def _mc_chunk(keys, swarm: Swarm, sigma: Swarm, pairs, ranges, horizon, tol, terms):
    """(S, P) lifetimes of ``pairs`` in S noisy swarms: one vmapped engine call.

    Under ``vmap`` the engine runs all S x P solves in lockstep lanes (its queue
    is sized P, every pair being linked at t0 in the nominal swarm). ``terms``: the
    ellipses' Fourier terms (static: the axes are traced here).
    """
    def one(key):
        return lifetime_pairs(_noisy(key, swarm, sigma), pairs, ranges, horizon, tol=tol,
                              ellipse_terms=terms)
    return jax.vmap(one)(keys)


def _linear_std(g: PairGradients, sigma: Swarm) -> jax.Array:
    var = 0.0
    for side, grad in ((0, g.a), (1, g.b)):
        u = g.pairs[:, side]
        for f, s in zip(grad[:5], sigma[:5]):
            var = var + jnp.sum(jnp.reshape((s[u] * f) ** 2, (f.shape[0], -1)), -1)
    return jnp.sqrt(var)


def lifetime_uncertainty(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *,
                         position_sigma, speed_sigma=0.0, heading_sigma=0.0,
                         curvature_sigma=0.0, climb_sigma=0.0, tol=DEFAULT_TOL, pairs=None,
                         n_samples: int = 256, key=None,
                         ellipse_terms: int | None = None) -> LifetimeUncertainty:
    """Standard deviation of each link lifetime under GPS (and optional speed/heading) noise.

    Noise model: every UAV's engine-form fields get independent zero-mean
    Gaussian errors (an arc's turn centre moves with its position and heading;
    its radius stays). A UAV on an ellipse gets them on its position, heading,
    speed and climb rate (its centre moves with its position, its phase with its
    heading, module docstring "Ellipses"); its axes (semi_major, semi_minor,
    orientation) are kept exact, and its curvature gets no noise (only its sign, the
    direction, is used: ``curvature_sigma`` applies to arcs and straights).
    Linearised:

        Var LLT_ij ~= sum over UAVs u in {i, j} and fields f of (sigma_{u,f} dLLT_ij/df_u)^2,

    from :func:`pair_gradients`. Monte Carlo: ``n_samples`` noisy swarms drawn
    and solved by one ``jax.vmap``-ped engine call per chunk of samples, and the
    sample mean and standard deviation of the lifetimes that stay finite and
    positive. The two agree to first order in sigma; near grazing crossings
    (large :attr:`LifetimeUncertainty.range_gradient`) only Monte Carlo means
    anything.

    Args:
      swarm: the swarm at t0.
      comm_range: m, a scalar or one per UAV.
      position_sigma: GPS error standard deviation, m: a scalar (all axes), (3,)
        per axis, or (N, 3) / (N, 1) per UAV.
      speed_sigma: m/s, a scalar or (N,).
      heading_sigma: rad, a scalar or (N,).
      curvature_sigma: 1/m, a scalar or (N,).
      climb_sigma: m/s, a scalar or (N,).
      horizon: s; tol: m (see ``lifetime_matrix``).
      pairs: (P, 2) int; default all pairs i < j linked at t0.
      n_samples: Monte-Carlo samples (0 skips Monte Carlo: mc fields are NaN / 0).
      key: a ``jax.random`` key or an int seed (default 0).
      ellipse_terms: Fourier terms K of the ellipses (static; see ``pair_gradients``),
        the same for the nominal and every noisy swarm.

    Returns:
      :class:`LifetimeUncertainty` with per-pair arrays in the swarm's dtype.
    """
    swarm = check_swarm(swarm)
    terms = _terms(swarm, ellipse_terms, tol)
    dtype = float_dtype(swarm)
    sigma = _sigmas(swarm, position_sigma, speed_sigma, heading_sigma, curvature_sigma,
                    climb_sigma, dtype)
    if swarm.ellipse is not None:
        sigma = sigma._replace(curvature=jnp.where(swarm.ellipse.semi_major > 0, 0.0,
                                                   sigma.curvature))
    g = pair_gradients(swarm, comm_range, horizon, pairs=pairs, tol=tol, ellipse_terms=terms)
    lin = _linear_std(g, sigma)
    p = g.pairs.shape[0]
    n = swarm.position.shape[0]
    if n_samples <= 0 or p == 0:
        nan = jnp.full((p,), jnp.nan, dtype)
        return LifetimeUncertainty(g.pairs, g.lifetime, lin, nan, nan,
                                   jnp.zeros((p,), jnp.int32), g.comm_range)
    key = as_key(0 if key is None else key)
    ranges = uav_ranges(comm_range, n, dtype)
    per_chunk = max(1, min(n_samples, _MC_LANES // p))
    n_chunks = math.ceil(n_samples / per_chunk)
    keys = jax.random.split(key, n_chunks * per_chunk)
    keys = keys.reshape((n_chunks, per_chunk) + keys.shape[1:])
    samples = [_mc_chunk(keys[c], swarm, sigma, g.pairs, ranges, horizon, tol, terms)
               for c in range(n_chunks)]
    llt = jnp.concatenate(samples, 0)[:n_samples]
    ok = jnp.isfinite(llt) & (llt > 0)
    count = jnp.sum(ok, 0)
    mean = jnp.sum(jnp.where(ok, llt, 0.0), 0) / jnp.where(count > 0, count, 1)
    dev = jnp.where(ok, llt - mean, 0.0)
    std = jnp.sqrt(jnp.sum(dev * dev, 0) / jnp.where(count > 1, count - 1, 1))
    return LifetimeUncertainty(g.pairs, g.lifetime, lin,
                               jnp.where(count > 0, mean, jnp.nan),
                               jnp.where(count > 1, std, jnp.nan),
                               count.astype(jnp.int32), g.comm_range)


# --------------------------------------------------------------------------- routes

def best_route_lifetime(swarm: Swarm, comm_range, src: int, dst: int,
                        horizon=DEFAULT_HORIZON, *, tol=DEFAULT_TOL,
                        ellipse_terms: int | None = None) -> jax.Array:
    """Lifetime of the best route from ``src`` to ``dst``, differentiable in the swarm.

    B_sd = max_R min_{l in R} LLT_l over the LLT matrix of ``swarm``; its
    gradient is that of the bottleneck link of a best route (a subgradient
    at ties). Works under ``jax.grad``, ``jax.jvp`` and ``jax.jit`` (under
    ``jit`` the lifetime queue cannot be sized by counting: fine for small
    swarms, see ``lifetime_matrix``). Swarms with ellipses too: gradients with
    respect to their fields as in :func:`pair_gradients` (module docstring,
    "Ellipses").

    Args:
      swarm: the swarm at t0; comm_range: m; horizon: s; tol: m.
      src, dst: UAV indices.
      ellipse_terms: Fourier terms K of the ellipses (static; see ``lifetime_matrix``):
        default chosen from the axes when they are concrete (also under ``jax.grad``);
        required under ``jit``.

    Returns:
      Scalar route lifetime, s (0 with no route, +inf when src == dst or the
      route outlives the horizon).
    """
    llt = lifetime_matrix(swarm, comm_range, horizon, tol=tol, ellipse_terms=ellipse_terms)
    return differentiable_route_lifetimes(llt)[src, dst]
