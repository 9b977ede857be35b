"""Command line: ``llt-jax lifetimes | demo | routes | estimate``.

One module per subcommand, each with ``add_parser`` and ``run``. Arguments are parsed
before JAX is imported; errors exit with status 2 and one line on stderr; outputs are
written atomically.
"""

from __future__ import annotations

import argparse
import sys

from . import convert, demo, estimate, intervals, lifetimes, routes, stats
from .common import setup_jax

__all__ = ["main"]

_COMMANDS = (lifetimes, demo, routes, estimate, intervals, stats, convert)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="llt-jax", description="Link lifetimes of UAV swarms.")
    sub = p.add_subparsers(dest="command", required=True)
    for command in _COMMANDS:
        command.add_parser(sub)
    return p


def main(argv=None) -> int:
    """Entry point of the ``llt-jax`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    setup_jax(getattr(args, "precision", "float64"))
    try:
        return args.func(args)
    except (ValueError, OSError) as e:
        print(f"llt-jax {args.command}: error: {e}", file=sys.stderr)
        return 2
