"""Host-side batching: fixed-size chunks and padded sizes, so that one compiled kernel
serves every input size instead of one compile per size."""

from __future__ import annotations

import numpy as np

__all__ = ["chunks", "padded", "bucket"]


def chunks(count: int, size: int):
    """(start, stop) of consecutive chunks of ``size`` covering ``range(count)``."""
    for a in range(0, count, size):
        yield a, min(a + size, count)


def padded(a, size: int, fill):
    """``a`` (NumPy, leading axis <= size) padded with ``fill`` to ``size`` rows."""
    a = np.asarray(a)
    out = np.full((size,) + a.shape[1:], fill, a.dtype)
    out[:a.shape[0]] = a
    return out


def bucket(n: int) -> int:
    """Padded size: sizes of similar magnitude share one compiled kernel.

    Powers of two from 64 to 1024 (a small swarm costs nothing to pad, and a compile
    costs seconds), then steps of 1/8 (at most 12.5 % padding on big inputs).
    """
    if n <= 1024:
        return max(64, 1 << max(0, n - 1).bit_length())
    step = 1 << ((n - 1).bit_length() - 4)
    return -(-n // step) * step
