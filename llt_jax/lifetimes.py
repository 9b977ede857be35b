"""Link lifetimes: the certified first range crossing of every linked pair.

LLT_ij = inf{t >= 0 : |p_i(t) - p_j(t)| >= r_ij}, r_ij = min(r_i, r_j): 0 when the pair
is not linked now, +inf when it does not break within the horizon (and on the
diagonal). The engine behind these front ends is :mod:`llt_jax.engine`: candidate
pairs from a cell grid, certified steps and a safeguarded refine per pair, a lane
queue that batches them, and an implicit-function JVP; their shared defaults and
option checks are in :mod:`llt_jax.engine.options`, the UAV table in
:mod:`llt_jax.engine.table`, the solve entry points in :mod:`llt_jax.engine.solve`.

**Guarantee.** A returned finite t* is a range crossing (Newton converged to 1e-10
relative in time, or |d(t*) - r| within a few ulps of r, or t* inside a bracket a few
ulps wide) and d(t) < r + tol for every t in [0, t*]: no excursion beyond the range
deeper than ``tol`` (1 cm by default) is skipped, however short. +inf means d < r + tol
on [0, horizon] and d(horizon) < r. In float32 the bound also carries the rounding of
the positions themselves, about |v| t 2^-24 m (e.g. 0.1 mm at 30 m/s after 60 s),
which in time is that distance over the separation rate d'(t*).

**Status.** Every pair ends OK (crossing, +inf or 0) or failed (step limit, buffer too
small, bad input under ``jit``); a failed pair's lifetime is NaN, never a plausible
number, and has zero gradient. Eager calls raise :class:`~llt_jax.status.SolveError`
(``on_failure="warn"`` warns instead, ``"ignore"`` does neither); under ``jax.jit``
pass ``return_status=True`` to get the per-pair :class:`~llt_jax.status.Status`.

**Checked inputs.** Shapes always (static); values (finite, speeds >= 0, ranges,
horizon and tol finite > 0) whenever they are concrete, with a ValueError naming the
field and UAV. Under ``jit`` the same conditions are checked in the graph and a pair
that fails them comes back NaN with Status.BAD_INPUT.

Outputs are JAX arrays in the swarm's float dtype (float64 when x64 is on), except
:func:`linked_pairs` (NumPy, host-sized).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .engine.options import (DEFAULT_HORIZON, DEFAULT_LANES, DEFAULT_MAX_STEPS, DEFAULT_TOL,
                             check_options, check_pairs, uav_ranges)
from .engine.solve import (count_pairs, links_solve, owned_links, pairs_in_range, pairs_kernel,
                           queue_size)
from .engine.table import ellipse_terms_of
from .limits import require_concrete
from .status import check_status, status_counts
from .swarm import Swarm, check_swarm, with_axes

__all__ = ["lifetime_matrix", "lifetime_links", "lifetime_pairs", "pair_lifetime",
           "linked_pairs"]


def _results(values, status, evals, return_status, return_evaluations):
    out = (values,) + ((status,) if return_status else ()) + \
        ((evals,) if return_evaluations else ())
    return out if len(out) > 1 else values


# --------------------------------------------------------------------------- public API

def lifetime_matrix(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *, tol=DEFAULT_TOL,
                    capacity: int | None = None, lanes: int = DEFAULT_LANES,
                    max_steps: int = DEFAULT_MAX_STEPS, on_failure: str = "raise",
                    return_status: bool = False, return_evaluations: bool = False,
                    ellipse_terms: int | None = None):
    """Link lifetime of every pair of UAVs, in one jitted call.

    Args:
      swarm: the swarm at time t0 (positions m, heading rad, speeds m/s,
        curvature 1/m, climb rate m/s; UAVs on ellipses when it carries
        :class:`~llt_jax.swarm.EllipseAxes`).
      comm_range: transmission range, m: a scalar or one per UAV
        (r_ij = min(r_i, r_j)).
      horizon: s, a scalar; lifetimes beyond it are +inf.
      tol: m; no excursion beyond the range deeper than ``tol`` is skipped.
      capacity: static bound on the candidate pairs of the cell grid (a superset
        of the linked pairs, about 2x). By default they are counted first (one cheap
        call) and bucketed; under ``jax.jit`` or ``vmap`` they cannot be counted and
        the bound is N(N-1)/2 (correct, slower). Pairs that do not fit are NaN with
        Status.OVERFLOW.
      lanes: size of the solver's lane pool (tuning, not semantics: results do not
        depend on it).
      max_steps: distance evaluations per pair (slow pass) before the pair is
        declared failed (Status.MAX_STEPS, NaN).
      on_failure: "raise" (default), "warn" or "ignore" when a pair fails (eager
        calls; under ``jit`` use ``return_status``).
      return_status: also return the (N, N) int8 :class:`~llt_jax.status.Status`.
      return_evaluations: also return the (N, N) int32 count of distance evaluations
        per pair (not differentiable).
      ellipse_terms: Fourier terms K of the ellipses' inverse arc length (static).
        Default: the fewest whose proven position error is <= min(1e-8 m, tol / 8)
        (:func:`llt_jax.swarm_terms`), read off the axes; a K given is checked against
        that bound (ValueError); under ``jit`` the axes are traced, K must be given and
        its accuracy is the caller's.

    Returns:
      (N, N) array, s: LLT_ij = inf{t >= 0 : |p_i(t) - p_j(t)| >= r_ij}; 0 where the
      pair is not linked now, +inf where it does not break within the horizon and on
      the diagonal, NaN where the solve failed. Symmetric. Differentiable (custom
      JVP, :mod:`llt_jax.engine.adjoint`). With the flags: (matrix, status,
      evaluations) in that order, each only if asked.

    Raises:
      ValueError: bad input, naming the argument, field and UAV.
      SolveError: some pairs failed (eager, ``on_failure="raise"``).
    """
    check_options(horizon, tol, lanes=lanes, max_steps=max_steps, capacity=capacity,
                  on_failure=on_failure)
    (m, s, e), counts, size = links_solve(swarm, comm_range, horizon, tol, capacity, lanes,
                                          max_steps, True, terms=ellipse_terms,
                                          extras=(return_status, return_evaluations))
    check_status(counts, on_failure, "lifetime_matrix", max_steps=max_steps, capacity=size)
    return _results(m, s, e, return_status, return_evaluations)


def lifetime_links(swarm: Swarm, comm_range, horizon=DEFAULT_HORIZON, *, tol=DEFAULT_TOL,
                   lanes: int = DEFAULT_LANES, max_steps: int = DEFAULT_MAX_STEPS,
                   on_failure: str = "raise", return_status: bool = False,
                   return_evaluations: bool = False, ellipse_terms: int | None = None):
    """Linked pairs and their lifetimes as a pair list (COO): no N x N array anywhere.

    For swarms too big for a dense matrix. Candidates come from a cell grid
    (:mod:`llt_jax.engine.candidates`), O(N log N + pairs). Not jittable (the output
    length is the number of links); under ``jit`` use :func:`lifetime_pairs`.
    Arguments as in :func:`lifetime_matrix`.

    Returns:
      (pairs (K, 2) int, i < j in each row, rows in no particular order; lifetimes
      (K,) s) for the K pairs linked at t0, then status / evaluations (K,) if asked.
    """
    return owned_links(swarm, comm_range, horizon, None, tol=tol, lanes=lanes,
                       max_steps=max_steps, on_failure=on_failure, return_status=return_status,
                       return_evaluations=return_evaluations, what="lifetime_links",
                       ellipse_terms=ellipse_terms)


def linked_pairs(swarm: Swarm, comm_range) -> np.ndarray:
    """(K, 2) int64 NumPy pairs i < j within range at t0, found by the cell grid (no
    N^2 pass). Host function (the output length is data dependent); not jittable."""
    require_concrete("linked_pairs", "its output size depends on the data",
                     "lifetime_pairs with a static pair list (0 where not linked)", swarm,
                     comm_range)
    swarm = check_swarm(swarm)
    if swarm.position.shape[0] == 0:
        return np.zeros((0, 2), np.int64)
    return pairs_in_range(swarm, comm_range)


def lifetime_pairs(swarm: Swarm, pairs, comm_range, horizon=DEFAULT_HORIZON, *,
                   tol=DEFAULT_TOL, capacity: int | None = None, lanes: int = DEFAULT_LANES,
                   max_steps: int = DEFAULT_MAX_STEPS, on_failure: str = "raise",
                   return_status: bool = False, return_evaluations: bool = False,
                   ellipse_terms: int | None = None):
    """Link lifetimes of a list of pairs (COO), for swarms too big for a dense matrix.

    Args:
      swarm, comm_range, tol, lanes, max_steps, on_failure, ellipse_terms: as in
        :func:`lifetime_matrix`.
      pairs: (P, 2) integer UAV indices; a pair (i, i) gives +inf.
      horizon: s, a scalar or one per pair.
      capacity: static bound on the linked pairs among ``pairs`` (default: counted,
        else P); linked pairs beyond it are NaN with Status.OVERFLOW.
      return_status, return_evaluations: also return (P,) status / evaluation counts.

    Returns:
      (P,) lifetimes, s (then status and evaluations if asked). Jittable.
    """
    swarm = check_swarm(swarm)
    terms, rows = ellipse_terms_of(swarm, ellipse_terms, tol)
    n = swarm.position.shape[0]
    pairs = check_pairs(pairs, n)
    check_options(horizon, tol, lanes=lanes, max_steps=max_steps, capacity=capacity,
                  on_failure=on_failure, horizon_shape=(pairs.shape[0],))
    dtype = swarm.position.dtype
    ranges = uav_ranges(comm_range, n, dtype)
    p = pairs.shape[0]
    if p == 0:
        return _results(jnp.zeros((0,), dtype), jnp.zeros((0,), jnp.int8),
                        jnp.zeros((0,), jnp.int32), return_status, return_evaluations)
    pi, pj = pairs[:, 0], pairs[:, 1]
    size = queue_size(lambda: count_pairs(swarm.position, ranges, pi, pj), p, capacity)
    llt, status, evals = pairs_kernel(swarm, ranges, pi, pj, jnp.asarray(horizon, dtype),
                                      jnp.asarray(tol, dtype), size, lanes, max_steps, terms,
                                      rows)
    check_status(status_counts(status), on_failure, "lifetime_pairs", max_steps=max_steps,
                 capacity=size)
    return _results(llt, status, evals, return_status, return_evaluations)


def pair_lifetime(a: Swarm, b: Swarm, comm_range, horizon=DEFAULT_HORIZON, *,
                  tol=DEFAULT_TOL, max_steps: int = DEFAULT_MAX_STEPS,
                  on_failure: str = "raise", return_status: bool = False,
                  ellipse_terms: int | None = None):
    """Lifetime of the link between two single UAVs (fields without the UAV axis).

    Works under ``jax.vmap``, ``jax.jit`` and both differentiation modes.

    Returns:
      Scalar LLT, s (0 if not linked, +inf if unbroken within the horizon, NaN if the
      solve failed), and the scalar status if asked.
    """
    if (a.ellipse is None) != (b.ellipse is None):   # one on an ellipse: 0 axes for the other
        a, b = with_axes(a), with_axes(b)
    both = jax.tree_util.tree_map(lambda x, y: jnp.stack([jnp.asarray(x), jnp.asarray(y)]),
                                  a, b)
    out = lifetime_pairs(both, np.array([[0, 1]]), comm_range, horizon, tol=tol, capacity=1,
                         lanes=1, max_steps=max_steps, on_failure=on_failure,
                         return_status=return_status, ellipse_terms=ellipse_terms)
    return (out[0][0], out[1][0]) if return_status else out[0]
