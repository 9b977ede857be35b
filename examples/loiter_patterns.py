"""Loiter patterns as plans, and an elliptical orbit, drawn with their parameters.

Circle, racetrack and figure-eight are periodic plans of arcs and straights
(:mod:`llt_jax.loiter`); the ellipse is flown at constant ground speed through the
Fourier inverse arc length (:mod:`llt_jax.ellipse`). Each panel shows one lap with the
segment joints, the reference point (phase 0), the UAV's start (its phase) and arrows
in the flight direction; the title line gives the lap time and, for the ellipse, the
number of series terms and the proven position error bound.

    python examples/loiter_patterns.py [--png PATH]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import jax
import numpy as np


def patterns():
    """The four examples: (title, parameter lines, track (T, 2), joints, start, reference
    point, dimension lines [(from, to, label)])."""
    from llt_jax import (Ellipse, circle_orbit, ellipse_coefficients, ellipse_error_bound,
                         ellipse_position_velocity, ellipse_terms, figure_eight,
                         loiter_period, plan_positions, racetrack)

    out = []

    def from_plan(title, lines, plan, lap, ref_point, dims):
        t = np.linspace(0.0, lap, 721)
        track = np.asarray(plan_positions(plan, t))[:, 0, :2]
        start = np.asarray(plan.start[0])
        joints = np.asarray(plan_positions(plan, start[np.isfinite(start) & (start < lap)]))
        out.append((title, lines, track, joints[:, 0, :2], track[0], np.asarray(ref_point),
                    dims))

    theta = math.radians(20.0)
    axis = np.array([math.cos(theta), math.sin(theta)])
    left = np.array([-axis[1], axis[0]])

    lap = float(loiter_period("circle", 300.0, 20.0)[()])
    from_plan("circle_orbit", ["R = 300 m, V = 20 m/s, CCW", "phase 0.125 (from c + R u)",
                               f"lap {lap:.1f} s, 1 arc a lap"],
              circle_orbit([[0.0, 0.0]], 300.0, 20.0, lap, orientation=theta, phase=0.125),
              lap, 300.0 * axis, [(np.zeros(2), -300.0 * (axis + left) / math.sqrt(2), "R")])

    lap = float(loiter_period("racetrack", 200.0, 25.0, 800.0)[()])
    from_plan("racetrack", ["R = 200 m, L = 800 m, V = 25 m/s, CW",
                            "orientation 20 deg, phase 0.3", f"lap {lap:.1f} s, 4 segments"],
              racetrack([[0.0, 0.0]], 200.0, 800.0, 25.0, lap, orientation=theta,
                        direction="cw", phase=0.3),
              lap, -400.0 * axis + 200.0 * left,
              [(-400.0 * axis - 260.0 * left, 400.0 * axis - 260.0 * left, "L"),
               (400.0 * axis, 400.0 * axis + 200.0 * left, "R")])

    lap = float(loiter_period("figure_eight", 250.0, 18.0)[()])
    from_plan("figure_eight", ["R = 250 m, V = 18 m/s", "+u lobe CCW, other lobe CW",
                               f"phase 0.6, lap {lap:.1f} s, 2 arcs"],
              figure_eight([[0.0, 0.0]], 250.0, 18.0, lap, orientation=theta, phase=0.6),
              lap, np.zeros(2), [(250.0 * axis, 250.0 * axis + 250.0 * left, "R"),
                                 (-250.0 * axis, -250.0 * axis - 250.0 * left, "R")])

    e = Ellipse.create([[0.0, 0.0]], 600.0, 240.0, theta, 1, 22.0, 2.0)
    k = ellipse_terms(e, 1e-6)
    series = ellipse_coefficients(e, k)
    lap = float(series.perimeter[0]) / 22.0
    t = np.linspace(0.0, lap, 721)
    track = np.asarray(ellipse_position_velocity(series, t[:, None])[0])[:, 0, :2]
    bound = float(ellipse_error_bound(e, k)[0])
    out.append(("ellipse (constant ground speed)",
                ["a = 600 m, b = 240 m, V = 22 m/s, CCW", "phase E0 = 2 rad; dots: every lap/12",
                 f"lap {lap:.1f} s, K = {k} terms, error <= {bound:.1e} m"],
                track, track[::60], track[0], 600.0 * axis,
                [(np.zeros(2), 600.0 * axis, "a"), (np.zeros(2), 240.0 * left, "b")]))
    return out, theta


def plot(png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from llt_jax.plotting import save_figure

    panels, theta = patterns()
    fig, axes = plt.subplots(2, 2, figsize=(11, 9.5), dpi=110)
    for ax, (title, lines, track, joints, start, ref, dims) in zip(axes.ravel(), panels):
        ax.plot(track[:, 0], track[:, 1], color="C0", lw=1.8, zorder=2)
        for p0, p1, label in dims:
            ax.annotate("", xy=p1, xytext=p0, zorder=1,
                        arrowprops=dict(arrowstyle="<->", color="C1", lw=1.2))
            mid = (p0 + p1) / 2
            ax.text(mid[0], mid[1], f" {label}", color="C1", fontsize=11, weight="bold",
                    ha="left", va="bottom", zorder=5)
        step = len(track) // 8
        for m in range(step // 2, len(track) - 1, step):          # flight direction
            ax.annotate("", xy=track[m + 2], xytext=track[m],
                        arrowprops=dict(arrowstyle="-|>", color="C0", lw=1.5), zorder=3)
        kind = "equal time steps" if title.startswith("ellipse") else "segment joints"
        ax.scatter(joints[:, 0], joints[:, 1], s=22, c="k", zorder=4, label=kind)
        ax.scatter(*ref, s=70, marker="s", facecolors="none", edgecolors="C2", lw=1.5,
                   zorder=5, label="reference point (phase 0)")
        ax.scatter(*start, s=80, marker="*", c="C3", zorder=6, label="start (t = 0)")
        span = np.abs(track).max() * 1.15
        u = np.array([math.cos(theta), math.sin(theta)])
        ax.plot([-span * u[0], span * u[0]], [-span * u[1], span * u[1]], ls=":", c="0.6",
                lw=1, zorder=1)
        ax.scatter([0.0], [0.0], marker="+", s=60, c="0.3", zorder=1)
        ax.text(0.02, 0.98, "\n".join(lines), transform=ax.transAxes, va="top", ha="left",
                fontsize=9, bbox=dict(boxstyle="round", fc="white", ec="0.8", alpha=0.9))
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.set_xlim(-span, span)
        ax.set_ylim(-span, span)
        ax.set_xlabel("x, m")
        ax.set_ylabel("y, m")
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle("Loiter patterns (orientation 20 deg, dotted: the pattern axis u; "
                 "+: centre)", fontsize=11)
    save_figure(fig, png)


def main(argv=None) -> None:
    jax.config.update("jax_enable_x64", True)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--png", type=Path, default=Path(__file__).with_suffix(".png"))
    args = p.parse_args(argv)
    plot(args.png)
    print(f"plot: {args.png}")


if __name__ == "__main__":
    main()
