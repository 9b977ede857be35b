"""Checks of LLT matrices and node ids shared by every route function.

An LLT matrix is (N, N), real, >= 0 (0 = no link, +inf = never breaks), not NaN and
symmetric within ``SYMMETRY_RTOL`` / ``SYMMETRY_ATOL``. Node ids are row indices.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = ["validate_llt", "as_float_matrix", "value_flags", "raise_for_flags", "check_node",
           "is_tracer", "SYMMETRY_RTOL", "SYMMETRY_ATOL"]

#: Relative tolerance of the symmetry check ``|LLT_ij - LLT_ji| <= atol + rtol min(...)``.
SYMMETRY_RTOL = 1e-5
#: Absolute tolerance of the symmetry check, seconds.
SYMMETRY_ATOL = 1e-6

_TILE = 128   # tile side of the blocked symmetry check


def is_tracer(x) -> bool:
    return isinstance(x, jax.core.Tracer)


def as_float_matrix(llt, name: str = "llt") -> jax.Array:
    """Shape and dtype checks (no value checks): a square 2-D real float jax array."""
    if not isinstance(llt, jax.Array):
        try:
            llt = np.asarray(llt)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{name}: expected a square 2-D numeric array ({e})") from None
    shape, dtype = tuple(llt.shape), np.dtype(llt.dtype)
    if len(shape) != 2 or shape[0] != shape[1]:
        raise ValueError(f"{name}: expected a square 2-D array (N, N), got shape {shape}")
    if dtype.kind in "biu":
        dtype = np.dtype(jnp.zeros((), float).dtype)   # default float (float64 under x64)
    elif dtype.kind == "f":
        if dtype.itemsize < 4:
            dtype = np.dtype(np.float32)
    else:
        raise ValueError(f"{name}: expected real numbers (LLT in seconds), got dtype {dtype}")
    return jnp.asarray(llt, dtype=dtype) if llt.dtype != dtype else jnp.asarray(llt)


def _asymmetric(a, b):
    """True where a != b beyond the tolerance (inf == inf is symmetric; inf vs finite is not)."""
    tol = SYMMETRY_ATOL + SYMMETRY_RTOL * jnp.minimum(jnp.abs(a), jnp.abs(b))
    return (a != b) & ~(jnp.abs(a - b) <= tol)


def _symmetry_flag(x):
    """Blocked check of ``x == x.T`` within tolerance: reads tile pairs (I, J), J >= I.

    XLA's CPU transpose of a whole large matrix is slow and cache-hostile; tiles of
    128 x 128 keep both reads in cache. The last tile start is clamped to N - b, so
    tiles overlap instead of needing padding.
    """
    n = x.shape[0]
    b = min(_TILE, n)
    nb = -(-n // b)

    def start(i):
        return jnp.minimum(i * b, n - b)

    def outer(i, flag):
        def inner(j, flag):
            si, sj = start(i), start(j)
            t1 = lax.dynamic_slice(x, (si, sj), (b, b))
            t2 = lax.dynamic_slice(x, (sj, si), (b, b))
            return flag | jnp.any(_asymmetric(t1, t2.T))
        return lax.fori_loop(i, nb, inner, flag)

    return lax.fori_loop(0, nb, outer, jnp.zeros((), bool))


def _bad_value_flag(x):
    return jnp.any(~(x >= 0))    # NaN or negative


@jax.jit
def value_flags(x):
    return _bad_value_flag(x), _symmetry_flag(x)


def raise_for_flags(bad, asym, name: str) -> None:
    if bool(bad):
        raise ValueError(f"{name}: LLT values must be >= 0 seconds (0 = no link, inf = never "
                         "breaks) and not NaN; found a negative or NaN entry")
    if bool(asym):
        raise ValueError(f"{name}: LLT matrix must be symmetric (LLT_ij == LLT_ji within "
                         f"rtol={SYMMETRY_RTOL:g}, atol={SYMMETRY_ATOL:g} s); it is not")


def validate_llt(llt, name: str = "llt") -> jax.Array:
    """Check an LLT matrix and return it as a float jax array.

    Args:
      llt: (N, N) link lifetimes, seconds: 0 where no link, +inf where the link never
        breaks. Integer or boolean input is converted to the default float dtype.
      name: argument name used in error messages.

    Returns:
      The matrix as a jax array (float32, or float64 when the input is float64 and
      ``jax_enable_x64`` is on).

    Raises:
      ValueError: naming ``name``, when the array is not square 2-D, not real, has a
        NaN or negative entry, or is not symmetric within ``SYMMETRY_RTOL`` /
        ``SYMMETRY_ATOL``. The diagonal is checked for NaN/negatives but otherwise
        ignored (a node's link to itself is +inf by convention).
    """
    x = as_float_matrix(llt, name)
    if x.shape[0] and not is_tracer(x):
        raise_for_flags(*value_flags(x), name)
    return x


def check_node(i, n: int, name: str) -> int:
    """An integer node id in [0, n)."""
    if isinstance(i, (bool, np.bool_)):
        raise ValueError(f"{name}: expected an integer node id in [0, {n}), got {i!r}")
    if isinstance(i, (np.ndarray, jax.Array)) and i.ndim == 0:
        if not np.issubdtype(i.dtype, np.integer):
            raise ValueError(f"{name}: expected an integer node id in [0, {n}), got {i!r}")
        i = int(i)
    if not isinstance(i, (int, np.integer)):
        raise ValueError(f"{name}: expected an integer node id in [0, {n}), got {i!r}")
    i = int(i)
    if not 0 <= i < n:
        raise ValueError(f"{name}: node {i} out of range; expected 0 <= {name} < {n}")
    return i

