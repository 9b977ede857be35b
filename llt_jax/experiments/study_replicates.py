"""Replicated route studies: mean and 95 % confidence interval per metric and policy.

A replicate is one :func:`llt_jax.route_study` (one seed of the smooth-turn model with
its flows, one trace, or one draw of flows on a trace). :func:`replicate_summary` takes
their :func:`llt_jax.study_summary` objects and gives, for every policy and every
metric of :data:`REPLICATE_METRICS`, the mean over the replicates and the two-sided
95 % interval of Student's t over them: mean +- t(0.975, n - 1) s / sqrt(n), with s the
sample standard deviation (ddof 1) and n the replicates where the metric is defined
(a NaN, e.g. the prediction error of "hops", is left out; n < 2 gives a NaN interval).
The replicates are taken as independent: distinct seeds, or traces of distinct runs.

:func:`t_quantile` is the quantile of Student's t from the closed-form distribution
function for whole degrees of freedom (Abramowitz and Stegun 26.7.3-4), inverted by
bisection: no SciPy. :func:`format_replicates` writes the table as Markdown, CSV or JSON.
"""

from __future__ import annotations

import csv
import io
import json
import math

__all__ = ["REPLICATE_METRICS", "t_quantile", "mean_interval", "replicate_summary",
           "replicate_studies", "format_replicates", "REPLICATE_FORMATS"]

#: Per-policy metrics of :func:`llt_jax.study_summary` that replicates summarise.
REPLICATE_METRICS = ("breaks_per_flow_hour", "breaks_per_connected_flow_hour",
                     "mean_lifetime", "median_lifetime", "p10_lifetime", "p90_lifetime",
                     "connected_fraction", "outage_no_route", "outage_policy",
                     "searches_per_flow_hour", "switches", "paired_ratio",
                     "paired_shortfall", "mean_abs_error", "median_abs_error", "mean_hops")
#: Table formats of :func:`format_replicates`.
REPLICATE_FORMATS = ("markdown", "csv", "json")


def _t_two_sided(x: float, dof: int) -> float:
    """P(|T| < x) for Student's t with ``dof`` whole degrees of freedom, x >= 0."""
    theta = math.atan(x / math.sqrt(dof))
    s, c2 = math.sin(theta), math.cos(theta) ** 2
    if dof % 2 == 0:
        term, total = 1.0, 1.0
        for k in range(2, dof, 2):          # cos^k theta (1 3 .. k-1) / (2 4 .. k)
            term *= c2 * (k - 1) / k
            total += term
        return s * total
    if dof == 1:
        return 2.0 * theta / math.pi
    term = math.cos(theta)
    total = term
    for k in range(3, dof, 2):              # cos^k theta (2 4 .. k-1) / (3 5 .. k)
        term *= c2 * (k - 1) / k
        total += term
    return 2.0 / math.pi * (theta + s * total)


def t_quantile(p: float, dof: int) -> float:
    """The p-quantile (0.5 <= p < 1) of Student's t with ``dof`` >= 1 whole degrees of
    freedom, to ~1e-12 relative (bisection on the closed-form distribution function)."""
    if not (0.5 <= p < 1.0) or int(dof) != dof or dof < 1:
        raise ValueError(f"t_quantile: expected 0.5 <= p < 1 and whole dof >= 1, got p={p}, "
                         f"dof={dof}")
    target, dof = 2.0 * p - 1.0, int(dof)
    lo, hi = 0.0, 1.0
    while _t_two_sided(hi, dof) < target:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _t_two_sided(mid, dof) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-13 * hi:
            break
    return 0.5 * (lo + hi)


def mean_interval(values, level: float = 0.95) -> dict:
    """Mean and two-sided ``level`` t interval of the finite ``values``: ``{"mean",
    "low", "high", "half_width", "std", "n"}`` (NaN where undefined: n = 0, or n < 2
    for the interval)."""
    x = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(x)
    nan = math.nan
    if not n:
        return {"mean": nan, "low": nan, "high": nan, "half_width": nan, "std": nan, "n": 0}
    mean = sum(x) / n
    if n < 2:
        return {"mean": mean, "low": nan, "high": nan, "half_width": nan, "std": nan, "n": 1}
    std = math.sqrt(sum((v - mean) ** 2 for v in x) / (n - 1))
    half = t_quantile(0.5 + level / 2.0, n - 1) * std / math.sqrt(n)
    return {"mean": mean, "low": mean - half, "high": mean + half, "half_width": half,
            "std": std, "n": n}


def replicate_summary(summaries) -> dict:
    """Mean and 95 % t interval over replicates (module doc).

    Args:
      summaries: :func:`llt_jax.study_summary` objects of the replicates (the same
        policies in each).

    Returns:
      ``{"replicates": K, "policies": {policy: {metric: mean_interval(...)}}}``.

    Raises:
      ValueError: no summaries, or replicates with different policies.
    """
    summaries = list(summaries)
    if not summaries:
        raise ValueError("summaries: expected at least one study summary")
    policies = list(summaries[0]["policies"])
    for k, s in enumerate(summaries):
        if list(s["policies"]) != policies:
            raise ValueError(f"summaries: replicate {k} has policies {list(s['policies'])}, "
                             f"replicate 0 {policies}")
    return {"replicates": len(summaries),
            "policies": {p: {m: mean_interval([s["policies"][p][m] for s in summaries])
                             for m in REPLICATE_METRICS} for p in policies}}


def replicate_studies(plans, comm_range, flows, *, seeds, **kwargs) -> list:
    """One :func:`llt_jax.route_study` per replicate.

    Args:
      plans: one :class:`~llt_jax.Plan` per replicate (e.g. K seeds of the smooth-turn
        model, several traces, or one trace K times to vary only the flows).
      comm_range, flows: as for :func:`llt_jax.route_study` (a count F draws each
        replicate's flows from its seed).
      seeds: one int seed per replicate, the ``key`` of its flows.
      kwargs: the other :func:`llt_jax.route_study` arguments, the same for every
        replicate.

    Returns:
      The list of :class:`~llt_jax.RouteStudy` (summaries: :func:`llt_jax.study_summary`,
      then :func:`replicate_summary`).

    Raises:
      ValueError: as many seeds as plans expected, or a bad study argument.
    """
    from .study import route_study

    plans, seeds = list(plans), list(seeds)
    if not plans or len(plans) != len(seeds):
        raise ValueError(f"seeds: expected one per plan, got {len(seeds)} seeds for "
                         f"{len(plans)} plans")
    return [route_study(p, comm_range, flows, key=s, **kwargs) for p, s in zip(plans, seeds)]


def _num(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:.4g}"


def format_replicates(rep: dict, fmt: str = "markdown") -> str:
    """The replicate table as ``"markdown"`` (one row per policy, ``mean ± half-width``
    per metric), ``"csv"`` (one row per policy and metric: mean, low, high, half_width,
    std, n; NaN as empty) or ``"json"`` (the object, NaN as null)."""
    if fmt not in REPLICATE_FORMATS:
        raise ValueError(f"fmt: expected one of {REPLICATE_FORMATS}, got {fmt!r}")
    pol = rep["policies"]
    if fmt == "json":
        clean = {p: {m: {k: (None if isinstance(v, float) and math.isnan(v) else v)
                         for k, v in c.items()} for m, c in ms.items()} for p, ms in pol.items()}
        return json.dumps({"replicates": rep["replicates"], "level": 0.95,
                           "policies": clean}, allow_nan=False)
    if fmt == "csv":
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        keys = ("mean", "low", "high", "half_width", "std", "n")
        w.writerow(("policy", "metric") + keys)
        for p, ms in pol.items():
            for m, c in ms.items():
                w.writerow([p, m] + ["" if isinstance(c[k], float) and math.isnan(c[k])
                                     else repr(c[k]) for k in keys])
        return out.getvalue()
    lines = [f"{rep['replicates']} replicates, mean ± 95 % t half-width",
             "", "| policy | " + " | ".join(REPLICATE_METRICS) + " |",
             "|---" * (len(REPLICATE_METRICS) + 1) + "|"]
    for p, ms in pol.items():
        cells = [_num(ms[m]["mean"]) + ("" if math.isnan(ms[m]["half_width"])
                                        else f" ± {_num(ms[m]['half_width'])}")
                 for m in REPLICATE_METRICS]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
