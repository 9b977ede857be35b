"""``llt-jax routes``: max-min routes from a lifetime file or a swarm CSV.

::

    llt-jax routes llt.csv --src uav3 --dst uav17   # {"route": [...], "lifetime": x, "hops": k}
    llt-jax routes llt.pairs.csv --src uav3         # best routes from uav3 to every UAV
    llt-jax routes llt.npz --out routes.csv         # all-pairs route lifetimes, with ids
    llt-jax routes swarm.csv --range 800 --src uav0 --dst uav9

INPUT is any lifetime file of :mod:`llt_jax.io.links` (a dense matrix, a pair list) or
a swarm CSV (recognised by its header; ranges from ``--range`` or its ``range``
column). ``--src`` / ``--dst`` and the routes in the JSON are UAV ids; for a file
without ids (``.npy``, a CSV of bare numbers) they are row numbers (0-based). A pair
list names only linked UAVs. In the JSON, ``lifetime`` is seconds, ``null`` for a
route that never breaks (+inf); no route gives ``"route": []``, ``"lifetime": 0.0``,
``"hops": null``. Files and arguments are checked before JAX is imported.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from .common import (add_precision, add_solver_options, output_path, positive, setup_jax,
                     solve_links, solver_options, swarm_input)

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``routes`` subcommand to an argparse subparsers object; returns it."""
    q = subparsers.add_parser(
        "routes", help="max-min (longest-lived) routes from a lifetime file or a swarm CSV",
        description="Best routes: the max over routes of the weakest link's LLT, "
                    "fewest hops among equals.")
    q.add_argument("input", help="lifetime file (.npy, .csv, .pairs.csv, .npz) or a swarm CSV")
    q.add_argument("--range", type=positive, default=None,
                   help="transmission range for a swarm CSV, m (default: its range column)")
    q.add_argument("--horizon", type=positive, default=3600.0,
                   help="LLT horizon for a swarm CSV, s (default 3600)")
    q.add_argument("--src", default=None, help="source UAV id (row number for files without ids)")
    q.add_argument("--dst", default=None,
                   help="destination UAV id; without it, routes to every UAV")
    q.add_argument("--out", default=None,
                   help="write the all-pairs route lifetimes (.npy, or .csv with ids)")
    add_solver_options(q)
    add_precision(q)
    q.set_defaults(func=run)
    return q


def _seconds(x: float):
    """JSON number for a lifetime; null for +inf (JSON has no infinity)."""
    return None if math.isinf(x) else float(x)


def _node(text: str, ids, n: int, option: str) -> int:
    """Row of the UAV ``text`` names: an id, or a row number when there are no ids."""
    if ids is not None:
        try:
            return ids.index(text.strip())
        except ValueError:
            shown = ", ".join(ids[:5]) + (", ..." if len(ids) > 5 else "")
            raise ValueError(f"{option}: unknown UAV id {text!r} (ids: {shown})") from None
    try:
        k = int(text)
    except ValueError:
        raise ValueError(f"{option}: this input has no ids; expected a row number in "
                         f"[0, {n}), got {text!r}") from None
    if not 0 <= k < n:
        raise ValueError(f"{option}: row {k} is out of range [0, {n})")
    return k


def _load(args):
    """(llt matrix or None, ids or None, parsed swarm or None, ranges), NumPy only."""
    from ..io.links import read_lifetimes
    from ..io.swarm_csv import is_swarm_csv

    if is_swarm_csv(args.input):
        parsed, ranges = swarm_input(args.input, args.range)
        return None, parsed.ids, parsed, ranges
    if args.range is not None:
        raise ValueError(f"--range: applies to a swarm CSV; {args.input} is not one")
    lifetimes = read_lifetimes(args.input)
    m = lifetimes.matrix
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise ValueError(f"{args.input}: expected a square LLT matrix, got shape {m.shape}")
    return m, lifetimes.ids, None, None


def run(args) -> int:
    """Run ``llt-jax routes`` for parsed arguments; returns the exit status (0)."""
    if args.src is None and args.dst is None and args.out is None:
        raise ValueError("nothing to do: give --src (and --dst) for routes, or --out for "
                         "the all-pairs matrix")
    if args.dst is not None and args.src is None:
        raise ValueError("--dst: needs --src")
    out = None if args.out is None else output_path(args.out, "--out", (".npy", ".csv"))
    llt, ids, parsed, ranges = _load(args)
    n = len(ids) if ids is not None else llt.shape[0]
    src = None if args.src is None else _node(args.src, ids, n, "--src")
    dst = None if args.dst is None else _node(args.dst, ids, n, "--dst")

    setup_jax(args.precision)
    import numpy as np

    from ..io.links import write_matrix
    from ..routing.checks import validate_llt
    from ..routing.dense import route_lifetimes
    from ..routing.paths import route_from_predecessors, widest_route, widest_routes_from

    if parsed is not None:
        llt = solve_links(parsed, ranges, args.horizon, dense=True, solver=solver_options(args),
                          failed=0.0)[3]     # a failed link is left out: lower bounds
    try:
        llt = validate_llt(llt, name=str(args.input))
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(str(args.input)) else f"{args.input}: {msg}") \
            from None
    label = (lambda k: int(k)) if ids is None else (lambda k: ids[int(k)])   # noqa: E731

    def route_json(route, lifetime: float) -> dict:
        return {"route": [label(v) for v in route], "lifetime": _seconds(lifetime),
                "hops": len(route) - 1 if len(route) else None}

    if out is not None:
        table = np.asarray(route_lifetimes(llt, validate=False))     # validated above
        write_matrix(table, out, ids=ids)
        upper = table[np.triu_indices(n, 1)]
        print(f"routes: {n} UAVs, {int(np.count_nonzero(upper > 0))} of {upper.size} pairs "
              f"connected; wrote {out}", file=sys.stderr if src is not None else sys.stdout)

    if src is not None:
        if dst is not None:
            result = route_json(*widest_route(llt, src, dst))
        else:
            sr = widest_routes_from(llt, src)
            result = {"src": label(src), "routes": [
                {"dst": label(d), **route_json(route_from_predecessors(sr.pred, src, d),
                                               float(sr.lifetime[d]) if sr.hops[d] >= 0
                                               else 0.0)}
                for d in range(n)]}
        print(json.dumps(result))
    return 0
