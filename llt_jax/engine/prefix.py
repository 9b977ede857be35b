"""Ranks and compaction of boolean masks, by population counts of 32-bit words.

XLA's cumsum on CPU costs about as much as a distance evaluation per element; a mask's
ranks need only a population count per element and a cumsum over 1/32 of them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["ranks", "compact", "refill"]


def ranks(mask):
    """Exclusive running count of True entries of a 1-D ``mask`` (int32), and the total.

    rank[k] = #{k' < k : mask[k']}. Any length (padded to a multiple of 32 inside).
    """
    n = mask.shape[0]
    pad = -n % 32
    m = jnp.pad(mask, (0, pad)) if pad else mask
    bit = jnp.arange(32, dtype=jnp.uint32)
    words = jnp.sum(m.reshape(-1, 32).astype(jnp.uint32) << bit, axis=1, dtype=jnp.uint32)
    per_word = jax.lax.population_count(words).astype(jnp.int32)
    before = jnp.cumsum(per_word, dtype=jnp.int32) - per_word
    below = jax.lax.population_count(words[:, None] & ((jnp.uint32(1) << bit) - 1))
    out = (before[:, None] + below.astype(jnp.int32)).reshape(-1)
    return (out[:n] if pad else out), jnp.sum(per_word, dtype=jnp.int32)


def compact(mask, size: int):
    """Indices of the first ``size`` True entries of ``mask``, in order (a scatter).

    Returns (indices (size,) int32, count, ranks): entries past ``count`` are 0;
    ``ranks`` is :func:`ranks`' exclusive count (a True entry with rank >= size did not
    fit).
    """
    r, count = ranks(mask)
    slot = jnp.where(mask, r, size)
    idx = jnp.zeros(size, jnp.int32).at[slot].set(
        jnp.arange(mask.shape[0], dtype=jnp.int32), mode="drop")
    return idx, count, r


def refill(free, ptr, available):
    """The lane pools' one refill: free lanes take the next queue entries, in lane order.

    Args: ``free`` (W,) bool lanes without work; ``ptr`` the next queue entry;
    ``available`` the number of entries in the queue. Returns (take (W,) bool, entry
    (W,) int32: the entry each taking lane gets, ptr after the refill).
    """
    rank, n_free = ranks(free)
    take = free & (ptr + rank < available)
    return take, ptr + rank, jnp.minimum(ptr + n_free, available)
