"""Input limits every check shares: magnitudes a float format can hold, and concrete inputs.

**Magnitudes.** A length or time x is stored to about |x| eps (eps = 2^-52 in float64,
2^-23 in float32). The solver squares distances and ranges and subtracts times, so a
value whose rounding alone is larger than the answers it feeds (the default tolerance is
1 cm) gives a number that means nothing, and past about 1e154 the squares overflow (pairs
with i == j and duplicates once came back from 1e200 m). Every input check refuses
magnitudes above :func:`max_magnitude`:

=========  ==========  ========================================
dtype      bound        rounding at the bound
=========  ==========  ========================================
float64    1e15         0.125 (m or s)
float32    1e6          0.0625 (m or s)
=========  ==========  ========================================

for coordinates (m), times (s), speeds and climb rates (m/s), curvatures (1/m), headings
(rad), ranges (m), horizons (s) and ellipse axes (m). Shift a far-away origin (UTM
northings are ~5e6 m) or use float64 (``jax.config.update("jax_enable_x64", True)``).

**Concrete inputs.** A front end whose output size depends on the data, or that reads
values on the host, cannot run under ``jax.jit``; :func:`require_concrete` says so in
one sentence and names what to use instead.

This module does not import JAX at import time (the file readers validate before it).
"""

from __future__ import annotations

import numpy as np

__all__ = ["DEFAULT_CHORD_ERROR", "MAX_MAGNITUDE", "max_magnitude", "check_magnitude", "is_traced",
           "require_concrete", "check_number", "check_bounds"]

#: m, the default bound on the distance between a plan and the waypoints written for it
#: (trace writers, ns-3), here so that the JAX-free trace readers share it.
DEFAULT_CHORD_ERROR = 0.1

#: Largest accepted |value| per float width (bits), in the input's own unit.
MAX_MAGNITUDE = {64: 1e15, 32: 1e6, 16: 1e2}


def max_magnitude(dtype=np.float64) -> float:
    """The largest |value| accepted for inputs computed in ``dtype`` (module doc)."""
    dtype = np.dtype(dtype)
    bits = 8 * dtype.itemsize if dtype.kind == "f" else 64
    return MAX_MAGNITUDE.get(bits, MAX_MAGNITUDE[64])


def check_magnitude(name: str, value, dtype=np.float64, *, unit: str = "m",
                    row: str = "UAV", columns: str | None = None,
                    hint: str | None = None) -> None:
    """ValueError if some finite entry of ``value`` exceeds :func:`max_magnitude` (NaN and
    inf are the finiteness checks' business).

    Args:
      name: the field or argument, for the message.
      value: array (or scalar) of numbers.
      dtype: the float dtype the values are computed in.
      unit: their unit, for the message.
      row: what axis 0 indexes ("UAV", "segment", "entry").
      columns: what axis 1 indexes, when ``value`` is 2-D and that matters ("segment").
      hint: what to do, added to the message ("shift the origin").
    """
    a = np.asarray(value, dtype=np.float64)
    bound = max_magnitude(dtype)
    with np.errstate(invalid="ignore"):
        over = np.isfinite(a) & (np.abs(a) > bound)
    if not over.any():
        return
    idx = tuple(int(k) for k in np.argwhere(over)[0]) if a.ndim else ()
    where = ""
    if idx:
        where = f"{row} {idx[0]}: "
        if columns is not None and len(idx) > 1:
            where = f"{row} {idx[0]} {columns} {idx[1]}: "
    dt = np.dtype(dtype)
    hints = ([hint] if hint else []) + ([] if dt.itemsize >= 8 else ["compute in float64"])
    raise ValueError(f"{name}: {where}expected |value| <= {bound:g} {unit} (the {dt.name} "
                     f"spacing there is {float(np.spacing(dt.type(bound))):.2g} {unit}"
                     + "".join(f"; {h}" for h in hints) + f"), got {float(a[idx])!r}")


def is_traced(*trees) -> bool:
    """Whether any leaf of ``trees`` is a JAX tracer (under ``jit``, ``vmap``, ``grad``)."""
    import jax

    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(trees))


def require_concrete(what: str, why: str, instead: str, *trees) -> None:
    """TypeError ``"{what} needs concrete arrays ({why}); under jit use {instead}"`` when any
    leaf of ``trees`` is traced by ``jit`` or ``vmap`` (values unknown). Under ``grad`` /
    ``jvp`` alone the values are known and nothing is raised."""
    import jax

    for leaf in jax.tree_util.tree_leaves(trees):
        if isinstance(leaf, jax.core.Tracer) and leaf.to_concrete_value() is None:
            raise TypeError(f"{what} needs concrete arrays ({why}); under jit use {instead}")


def check_number(name: str, value, *, low: float = -np.inf, high: float = np.inf,
                 low_open: bool = False, allow_inf: bool = False, unit: str = "") -> float:
    """``value`` as a float in [low, high] (or (low, high] with ``low_open``), finite
    (+inf also passes with ``allow_inf``) and, when finite, at most
    :func:`max_magnitude` (float64); ValueError naming ``name`` and what was expected.
    The one scalar-argument check of the library (bools and strings are refused: a
    flag or a text is not a number)."""
    if low > -np.inf and high == np.inf:
        where = f" {'>' if low_open else '>='} {low:g}"
    elif low > -np.inf:
        where = f" in {'(' if low_open else '['}{low:g}, {high:g}]"
    else:
        where = "" if high == np.inf else f" <= {high:g}"
    units = "" if not unit else f" {unit}" if where else f" ({unit})"
    want = ("a number" if allow_inf else "a finite number") + where + units + \
        (" (inf allowed)" if allow_inf else "")
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name}: expected {want}, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {want}, got {value!r}") from None
    ok = np.isfinite(x) or (allow_inf and x == np.inf)
    if not (ok and (x > low if low_open else x >= low) and x <= high):
        raise ValueError(f"{name}: expected {want}, got {value!r}")
    if np.isfinite(x):
        check_magnitude(name, x, unit=unit or "(its unit)")
    return x


def check_bounds(name: str, value, *, low: float = -np.inf, high: float = np.inf,
                 low_open: bool = False, unit: str = "") -> tuple[float, float]:
    """A pair (lo, hi) of :func:`check_number` values with lo <= hi; ValueError naming
    ``name``."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a pair (low, high), got {value!r}") from None
    lo = check_number(f"{name}[0]", lo, low=low, high=high, low_open=low_open, unit=unit)
    hi = check_number(f"{name}[1]", hi, low=low, high=high, low_open=low_open, unit=unit)
    if lo > hi:
        raise ValueError(f"{name}: expected low <= high, got {value!r}")
    return lo, hi
