"""Benchmark: what a new user waits for, each case in a fresh Python process.

* ``import llt_jax``;
* a command-line usage error (a missing file), which must come before JAX is imported;
* ``llt-jax lifetimes`` on 50 UAVs with a cold and with a warm compile cache;
* ``llt-jax demo`` (300 UAVs) with a warm cache;
* the first ``lifetime_matrix`` call (N = 1000, float64) of a process without the
  persistent cache and with it warm.

Each case runs ``--repeats`` times against this checkout (``PYTHONPATH``), every cache in
a fresh temporary folder; the table gives the median wall time, every run, and the
issue's target. Timings on a shared machine are noisy: compare runs made together.
Prints the table; with ``--save`` also writes JSON (default benchmarks/results/startup.json).

    python benchmarks/bench_startup.py [--repeats 3] [--save [--json PATH]]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
from benchlib import save_json  # noqa: E402
ROOT = HERE.parent
CLI = [sys.executable, "-c",
       "import sys; from llt_jax.cli import main; sys.exit(main(sys.argv[1:]))"]
FIRST_CALL = """
import time
import jax
jax.config.update("jax_enable_x64", True)
import llt_jax
swarm = llt_jax.standard_swarm(1000, key=0)
start = time.perf_counter()
llt_jax.lifetime_matrix(swarm, 800.0).block_until_ready()
print(time.perf_counter() - start)
"""
TARGETS = {"cli usage error": 0.5, "lifetimes 50 UAVs, warm cache": 2.5,
           "first lifetime_matrix N=1000, no cache": 4.0,
           "first lifetime_matrix N=1000, warm cache": 1.0}


def _env(**over):
    env = {k: v for k, v in os.environ.items()
           if k not in ("JAX_COMPILATION_CACHE_DIR", "LLT_JAX_CACHE", "LLT_JAX_CACHE_AUTO")}
    env["PYTHONPATH"] = str(ROOT)
    env.update(over)
    return env


def _run(cmd, env, cwd):
    start = time.perf_counter()
    r = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if r.returncode not in (0, 2):
        raise SystemExit(f"{cmd[2:]} failed:\n{r.stderr[-2000:]}")
    return seconds, r.stdout


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", default=str(HERE / "results" / "startup.json"))
    p.add_argument("--save", action="store_true",
                   help="write the JSON result to --json (default: print only)")
    args = p.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="llt_startup_"))
    fresh = lambda: _env(LLT_JAX_CACHE=tempfile.mkdtemp(dir=work))   # noqa: E731
    swarm_csv = work / "s50.csv"
    _run([sys.executable, "-c", "import jax; jax.config.update('jax_enable_x64', True); "
          "import llt_jax; llt_jax.write_swarm(llt_jax.standard_swarm(50, key=1), "
          f"{str(swarm_csv)!r})"], _env(LLT_JAX_CACHE=""), work)
    lifetimes = CLI + ["lifetimes", str(swarm_csv), "--range", "800", "--out", "o.npy"]
    demo_env, first_env = fresh(), fresh()
    _run(CLI + ["demo", "--png", "d.png"], demo_env, work)            # fill the warm caches
    _run([sys.executable, "-c", FIRST_CALL], first_env, work)

    def warm_lifetimes():
        env = fresh()
        _run(lifetimes, env, work)
        return _run(lifetimes, env, work)[0]

    cases = {
        "import llt_jax": lambda: _run([sys.executable, "-c", "import llt_jax"], _env(), work)[0],
        "cli usage error": lambda: _run(CLI + ["lifetimes", "none.csv", "--range", "800",
                                               "--out", "x.npy"], _env(), work)[0],
        "lifetimes 50 UAVs, cold cache": lambda: _run(lifetimes, fresh(), work)[0],
        "lifetimes 50 UAVs, warm cache": warm_lifetimes,
        "demo 300 UAVs, warm cache": lambda: _run(CLI + ["demo", "--png", "d.png"], demo_env,
                                                  work)[0],
        "first lifetime_matrix N=1000, no cache": lambda: float(_run(
            [sys.executable, "-c", FIRST_CALL], _env(LLT_JAX_CACHE=""), work)[1]),
        "first lifetime_matrix N=1000, warm cache": lambda: float(_run(
            [sys.executable, "-c", FIRST_CALL], first_env, work)[1]),
    }
    rows = {}
    print(f"{'case':42s} {'median':>8s}  {'target':>7s}  runs (s)")
    for name, fn in cases.items():
        runs = [fn() for _ in range(args.repeats)]
        rows[name] = dict(median_s=statistics.median(runs), runs_s=runs, target_s=TARGETS.get(name))
        target = f"{TARGETS[name]:.1f} s" if name in TARGETS else ""
        print(f"{name:42s} {statistics.median(runs):6.2f} s  {target:>7s}  "
              f"{', '.join(f'{x:.2f}' for x in runs)}", flush=True)
    print(f"load average at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    out = Path(args.json)
    if not args.save:
        print(f"not saved (--save writes {out})")
        return 0
    print(f"wrote {save_json(out, dict(cases=rows, cpus=os.cpu_count(), load=os.getloadavg()[0]))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
