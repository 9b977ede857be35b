"""Benchmark: ``read_trace`` + ``link_intervals`` against BonnMotion's LinkDump on one file.

The trace is :func:`bench_traces.random_waypoints` (``--uavs`` nodes over ``--duration``
s, 3-D random waypoint in a 20 km x 20 km x 300 m box), written once with
``llt_jax.write_trace`` as BonnMotion ``NAME.movements.gz`` + ``NAME.params`` into
``--workdir`` (a temporary folder by default). In the same run:

* llt_jax: ``read_trace`` of that file, then ``link_intervals(plan, --range,
  threads=--threads)`` (default: 2 threads where the load leaves a core idle); the
  first pass compiles, then best of ``--repeats`` (wall and CPU seconds of this
  process, each part and their sum);
* BonnMotion: ``bm.sh LinkDump -f NAME -r RANGE`` (a Java process, JVM start included,
  its output to a file) ``--bm-repeats`` times, best wall and child CPU seconds. Skipped
  with a message when ``--bm`` (default /tmp/bm) has no ``bm.sh`` or ``java`` is not on
  PATH.

Printed: both times and the ratio BonnMotion / llt_jax (wall and CPU), and how far
LinkDump's intervals are from ours (pairs with another interval count, largest
endpoint difference: LinkDump prints its own floats for the same waypoints). The
machine may be shared: compare only numbers from one run.

    python benchmarks/bench_linkdump.py [--uavs 1000] [--duration 3600] [--range 800]
                                        [--repeats 5] [--bm /tmp/bm] [--threads N] [--save]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
from bench_traces import random_waypoints  # noqa: E402
from benchlib import RESULTS, environment, save_json  # noqa: E402
sys.path.insert(0, str(HERE.parent))


def bonnmotion_runner(bm: Path):
    """The ``bm.sh`` to run, or a sentence saying why BonnMotion is skipped."""
    script = bm / "bm.sh"
    if not script.is_file():
        return None, f"BonnMotion skipped: no {script} (build BonnMotion there to compare)"
    if shutil.which("java") is None:
        return None, "BonnMotion skipped: no java on PATH"
    return script, None


def run_linkdump(script: Path, folder: Path, name: str, comm_range: float):
    """(wall s, child CPU s, output path) of one LinkDump run; RuntimeError on failure."""
    out = folder / f"{name}.linkdump.txt"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    with open(out, "wb") as f:
        done = subprocess.run(["bash", str(script), "LinkDump", "-f", name, "-r",
                               repr(comm_range)], cwd=folder, stdout=f,
                              stderr=subprocess.PIPE)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"LinkDump failed ({done.returncode}): "
                           f"{done.stderr.decode(errors='replace')[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out


_SPAN = re.compile(r"^(.*?[\d.])-(.*)$")   # up-down; a minus after E is an exponent's


def linkdump_intervals(path: Path) -> dict:
    """(i, j) -> (L, 2) intervals from LinkDump's ``i j up-down up-down ...`` lines."""
    pairs = {}
    for line in path.read_text().splitlines():
        tokens = line.split()
        if len(tokens) < 3 or not tokens[0].isdigit() or not tokens[1].isdigit():
            continue                    # its progress and summary lines
        spans = [_SPAN.match(tok).groups() for tok in tokens[2:]]
        pairs[(int(tokens[0]), int(tokens[1]))] = np.array(spans, float).reshape(-1, 2)
    return pairs


def agreement(li, pairs: dict):
    """(pairs in either, pairs with another interval count, max |endpoint diff| s over
    the others)."""
    ours = {}
    key = li.i * (int(max(li.j.max(initial=0), 0)) + 1) + li.j
    cuts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    for a, b in zip(cuts, np.r_[cuts[1:], key.size]):
        ours[(int(li.i[a]), int(li.j[a]))] = np.stack([li.up[a:b], li.down[a:b]], -1)
    differ, worst = 0, 0.0
    for pair in set(ours) | set(pairs):
        x, y = ours.get(pair), pairs.get(pair)
        if x is None or y is None or x.shape != y.shape:
            differ += 1
        else:
            worst = max(worst, float(np.abs(x - y).max()))
    return len(set(ours) | set(pairs)), differ, worst


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--uavs", type=int, default=1000)
    p.add_argument("--duration", type=float, default=3600.0)
    p.add_argument("--range", type=float, default=800.0, dest="comm_range")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--bm-repeats", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--bm", type=Path, default=Path("/tmp/bm"), help="BonnMotion folder (bm.sh)")
    p.add_argument("--workdir", type=Path, default=None, help="where the trace is written")
    p.add_argument("--threads", type=int, default=None,
                   help="link_intervals worker threads (default: the library's choice)")
    p.add_argument("--save", action="store_true", help="write benchmarks/results/linkdump.json")
    args = p.parse_args(argv)

    import jax
    jax.config.update("jax_enable_x64", True)
    import llt_jax

    folder = Path(tempfile.mkdtemp(prefix="llt_linkdump_")) if args.workdir is None else \
        args.workdir
    folder.mkdir(parents=True, exist_ok=True)
    name = f"rwp{args.uavs}"
    trace = folder / f"{name}.movements.gz"
    tracks = random_waypoints(args.uavs, args.duration, args.seed)
    plan = llt_jax.plan_from_waypoints([t for t, _ in tracks], [q for _, q in tracks],
                                       args.duration, start=0.0)
    for stale in (trace, folder / f"{name}.params"):
        stale.unlink(missing_ok=True)        # write_trace never replaces another's files
    llt_jax.write_trace(plan, trace)

    def ours():
        t0, c0 = time.perf_counter(), time.process_time()
        read = llt_jax.read_trace(trace)
        t1, c1 = time.perf_counter(), time.process_time()
        li = llt_jax.link_intervals(read, args.comm_range, threads=args.threads)
        t2, c2 = time.perf_counter(), time.process_time()
        return np.array([t1 - t0, t2 - t1, t2 - t0]), np.array([c1 - c0, c2 - c1, c2 - c0]), li

    start = time.perf_counter()
    ours()
    first = time.perf_counter() - start
    wall = cpu = np.full(3, np.inf)
    for _ in range(args.repeats):
        w, c, li = ours()
        wall, cpu = np.minimum(wall, w), np.minimum(cpu, c)
    print(f"trace: {trace} ({args.uavs} UAVs, {args.duration:g} s, "
          f"{int(llt_jax.segment_counts(plan).sum())} segments), range {args.comm_range:g} m")
    from llt_jax.batching import resolve_threads
    threads = resolve_threads(args.threads)
    print(f"llt_jax: read_trace {wall[0]:.3f} s + link_intervals {wall[1]:.3f} s = "
          f"{wall[2]:.3f} s wall (CPU {cpu[0]:.3f} + {cpu[1]:.3f} = {cpu[2]:.3f} s; best of "
          f"{args.repeats}; first pass {first:.1f} s; {threads} thread(s), load "
          f"{os.getloadavg()[0]:.1f}), {li.i.size} intervals")
    body = dict(uavs=args.uavs, duration=args.duration, range=args.comm_range,
                seed=args.seed, repeats=args.repeats, threads=threads, intervals=int(li.i.size),
                read_s=wall[0], intervals_s=wall[1], total_s=wall[2], read_cpu_s=cpu[0],
                intervals_cpu_s=cpu[1], total_cpu_s=cpu[2], first_pass_s=first)
    script, why = bonnmotion_runner(args.bm)
    if script is None:
        print(why)
    else:
        bm_wall = bm_cpu = np.inf
        for _ in range(args.bm_repeats):
            w, c, out = run_linkdump(script, folder, name, args.comm_range)
            bm_wall, bm_cpu = min(bm_wall, w), min(bm_cpu, c)
        checked, differ, worst = agreement(li, linkdump_intervals(out))
        print(f"BonnMotion LinkDump: {bm_wall:.2f} s wall, {bm_cpu:.2f} s CPU (best of "
              f"{args.bm_repeats}, JVM start included)")
        print(f"ratio BonnMotion / llt_jax: {bm_wall / wall[2]:.1f}x wall, "
              f"{bm_cpu / cpu[2]:.1f}x CPU")
        print(f"agreement: {checked} linked pairs, {differ} with another interval count, "
              f"max |endpoint difference| {worst:.1e} s on the others")
        body.update(bonnmotion_s=bm_wall, bonnmotion_cpu_s=bm_cpu,
                    ratio_wall=bm_wall / wall[2], ratio_cpu=bm_cpu / cpu[2],
                    pairs=checked, pairs_with_other_count=differ, max_difference_s=worst)
    if args.save:
        body["environment"] = environment(f"shared machine ({os.cpu_count()} CPUs): best-of-N "
                                          "wall times, noisy")
        print(f"wrote {save_json(RESULTS / 'linkdump.json', body)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
