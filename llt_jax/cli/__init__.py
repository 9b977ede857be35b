"""Command line: ``llt-jax lifetimes | routes | estimate | demo | intervals | stats | convert |
study`` (also ``python -m llt_jax``).

One module per subcommand, each with ``add_parser`` and ``run``. Each ``run`` checks its
arguments and reads its files with NumPy before it imports JAX, so a usage error costs
a fraction of a second; errors exit with status 2 and one line on stderr; outputs are
written atomically; Python warnings from the libraries underneath come out as one
``warning:`` line each.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from .. import __version__
from ..status import SolveError
from . import convert, demo, estimate, intervals, lifetimes, routes, stats, study

__all__ = ["main"]

_COMMANDS = (lifetimes, routes, estimate, demo, intervals, stats, convert, study)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="llt-jax", description="Link lifetimes of UAV swarms.")
    p.add_argument("--version", action="version", version=f"llt-jax {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for command in _COMMANDS:
        command.add_parser(sub)
    return p


def main(argv=None) -> int:
    """Entry point of the ``llt-jax`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    prefix = f"llt-jax {args.command}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            status = args.func(args)
        except (ValueError, OSError, SolveError) as e:   # one line, exit 2: never a traceback
            print(f"{prefix}: error: {e}", file=sys.stderr)
            status = 2
    for w in caught:
        print(f"{prefix}: warning: {w.message}", file=sys.stderr)
    return status
