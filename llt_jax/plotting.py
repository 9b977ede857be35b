"""Figures: the swarm with its links and routes, and atomic PNG writes for every figure."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .io.atomic import atomic_write
from .motion import positions

__all__ = ["plot_swarm", "save_figure"]


def plot_swarm(swarm, llt, png: Path, ahead: float = 60.0, route=None, title: str = "") -> None:
    """PNG of the swarm: UAVs, their trajectories ``ahead`` seconds on, links coloured by
    LLT (log scale, unbroken links darkest), and an optional route drawn on top."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
        from matplotlib.colors import LogNorm
    except ImportError:
        raise ValueError("the demo plot needs matplotlib: pip install 'llt_jax[plot]'") from None
    m = np.asarray(llt, float)
    p0 = np.asarray(swarm.position, float)
    track = np.asarray(positions(swarm, np.linspace(0.0, ahead, 31)), float)   # (T, N, 3)
    i, j = np.nonzero(np.triu(m > 0, 1))
    life = m[i, j]
    finite = np.isfinite(life)
    top = float(life[finite].max()) if finite.any() else 1.0
    shown = np.where(finite, life, top * 2)
    fig, ax = plt.subplots(figsize=(9, 8))
    for k in range(p0.shape[0]):
        ax.plot(track[:, k, 0], track[:, k, 1], color="0.75", lw=0.6, zorder=1)
    segs = np.stack([p0[i, :2], p0[j, :2]], 1)
    lc = LineCollection(segs, cmap="viridis_r", lw=1.0, zorder=2,
                        norm=LogNorm(vmin=max(shown.min(), 0.1), vmax=shown.max()))
    lc.set_array(shown)
    ax.add_collection(lc)
    ax.scatter(p0[:, 0], p0[:, 1], s=6, c="k", zorder=3)
    if route is not None and len(route) > 1:
        r = np.asarray(route)
        ax.plot(p0[r, 0], p0[r, 1], color="crimson", lw=2.5, zorder=4, label="best route")
        ax.scatter(p0[r[[0, -1]], 0], p0[r[[0, -1]], 1], s=60, c="crimson", zorder=5)
        ax.legend(loc="upper right")
    fig.colorbar(lc, ax=ax, label="link lifetime, s (unbroken: top)")
    ax.set_aspect("equal")
    ax.set_xlabel("x, m")
    ax.set_ylabel("y, m")
    ax.set_title(title or f"{p0.shape[0]} UAVs, trajectories {ahead:.0f} s ahead")
    save_figure(fig, png)


def save_figure(fig, png: Path, dpi: int = 110) -> None:
    """Write a matplotlib figure as PNG atomically (no half-written picture) and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    atomic_write(png, buf.getvalue())
