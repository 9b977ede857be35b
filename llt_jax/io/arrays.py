"""Arrays on disk: ``.npy`` or numeric ``.csv`` (inf written as ``inf``), written atomically.

Lifetime matrices with their UAV ids, and pair lists, are in :mod:`llt_jax.io.links`.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np

from .atomic import atomic_write

__all__ = ["save_array", "load_array"]


def save_array(array, path) -> None:
    """Save an array atomically: ``.csv`` as text (inf written as ``inf``), else ``.npy``.

    Raises:
      ValueError: another suffix, a missing folder, or a CSV of more than 2 dimensions.
    """
    path = Path(path)
    arr = np.asarray(array)
    buf = io.BytesIO()
    if path.suffix.lower() == ".csv":
        if arr.ndim > 2:
            raise ValueError(f"{path}: a CSV holds at most 2 dimensions, got shape {arr.shape}")
        np.savetxt(buf, np.atleast_2d(arr) if arr.ndim < 2 else arr, delimiter=",", fmt="%.17g")
    elif path.suffix.lower() == ".npy":
        np.save(buf, arr)
    else:
        raise ValueError(f"{path}: unknown output suffix {path.suffix!r}; expected .npy or .csv")
    atomic_write(path, buf.getvalue())


def load_array(path) -> np.ndarray:
    """Load a ``.npy`` or numeric ``.csv`` array (2-D for CSV).

    Raises:
      ValueError: naming the file: unreadable, empty, malformed, or another suffix.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".npy", ".csv"):
        raise ValueError(f"{path}: unknown suffix {path.suffix!r}; expected .npy or .csv")
    try:
        if suffix == ".npy":
            return np.load(path, allow_pickle=False)
        with warnings.catch_warnings():
            warnings.simplefilter("error")   # NumPy only warns about an empty file
            return np.loadtxt(path, delimiter=",", ndmin=2)
    except UserWarning:
        raise ValueError(f"{path}: empty file, expected comma-separated numbers") from None
    except (OSError, ValueError, EOFError) as e:
        why = e.strerror if isinstance(e, OSError) and e.strerror else e
        raise ValueError(f"{path}: cannot read array ({why})") from None
