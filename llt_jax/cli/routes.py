"""``llt-jax routes``: max-min routes from a lifetime file or a swarm CSV.

::

    llt-jax routes llt.csv --src uav3 --dst uav17   # {"route": [...], "lifetime": x, "hops": k}
    llt-jax routes llt.pairs.csv --src uav3         # best routes from uav3 to every UAV
    llt-jax routes llt.npz --out routes.csv         # all-pairs route lifetimes, with ids
    llt-jax routes swarm.csv --range 800 --src uav0 --dst uav9

INPUT is any lifetime file of :mod:`llt_jax.io.links` (a dense matrix, a pair list) or
a swarm CSV (recognised by its header; ranges from ``--range`` or its ``range``
column). ``--src`` / ``--dst`` and the routes in the JSON are UAV ids, always JSON
strings. A ``.npy`` carries its ids in ``NAME.npy.ids.csv`` (written by ``lifetimes``
and ``routes --out``); for a file without ids (a ``.npy`` without that sidecar, a CSV of
bare numbers) a query by id is refused, and ``--rows`` says that ``--src`` / ``--dst``
are 0-based row numbers (the routes then list row numbers). A pair list names only
linked UAVs. In the JSON, ``lifetime`` is seconds, ``null`` for a route that never
breaks (+inf); no route gives ``"route": []``, ``"lifetime": 0.0``, ``"hops": null``.

Ties: the route is the longest-lived one, then the fewest hops, then, among those, the
one whose UAVs read from the destination back to the source come first in id order
(ids compared as text, code point by code point; with ``--rows``, row numbers as
numbers). The rule depends on the ids only, not on the rows' order in the file, so
``.csv``, ``.pairs.csv``, ``.npz``, ``.npy`` and the swarm CSV give the same route for
the same lifetimes. Files and arguments are checked before JAX is imported.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from ..engine.options import DEFAULT_HORIZON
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
    q.add_argument("--horizon", type=positive, default=DEFAULT_HORIZON,
                   help=f"LLT horizon for a swarm CSV, s (default {DEFAULT_HORIZON:g})")
    q.add_argument("--src", default=None, help="source UAV id (a row number with --rows)")
    q.add_argument("--dst", default=None,
                   help="destination UAV id; without it, routes to every UAV")
    q.add_argument("--rows", action="store_true",
                   help="input without ids only: --src / --dst are 0-based row numbers")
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
    """Row of the UAV ``text`` names: an id, or (``ids`` None: ``--rows``) a row number."""
    if ids is not None:
        try:
            return ids.index(text.strip())
        except ValueError:
            shown = ", ".join(ids[:5]) + (", ..." if len(ids) > 5 else "")
            raise ValueError(f"{option}: unknown UAV id {text!r} (ids: {shown})") from None
    try:
        k = int(text)
    except ValueError:
        raise ValueError(f"{option}: with --rows, expected a row number in [0, {n}), got "
                         f"{text!r}") from None
    if not 0 <= k < n:
        raise ValueError(f"{option}: row {k} is out of range [0, {n})")
    return k


def _check_ids(args, ids) -> None:
    """Refuse a query by id on a file without ids, and ``--rows`` on one with ids."""
    from pathlib import Path

    from ..io.sidecars import ids_path

    if args.rows and ids is not None:
        raise ValueError(f"--rows: {args.input} has UAV ids; name UAVs by id")
    if ids is None and not args.rows and (args.src is not None or args.dst is not None):
        option = "--src" if args.src is not None else "--dst"
        where = (f"no {ids_path(args.input).name} beside it" if
                 Path(args.input).suffix.lower() == ".npy" else "a matrix of bare numbers")
        raise ValueError(f"{option}: {args.input} has no UAV ids ({where}); write it with "
                         "`llt-jax lifetimes SWARM.csv --out` (a .npy gets its ids beside "
                         "it), or pass --rows to give 0-based row numbers")


def id_order(ids, n: int):
    """Rows in tie-break order (module doc) and each row's place in it (NumPy int arrays)."""
    import numpy as np

    order = np.arange(n) if ids is None else np.array(sorted(range(n), key=ids.__getitem__),
                                                      dtype=np.int64)
    place = np.empty(n, np.int64)
    place[order] = np.arange(n)
    return order, place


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
    if out is not None and out.suffix.lower() == ".npy":   # before any solving
        from ..io.sidecars import check_side_files, ids_path
        check_side_files(out, [ids_path(out)])
    _check_ids(args, ids)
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
    order, place = id_order(ids, n)
    ranked = np.asarray(llt)[np.ix_(order, order)]   # row k: the UAV k-th in id order

    def label(k) -> str:
        return str(int(k)) if ids is None else ids[int(k)]

    def route_json(route, lifetime: float) -> dict:
        return {"route": [label(order[v]) for v in route], "lifetime": _seconds(lifetime),
                "hops": len(route) - 1 if len(route) else None}

    if out is not None:
        table = np.asarray(route_lifetimes(llt, validate=False))     # validated above
        side = write_matrix(table, out, ids=ids)
        upper = table[np.triu_indices(n, 1)]
        also = f" (ids in {side})" if side is not None else ""
        print(f"routes: {n} UAVs, {int(np.count_nonzero(upper > 0))} of {upper.size} pairs "
              f"connected; wrote {out}{also}",
              file=sys.stderr if src is not None else sys.stdout)

    if src is not None:
        if dst is not None:
            result = route_json(*widest_route(ranked, place[src], place[dst]))
        else:
            sr = widest_routes_from(ranked, place[src])
            result = {"src": label(src), "routes": [
                {"dst": label(d), **route_json(
                    route_from_predecessors(sr.pred, place[src], place[d]),
                    float(sr.lifetime[place[d]]) if sr.hops[place[d]] >= 0 else 0.0)}
                for d in range(n)]}
        print(json.dumps(result))
    return 0
