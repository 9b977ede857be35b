"""Candidate pairs from a sweep over strips: O(N log N + pairs) instead of N^2.

UAVs are sorted by (strip, x) with horizontal strips of width w >= every
pair's range. Any pair within range lies in the same strip or in adjacent
strips, with |x_i - x_j| <= w; so each UAV's candidates are two contiguous
runs of the sorted order: later UAVs of its own strip up to x + w, and the
UAVs of the next strip with x in [x - w, x + w]. Every pair is listed once.
The list is a superset of the linked pairs; the exact test is the caller's.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["count_candidates", "candidates"]

_FAR = 1 << 30   # strip of padding rows: never adjacent to a real one


def _sweep(position, width, valid):
    """Sorted order and, per sorted UAV, the two candidate runs [start, end)."""
    n = position.shape[0]
    x, y = position[:, 0], position[:, 1]
    y0 = jnp.min(jnp.where(valid, y, jnp.inf))
    strip = jnp.clip(jnp.floor((y - y0) / width), 0, _FAR - 2).astype(jnp.int32)
    strip = jnp.where(valid, strip, _FAR)
    order = jnp.lexsort((x, strip))
    xs, ss = x[order], strip[order]

    def first_at_or_after(s, xq, inclusive: bool):
        """First sorted index whose (strip, x) is >= (s, xq) (> when ``inclusive``)."""
        lo = jnp.zeros_like(s)
        hi = jnp.full_like(s, n)

        def body(_, c):
            lo, hi = c
            mid = (lo + hi) // 2
            xm, sm = xs[jnp.minimum(mid, n - 1)], ss[jnp.minimum(mid, n - 1)]
            before = (sm < s) | ((sm == s) & ((xm <= xq) if inclusive else (xm < xq)))
            go = lo < hi
            return jnp.where(go & before, mid + 1, lo), jnp.where(go & ~before, mid, hi)

        return jax.lax.fori_loop(0, max(1, n.bit_length()) + 1, body, (lo, hi))[0]

    me = jnp.arange(n, dtype=jnp.int32)
    own_end = first_at_or_after(ss, xs + width, True)
    next_start = first_at_or_after(ss + 1, xs - width, False)
    next_end = first_at_or_after(ss + 1, xs + width, True)
    real = ss < _FAR
    own = jnp.where(real, jnp.maximum(own_end - me - 1, 0), 0)
    nxt = jnp.where(real, jnp.maximum(next_end - next_start, 0), 0)
    return order, me + 1, own, next_start, nxt


def count_candidates(position, width, valid):
    """Number of candidate pairs the sweep lists (for a static buffer size)."""
    _, _, own, _, nxt = _sweep(position, width, valid)
    return jnp.sum(own) + jnp.sum(nxt)


def candidates(position, width, valid, size: int):
    """The first ``size`` candidate pairs (i, j) in original indices, and their count.

    Args:
      position: (N, 3) m.
      width: strip width, m, at least the largest pair range.
      valid: (N,) bool; invalid rows (padding) take part in no pair.
      size: static buffer length; slots past the count repeat pair (0, 0).

    Returns:
      (i (size,), j (size,), count).
    """
    order, own_start, own, next_start, nxt = _sweep(position, width, valid)
    per = own + nxt
    ends = jnp.cumsum(per)
    count = ends[-1]
    k = jnp.arange(size, dtype=ends.dtype)
    a = jnp.minimum(jnp.searchsorted(ends, k, side="right"), position.shape[0] - 1)
    local = k - (ends[a] - per[a])
    b = jnp.where(local < own[a], own_start[a] + local, next_start[a] + local - own[a])
    used = k < count
    i = jnp.where(used, order[a], 0)
    j = jnp.where(used, order[jnp.clip(b, 0, position.shape[0] - 1)], 0)
    return i, j, count
