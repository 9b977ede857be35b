"""``llt-jax lifetimes SWARM.csv --range R --out LLT.npy``: the LLT matrix of a swarm CSV."""

from __future__ import annotations

import time
from pathlib import Path

from .common import add_precision, positive, summary_line

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    """Add the ``lifetimes`` subcommand; returns its parser."""
    q = subparsers.add_parser("lifetimes", help="LLT matrix of a swarm CSV")
    q.add_argument("swarm", help="swarm CSV (id,x,y,z,state,cx,cy,radius,speed,heading_deg"
                                 "[,climb_rate])")
    q.add_argument("--range", type=positive, required=True, help="transmission range, m")
    q.add_argument("--horizon", type=positive, default=3600.0, help="s (default 3600)")
    add_precision(q)
    q.add_argument("--out", required=True, help="output .npy (or .csv)")
    q.set_defaults(func=run)
    return q


def run(args) -> int:
    """Run ``llt-jax lifetimes``; returns the exit status (0)."""
    from ..io.arrays import save_array
    from ..io.swarm_csv import read_swarm
    from ..lifetimes import lifetime_matrix

    out = Path(args.out)
    if out.suffix.lower() not in (".npy", ".csv"):
        raise ValueError(f"--out: expected a .npy or .csv path, got {args.out!r}")
    swarm = read_swarm(args.swarm)
    start = time.perf_counter()
    llt = lifetime_matrix(swarm, args.range, args.horizon)
    llt.block_until_ready()
    seconds = time.perf_counter() - start
    save_array(out, llt)
    print(summary_line(llt, seconds))
    print(f"wrote {out}")
    return 0
