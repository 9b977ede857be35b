"""A smooth-turn swarm as a BonnMotion trace: written, read back, every link interval,
the link statistics and a histogram of link durations.

The swarm flies arcs; BonnMotion holds waypoints, so the writer cuts each arc into
pieces whose chords stay within ``--chord-error`` m of it. The intervals of the trace
read back are compared with those of the original arcs (the chord error moves a link's
up and down by about that distance over the pair's separation rate).

    python examples/trace_stats.py [--uavs 60] [--duration 900] [--png PATH]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import jax
import numpy as np


def compare(a, b):
    """(pairs whose interval counts differ, largest |up/down difference| over the pairs
    whose counts agree)."""
    def by_pair(li):
        out = {}
        for i, j, u, d in zip(li.i.tolist(), li.j.tolist(), li.up.tolist(), li.down.tolist()):
            out.setdefault((i, j), []).append((u, d))
        return out
    pa, pb = by_pair(a), by_pair(b)
    differ, worst = 0, 0.0
    for key in set(pa) | set(pb):
        x, y = np.array(pa.get(key, [])), np.array(pb.get(key, []))
        if x.shape != y.shape:
            differ += 1
        elif x.size:
            worst = max(worst, float(np.abs(x - y).max()))
    return differ, worst


def plot(li, stats, png: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from llt_jax.plotting import save_figure

    duration = li.down - li.up
    censored = li.up_censored | li.down_censored
    bins = np.linspace(0.0, float(duration.max()) * 1.0001, 40)
    fig, ax = plt.subplots(figsize=(8, 4.8))
    ax.hist([duration[~censored], duration[censored]], bins=bins, stacked=True,
            color=["tab:blue", "tab:gray"],
            label=[f"seen up and down ({int((~censored).sum())})",
                   f"censored by the window ({int(censored.sum())})"])
    ax.axvline(stats.mean_link_duration, color="k", ls="--",
               label=f"mean link duration {stats.mean_link_duration:.1f} s")
    ax.axvline(stats.mean_time_to_break, color="tab:red", ls=":",
               label=f"mean time to break {stats.mean_time_to_break:.1f} s")
    ax.set_xlabel("link duration, s")
    ax.set_ylabel("links")
    ax.set_yscale("log")
    ax.set_title(title)
    ax.legend()
    save_figure(fig, png)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--uavs", type=int, default=60)
    p.add_argument("--duration", type=float, default=900.0)
    p.add_argument("--range", type=float, default=800.0)
    p.add_argument("--chord-error", type=float, default=0.1)
    p.add_argument("--png", type=Path, default=Path(__file__).with_suffix(".png"))
    args = p.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    import llt_jax

    model = llt_jax.SmoothTurn(area=(0.0, 0.0, 6000.0, 6000.0))
    plan = llt_jax.smooth_turn_plan(jax.random.key(0), args.uavs, args.duration, model)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "swarm.movements.gz"
        llt_jax.write_trace(plan, path, max_chord_error=args.chord_error)
        trace = llt_jax.read_trace_file(path)
        size = path.stat().st_size
    waypoints = int(llt_jax.segment_counts(trace.plan).sum())
    print(f"BonnMotion trace: {len(trace.ids)} nodes, {waypoints} waypoint segments, "
          f"{size / 1e6:.2f} MB gzipped, within {args.chord_error:g} m of the arcs")

    li = llt_jax.link_intervals(trace.plan, args.range)
    arcs = llt_jax.link_intervals(plan, args.range)
    differ, worst = compare(li, arcs)
    print(f"intervals: {li.i.size} from the trace, {arcs.i.size} from the arcs; largest "
          f"up/down difference {worst:.2e} s; {differ} pair(s) with another count (a "
          f"link that grazes the range by less than the chord error)")
    stats = llt_jax.link_statistics(li, len(trace.ids))
    print(llt_jax.format_link_statistics(stats))
    plot(li, stats, args.png, f"{args.uavs} UAVs, smooth turn, {args.duration:g} s, "
                              f"range {args.range:g} m (BonnMotion trace)")
    print(f"plot: {args.png}")


if __name__ == "__main__":
    main()
