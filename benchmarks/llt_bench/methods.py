"""The methods the benchmark scores, each as ``method(a, b, r, horizon) -> (t, failed)``.

Arguments: ``a``, ``b`` (P, 10) float64 UAV rows (:data:`llt_bench.exact.ROW`), ``r``
(P,) ranges m, ``horizon`` (P,) s. Returns ``t`` (P,) lifetimes s (0 not linked, +inf
no break within the horizon) and ``failed`` (P,) bool: the method said it could not
answer (a status or NaN). Any function of that form can be scored (``score.py``).

The NumPy baselines (time stepping, the report's Taylor-12 method, straight-line LET)
know no ellipses: an ellipse row reaches them as its osculating circle (the row's
curvature), which is what a user of those methods would give them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE.parent.parent)]

import baselines  # noqa: E402  (benchmarks/baselines.py)

#: pairs per llt_jax call: every call is padded to this many (one compiled shape)
PAD = 512


def _fields(a, b):
    """Per-UAV fields of the 2P UAVs (pair k = rows 2k, 2k + 1)."""
    rows = np.empty((2 * a.shape[0], a.shape[1]))
    rows[0::2], rows[1::2] = a, b
    return rows


def _swarm(rows, dtype):
    import jax.numpy as jnp

    import llt_jax

    def arr(x):
        return jnp.asarray(np.ascontiguousarray(x), dtype)

    ellipse = None
    if np.any(rows[:, 7] > 0):
        ellipse = llt_jax.EllipseAxes(arr(rows[:, 7]), arr(np.where(rows[:, 7] > 0,
                                                                    rows[:, 8], 0.0)),
                                      arr(rows[:, 9]))
    return llt_jax.Swarm(arr(rows[:, :3]), arr(rows[:, 3]), arr(rows[:, 4]), arr(rows[:, 5]),
                         arr(rows[:, 6]), ellipse=ellipse)


def llt_jax_method(dtype_name: str, pad: int = PAD, split_ellipses: bool = True):
    """llt_jax.lifetime_pairs (default tol 1 cm) in float64 or float32: one call per
    ``pad`` pairs (padded with unlinked pairs, so one compiled shape serves every call),
    pairs with an ellipse in calls of their own unless ``split_ellipses`` is False."""
    def method(a, b, r, horizon):
        import jax
        import jax.numpy as jnp

        import llt_jax

        dtype = jnp.float64 if dtype_name == "float64" else jnp.float32
        if dtype_name == "float64" and not jax.config.jax_enable_x64:
            raise RuntimeError("llt_jax float64 needs jax_enable_x64")
        p = a.shape[0]
        t = np.full(p, np.nan)
        failed = np.zeros(p, bool)
        ell = ((a[:, 7] > 0) | (b[:, 7] > 0)) & split_ellipses
        for group in (np.flatnonzero(~ell), np.flatnonzero(ell)):
            for start in range(0, group.size, pad):
                idx = group[start:start + pad]
                n = idx.size
                pa, pb = np.zeros((pad, a.shape[1])), np.zeros((pad, a.shape[1]))
                pa[:n], pb[:n] = a[idx], b[idx]
                pb[n:, 0] = 1e3                         # padding: 1 km apart, range 1 m
                ranges = np.ones(2 * pad)
                ranges[0:2 * n:2] = ranges[1:2 * n:2] = r[idx]
                hz = np.ones(pad)
                hz[:n] = horizon[idx]
                swarm = _swarm(_fields(pa, pb), dtype)
                pairs = np.arange(2 * pad).reshape(pad, 2)
                llt, status = llt_jax.lifetime_pairs(
                    swarm, pairs, jnp.asarray(ranges, dtype), jnp.asarray(hz, dtype),
                    capacity=pad, return_status=True, on_failure="ignore")
                llt, status = np.asarray(llt, float)[:n], np.asarray(status)[:n]
                t[idx] = llt
                failed[idx] = (status != 0) | np.isnan(llt)
        return t, failed

    return method


def _baseline_fields(rows):
    return rows[:, :3], rows[:, 3], rows[:, 4], rows[:, 5], rows[:, 6]


def time_stepping(dt: float):
    """benchmarks/baselines.py time stepping at step ``dt`` s; pairs grouped by horizon
    (powers of 2), a step time beyond a pair's own horizon read as +inf."""
    def method(a, b, r, horizon):
        p = a.shape[0]
        t = np.full(p, np.inf)
        bucket = np.ceil(np.log2(horizon)).astype(int)
        for k in np.unique(bucket):
            idx = np.flatnonzero(bucket == k)
            rows = _fields(a[idx], b[idx])
            ranges = np.repeat(r[idx], 2)
            pairs = np.arange(2 * idx.size).reshape(-1, 2)
            out = baselines.time_stepping_lifetimes(*_baseline_fields(rows), pairs, ranges,
                                                    dt, float(horizon[idx].max()))
            t[idx] = np.where(out > horizon[idx], np.inf, out)
        return t, np.zeros(p, bool)

    return method


def report_taylor(a, b, r, horizon):
    """The report's method (benchmarks/baselines.py): 12-term Taylor series, numpy.roots,
    the smallest positive real root, altitude dropped as in the report; a root beyond the
    horizon read as +inf."""
    rows = _fields(a, b)
    pairs = np.arange(rows.shape[0]).reshape(-1, 2)
    out = baselines.report_taylor_lifetimes(*_baseline_fields(rows), pairs, np.repeat(r, 2))
    return np.where(out > horizon, np.inf, out), np.zeros(a.shape[0], bool)


def straight_let(a, b, r, horizon):
    """Straight-line link expiration time (llt_jax.routing.let.expiration_time) from the
    current velocities (V cos psi, V sin psi, vz)."""
    from llt_jax.routing.let import expiration_time

    def velocity(x):
        return np.c_[x[:, 4] * np.cos(x[:, 3]), x[:, 4] * np.sin(x[:, 3]), x[:, 6]]

    out = expiration_time(a[:, :3] - b[:, :3], velocity(a) - velocity(b), r, horizon)
    return out, np.zeros(a.shape[0], bool)


#: name -> method, in the table's order
METHODS = {
    "llt_jax float64": llt_jax_method("float64"),
    "llt_jax float32": llt_jax_method("float32"),
    "time stepping 1 s": time_stepping(1.0),
    "time stepping 0.1 s": time_stepping(0.1),
    "report Taylor-12": report_taylor,
    "straight-line LET": straight_let,
}

__all__ = ["METHODS", "llt_jax_method", "time_stepping", "report_taylor", "straight_let"]
