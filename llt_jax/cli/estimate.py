"""``llt-jax estimate``: a swarm CSV from GPS fixes.

::

    llt-jax estimate FIXES.csv --out SWARM.csv [--at T] [--collinear-tol M]

FIXES.csv has the columns ``id,t,x,y,z`` (s, m; any order, other columns
ignored), three or more fixes per UAV, in any row order and with uneven
spacing allowed. Each UAV's state comes from its newest three fixes
(:func:`llt_jax.estimate_swarm`) and is then moved along its estimated motion
to the common time T (default: the newest fix of all), so SWARM.csv is one
snapshot the ``lifetimes`` and ``routes`` commands can read. Bad input raises
``ValueError`` naming the file, line, column or UAV id; the main command turns
it into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .common import add_precision

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``estimate`` subcommand to an argparse subparsers object; returns it."""
    q = subparsers.add_parser(
        "estimate", help="swarm CSV from three or more GPS fixes per UAV",
        description="Constant-curvature state of every UAV from its newest three GPS fixes "
                    "(circle through them, or straight when collinear), written as a swarm "
                    "CSV at one common time.")
    q.add_argument("fixes", help="fixes CSV with columns id,t,x,y,z (s, m)")
    q.add_argument("--out", required=True, help="output swarm CSV")
    q.add_argument("--at", type=float, default=None,
                   help="time of the output snapshot, s (default: the newest fix)")
    q.add_argument("--collinear-tol", type=float, default=None,
                   help="m: a middle fix this close to the line through the other two means "
                        "straight (default 1e-3)")
    add_precision(q)
    q.set_defaults(func=run)
    return q


def run(args) -> int:
    """Run ``llt-jax estimate`` for parsed arguments; returns the exit status (0)."""
    import numpy as np

    from ..estimation import DEFAULT_COLLINEAR_TOL, estimate_swarm
    from ..io.fixes import read_fixes
    from ..io.swarm_csv import write_swarm
    from ..motion import advance_swarm

    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise ValueError(f"--out: expected a .csv path, got {args.out!r}")
    tol = DEFAULT_COLLINEAR_TOL if args.collinear_tol is None else args.collinear_tol
    if not (math.isfinite(tol) and tol >= 0):
        raise ValueError(f"--collinear-tol: expected a finite number >= 0 m, got {tol}")
    ids, fixes = read_fixes(args.fixes)
    last3 = np.array([[r[:4] for r in fixes[u][-3:]] for u in ids])   # (N, 3, 4): t, x, y, z
    t = last3[:, :, 0]
    at = float(t[:, 2].max()) if args.at is None else float(args.at)
    if not math.isfinite(at):
        raise ValueError(f"--at: expected a finite time, got {args.at}")
    try:
        swarm = estimate_swarm(last3[:, 0, 1:], last3[:, 1, 1:], last3[:, 2, 1:],
                               (t[:, 1] - t[:, 0], t[:, 2] - t[:, 1]), collinear_tol=tol)
    except ValueError as e:   # name the UAV by its id
        msg = str(e)
        for k, uid in enumerate(ids):
            if f"UAV {k}:" in msg:
                msg = msg.replace(f"UAV {k}:", f"id {uid!r}:", 1)
                break
        raise ValueError(f"{args.fixes}: {msg}") from None
    swarm = advance_swarm(swarm, at - t[:, 2])
    write_swarm(out, swarm, ids)
    kappa = np.asarray(swarm.curvature)
    print(f"estimated {len(ids)} UAVs at t = {at:g} s ({int(np.sum(kappa == 0))} straight, "
          f"{int(np.sum(kappa > 0))} ccw, {int(np.sum(kappa < 0))} cw); wrote {out}")
    return 0
