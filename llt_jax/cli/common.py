"""Pieces every subcommand shares: precision and compile cache, number arguments, the
summary line. Nothing here imports JAX at module import time."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

__all__ = ["setup_jax", "summary_line", "positive", "add_precision"]


def setup_jax(precision: str = "float64") -> None:
    """Precision for this process, and JAX's persistent compilation cache so repeated
    runs reuse compiled kernels (``LLT_JAX_CACHE`` sets the folder; empty disables)."""
    import jax

    jax.config.update("jax_enable_x64", precision == "float64")
    cache = os.environ.get("LLT_JAX_CACHE", str(Path.home() / ".cache" / "llt_jax" / "xla"))
    if cache:
        try:
            Path(cache).mkdir(parents=True, exist_ok=True)
            jax.config.update("jax_compilation_cache_dir", cache)
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        except OSError:
            pass   # a read-only home only costs compile time


def summary_line(llt, seconds: float) -> str:
    """UAVs, linked pairs, shortest and median LLT of a lifetime matrix, and the time taken."""
    import numpy as np

    m = np.asarray(llt)
    n = m.shape[0]
    upper = m[np.triu_indices(n, 1)]
    linked = upper[upper > 0]
    finite = linked[np.isfinite(linked)]
    shortest = f"{finite.min():.3f} s" if finite.size else "none"
    median = f"{np.median(linked):.3f} s" if linked.size else "none"
    return (f"UAVs: {n}  linked pairs: {linked.size}  unbroken within horizon: "
            f"{linked.size - finite.size}  shortest LLT: {shortest}  median LLT: {median}  "
            f"time: {seconds:.3f} s")


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def add_precision(q) -> None:
    """The ``--precision`` option every subcommand that computes takes."""
    q.add_argument("--precision", choices=("float64", "float32"), default="float64")
