"""``llt-jax estimate``: a swarm CSV from GPS fixes.

::

    llt-jax estimate FIXES.csv --sigma 0.02 --out SWARM.csv [--at T] [--window 10]

FIXES.csv has exactly the columns ``id,t,x,y,z`` (s, m; any column order), three or
more fixes per UAV, rows in any order, uneven spacing allowed. Each UAV's newest
``--window`` fixes are fitted by least squares (:func:`llt_jax.fit_swarm`): straight
or arc decided by a test against the GPS noise ``--sigma`` (m, per coordinate), and
the state reported at the common time T (default: the newest fix of all), so SWARM.csv
is one snapshot ``lifetimes`` and ``routes`` can read. UAVs come out in id order
(numbers in ids compared as numbers), whatever the row order. UAVs whose fixes do not
fit one constant-curvature motion at that noise are named on stderr. NumPy only (no
JAX import). Bad input raises ``ValueError`` naming the file, line, column or id.
"""

from __future__ import annotations

import argparse
import math
import sys

from .common import at_least, finite, output_path, positive

__all__ = ["add_parser", "run"]



def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``estimate`` subcommand to an argparse subparsers object; returns it."""
    from ..estimation import DEFAULT_WINDOW

    q = subparsers.add_parser(
        "estimate", help="swarm CSV from three or more GPS fixes per UAV",
        description="Constant-curvature state of every UAV by least squares over its newest "
                    "GPS fixes (straight or arc by a test against --sigma), written as a "
                    "swarm CSV at one common time.")
    q.add_argument("fixes", help="fixes CSV with columns id,t,x,y,z (s, m)")
    q.add_argument("--sigma", type=positive, required=True,
                   help="GPS noise std per coordinate, m (e.g. 0.02 for RTK, 2 for plain GPS)")
    q.add_argument("--out", required=True, help="output swarm CSV")
    q.add_argument("--at", type=finite, default=None,
                   help="time of the output snapshot, s (default: the newest fix)")
    q.add_argument("--window", type=at_least(3, "fixes"), default=DEFAULT_WINDOW,
                   help=f"newest fixes fitted per UAV (default {DEFAULT_WINDOW})")
    q.set_defaults(func=run)
    return q


def run(args) -> int:
    """Run ``llt-jax estimate`` for parsed arguments; returns the exit status (0)."""
    import numpy as np

    from ..estimation import fit_swarm
    from ..io.fixes import read_fixes
    from ..io.swarm_csv import write_swarm

    out = output_path(args.out, "--out", (".csv",))
    if args.at is not None and not math.isfinite(args.at):
        raise ValueError(f"--at: expected a finite time, s, got {args.at:g}")
    fixes = read_fixes(args.fixes)
    fit = fit_swarm(fixes.times, fixes.positions, args.sigma, at=args.at, window=args.window)
    write_swarm(fit.swarm, out, ids=fixes.ids)
    kappa = np.asarray(fit.swarm.curvature)
    at = max(float(t[-1]) for t in fixes.times) if args.at is None else args.at
    print(f"estimated {len(fixes.ids)} UAVs at t = {at:g} s ({int(np.sum(kappa == 0))} "
          f"straight, {int(np.sum(kappa > 0))} ccw, {int(np.sum(kappa < 0))} cw) from up to "
          f"{int(fit.used.max())} fixes each; wrote {out}")
    bad = [fixes.ids[k] for k in np.flatnonzero(~fit.consistent)]
    if bad:
        shown = ", ".join(bad[:10]) + (f" and {len(bad) - 10} more" if len(bad) > 10 else "")
        print(f"llt-jax estimate: warning: {len(bad)} UAV(s) do not fit one constant-curvature "
              f"motion with --sigma {args.sigma:g} m: {shown} (a trajectory change inside "
              "the window, or noise above --sigma? try a smaller --window)", file=sys.stderr)
    return 0
