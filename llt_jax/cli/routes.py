"""``llt-jax routes``: max-min routes from an LLT matrix or a swarm CSV.

::

    llt-jax routes LLT.npy --src 3 --dst 17      # {"route": [...], "lifetime": x, "hops": k}
    llt-jax routes LLT.npy --src 3               # best routes from 3 to every UAV
    llt-jax routes LLT.npy --out ROUTES.npy      # all-pairs route lifetimes
    llt-jax routes swarm.csv --range 800 --src 0 --dst 9

Node ids are row indices of the matrix (0-based; file order for a swarm CSV).
In the JSON, ``lifetime`` is seconds, ``null`` for a route that never breaks
(+inf); no route gives ``"route": []``, ``"lifetime": 0.0``, ``"hops": null``.
Bad input raises ``ValueError`` naming the argument; the main command turns it
into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from .common import add_precision

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``routes`` subcommand to an argparse subparsers object; returns it."""
    q = subparsers.add_parser(
        "routes", help="max-min (longest-lived) routes from an LLT matrix or a swarm CSV",
        description="Best routes: the max over routes of the weakest link's LLT, "
                    "fewest hops among equals.")
    q.add_argument("input", help="LLT matrix (.npy, or .csv without --range), or a swarm "
                                 "CSV with --range")
    q.add_argument("--range", type=float, default=None,
                   help="transmission range, m: treat INPUT as a swarm CSV and compute LLT")
    q.add_argument("--horizon", type=float, default=3600.0,
                   help="LLT horizon for a swarm CSV, s (default 3600)")
    q.add_argument("--src", type=int, default=None, help="source node (row index)")
    q.add_argument("--dst", type=int, default=None,
                   help="destination node (row index); without it, routes to every node")
    q.add_argument("--out", default=None, help="write the all-pairs route lifetimes (.npy or .csv)")
    add_precision(q)
    q.set_defaults(func=run)
    return q


def _seconds(x: float):
    """JSON number for a lifetime; null for +inf (JSON has no infinity)."""
    return None if math.isinf(x) else float(x)


def _route_json(route, lifetime: float) -> dict:
    route = [int(v) for v in route]
    return {"route": route, "lifetime": _seconds(lifetime),
            "hops": len(route) - 1 if route else None}


def _load_llt(args):
    """The LLT matrix named by ``args.input`` (computed from a swarm when --range is given)."""
    from ..io.arrays import load_array
    from ..io.swarm_csv import read_swarm

    path = Path(args.input)
    suffix = path.suffix.lower()
    if args.range is not None:
        if suffix != ".csv":
            raise ValueError(f"--range: applies to a swarm CSV; {path} is not a .csv file")
        if not (args.range > 0 and math.isfinite(args.range)):
            raise ValueError(f"--range: expected a finite range > 0 m, got {args.range}")
        if not (args.horizon > 0):
            raise ValueError(f"--horizon: expected a horizon > 0 s, got {args.horizon}")
        from ..lifetimes import lifetime_matrix

        return lifetime_matrix(read_swarm(path), args.range, args.horizon)
    if suffix not in (".npy", ".csv"):
        raise ValueError(f"{path}: expected an LLT matrix (.npy or .csv) or a swarm CSV "
                         "with --range")
    try:
        return load_array(path)
    except ValueError as e:
        if suffix == ".csv":
            raise ValueError(f"{e}; a swarm CSV needs --range") from None
        raise


def run(args) -> int:
    """Run ``llt-jax routes`` for parsed arguments; returns the exit status (0)."""
    import numpy as np

    from ..io.arrays import save_array
    from ..routing.checks import check_node, validate_llt
    from ..routing.dense import route_lifetimes
    from ..routing.paths import route_from_predecessors, widest_route, widest_routes_from

    if args.src is None and args.dst is None and args.out is None:
        raise ValueError("nothing to do: give --src (and --dst) for routes, or --out for "
                         "the all-pairs matrix")
    if args.dst is not None and args.src is None:
        raise ValueError("--dst: needs --src")
    if args.out is not None and Path(args.out).suffix.lower() not in (".npy", ".csv"):
        raise ValueError(f"--out: expected a .npy or .csv path, got {args.out!r}")

    try:
        llt = validate_llt(_load_llt(args), name=str(args.input))
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(str(args.input)) else f"{args.input}: {msg}") \
            from None
    n = llt.shape[0]
    if args.src is not None:
        src = check_node(args.src, n, "--src")
        dst = None if args.dst is None else check_node(args.dst, n, "--dst")

    if args.out is not None:
        table = route_lifetimes(llt, validate=False)     # validated above
        save_array(args.out, np.asarray(table))
        upper = np.asarray(table)[np.triu_indices(n, 1)]
        line = (f"routes: {n} UAVs, {int(np.count_nonzero(upper > 0))} of {upper.size} pairs "
                f"connected; wrote {args.out}")
        print(line, file=sys.stderr if args.src is not None else sys.stdout)

    if args.src is not None:
        if dst is not None:
            route, lifetime = widest_route(llt, src, dst)
            out = _route_json(route, lifetime)
        else:
            sr = widest_routes_from(llt, src)
            out = {"src": src, "routes": [
                {"dst": d, **_route_json(route_from_predecessors(sr.pred, src, d),
                                         float(sr.lifetime[d]) if sr.hops[d] >= 0 else 0.0)}
                for d in range(n)]}
        print(json.dumps(out))
    return 0
