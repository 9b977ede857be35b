"""The solver's defaults and the checks of the options every front end shares.

One home for the tolerance, horizon, lane-pool and step-limit defaults, the
positive-integer option check, the horizon / tol / on_failure checks, the pair-list
check and the per-UAV range argument: the lifetime front ends
(:mod:`llt_jax.lifetimes`), the multi-device and multi-process forms, link intervals,
ground truth, recomputation, sensitivity and the command line take them from here.

This module does not import JAX at import time (the command line reads its defaults
before JAX is set up); the array checks import it when they run.
"""

from __future__ import annotations

import numpy as np

from ..limits import check_magnitude
from ..status import ON_FAILURE, concrete

__all__ = ["DEFAULT_TOL", "DEFAULT_HORIZON", "DEFAULT_LANES", "DEFAULT_MAX_STEPS",
           "positive_int", "check_options", "check_pairs", "host_pairs", "uav_ranges",
           "range_arg", "host_ranges"]

DEFAULT_TOL = 0.01        # m: deepest excursion beyond the range that may be skipped
DEFAULT_HORIZON = 3600.0  # s
DEFAULT_LANES = 2048      # the lane pool of the first-crossing queue (llt_jax.engine.queue)
DEFAULT_MAX_STEPS = 1 << 16   # evaluations per pair in the slow pass before giving up


def positive_int(name: str, value, *, allow_none: bool = False):
    """``value`` as an int >= 1 (None passes when ``allow_none``); ValueError naming
    ``name`` otherwise (bools are refused: ``True`` is not a count)."""
    if value is None and allow_none:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < 1:
        raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
    return int(value)


def _check_range_shape(shape, n: int) -> None:
    if shape not in ((), (n,)):
        raise ValueError(f"comm_range: expected a scalar or one range per UAV ({n},), "
                         f"got shape {shape}")


def _check_range_values(c, n: int, dtype) -> None:
    check_magnitude("comm_range", c, dtype)
    c = np.broadcast_to(c, (n,))
    bad = np.flatnonzero(~(np.isfinite(c) & (c > 0)))
    if bad.size:
        raise ValueError(f"comm_range: UAV {bad[0]}: expected a finite range > 0 m, "
                         f"got {float(c[bad[0]])}")


def range_arg(comm_range, n: int, dtype):
    """:func:`uav_ranges`' checks, the scalar left a scalar (broadcast inside the jitted
    kernels, so that an eager call runs no extra compiled program)."""
    import jax.numpy as jnp

    r = jnp.asarray(comm_range, dtype)
    _check_range_shape(r.shape, n)
    c = concrete(r)
    if c is not None:
        _check_range_values(c, n, dtype)
    return r


def host_ranges(comm_range, n: int) -> np.ndarray:
    """(N,) float64 NumPy ranges, m, from a scalar or an (N,) array, with the checks of
    :func:`uav_ranges` (for NumPy-only callers such as the LET baseline)."""
    r = np.asarray(comm_range, np.float64)
    _check_range_shape(r.shape, n)
    _check_range_values(r, n, np.float64)
    return np.full(n, float(r)) if r.ndim == 0 else r


def uav_ranges(comm_range, n: int, dtype):
    """One range per UAV, m, from a scalar or an (N,) array; ValueError if not finite > 0
    or above :func:`~llt_jax.limits.max_magnitude` of ``dtype`` (checked when concrete)."""
    import jax.numpy as jnp

    r = range_arg(comm_range, n, dtype)
    return jnp.full((n,), r) if r.ndim == 0 else r


def check_options(horizon, tol, *, lanes=DEFAULT_LANES, max_steps=DEFAULT_MAX_STEPS,
                  capacity=None, on_failure="raise", horizon_shape=None):
    """Check the options every lifetime front end shares; ValueError names the argument.

    ``horizon`` must be a scalar, or have ``horizon_shape`` when one is given; values are
    checked (finite > 0, at most :func:`~llt_jax.limits.max_magnitude`) when concrete.
    """
    import jax.numpy as jnp

    for name, v in (("horizon", horizon), ("tol", tol)):
        shape = np.shape(v)
        allowed = [()] + ([tuple(horizon_shape)] if name == "horizon" and horizon_shape
                          is not None else [])
        if shape not in allowed:
            want = "a scalar" + (f" or shape {tuple(horizon_shape)} (one per pair)"
                                 if len(allowed) > 1 else "")
            extra = (" (per-pair horizons: lifetime_pairs)" if name == "horizon"
                     and len(allowed) == 1 else "")
            raise ValueError(f"{name}: expected {want}, got shape {shape}{extra}")
        c = concrete(v)
        if c is not None:
            a = np.asarray(c, dtype=float).reshape(-1)
            bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)))
            if bad.size:
                where = f" (entry {bad[0]})" if np.ndim(c) else ""
                raise ValueError(f"{name}: expected finite numbers > 0, got "
                                 f"{float(a[bad[0]])}{where}")
            check_magnitude(name, c, jnp.result_type(float), unit="s" if name == "horizon"
                            else "m", row="entry")
    positive_int("lanes", lanes)
    positive_int("max_steps", max_steps)
    positive_int("capacity", capacity, allow_none=True)
    if on_failure not in ON_FAILURE:
        raise ValueError(f"on_failure: expected one of {ON_FAILURE}, got {on_failure!r}")


def _check_pair_array(shape, dtype, n_dims: int) -> None:
    if n_dims != 2 or shape[1] != 2 or not np.issubdtype(dtype, np.integer):
        raise ValueError(f"pairs: expected a (P, 2) integer array, got shape {shape} "
                         f"dtype {dtype}")


def _check_pair_values(c, n: int) -> None:
    if c.size and (int(c.min()) < 0 or int(c.max()) >= n):
        raise ValueError(f"pairs: indices must lie in [0, {n}), got [{int(c.min())}, "
                         f"{int(c.max())}]")


def check_pairs(pairs, n: int):
    """``pairs`` as a (P, 2) integer array of UAV indices in [0, n); ValueError otherwise
    (indices checked when concrete)."""
    import jax.numpy as jnp

    pairs = jnp.asarray(pairs)
    _check_pair_array(pairs.shape, pairs.dtype, pairs.ndim)
    c = concrete(pairs)
    if c is not None:
        _check_pair_values(c, n)
    return pairs


def host_pairs(pairs, n: int) -> np.ndarray:
    """:func:`check_pairs` for NumPy-only callers: a (P, 2) NumPy integer array."""
    pairs = np.asarray(pairs)
    _check_pair_array(pairs.shape, pairs.dtype, pairs.ndim)
    _check_pair_values(pairs, n)
    return pairs
