"""Command line: ``llt-jax lifetimes | routes | estimate | demo | intervals | stats | convert |
study`` (also ``python -m llt_jax``).

One module per subcommand, each with ``add_parser`` and ``run``. Each ``run`` checks its
arguments and reads its files with NumPy before it imports JAX, so a usage error costs
a fraction of a second. Every error is one line on stderr, ``llt-jax CMD: error: ...``,
naming the file, line or flag (flags, never Python argument names:
:func:`~llt_jax.cli.common.cli_message`), with exit status 2 and no traceback; options
must be spelt out (no prefix matching) and a misspelt one is named with the closest
option. Outputs are written atomically; Python warnings from the libraries underneath
come out as one ``warning:`` line each.
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
import warnings

from .. import __version__
from ..status import SolveError
from . import convert, demo, estimate, intervals, lifetimes, routes, stats, study
from .common import cli_message

__all__ = ["main", "UsageError"]

_COMMANDS = (lifetimes, routes, estimate, demo, intervals, stats, convert, study)
_NEGATIVE_NUMBER = re.compile(r"^-\d|^-\.\d")


class UsageError(Exception):
    """A command line argparse rejects; the message is the whole line to print."""


class _Parser(argparse.ArgumentParser):
    """argparse without prefix matching (``--rang`` is not ``--range``) whose errors are
    one line, ``PROG: error: MESSAGE``, with no usage block before it."""

    def __init__(self, *args, **kwargs):
        kwargs["allow_abbrev"] = False        # subparsers too: they are made by this class
        super().__init__(*args, **kwargs)

    def error(self, message):
        raise UsageError(f"{self.prog}: error: {message}")


def _parser() -> _Parser:
    p = _Parser(prog="llt-jax", description="Link lifetimes of UAV swarms.")
    p.add_argument("--version", action="version", version=f"llt-jax {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for command in _COMMANDS:
        command.add_parser(sub)
    return p


def _suggest(word: str, known) -> str:
    close = difflib.get_close_matches(word, list(known), n=1, cutoff=0.5)
    return f"; did you mean {close[0]}?" if close else ""


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _check_words(parser: _Parser, argv: list) -> list:
    """``argv`` with ``--opt -1e16`` as ``--opt=-1e16`` (argparse takes a negative number
    in exponent form for an option); UsageError for an unknown command or option, naming
    it with the closest known one (before argparse, which would report a missing
    required option first)."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    current, known = parser, parser._option_string_actions
    out = []
    for k, token in enumerate(argv):
        if token == "--":
            return out + argv[k:]
        action = known.get(out[-1]) if out else None
        if token.startswith("-") and _is_number(token) and action is not None \
                and action.nargs is None and action.option_strings:
            out[-1] = f"{out[-1]}={token}"         # a negative value of that option
            continue
        out.append(token)
        if token.startswith("-") and token != "-" and not _NEGATIVE_NUMBER.match(token):
            name = token.split("=", 1)[0]
            if name not in known and current is parser:
                raise UsageError(f"llt-jax: error: unknown option {name}; expected a command "
                                 f"first ({', '.join(sub.choices)}), then its options")
            if name not in known:
                options = sorted(o for o in known if o.startswith("--"))
                raise UsageError(f"{current.prog}: error: unknown option {name}"
                                 f"{_suggest(name, options)} ({current.prog} --help lists "
                                 "the options)")
        elif current is parser:
            if token not in sub.choices:
                raise UsageError(f"llt-jax: error: unknown command {token!r}"
                                 f"{_suggest(token, sub.choices)} (commands: "
                                 f"{', '.join(sub.choices)})")
            current = sub.choices[token]
            known = current._option_string_actions
    if current is parser and not {"-h", "--help", "--version"} & set(out):
        raise UsageError(f"llt-jax: error: expected a command: {', '.join(sub.choices)} "
                         "(llt-jax COMMAND --help for its options)")
    return out


def _parse(argv):
    """Parsed arguments; UsageError for a bad command line."""
    parser = _parser()
    argv = _check_words(parser, list(sys.argv[1:] if argv is None else argv))
    args, extra = parser.parse_known_args(argv)
    if extra:
        raise UsageError(f"llt-jax {args.command}: error: unexpected argument(s) "
                         f"{' '.join(extra)} (llt-jax {args.command} --help shows the usage)")
    return args


def main(argv=None) -> int:
    """Entry point of the ``llt-jax`` console script; returns the exit status."""
    try:
        args = _parse(argv)
    except UsageError as e:           # (--help and --version exit 0 through argparse)
        print(cli_message(str(e)), file=sys.stderr)
        return 2
    prefix = f"llt-jax {args.command}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            status = args.func(args)
        except (ValueError, OSError, SolveError) as e:   # one line, exit 2: never a traceback
            print(f"{prefix}: error: {cli_message(str(e), args.command)}", file=sys.stderr)
            status = 2
        except MemoryError:
            print(f"{prefix}: error: out of memory; try fewer UAVs, a shorter window or a "
                  "pair-list output (.pairs.csv, .npz)", file=sys.stderr)
            status = 2
        except KeyboardInterrupt:
            print(f"{prefix}: interrupted", file=sys.stderr)
            status = 130
    for w in caught:
        print(f"{prefix}: warning: {cli_message(str(w.message), args.command)}",
              file=sys.stderr)
    return status
