"""Benchmark: every link interval and the link statistics of a random-waypoint trace,
llt_jax against NumPy time stepping.

The trace is made in code (NumPy, seeded): ``--uavs`` nodes over ``--duration`` s in a
20 km square, 300 m tall, random waypoint with speeds 10-40 m/s and pauses up to 5 s,
range 800 m. In the same run:

* ``llt_jax.link_intervals`` (warm: best of ``--repeats`` after a first call that
  compiles) and ``llt_jax.link_statistics`` (best of ``--repeats``);
* a time-stepping baseline at each ``--steps`` dt: positions of every node at t = k dt
  by linear interpolation of its waypoints (NumPy), the pairs within range at each step
  (SciPy ``cKDTree.query_pairs``), a link up from the first step it is in range to the
  first step it is not, and the components at each step (SciPy
  ``connected_components``) for the time-averaged partitions.

Reported: seconds, interval counts, how many exact intervals (and breaks) a grid of dt
cannot see (no grid time inside them), peak memory, and the largest error of our
intervals against an independent per-piece ``np.roots`` reference on ``--check`` random
linked pairs. The machine may be shared with
other jobs: times are best of N and noisy; compare only within one run.

    python benchmarks/bench_traces.py [--uavs 1000] [--duration 3600] [--steps 1 0.1]
                                      [--repeats 5] [--save]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
from benchlib import RESULTS, environment, save_json  # noqa: E402
sys.path.insert(0, str(HERE.parent))

SIDE, HEIGHT, RANGE = 20_000.0, 300.0, 800.0


def random_waypoints(n: int, duration: float, seed: int = 0, side: float = SIDE,
                     height: float = HEIGHT, speed=(10.0, 40.0), pause: float = 5.0):
    """Per node (times, points): random waypoint in a box, uniform speeds and pauses."""
    rng = np.random.default_rng(seed)
    lo, hi = np.zeros(3), np.array([side, side, height])
    tracks = []
    for _ in range(n):
        t, p = [0.0], [rng.uniform(lo, hi)]
        while t[-1] < duration:
            q = rng.uniform(lo, hi)
            t.append(t[-1] + float(np.linalg.norm(q - p[-1])) / rng.uniform(*speed))
            p.append(q)
            wait = rng.uniform(0.0, pause)
            if wait > 0:
                t.append(t[-1] + wait)
                p.append(q)
        tracks.append((np.array(t), np.array(p)))
    return tracks


def best_of(fn, repeats: int):
    """(best wall seconds, best CPU seconds of this process, last result) over
    ``repeats`` calls (CPU time is less disturbed by other jobs on the machine)."""
    best, cpu, out = float("inf"), float("inf"), None
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return best, cpu, out


# --------------------------------------------------------------------------- baseline

def lerp(times, points, t):
    return np.stack([np.interp(t, times, points[:, c]) for c in range(3)], -1)


def linear_intervals(ta, pa, tb, pb, r, t_s, t_e):
    """Reference in-range intervals of two piecewise-linear tracks, independent of llt_jax:
    on each piece between the merged waypoint times D(t) is linear, |D|^2 = r^2 is solved
    by np.roots, and the pieces between consecutive roots are classified at their
    middles. (Also the tests' reference.)"""
    ta, pa, tb, pb = (np.asarray(x, float) for x in (ta, pa, tb, pb))
    cuts = np.unique(np.r_[t_s, t_e, ta[(ta > t_s) & (ta < t_e)], tb[(tb > t_s) & (tb < t_e)]])
    points = [cuts]
    for x, y in zip(cuts[:-1], cuts[1:]):
        d0 = lerp(ta, pa, x) - lerp(tb, pb, x)
        w = (lerp(ta, pa, y) - lerp(tb, pb, y) - d0) / (y - x)
        roots = np.roots([w @ w, 2 * d0 @ w, d0 @ d0 - r * r]) if w @ w > 0 else []
        real = [x + float(z.real) for z in roots if abs(z.imag) < 1e-9 and 0 < z.real < y - x]
        points.append(np.array(real))
    times = np.unique(np.concatenate(points))
    mid = 0.5 * (times[:-1] + times[1:])
    inside = np.linalg.norm(lerp(ta, pa, mid) - lerp(tb, pb, mid), axis=-1) < r
    out, start = [], None
    for k, flag in enumerate(inside):
        if flag and start is None:
            start = times[k]
        if not flag and start is not None:
            out.append((start, times[k]))
            start = None
    if start is not None:
        out.append((start, times[-1]))
    return np.array(out).reshape(-1, 2)



def positions_at(tracks, t):
    """(len(t), N, 3) positions by per-node linear interpolation (holds at the ends)."""
    out = np.empty((t.shape[0], len(tracks), 3))
    for k, (times, points) in enumerate(tracks):
        out[:, k] = lerp(times, points, t)
    return out


def time_stepping(tracks, r: float, duration: float, dt: float, block: int = 2000):
    """Sampled link intervals and step-averaged degree and partitions at spacing dt."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(tracks)
    steps = int(round(duration / dt)) + 1
    cur = np.zeros(0, np.int64)
    cur_up = np.zeros(0)
    keys, ups, downs = [], [], []
    parts = degree = 0.0
    for a in range(0, steps, block):
        t = np.arange(a, min(a + block, steps)) * dt
        pos = positions_at(tracks, t)
        for k in range(t.shape[0]):
            pairs = cKDTree(pos[k]).query_pairs(r, output_type="ndarray")
            key = np.sort(pairs[:, 0].astype(np.int64) * n + pairs[:, 1]) if pairs.size else \
                np.zeros(0, np.int64)
            if k + a < steps - 1:             # the last sample only closes intervals
                m = key.shape[0]
                g = coo_matrix((np.ones(m), (key // n, key % n)), shape=(n, n))
                parts += connected_components(g, directed=False)[0]
                degree += 2.0 * m / n
            gone = ~np.isin(cur, key, assume_unique=True)
            keys.append(cur[gone])
            ups.append(cur_up[gone])
            downs.append(np.full(int(gone.sum()), t[k]))
            new = ~np.isin(key, cur, assume_unique=True)
            keep = ~gone
            cur = np.concatenate([cur[keep], key[new]])
            cur_up = np.concatenate([cur_up[keep], np.full(int(new.sum()), t[k])])
            order = np.argsort(cur)
            cur, cur_up = cur[order], cur_up[order]
    keys.append(cur)
    ups.append(cur_up)
    downs.append(np.full(cur.shape[0], (steps - 1) * dt))
    key = np.concatenate(keys)
    order = np.lexsort((np.concatenate(ups), key))
    return (key[order] // n, key[order] % n, np.concatenate(ups)[order],
            np.concatenate(downs)[order], parts / (steps - 1), degree / (steps - 1))


def exactness(li, tracks, r: float, t_s: float, t_e: float, pairs: int, seed: int = 0):
    """(pairs checked, pairs whose interval count differs, max |up/down error| s) against
    :func:`linear_intervals` on randomly chosen linked pairs."""
    rng = np.random.default_rng(seed)
    keys = np.unique(li.i * len(tracks) + li.j)
    chosen = rng.choice(keys, min(pairs, keys.size), replace=False)
    differ, worst = 0, 0.0
    for key in chosen.tolist():
        a, b = divmod(key, len(tracks))
        want = linear_intervals(*tracks[a], *tracks[b], r, t_s, t_e)
        sel = (li.i == a) & (li.j == b)
        got = np.stack([li.up[sel], li.down[sel]], -1)
        if got.shape != want.shape:
            differ += 1
        else:
            worst = max(worst, float(np.abs(got - want).max()))
    return chosen.size, differ, worst


def unseen(li, dt: float, t_start: float):
    """Exact intervals with no grid time t_start + k dt inside, and breaks (gaps between
    consecutive intervals of a pair) with none inside: what a grid of dt cannot see."""
    def empty(a, b):   # no k with a < t_s + k dt < b
        return np.floor((b - t_start) / dt - 1e-12) < np.floor((a - t_start) / dt) + 1
    same = (li.i[1:] == li.i[:-1]) & (li.j[1:] == li.j[:-1])
    return (int(empty(li.up, li.down).sum()),
            int(empty(li.down[:-1][same], li.up[1:][same]).sum()))


# --------------------------------------------------------------------------- main

def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--uavs", type=int, default=1000)
    p.add_argument("--duration", type=float, default=3600.0)
    p.add_argument("--steps", type=float, nargs="*", default=[1.0, 0.1])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--check", type=int, default=500, help="pairs checked against np.roots")
    p.add_argument("--save", action="store_true", help="write benchmarks/results/traces.json")
    args = p.parse_args(argv)

    import jax
    jax.config.update("jax_enable_x64", True)
    import llt_jax
    from llt_jax.link_stats import SCALARS

    tracks = random_waypoints(args.uavs, args.duration, args.seed)
    plan = llt_jax.plan_from_waypoints([t for t, _ in tracks], [q for _, q in tracks],
                                       args.duration, start=0.0)
    start = time.perf_counter()
    li = llt_jax.link_intervals(plan, RANGE)
    first = time.perf_counter() - start
    t_int, c_int, li = best_of(lambda: llt_jax.link_intervals(plan, RANGE), args.repeats)
    t_stat, c_stat, st = best_of(lambda: llt_jax.link_statistics(li, args.uavs), args.repeats)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    ours = dict(intervals_s=t_int, intervals_cpu_s=c_int, first_call_s=first,
                statistics_s=t_stat, statistics_cpu_s=c_stat,
                intervals=int(li.i.size), peak_rss_mb=peak_mb,
                statistics={k: getattr(st, k) for k in SCALARS})
    checked, differ, worst = exactness(li, tracks, RANGE, 0.0, args.duration, args.check)
    ours.update(checked_pairs=checked, pairs_with_other_count=differ, max_error_s=worst)
    print(f"trace: {args.uavs} UAVs, {args.duration:g} s, "
          f"{int(llt_jax.segment_counts(plan).sum())} segments, range {RANGE:g} m")
    print(f"llt_jax: intervals {t_int:.3f} s warm (CPU {c_int:.3f} s; first call "
          f"{first:.1f} s), {li.i.size} intervals; statistics {t_stat:.3f} s (CPU "
          f"{c_stat:.3f} s); peak RSS {peak_mb:.0f} MB (best of {args.repeats})")
    print(f"exactness on {checked} random linked pairs against per-piece np.roots: "
          f"{differ} with another interval count, max |up/down error| {worst:.1e} s")
    baselines = []
    for dt in args.steps:
        start = time.perf_counter()
        bi, bj, bu, bd, parts, degree = time_stepping(tracks, RANGE, args.duration, dt)
        seconds = time.perf_counter() - start
        missed, breaks = unseen(li, dt, 0.0)
        baselines.append(dict(dt=dt, seconds=seconds, intervals=int(bi.size),
                              unseen_intervals=missed, unseen_breaks=breaks,
                              mean_partitions=parts, mean_degree=degree))
        print(f"time stepping dt={dt:g} s: {seconds:.1f} s ({seconds / t_int:.0f}x), "
              f"{bi.size} intervals; exact intervals it cannot see: {missed}, breaks: "
              f"{breaks}; mean partitions {parts:.4f} (exact {st.mean_partitions:.4f}), "
              f"mean degree {degree:.4f} (exact {st.mean_degree:.4f})")
    if args.save:
        info = environment("shared machine: best-of-N wall times, noisy")
        body = dict(uavs=args.uavs, duration=args.duration, range=RANGE, seed=args.seed,
                    repeats=args.repeats, ours=ours, baselines=baselines, environment=info)
        print(f"wrote {save_json(RESULTS / 'traces.json', body)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
