"""The report's trajectory-change argument (its Fig. 3), with numbers.

A smooth-turn run (300 UAVs, 30 minutes, waits uniform in 30-90 s, the
report's setting; buffer boundary, CW/CCW separated by a straight stretch).
Links come up on 1 s Hello ticks. Each link's LLT is predicted at
establishment from the two current states and recomputed at every trajectory
change of either UAV; the true termination comes from the piecewise
trajectories (certified across changes). The table and the figure show the
error of the first prediction against the number of changes before the break,
and of every prediction against the number of changes still to come: exact
with none left, growing with each one.

    python examples/trajectory_changes.py [--n 300] [--duration 1800] [--png PATH]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np

from llt_jax.plotting import save_figure
from llt_jax import SmoothTurn, plan_positions, plan_state, smooth_turn_plan
from llt_jax.motion import positions
from llt_jax.experiments.recompute import (format_recomputation_table, plan_links,
                                           recompute_lifetimes, recomputation_table)
from llt_jax.scenarios import area_side


def run(n: int, duration: float, comm_range: float, seed: int):
    side = area_side(n, comm_range, 10.0)
    model = SmoothTurn(area=(0.0, 0.0, side, side), min_wait=30.0, max_wait=90.0)
    start = time.perf_counter()
    plan = smooth_turn_plan(jax.random.key(seed), n, duration, model)
    links = plan_links(plan, comm_range, 1.0)
    preds = recompute_lifetimes(plan, links, comm_range)
    return plan, links, preds, time.perf_counter() - start


def example_link(links, preds, changes=3):
    """A link with ``changes`` recomputations whose first prediction is far off."""
    first = preds.order == 0
    cand = np.flatnonzero(first & (preds.changes == changes) & np.isfinite(preds.error))
    if not cand.size:
        cand = np.flatnonzero(first & (preds.changes >= 1) & np.isfinite(preds.error))
    k = cand[np.argsort(np.abs(preds.error[cand]))[int(0.75 * (cand.size - 1))]]
    return int(preds.link[k])


def plot(plan, links, preds, comm_range, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), dpi=110)
    err = np.abs(preds.error)
    top = 6

    def bands(ax, group, mask, label, colour):
        xs, med, lo, hi = [], [], [], []
        for g in range(top + 1):
            e = err[mask & (np.minimum(group, top) == g)]
            if e.size:
                xs.append(g)
                q = np.quantile(e, [0.25, 0.5, 0.75], method="higher")
                lo.append(q[0]), med.append(q[1]), hi.append(q[2])
        floor = 1e-6   # log axis: exact predictions are drawn on the floor
        med, lo, hi = (np.maximum(np.minimum(x, 1e4), floor) for x in (med, lo, hi))
        ax.fill_between(xs, lo, hi, color=colour, alpha=0.25)
        ax.plot(xs, med, "o-", color=colour, label=label)

    first = preds.order == 0
    bands(axes[0], preds.changes, first, "prediction at establishment", "C0")
    axes[0].set_xlabel("trajectory changes of either UAV before the break")
    axes[0].set_title("(a) first prediction")
    bands(axes[1], preds.remaining, np.ones_like(first), "every prediction", "C3")
    axes[1].set_xlabel("changes still to come before the break")
    axes[1].set_title("(b) recomputed at every change")
    for ax in axes[:2]:
        ax.set_yscale("log")
        ax.set_ylabel("|predicted - true termination|, s (median, quartiles)")
        ax.set_xticks(range(top + 1), [str(g) for g in range(top)] + [f">={top}"])
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
    axes[0].text(0.03, 0.95, "exact predictions are drawn at 1e-6 s", transform=axes[0].transAxes,
                 va="top", fontsize=8)
    axes[1].text(0.03, 0.95, "1e4 s: predicted never to break (horizon 3600 s)",
                 transform=axes[1].transAxes, va="top", fontsize=8)

    # (c) one link: true distance, and each prediction's constant-motion extrapolation
    ax = axes[2]
    k = example_link(links, preds)
    (i, j), te, tb = links.pairs[k], float(links.established[k]), float(links.terminated[k])
    t = np.linspace(te, min(tb + 0.3 * (tb - te) + 5, float(plan.end)), 800)  # not past the plan
    p = np.asarray(plan_positions(plan, t))
    ax.plot(t - te, np.linalg.norm(p[:, i] - p[:, j], axis=1), "k", lw=2, label="true distance")
    mine = np.flatnonzero(preds.link == k)
    for m, row in enumerate(mine):
        tc = float(preds.time[row])
        s = plan_state(plan, tc, np.array([i, j]))
        tt = np.linspace(0.0, t[-1] - tc, 400)
        q = np.asarray(positions(s, tt))
        ax.plot(tc + tt - te, np.linalg.norm(q[:, 0] - q[:, 1], axis=1), "--", color=f"C{m}",
                label=f"prediction {m} (t = {tc - te:.0f} s): break at "
                      f"{float(preds.predicted[row]) - te:.1f} s")
        if m:
            ax.axvline(tc - te, color=f"C{m}", lw=0.8, alpha=0.6)
    ax.axhline(comm_range, color="grey", lw=1)
    ax.axvline(tb - te, color="k", lw=1, ls=":")
    ax.set_ylim(0, 1.6 * comm_range)
    ax.set_xlabel(f"time since establishment, s (link {i}-{j}; true break {tb - te:.1f} s)")
    ax.set_ylabel("distance, m")
    ax.set_title("(c) one link: each change invalidates the last prediction")
    ax.legend(fontsize=7, loc="upper left")
    save_figure(fig, png)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=300, help="UAVs (default 300)")
    p.add_argument("--duration", type=float, default=1800.0, help="simulated s (default 1800)")
    p.add_argument("--range", type=float, default=800.0, help="transmission range, m")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--png", type=Path, default=Path(__file__).with_suffix(".png"))
    args = p.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    plan, links, preds, seconds = run(args.n, args.duration, args.range, args.seed)
    done = int(np.isfinite(links.terminated).sum())
    print(f"{args.n} UAVs, {args.duration:g} s, {len(links.established)} links "
          f"({done} broke within the run), {preds.order.size} predictions; {seconds:.1f} s")
    print()
    print(format_recomputation_table(recomputation_table(preds)))
    plot(plan, links, preds, args.range, args.png)
    print(f"\nplot: {args.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
