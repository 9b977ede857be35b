"""Pieces every subcommand shares: argument checks, JAX set-up, compile/compute timing,
progress and the summary line. Nothing here imports JAX at module import time: a
subcommand checks its arguments and reads its files with NumPy first, and only then
calls :func:`setup_jax`."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np

from ..cache import enable_compile_cache
from ..io.atomic import check_folder

__all__ = ["setup_jax", "summary_line", "positive", "at_least", "add_precision", "output_path",
           "Clock", "progress", "swarm_input", "solve_links", "emit", "PROGRESS_DELAY_S"]

#: Progress appears on stderr (a terminal only, with tqdm installed) after this long.
PROGRESS_DELAY_S = 2.0


def setup_jax(precision: str = "float64") -> None:
    """Import JAX for this process: the precision (before any JAX array exists) and the
    persistent compilation cache (:mod:`llt_jax.cache`)."""
    enable_compile_cache()     # environment defaults before the import, else jax.config
    import jax

    jax.config.update("jax_enable_x64", precision == "float64")


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value != math.inf):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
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


def solve_links(parsed, comm_range, horizon, *, dense: bool):
    """The engine on a parsed swarm file (call after :func:`setup_jax`).

    Returns:
      (clock, pairs (K, 2) rows i < j, lifetimes (K,) s, the dense (N, N) matrix or None),
      NumPy arrays; ``dense=False`` never builds an N x N array.

    Raises:
      ValueError: when the engine reports failed pairs as NaN (nothing is written).
    """
    from ..io.links import upper_links
    from ..io.swarm_csv import as_jax
    from ..lifetimes import lifetime_links, lifetime_matrix

    swarm = as_jax(parsed).swarm
    with Clock() as clock:
        if dense:
            matrix = np.asarray(lifetime_matrix(swarm, comm_range, horizon))
            pairs, life = upper_links(matrix)
        else:
            matrix = None
            pairs, life = (np.asarray(a) for a in lifetime_links(swarm, comm_range, horizon))
    failed = int(np.count_nonzero(np.isnan(life)) if matrix is None
                 else np.count_nonzero(np.isnan(matrix)))
    if failed:
        raise ValueError(f"the solver failed on {failed} entries (NaN); nothing written")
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
    finite = linked[np.isfinite(linked)]
    shortest = f"{finite.min():.3f} s" if finite.size else "none"
    median = f"{np.median(linked):.3f} s" if linked.size else "none"
    text = (f"UAVs: {n}  linked pairs: {linked.size}  unbroken within horizon: "
            f"{linked.size - finite.size}  shortest LLT: {shortest}  median LLT: {median}")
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
