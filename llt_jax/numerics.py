"""Safe elementwise operations: the one home for division, sinc, angle wrapping and the
in-range test, so that every module handles zeros, signs and gradients the same way.

All functions work on NumPy or JAX arrays, under ``jit``, ``vmap`` and both
differentiation modes, without NaN gradients at the special points. :func:`wrap_angle`
and :func:`in_range` use operators only, so NumPy code (file readers, which run before
JAX is imported) gets NumPy results; the others return JAX arrays.
"""

from __future__ import annotations

import math

__all__ = ["safe_div", "sinc", "sinc_from_sin", "wrap_angle", "in_range", "tree_select",
           "TWO_PI"]

TWO_PI = 2.0 * math.pi

# Below this |x| sinc uses its series 1 - x^2/6 + x^4/120 (error < 1e-17 relative).
_SERIES_BELOW = 1e-3


def safe_div(num, den, fill, xp=None):
    """num / den where den != 0, else ``fill``; the double ``where`` keeps gradients finite.
    ``xp``: the array module (default ``jax.numpy``; ``numpy`` for host code)."""
    if xp is None:
        import jax.numpy as xp

    ok = den != 0
    return xp.where(ok, num / xp.where(ok, den, 1.0), fill)


def sinc_from_sin(x, sin_x):
    """sin(x)/x from a precomputed sin(x) (the kernels already hold it), series near 0."""
    import jax.numpy as jnp

    small = jnp.abs(x) < _SERIES_BELOW
    safe = jnp.where(small, 1.0, x)
    x2 = x * x
    return jnp.where(small, 1.0 - x2 / 6.0 + x2 * x2 / 120.0, sin_x / safe)


def sinc(x):
    """sin(x)/x (unnormalised), 1 at x = 0, smooth there."""
    import jax.numpy as jnp

    return sinc_from_sin(x, jnp.sin(x))


def wrap_angle(angle):
    """Angle wrapped to [-pi, pi), rad."""
    return (angle + math.pi) % TWO_PI - math.pi    # floor modulo for NumPy and JAX alike


def in_range(d2, r):
    """The link test: squared distance ``d2`` (m^2) strictly below ``r^2``.

    A pair exactly at the range is not linked (LLT 0): the lifetime is the first t
    with d(t) >= r.
    """
    return d2 < r * r


def tree_select(mask, new, old):
    """``where(mask, new, old)`` over matching pytrees (``mask`` broadcast against each
    leaf's trailing axes: lanes (W,) and table columns (F, W) alike)."""
    import jax
    import jax.numpy as jnp

    return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), new, old)
