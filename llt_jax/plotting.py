"""Figures: the swarm with its links and routes, and atomic PNG writes for every figure."""

from __future__ import annotations

import io
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from .io.atomic import atomic_write
from .motion import positions

__all__ = ["plot_swarm", "save_figure", "RouteDrawing", "require_matplotlib"]

# route styles, in colours the link scale (inferno: black-purple-red-orange) does not use;
# the first route is drawn solid on top, the others dashed
_ROUTE_STYLES = [dict(color="#0a84ff", lw=3.2, ls="-"), dict(color="#00c853", lw=2.2, ls="--"),
                 dict(color="#00e5ff", lw=2.2, ls=":")]
# links that outlive the horizon: one hue the link scale and the routes do not use, drawn
# wide enough to see beside the coloured links
_UNBROKEN = dict(color="#17becf", lw=1.8, ls="-")


class RouteDrawing(NamedTuple):
    """A route to draw: its UAV rows (source first) and its legend text."""

    nodes: Sequence[int]
    label: str


def require_matplotlib():
    """Import matplotlib for files (Agg); ValueError saying how to install it."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ValueError("the picture needs matplotlib: pip install 'llt_jax[plot]'") from None
    return plt


def plot_swarm(swarm, llt, png: Path, *, ahead: float = 60.0, routes=(), ids=None,
               horizon: float | None = None, title: str = "") -> None:
    """PNG of the swarm: UAVs, their tracks ``ahead`` seconds on, links coloured by LLT and
    the given routes on top.

    Links are coloured on a log scale that stays dark for the shortest-lived (drawn
    last, thickest: the ones that matter for routing); links that do not break within
    the horizon get one light colour. The colour bar matches the plot's height.

    Args:
      swarm: the :class:`llt_jax.Swarm`.
      llt: (N, N) lifetimes, s.
      png: output path (written atomically).
      ahead: s of track drawn after t0.
      routes: :class:`RouteDrawing` s; the ends of the first are labelled with their ids.
      ids: (N,) UAV ids for the labels (default row numbers).
      horizon: s, for the legend of unbroken links.
      title: the figure title (default: the UAV count and ``ahead``).
    """
    plt = require_matplotlib()
    from matplotlib import patheffects
    from matplotlib.collections import LineCollection
    from matplotlib.colors import ListedColormap, LogNorm
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    m = np.asarray(llt, float)
    n = m.shape[0]
    ids = [str(k) for k in range(n)] if ids is None else [str(u) for u in ids]
    p0 = np.asarray(swarm.position, float)
    track = np.asarray(positions(swarm, np.linspace(0.0, ahead, 31)), float)   # (T, N, 3)
    i, j = np.nonzero(np.triu(m > 0, 1))
    life = m[i, j]
    finite = np.isfinite(life)

    fig, ax = plt.subplots(figsize=(9.5, 8))
    ax.add_collection(LineCollection(np.transpose(track[:, :, :2], (1, 0, 2)), colors="0.8",
                                     lw=0.6, zorder=1))
    if (~finite).any():
        ax.add_collection(LineCollection(np.stack([p0[i[~finite], :2], p0[j[~finite], :2]], 1),
                                         colors=_UNBROKEN["color"], lw=_UNBROKEN["lw"],
                                         linestyles=[_UNBROKEN["ls"]], zorder=3.5))
        ax.plot([], [], **_UNBROKEN,
                label="unbroken" + (f" within {horizon:g} s" if horizon else "")
                      + f" ({int((~finite).sum())} links)")
    cmap = ListedColormap(plt.get_cmap("inferno")(np.linspace(0.0, 0.82, 256)))  # no pale end
    lc = None
    if finite.any():
        order = np.argsort(-life[finite])                      # shortest drawn last, on top
        fi, fj, fl = i[finite][order], j[finite][order], life[finite][order]
        lo, hi = max(float(fl.min()), 0.1), max(float(fl.max()), 0.2)
        norm = LogNorm(vmin=lo, vmax=max(hi, lo * 1.01))
        width = 0.7 + 1.6 * (1 - (np.log(np.clip(fl, lo, hi)) - np.log(lo))
                             / max(np.log(hi / lo), 1e-12))
        lc = LineCollection(np.stack([p0[fi, :2], p0[fj, :2]], 1), cmap=cmap, norm=norm,
                            lw=width, zorder=3)
        lc.set_array(fl)
        ax.add_collection(lc)
    ax.scatter(p0[:, 0], p0[:, 1], s=7, c="k", zorder=4)
    for k, route in enumerate(routes):
        r = np.asarray(route.nodes, int)
        if r.size < 2:
            continue
        style = _ROUTE_STYLES[k % len(_ROUTE_STYLES)]
        halo = [patheffects.Stroke(linewidth=style["lw"] + 2.5, foreground="white"),
                patheffects.Normal()]
        ax.plot(p0[r, 0], p0[r, 1], zorder=6 - k * 0.1, label=route.label, path_effects=halo,
                **style)
        # relays on top of their route line, or the line hides them
        ax.scatter(p0[r[1:-1], 0], p0[r[1:-1], 1], s=26, c="white", zorder=6.5 - k * 0.1,
                   edgecolors=style["color"], linewidths=1.6)
        if k == 0:
            ax.scatter(p0[r[[0, -1]], 0], p0[r[[0, -1]], 1], s=80, c=style["color"], zorder=7,
                       edgecolors="white", linewidths=1.5)
            for end, tag in ((r[0], "source"), (r[-1], "destination")):
                ax.annotate(f"{tag} {ids[end]}", p0[end, :2], xytext=(6, 6),
                            textcoords="offset points", fontsize=10, fontweight="bold",
                            zorder=8, bbox=dict(boxstyle="round,pad=0.2", fc="white",
                                                ec=style["color"], alpha=0.9))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x, m")
    ax.set_ylabel("y, m")
    ax.set_title(title or f"{n} UAVs, tracks {ahead:.0f} s ahead")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=9, framealpha=0.9)
    if lc is not None:
        cax = make_axes_locatable(ax).append_axes("right", size="3.5%", pad=0.12)
        fig.colorbar(lc, cax=cax).set_label("link lifetime, s (log scale)")
    save_figure(fig, png)


def save_figure(fig, png: Path, dpi: int = 110) -> None:
    """Write a matplotlib figure as PNG atomically (no half-written picture) and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    atomic_write(png, buf.getvalue())
