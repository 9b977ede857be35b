"""Pieces every subcommand shares: argument checks, CLI wording of library messages, JAX
set-up, compile/compute timing, progress and the summary line. Nothing here imports JAX
at module import time, and :func:`setup_jax` does not import it either: a subcommand
checks its arguments and reads its files with NumPy first, and JAX is imported by the
first computation."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from ..cache import enable_compile_cache
from ..io.atomic import check_folder
from ..io.tables import bounded_number

__all__ = ["setup_jax", "summary_line", "positive", "finite", "at_least", "add_precision",
           "output_path", "Clock", "progress", "swarm_input", "solve_links", "emit",
           "add_solver_options", "solver_options", "cli_message", "trace_input",
           "trace_window", "PROGRESS_DELAY_S"]

#: Progress appears on stderr (a terminal only, with tqdm installed) after this long.
PROGRESS_DELAY_S = 2.0

#: What a library message calls an option (a Python argument), and the flag that sets it
#: on the command line; ``_COMMAND_FLAGS`` overrides per subcommand.
_FLAGS = {"t_start": "--start", "t_end": "--end", "max_steps": "--max-steps",
          "on_failure": "--on-failure", "comm_range": "--range", "hello_interval": "--hello",
          "max_chord_error": "--max-chord-error", "two_d": "--two-d", "horizon": "--horizon",
          "tol": "--tol", "flows": "--flows", "sigma": "--sigma", "window": "--window",
          "at": "--at", "arcs": "--arcs", "format": "--format", "policies": "--policies",
          "reroute": "--reroute"}
_COMMAND_FLAGS = {"study": {"t_end": "--duration"},
                  "convert": {"format": "--in-format / --out-format"},
                  "intervals": {"rate": "--rate", "owlt": "--owlt", "epoch": "--epoch"}}
#: Python names in library messages with no flag behind them, and their CLI wording.
_PHRASES = ((re.compile(r"\b(?:lifetime_matrix|lifetime_links|lifetime_pairs|link_intervals"
                        r"|route_study): "), ""),
            (re.compile(r" \(LinkIntervals\.failed lists them\)"), ""),
            # study --smooth-turn: the square is sized from --range and N
            (re.compile(r"area: \(\S+, \S+, (\S+), \S+\) must be wider and taller than "
                        r"4 \* min_radius = (\S+) m"),
             r"--range, --smooth-turn: the swarm's square (sized for 10 neighbours in range) "
             r"would be \1 m wide; the smooth-turn model needs more than \2 m: raise --range "
             r"or --smooth-turn"),
            # the CLI always sizes buffers by counting: an overflow is a bug, not a knob
            (re.compile(r"the buffer capacity=\S+; raise capacity \(or leave it None so that "
                        r"it is sized by counting\)"), "an internal buffer (please report "
                                                       "this)"),
            (re.compile(r"\bLinkIntervals\.failed\b"), "the failed pairs"))
_EDGE = r"(?<![\w\-./])"


def cli_message(text: str, command: str | None = None) -> str:
    """A library message as the command line says it: one line, Python argument names
    replaced by the flags that set them (``on_failure='warn'`` -> ``--on-failure warn``,
    ``raise max_steps`` -> ``raise --max-steps``, ``two_d=False`` -> ``without
    --two-d``, ``comm_range:`` -> ``--range:``); file paths and ids are left alone.

    Args:
      text: the message (of a ValueError, SolveError or warning).
      command: the subcommand, for the flags that differ between commands.
    """
    flags = dict(_FLAGS, **_COMMAND_FLAGS.get(command, {}))
    names = "|".join(sorted(map(re.escape, flags), key=len, reverse=True))
    text = " ".join(str(text).split("\n"))

    def assigned(m):
        flag, value = flags[m.group(1)], next(v for v in m.group(2, 3, 4) if v is not None)
        if value == "True":
            return flag
        if value in ("False", "None"):
            return f"without {flag}"
        return f"{flag} {value}"

    text = re.sub(_EDGE + rf"({names})=(?:'([^']*)'|\"([^\"]*)\"|([\w.+-]+))(?: or None)?",
                  assigned, text)
    # the rest of a list of choices: --format bonnmotion, 'ns2' or 'csv' -> ns2 or csv
    text = re.sub(r"(--[\w-]+ \w+)((?:(?:, | or )'\w+')+)",
                  lambda m: m.group(1) + m.group(2).replace("'", ""), text)
    text = re.sub(_EDGE + rf"({names})(?=:)", lambda m: flags[m.group(1)], text)
    bare = "|".join(re.escape(n) for n in flags if "_" in n)
    text = re.sub(_EDGE + rf"({bare})(?![\w/]|\.\w)", lambda m: flags[m.group(1)], text)
    for pattern, replacement in _PHRASES:
        text = pattern.sub(replacement, text)
    return text


def setup_jax(precision: str = "float64") -> None:
    """Prepare JAX for this process without importing it: the precision (before any JAX
    array exists) and the persistent compilation cache (:mod:`llt_jax.cache`). JAX is
    imported by the first computation, after the files are checked; when it is imported
    already, its config is updated."""
    enable_compile_cache()     # environment defaults before the import, else jax.config
    x64 = precision == "float64"
    jax = sys.modules.get("jax")
    if jax is not None and getattr(jax, "config", None) is not None:
        jax.config.update("jax_enable_x64", x64)
    else:
        os.environ["JAX_ENABLE_X64"] = "1" if x64 else "0"   # JAX reads it on import


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    try:
        return bounded_number(value, "", text)   # argparse names the flag
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def finite(text: str) -> float:
    """argparse type: a finite number of magnitude <= 1e15 (a time, s)."""
    return _number(text)


def positive(text: str) -> float:
    """argparse type: a finite number > 0 and <= 1e15 (a range, m; a horizon, s)."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def at_least(minimum: int, what: str = ""):
    """argparse type: a whole number >= ``minimum`` (``what`` names the unit in messages)."""
    unit = f" {what}" if what else ""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected at least {minimum}{unit}, got {value}")
        return value

    return parse


def add_solver_options(q, *, on_failure: bool = True) -> None:
    """``--max-steps`` and (with ``on_failure``) ``--on-failure``, for the subcommands
    whose solves can fail; read back with :func:`solver_options`."""
    q.add_argument("--max-steps", type=at_least(1, "evaluations"), default=None,
                   help="distance evaluations per pair (per arc epoch for intervals) before "
                        "the pair fails (default 65536)")
    if on_failure:
        q.add_argument("--on-failure", choices=("raise", "warn", "ignore"), default="raise",
                       help="a pair that fails to solve: raise (default: error, nothing "
                            "written), warn (one warning line; failed pairs NaN or left "
                            "out) or ignore")


def solver_options(args) -> dict:
    """The keyword arguments for the library call from :func:`add_solver_options`' flags."""
    out = {} if getattr(args, "max_steps", None) is None else {"max_steps": args.max_steps}
    if hasattr(args, "on_failure"):
        out["on_failure"] = args.on_failure
    return out


def trace_input(path, format=None):
    """The trace file parsed and checked with NumPy (no JAX import), or ValueError naming
    the file, line or flag (``format`` names ``--format``)."""
    from ..io.traces import parse_trace_file

    return parse_trace_file(path, format=format)


def trace_window(parsed, path, start=None, end=None, *, end_flag: str = "--end"):
    """The window [start, end], s, checked against the trace's span [first time, end]
    before any work: a window outside the span is an error (nothing is extrapolated).

    Args:
      parsed: the :class:`~llt_jax.io.trace_common.ParsedTrace`.
      path: the trace file, for messages.
      start, end: the flags' values, s (None: the trace's first time / end).
      end_flag: the flag that set ``end``, for messages.

    Raises:
      ValueError: a trace of zero duration (one fix per UAV, all at one time), a window
        beyond the span, or start >= end, naming the flags.
    """
    t0, t1 = float(parsed.start), float(parsed.end)
    if t1 <= t0:
        raise ValueError(f"{path}: the trace has zero duration (every node is at its place "
                         f"only at t = {t0:g} s: one fix or waypoint time per node); expected "
                         "a trace that spans some time")
    if start is not None and start < t0:
        raise ValueError(f"--start: {start:g} s is before the trace starts (t = {t0:g} s); "
                         f"expected --start >= {t0:g}")
    if end is not None and end > t1:
        raise ValueError(f"{end_flag}: the window ends at t = {end:g} s, after the trace ends "
                         f"(t = {t1:g} s); nothing is extrapolated")
    s, e = t0 if start is None else start, t1 if end is None else end
    if not s < e:
        said = f"--start {s:g}" if start is not None else f"the trace's start {t0:g}"
        till = f"{end_flag} {e:g}" if end is not None else f"the trace's end {t1:g}"
        raise ValueError(f"--start, {end_flag}: expected a window start before its end, got "
                         f"{said} s >= {till} s")
    return s, e


def emit(text: str, out) -> None:
    """Print ``text``, or write it atomically to the path ``out`` (when not None)."""
    from ..io.atomic import atomic_write

    if out is None:
        print(text, end="")
    else:
        atomic_write(Path(out), text.encode())
        print(f"wrote {out}")


def add_precision(q) -> None:
    """The ``--precision`` option every subcommand that computes takes."""
    q.add_argument("--precision", choices=("float64", "float32"), default="float64",
                   help="float64 (default) or float32")


def output_path(text: str, option: str, suffixes) -> Path:
    """An output path with one of ``suffixes`` (names may end e.g. ``.pairs.csv``) whose
    folder exists; ValueError naming ``option`` otherwise. Checked before any work."""
    path = Path(text)
    name = path.name.lower()
    if not any(name.endswith(s) for s in suffixes):
        raise ValueError(f"{option}: expected a path ending {' or '.join(suffixes)}, got "
                         f"{text!r}")
    try:
        return check_folder(path)
    except ValueError as e:
        raise ValueError(f"{option}: {e}") from None


def swarm_input(path, comm_range):
    """Parse a swarm CSV (NumPy only) and pick its ranges: ``--range`` when given (a note
    on stderr if it overrides the file's ``range`` column), else that column.

    Returns:
      (:class:`llt_jax.io.swarm_csv.SwarmFile` with NumPy fields, ranges: a float or (N,)).

    Raises:
      ValueError: a bad file, or neither ``--range`` nor a ``range`` column.
    """
    from ..io.swarm_csv import parse_swarm_csv

    parsed = parse_swarm_csv(path)
    if comm_range is None:
        if parsed.comm_range is None:
            raise ValueError(f"--range: required: {path} has no range column")
        return parsed, parsed.comm_range
    if parsed.comm_range is not None:
        print(f"llt-jax: note: --range {comm_range:g} m overrides the range column of {path}",
              file=sys.stderr)
    return parsed, comm_range


def solve_links(parsed, comm_range, horizon, *, dense: bool, solver=None,
                failed: float = math.nan):
    """The engine on a parsed swarm file (call after :func:`setup_jax`).

    Args:
      parsed, comm_range, horizon: the swarm file, ranges (m) and horizon (s).
      dense: the (N, N) matrix (True) or the pair list only.
      solver: ``max_steps`` / ``on_failure`` (:func:`solver_options`); default raise.
      failed: the value given to failed pairs when ``on_failure`` lets them through
        (NaN; routes use 0: a failed link is not used, so route lifetimes are lower
        bounds).

    Returns:
      (clock, pairs (K, 2) rows i < j, lifetimes (K,) s, the dense (N, N) matrix or None),
      NumPy arrays; ``dense=False`` never builds an N x N array.

    Raises:
      SolveError: failed pairs with ``on_failure="raise"`` (nothing is written).
      ValueError: when the engine reports failed pairs as NaN anyway.
    """
    from ..io.links import upper_links
    from ..io.swarm_csv import as_jax
    from ..lifetimes import lifetime_links, lifetime_matrix

    options = dict(solver or {})
    swarm = as_jax(parsed).swarm
    with Clock() as clock:
        if dense:
            matrix = np.asarray(lifetime_matrix(swarm, comm_range, horizon, **options))
            pairs, _ = upper_links(np.where(np.isnan(matrix), 1.0, matrix))
            life = matrix[pairs[:, 0], pairs[:, 1]]     # failed pairs come along as NaN
        else:
            matrix = None
            pairs, life = (np.asarray(a) for a in lifetime_links(swarm, comm_range, horizon,
                                                                 **options))
    nan = np.isnan(life)
    if nan.any() and options.get("on_failure", "raise") == "raise":
        raise ValueError(f"the solver failed on {int(nan.sum())} pairs (NaN); nothing written")
    if not math.isnan(failed):
        if nan.any() and options.get("on_failure") == "warn":
            warnings.warn(f"{int(nan.sum())} failed pair(s) are left out as links (LLT "
                          f"{failed:g} s): the answers are lower bounds", RuntimeWarning,
                          stacklevel=2)
        life = np.where(nan, failed, life)
        matrix = None if matrix is None else np.where(np.isnan(matrix), failed, matrix)
    return clock, pairs, life, matrix


_OPEN_CLOCKS: list = []        # span lists of the clocks now running (nested clocks allowed)
_LISTENING = False


def _record_span(event, start, end, **kw) -> None:
    for spans in _OPEN_CLOCKS:
        spans.append((start, end))


class Clock:
    """Wall time of a block, split into JAX compile work (tracing, lowering, XLA compile
    or persistent-cache load: the union of JAX's own event spans) and the rest."""

    def __init__(self):
        self.total = self.compile = 0.0

    @property
    def compute(self) -> float:
        return max(0.0, self.total - self.compile)

    def __enter__(self):
        global _LISTENING
        if not _LISTENING:
            # one listener for the process: JAX 0.8 can register but not unregister one
            import jax.monitoring as monitoring

            monitoring.register_event_time_span_listener(_record_span)
            _LISTENING = True
        self._spans = []
        _OPEN_CLOCKS.append(self._spans)
        self._start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.total = time.perf_counter() - self._start
        _OPEN_CLOCKS.remove(self._spans)
        covered, end = 0.0, -math.inf
        for a, b in sorted(self._spans):      # union: nested traces count once
            if b > end:
                covered += b - max(a, end)
                end = b
        self.compile = min(covered, self.total)
        return False

    def line(self) -> str:
        return f"time: {self.compute:.3f} s compute + {self.compile:.2f} s compile"


def summary_line(n: int, lifetimes, clock: Clock | None = None) -> str:
    """UAVs, linked pairs, unbroken links, shortest and median LLT, and the times.

    Args:
      n: UAVs.
      lifetimes: the LLT of every linked pair (each pair once), s.
      clock: the :class:`Clock` of the computation, if timed.
    """
    linked = np.asarray(lifetimes, float).reshape(-1)
    failed = np.isnan(linked)
    solved = linked[~failed]
    finite = solved[np.isfinite(solved)]
    shortest = f"{finite.min():.3f} s" if finite.size else "none"
    median = f"{np.median(solved):.3f} s" if solved.size else "none"
    text = (f"UAVs: {n}  linked pairs: {linked.size}  unbroken within horizon: "
            f"{solved.size - finite.size}  shortest LLT: {shortest}  median LLT: {median}")
    text += f"  failed (NaN): {int(failed.sum())}" if failed.any() else ""
    return text + (f"  {clock.line()}" if clock is not None else "")


@contextlib.contextmanager
def progress(command: str, stream=None, delay: float = PROGRESS_DELAY_S):
    """Stage progress for long runs: yields ``stage(text)``, to call as each stage starts.

    A tqdm line on stderr ("llt-jax lifetimes: solving 4000 UAVs [00:07]") appears only
    when stderr is a terminal, tqdm is installed, and the run has lasted ``delay`` s; it
    ticks every half second and is erased at the end. Otherwise nothing is written.
    """
    stream = sys.stderr if stream is None else stream
    tqdm = None
    if getattr(stream, "isatty", lambda: False)():      # before the import: it costs 0.1 s
        try:
            from tqdm import tqdm
        except ImportError:
            pass
    if tqdm is None:
        yield lambda text: None
        return
    state = {"text": "starting", "bar": None}
    lock, done = threading.Lock(), threading.Event()
    start = time.monotonic()

    def show():      # under the lock; our clock, so the time counts from the start
        elapsed = tqdm.format_interval(time.monotonic() - start)
        state["bar"].set_description_str(f"llt-jax {command}: {state['text']} [{elapsed}]")

    def tick():
        while not done.wait(0.5):
            with lock:
                if state["bar"] is None and time.monotonic() - start >= delay:
                    state["bar"] = tqdm(total=None, file=stream, leave=False,
                                        bar_format="{desc}")
                if state["bar"] is not None:
                    show()

    def stage(text: str) -> None:
        with lock:
            state["text"] = text
            if state["bar"] is not None:
                show()

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield stage
    finally:
        done.set()
        thread.join()
        if state["bar"] is not None:
            state["bar"].close()
