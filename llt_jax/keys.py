"""Randomness: one convention for the whole package, a ``jax.random`` key (an int is
accepted and taken as ``jax.random.key(int)``)."""

from __future__ import annotations

import numpy as np

__all__ = ["as_key", "uniforms"]


def as_key(key):
    """A ``jax.random`` key from a key or an int seed (the one randomness convention)."""
    import jax

    if isinstance(key, (bool, np.bool_)):
        raise ValueError(f"key: expected a jax.random key or an int seed, got {key!r}")
    if isinstance(key, (int, np.integer)):
        return jax.random.key(int(key))
    try:
        if jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key) or (
                key.dtype == np.uint32 and key.shape == (2,)):
            return key
    except AttributeError:
        pass
    raise ValueError(f"key: expected a jax.random key or an int seed, got {key!r}")


def uniforms(key, shape) -> np.ndarray:
    """Uniform [0, 1) float64 NumPy numbers from a key, the same whatever the x64 setting
    (drawn as 32-bit integers)."""
    import jax
    import jax.numpy as jnp

    return np.asarray(jax.random.bits(as_key(key), shape, jnp.uint32), np.float64) / 2.0 ** 32
