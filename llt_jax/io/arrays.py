"""Arrays on disk: ``.npy`` or numeric ``.csv`` (inf written as ``inf``), written atomically."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .atomic import atomic_write

__all__ = ["save_array", "load_array"]


def save_array(path, array) -> None:
    """Save an array atomically: ``.csv`` as text (inf written as ``inf``), else ``.npy``."""
    path = Path(path)
    arr = np.asarray(array)
    buf = io.BytesIO()
    if path.suffix.lower() == ".csv":
        np.savetxt(buf, np.atleast_2d(arr) if arr.ndim < 2 else arr, delimiter=",", fmt="%.17g")
    elif path.suffix.lower() == ".npy":
        np.save(buf, arr)
    else:
        raise ValueError(f"{path}: unknown output suffix {path.suffix!r}; expected .npy or .csv")
    atomic_write(path, buf.getvalue())


def load_array(path) -> np.ndarray:
    """Load a ``.npy`` or numeric ``.csv`` array; ValueError names the file on failure."""
    path = Path(path)
    try:
        if path.suffix.lower() == ".npy":
            return np.load(path, allow_pickle=False)
        if path.suffix.lower() == ".csv":
            return np.loadtxt(path, delimiter=",", ndmin=2)
    except (OSError, ValueError, EOFError) as e:
        raise ValueError(f"{path}: cannot read array ({e})") from None
    raise ValueError(f"{path}: unknown suffix {path.suffix!r}; expected .npy or .csv")
