"""Link statistics of a trace from its link intervals: BonnMotion's link metrics,
with the connectivity metrics computed exactly at every link event.

For a window [t_s, t_e] of length T, N UAVs and L intervals [up_k, down_k]:

* ``links`` = L (censored included); ``mean_link_duration`` = sum(down - up) / L;
* ``link_breaks``: intervals with up > t_s and down < t_e (seen come up and go down);
  ``mean_time_to_break``, ``std_time_to_break`` (sample, n - 1) of their durations;
* ``mean_degree`` = 2 sum(down - up) / (N T);
* ``link_changes`` = L / (pairs with at least one link);
* ``mean_partitions`` = (1/T) integral of the number of connected components (isolated
  UAVs count); ``partitioning_degree`` = (1/T) integral of the fraction of ordered
  pairs with no multi-hop path, (N^2 - sum_c s_c^2) / (N (N - 1));
  ``path_availability`` = mean over the pairs that ever had a path of the fraction of
  T they had one: integral of sum_c s_c (s_c - 1) / 2 over T times that count.

These are the definitions of BonnMotion's ``Statistics`` application; BonnMotion updates
its components only at some link breaks, ours come from :mod:`llt_jax.connectivity`,
exact at every event. Empty averages (no links, no breaks, fewer than two breaks for
the standard deviation, no pair ever connected) are NaN, never a made-up number.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .connectivity import MERGE, SPLIT, component_events
from .engine.options import positive_int
from .status import SolveError, Status

__all__ = ["LinkStatistics", "link_statistics", "format_link_statistics", "SCALARS",
           "FIELDS", "check_intervals"]

#: The scalar fields of :class:`LinkStatistics`, in table order.
SCALARS = ("n_uavs", "duration", "links", "total_link_time", "mean_link_duration",
           "link_breaks", "mean_time_to_break", "std_time_to_break", "mean_degree",
           "linked_pairs", "link_changes", "mean_partitions", "partitioning_degree",
           "connected_pairs", "path_availability")


class LinkStatistics(NamedTuple):
    """Link statistics over a window (module doc for the definitions).

    Attributes:
      n_uavs: N. duration: T = t_end - t_start, s.
      links, total_link_time (s), mean_link_duration (s).
      link_breaks, mean_time_to_break (s), std_time_to_break (s).
      mean_degree; linked_pairs (pairs with >= 1 link); link_changes.
      mean_partitions, partitioning_degree; connected_pairs (pairs that ever had a
        multi-hop path), path_availability.
      times: (M,) s, t_start then every distinct event time; the step functions below
        hold their value on [times[k], times[k + 1]) (the last until t_end).
      degree: (M,) mean degree 2 |E(t)| / N. components: (M,) number of components.
    """

    n_uavs: int
    duration: float
    links: int
    total_link_time: float
    mean_link_duration: float
    link_breaks: int
    mean_time_to_break: float
    std_time_to_break: float
    mean_degree: float
    linked_pairs: int
    link_changes: float
    mean_partitions: float
    partitioning_degree: float
    connected_pairs: int
    path_availability: float
    times: np.ndarray
    degree: np.ndarray
    components: np.ndarray


def _ratio(num, den) -> float:
    return float(num) / float(den) if den else math.nan


def check_intervals(intervals, n_uavs):
    """Validated arrays of a :class:`~llt_jax.intervals.LinkIntervals` (or any object with
    its fields): (i, j, up, down, t_start, t_end), i and j int64, up and down float64.

    Raises:
      ValueError: n_uavs not an integer >= 1, missing fields, indices outside [0, N) or
        i >= j, intervals outside the window, empty or overlapping intervals of one
        pair, naming the interval.
      SolveError: the intervals list failed pairs (``LinkIntervals.failed``).
    """
    positive_int("n_uavs", n_uavs)
    names = ("i", "j", "up", "down", "t_start", "t_end")
    missing = [f for f in names if not hasattr(intervals, f)]
    if missing:
        raise ValueError(f"intervals: expected a LinkIntervals (fields {', '.join(names)}), "
                         f"missing {missing[0]}")
    failed = getattr(intervals, "failed", np.zeros((0, 2)))
    if np.shape(failed)[0]:
        # their intervals are missing: every statistic would count them as never linked
        raise SolveError(f"intervals: {np.shape(failed)[0]} pair(s) failed to solve "
                         "(LinkIntervals.failed); no statistics from incomplete links",
                         np.bincount(intervals.failed_status, minlength=len(Status)))
    t_s, t_e = float(intervals.t_start), float(intervals.t_end)
    if not (math.isfinite(t_s) and math.isfinite(t_e) and t_s < t_e):
        raise ValueError(f"intervals.t_start, t_end: expected finite t_start < t_end, got "
                         f"{t_s} and {t_e}")
    i, j = np.asarray(intervals.i), np.asarray(intervals.j)
    up, down = np.asarray(intervals.up, float), np.asarray(intervals.down, float)
    m = i.shape[0]
    for name, a in (("j", j), ("up", up), ("down", down)):
        if a.shape != (m,):
            raise ValueError(f"intervals.{name}: expected shape ({m},) like intervals.i, got "
                             f"{a.shape}")
    if m and not (np.issubdtype(i.dtype, np.integer) and np.issubdtype(j.dtype, np.integer)):
        raise ValueError("intervals.i, j: expected integer UAV indices")
    i, j = i.astype(np.int64), j.astype(np.int64)
    bad = np.flatnonzero((i < 0) | (j >= n_uavs) | (i >= j))
    if bad.size:
        k = bad[0]
        raise ValueError(f"intervals: interval {k}: expected 0 <= i < j < n_uavs = {n_uavs}, "
                         f"got i = {i[k]}, j = {j[k]}")
    bad = np.flatnonzero(~(np.isfinite(up) & np.isfinite(down) & (t_s <= up) & (up < down)
                           & (down <= t_e)))
    if bad.size:
        k = bad[0]
        raise ValueError(f"intervals: interval {k}: expected t_start <= up < down <= t_end "
                         f"in [{t_s}, {t_e}], got up = {up[k]}, down = {down[k]}")
    order = np.lexsort((up, j, i))
    same = (i[order][1:] == i[order][:-1]) & (j[order][1:] == j[order][:-1])
    overlap = np.flatnonzero(same & (up[order][1:] < down[order][:-1]))
    if overlap.size:
        k = order[overlap[0] + 1]
        raise ValueError(f"intervals: interval {k} of pair ({i[k]}, {j[k]}) overlaps another "
                         "of the same pair")
    return i, j, up, down, t_s, t_e


def link_statistics(intervals, n_uavs: int) -> LinkStatistics:
    """Link statistics of a trace from its link intervals (module doc).

    Args:
      intervals: a :class:`~llt_jax.intervals.LinkIntervals` (or any object with the
        fields i, j, up, down, t_start, t_end).
      n_uavs: N, the number of UAVs (also those that never link).

    Returns:
      :class:`LinkStatistics`.

    Raises:
      ValueError: indices outside [0, N) or i >= j, intervals outside the window, empty
        or overlapping intervals of one pair, naming the interval.
      SolveError: the intervals list failed pairs (``LinkIntervals.failed``).
    """
    i, j, up, down, t_s, t_e = check_intervals(intervals, n_uavs)
    n = int(n_uavs)
    big_t = t_e - t_s
    m = i.shape[0]
    dur = down - up
    total = float(dur.sum())
    breaks = dur[(up > t_s) & (down < t_e)]
    linked_pairs = int(np.unique(i * n + j).shape[0])

    # events in time order, removals first at one instant
    t = np.concatenate([up, down])
    insert = np.r_[np.ones(m, bool), np.zeros(m, bool)]
    order = np.lexsort((insert, t))
    t, insert = t[order], insert[order]
    eu, ev = np.tile(i, 2)[order], np.tile(j, 2)[order]
    res = component_events(n, insert, eu, ev)
    two_ab = 2 * res.a * res.b
    components = n - np.cumsum(res.change == MERGE) + np.cumsum(res.change == SPLIT)
    sq = n + np.cumsum(np.where(res.change == MERGE, two_ab, 0)
                       - np.where(res.change == SPLIT, two_ab, 0))
    edges = np.cumsum(np.where(insert, 1, -1))
    # the state after the last event of each instant holds until the next instant
    last = np.r_[t[1:] != t[:-1], True] if t.size else np.zeros(0, bool)
    times = np.r_[t_s, t[last]]
    components = np.r_[n, components[last]]
    sq = np.r_[n, sq[last]].astype(np.float64)
    edges = np.r_[0, edges[last]]
    # events at t_s leave no state before them; events at t_e none after them
    keep = np.r_[not (times.size > 1 and times[1] == t_s), times[1:] < t_e]
    times, components, sq, edges = times[keep], components[keep], sq[keep], edges[keep]
    hold = np.diff(np.r_[times, t_e])
    connected = res.connected_pairs
    pair_time = float(np.sum(hold * (sq - n) / 2.0))
    return LinkStatistics(
        n_uavs=n, duration=big_t, links=m, total_link_time=total,
        mean_link_duration=_ratio(total, m), link_breaks=int(breaks.shape[0]),
        mean_time_to_break=float(breaks.mean()) if breaks.size else math.nan,
        std_time_to_break=float(breaks.std(ddof=1)) if breaks.size > 1 else math.nan,
        mean_degree=2.0 * total / (n * big_t), linked_pairs=linked_pairs,
        link_changes=_ratio(m, linked_pairs),
        mean_partitions=float(np.sum(hold * components)) / big_t,
        partitioning_degree=(float(np.sum(hold * (n * n - sq))) / (big_t * n * (n - 1))
                             if n > 1 else math.nan),
        connected_pairs=connected,
        path_availability=_ratio(pair_time, connected * big_t),
        times=times, degree=2.0 * edges / n, components=components)


#: name -> (unit, BonnMotion Statistics' name or "", "*" where BonnMotion computes it
#: differently: README "Link statistics and BonnMotion"). Units: "1" dimensionless,
#: "s" seconds, "m/s".
FIELDS = {
    "n_uavs": ("1", "", ""),
    "duration": ("s", "", ""),
    "links": ("1", "total links", ""),
    "total_link_time": ("s", "", ""),
    "mean_link_duration": ("s", "avg. link duration", ""),
    "link_breaks": ("1", "link breaks", ""),
    "mean_time_to_break": ("s", "avg. time to link break", ""),
    "std_time_to_break": ("s", "std. deviation of time to link break", ""),
    "mean_degree": ("1", "avg. degree", ""),
    "linked_pairs": ("1", "", ""),
    "link_changes": ("1", "avg. number of link changes", ""),
    "mean_partitions": ("1", "avg. num. of partitions", "*"),
    "partitioning_degree": ("1", "partitioning degree", "*"),
    "connected_pairs": ("1", "", ""),
    "path_availability": ("1", "avg. path availability", "*"),
}


def format_link_statistics(stats: LinkStatistics, mobility=None) -> str:
    """The scalar statistics as an aligned text table: name, value, unit and
    BonnMotion's name for it ("*": BonnMotion computes it differently, see the README);
    the mobility metrics of :func:`llt_jax.mobility_stats.mobility_statistics` follow
    the link ones when given."""
    from .mobility_stats import FIELDS as MOBILITY_FIELDS

    rows = [(name, getattr(stats, name)) + FIELDS[name] for name in SCALARS]
    if mobility is not None:
        rows += [(name, getattr(mobility, name)) + MOBILITY_FIELDS[name]
                 for name in MOBILITY_FIELDS]
    cells = [("metric", "value", "unit", "BonnMotion Statistics")]
    for name, value, unit, bonn, mark in rows:
        text = f"{value:d}" if isinstance(value, (int, np.integer)) else f"{value:.6g}"
        cells.append((name, text, unit, (bonn + (" *" if mark else "")) or "-"))
    width = [max(len(c[k]) for c in cells) for k in range(3)]
    lines = [f"{a:<{width[0]}}  {b:>{width[1]}}  {c:<{width[2]}}  {d}".rstrip()
             for a, b, c, d in cells]
    if any(r[4] for r in rows):
        lines.append("* BonnMotion computes this one differently (README: link statistics "
                     "and BonnMotion)")
    return "\n".join(lines)
