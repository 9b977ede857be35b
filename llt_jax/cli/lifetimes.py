"""``llt-jax lifetimes SWARM.csv [--range R] --out OUT``: link lifetimes of a swarm CSV.

::

    llt-jax lifetimes swarm.csv --range 800 --out llt.csv         # dense matrix, ids
    llt-jax lifetimes swarm.csv --range 800 --out llt.pairs.csv   # id_i,id_j,llt
    llt-jax lifetimes swarm.csv --out llt.npz                     # pair list, range column

OUT is a dense matrix (``.npy``, with the ids in ``OUT.ids.csv`` beside it; ``.csv`` with
the ids as header and first column) or a
pair list of the linked pairs (``.pairs.csv``, ``.npz``, or any ``.csv`` with
``--pairs``); formats in :mod:`llt_jax.io.links`. A ``.csv`` for more than
:data:`DENSE_CSV_LIMIT` UAVs gets the pair list unless ``--dense`` says otherwise. The
ranges are ``--range`` or the file's ``range`` column. The file and arguments are
checked before JAX is imported.
"""

from __future__ import annotations

from ..engine.options import DEFAULT_HORIZON
from .common import (add_precision, add_solver_options, output_path, positive, progress,
                     setup_jax, solve_links, solver_options, summary_line, swarm_input)

__all__ = ["add_parser", "run", "DENSE_CSV_LIMIT"]

#: Above this many UAVs a ``.csv`` output is a pair list unless ``--dense`` is given.
DENSE_CSV_LIMIT = 1000


def add_parser(subparsers):
    """Add the ``lifetimes`` subcommand; returns its parser."""
    q = subparsers.add_parser(
        "lifetimes", help="LLT of every linked pair of a swarm CSV (matrix or pair list)",
        description="Link lifetimes of a swarm CSV: a dense matrix or a pair list.")
    q.add_argument("swarm", help="swarm CSV (id,x,y,z,state,cx,cy,radius,speed,heading_deg"
                                 "[,climb_rate][,range])")
    q.add_argument("--range", type=positive, default=None,
                   help="transmission range, m (default: the file's range column)")
    q.add_argument("--horizon", type=positive, default=DEFAULT_HORIZON,
                   help=f"s (default {DEFAULT_HORIZON:g})")
    add_solver_options(q)
    add_precision(q)
    q.add_argument("--out", required=True,
                   help="output: .npy or .csv (matrix), .pairs.csv or .npz (pair list)")
    form = q.add_mutually_exclusive_group()
    form.add_argument("--pairs", action="store_true",
                      help="write the pair list id_i,id_j,llt (also for a plain .csv)")
    form.add_argument("--dense", action="store_true",
                      help=f"write the dense matrix even above {DENSE_CSV_LIMIT} UAVs")
    q.set_defaults(func=run)
    return q


def _pair_list(args, out, n: int) -> tuple[bool, str]:
    """Whether to write a pair list, and why (for the message)."""
    from ..io.links import is_pairs_path

    suffix = out.suffix.lower()
    if args.dense and is_pairs_path(out):
        raise ValueError(f"--dense: {out.name} names a pair list; use .npy or .csv")
    if args.pairs and suffix == ".npy":
        raise ValueError("--pairs: a pair list is written as .csv or .npz, not .npy")
    if args.pairs or is_pairs_path(out):
        return True, ""
    if suffix == ".csv" and n > DENSE_CSV_LIMIT and not args.dense:
        return True, f" (more than {DENSE_CSV_LIMIT} UAVs; --dense for the matrix)"
    return False, ""


def run(args) -> int:
    """Run ``llt-jax lifetimes``; returns the exit status (0)."""
    from ..io.links import write_matrix, write_pairs

    out = output_path(args.out, "--out", (".npy", ".csv", ".npz"))
    parsed, ranges = swarm_input(args.swarm, args.range)
    n = len(parsed.ids)
    pairs_out, why = _pair_list(args, out, n)
    if out is not None and out.suffix.lower() == ".npy":   # before any solving
        from ..io.sidecars import check_side_files, ids_path
        check_side_files(out, [ids_path(out)])
    with progress("lifetimes") as stage:
        setup_jax(args.precision)
        stage(f"solving {n} UAVs")
        clock, pairs, life, matrix = solve_links(parsed, ranges, args.horizon,
                                                 dense=not pairs_out, solver=solver_options(args))
        stage("writing")
        side = None
        if pairs_out:
            write_pairs(pairs, life, parsed.ids, out)
        else:
            side = write_matrix(matrix, out, ids=parsed.ids)
    print(summary_line(n, life, clock))
    what = f"pair list of {len(life)} links{why}" if pairs_out else f"{n} x {n} matrix"
    also = f"; ids in {side}" if side is not None else ""
    print(f"wrote {out}: {what}{also}")
    return 0
