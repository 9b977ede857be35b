"""Link lifetimes of one standard swarm computed by several processes (jax.distributed).

Start the same command once per process, each with its own ``--process-id``; all give
the same ``--coordinator`` (host:port of process 0, which must be reachable from the
others). Every process builds ``standard_swarm(N, key=S)`` (range 800 m, horizon
3600 s), solves the links of its slab of the swarm (``llt_jax.distributed``), and
process 0 writes them all to ``--out`` (NumPy .npz: ``pairs`` (K, 2) i < j, rows sorted,
``lifetimes`` (K,) s, ``status`` (K,) int8).

On one machine (CPU processes talk through gloo):

    python examples/multi_process.py --processes 2 --process-id 0 \\
        --coordinator 127.0.0.1:12355 --n 100000 --out links.npz &
    python examples/multi_process.py --processes 2 --process-id 1 \\
        --coordinator 127.0.0.1:12355 --n 100000 --out links.npz

On a cluster, run the same command on every host with the coordinator's address.
"""

from __future__ import annotations

import argparse
import inspect
import io
import sys
import time
from pathlib import Path

import numpy as np

RANGE, HORIZON = 800.0, 3600.0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--processes", type=int, required=True)
    p.add_argument("--process-id", type=int, required=True)
    p.add_argument("--coordinator", required=True, help="HOST:PORT of process 0")
    p.add_argument("--n", type=int, required=True, help="UAVs in the standard swarm")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="links.npz")
    p.add_argument("--timeout", type=int, default=120,
                   help="seconds to wait for the other processes at start and at exit")
    args = p.parse_args(argv)
    if args.processes < 1 or not 0 <= args.process_id < args.processes:
        p.error(f"--process-id must lie in [0, {args.processes})")
    if args.n < 1:
        p.error("--n must be >= 1")
    out = Path(args.out)
    if args.process_id == 0 and not out.parent.resolve().is_dir():
        p.error(f"--out: folder {out.parent} does not exist")

    import jax

    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    # every timeout this jax knows (shutdown_timeout_seconds is newer than jax 0.8)
    known = inspect.signature(jax.distributed.initialize).parameters
    timeouts = {k: args.timeout for k in ("initialization_timeout",
                                          "heartbeat_timeout_seconds",
                                          "shutdown_timeout_seconds") if k in known}
    jax.distributed.initialize(args.coordinator, num_processes=args.processes,
                               process_id=args.process_id, **timeouts)
    from llt_jax import standard_swarm
    from llt_jax.distributed import lifetime_links_distributed
    from llt_jax.io.atomic import atomic_write

    try:
        swarm = standard_swarm(args.n, key=args.seed)
        start = time.perf_counter()
        pairs, llt, status = lifetime_links_distributed(swarm, RANGE, HORIZON,
                                                        return_status=True)
        seconds = time.perf_counter() - start
        print(f"process {args.process_id}/{args.processes} (jax: process "
              f"{jax.process_index()} of {jax.process_count()}): {len(llt)} links in "
              f"{seconds:.2f} s", flush=True)
        if args.process_id == 0:
            buf = io.BytesIO()
            np.savez(buf, pairs=pairs, lifetimes=llt, status=status)
            atomic_write(out, buf.getvalue())
            print(f"wrote {out}", flush=True)
    finally:
        jax.distributed.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
