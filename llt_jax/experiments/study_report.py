"""The route study's scenario, table and figure (:func:`llt_jax.route_study`).

:func:`study_plan` is the study's standard swarm (our smooth-turn model over a square
sized for 10 mean neighbours, or the same flown along chords: a straight-line-only
control); :func:`format_study_table` prints :func:`llt_jax.study_summary` as one row
per policy; :func:`plot_study` draws the CDF of actual route lifetimes per policy and
predicted against actual lifetime (matplotlib, imported on use: the ``plot`` extra).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["study_plan", "format_study_table", "plot_study", "STUDY_COLUMNS",
           "plot_replicates", "REPLICATE_PANELS"]

#: (summary key, column title, format) of the table.
STUDY_COLUMNS = (("breaks_per_flow_hour", "breaks/flow-h", "{:.1f}"),
                 ("breaks_per_connected_flow_hour", "breaks/conn-h", "{:.1f}"),
                 ("mean_lifetime", "mean life s", "{:.1f}"),
                 ("median_lifetime", "median s", "{:.1f}"),
                 ("mean_abs_error", "mean err s", "{:.2f}"),
                 ("median_abs_error", "median err s", "{:.2f}"),
                 ("connected_fraction", "connected", "{:.3f}"),
                 ("outage_no_route", "no-route", "{:.3f}"),
                 ("outage_policy", "policy out", "{:.3f}"),
                 ("searches_per_flow_hour", "searches/flow-h", "{:.1f}"),
                 ("paired_ratio", "paired", "{:.3f}"),
                 ("mean_hops", "hops", "{:.2f}"),
                 ("routes", "routes", "{:d}"),
                 ("switches", "switches", "{:d}"))


def study_plan(key, n: int, duration: float, comm_range: float, *, neighbours: float = 10.0,
               chord_error: float | None = None):
    """The study's swarm: ``n`` UAVs of the smooth-turn model (waits 30-90 s, radii
    50-600 m, 10-40 m/s) over [0, duration] s in a square of side
    :func:`llt_jax.scenarios.area_side` (``neighbours`` mean neighbours within
    ``comm_range``). With ``chord_error`` (m) the same trajectories flown along chords
    within that distance (:func:`llt_jax.plans.plan_waypoints`): straight segments only,
    where LLT and LET predictions coincide."""
    from ..mobility import SmoothTurn, smooth_turn_plan
    from ..plans import plan_from_waypoints, plan_waypoints
    from ..scenarios import area_side

    side = area_side(n, comm_range, neighbours)
    plan = smooth_turn_plan(key, n, duration, SmoothTurn(area=(0.0, 0.0, side, side)))
    if chord_error is None:
        return plan
    times, points = plan_waypoints(plan, max_chord_error=chord_error)
    return plan_from_waypoints(times, points, duration)


def _cell(fmt: str, value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return fmt.format(value)


def format_study_table(summary: dict) -> str:
    """The per-policy summary as a fixed-width text table (``-`` for NaN), with a header
    line giving the flows, the window and the options."""
    head = (f"{summary['flows']} flows, {summary['n_uavs']} UAVs, "
            f"[{summary['t_start']:g}, {summary['t_end']:g}] s, Hello every "
            f"{summary['hello_interval']:g} s, reroute {summary['reroute']}")
    rows = [["policy"] + [title for _, title, _ in STUDY_COLUMNS]]
    for policy, s in summary["policies"].items():
        rows.append([policy] + [_cell(fmt, s[key]) for key, _, fmt in STUDY_COLUMNS])
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = ["  ".join(x.rjust(w) if c else x.ljust(w) for c, (x, w) in
                       enumerate(zip(r, widths))) for r in rows]
    return "\n".join([head] + lines)


def plot_study(study, png: Path, *, title: str = "") -> None:
    """PNG (written atomically) of a :class:`llt_jax.RouteStudy`: left, the empirical CDF
    of the actual route lifetimes per policy (censored routes count at their censored
    lifetime; symmetric-log time axis, so routes dead on arrival show at 0); then one
    panel per predicting policy ("llt", "let": the oracle's lie on the diagonal by
    construction) of predicted against actual lifetime of the routes that broke in the
    window, on shared log axes that hold every plotted point, so that neither policy's
    cloud hides the other's. What a panel leaves out (censored routes, +inf predictions)
    is counted in its legend."""
    from ..plotting import require_matplotlib, save_figure

    plt = require_matplotlib()
    predicting = [p for p in study.policies if p in ("llt", "let")]
    fig, axes = plt.subplots(1, 1 + len(predicting), figsize=(5.5 * (1 + len(predicting)), 4.5))
    axes = np.atleast_1d(axes)
    left, colours, clouds = axes[0], {}, {}
    for policy in study.policies:
        m = study.policy == policy
        life = np.sort(study.actual[m])
        (line,) = left.step(life, np.arange(1, life.size + 1) / max(life.size, 1),
                            where="post", label=f"{policy} ({life.size} routes)")
        colours[policy] = line.get_color()
        broke = m & ~study.censored & np.isfinite(study.predicted) & (study.actual > 0)
        if policy in predicting and broke.any():
            clouds[policy] = (study.actual[broke], study.predicted[broke],
                              int(m.sum() - broke.sum()))
    left.set_xscale("symlog", linthresh=1.0)
    left.set_xlabel("actual route lifetime, s")
    left.set_ylabel("fraction of routes")
    left.legend(loc="upper left")
    left.grid(alpha=0.3)
    if clouds:
        values = np.concatenate([np.r_[a, p] for a, p, _ in clouds.values()])
        values = values[values > 0]
        lo, hi = float(values.min()) / 1.5, float(values.max()) * 1.5
    for ax, policy in zip(axes[1:], predicting):
        if policy in clouds:
            actual, predicted, left_out = clouds[policy]
            ax.scatter(actual, predicted, s=3, alpha=0.25, color=colours[policy],
                       label=f"{policy}: {actual.size} broken routes")
            if left_out:
                ax.text(0.98, 0.02, f"not shown: {left_out} censored, dead on arrival\n"
                                    f"or predicted +inf", transform=ax.transAxes,
                        ha="right", va="bottom", fontsize=8, color="0.3")
            ax.plot([lo, hi], [lo, hi], color="0.3", lw=1, ls="--", label="predicted = actual")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlim(lo, hi)
            ax.set_ylim(lo, hi)
            ax.legend(loc="upper left", markerscale=3)
        ax.set_title(f'"{policy}": predicted vs actual')
        ax.set_xlabel("actual lifetime, s")
        ax.set_ylabel("predicted lifetime, s")
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"Route lifetimes: {len(study.flows)} flows, "
                          f"{study.t_end - study.t_start:g} s")
    save_figure(fig, Path(png))


#: The metrics :func:`plot_replicates` draws, with their axis labels.
REPLICATE_PANELS = (("breaks_per_flow_hour", "breaks / flow-hour"),
                    ("breaks_per_connected_flow_hour", "breaks / connected flow-hour"),
                    ("mean_lifetime", "mean route lifetime, s"),
                    ("paired_ratio", "paired ratio to the oracle"),
                    ("outage_policy", "outage: a route existed, the policy had none"))


def plot_replicates(rep: dict, png: Path, *, title: str = ""):
    """PNG (written atomically) of a replicate summary
    (:func:`~llt_jax.experiments.study_replicates.replicate_summary`): one panel per
    metric of :data:`REPLICATE_PANELS`, one bar per policy at the mean over
    the replicates with its 95 % t interval as an error bar (no bar where the metric is
    undefined, no error bar with fewer than two replicates). Returns the bars drawn:
    ``{metric: {policy: (mean, low, high)}}``."""
    from ..plotting import require_matplotlib, save_figure

    plt = require_matplotlib()
    policies = list(rep["policies"])
    fig, axes = plt.subplots(1, len(REPLICATE_PANELS),
                             figsize=(3.2 * len(REPLICATE_PANELS), 3.8))
    drawn = {}
    for ax, (metric, label) in zip(np.atleast_1d(axes), REPLICATE_PANELS):
        drawn[metric] = {}
        for k, policy in enumerate(policies):
            m = rep["policies"][policy][metric]
            if not np.isfinite(m["mean"]):
                continue
            err = None if not np.isfinite(m["half_width"]) else [[m["half_width"]],
                                                                  [m["half_width"]]]
            ax.bar(k, m["mean"], yerr=err, capsize=4, color=f"C{k}")
            drawn[metric][policy] = (m["mean"], m["low"], m["high"])
        ax.set_xticks(range(len(policies)), policies, rotation=30)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(title or f"{rep['replicates']} replicates: mean and 95 % t interval")
    save_figure(fig, Path(png))
    return drawn
