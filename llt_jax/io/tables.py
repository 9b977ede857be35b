"""CSV tables with errors that name the file, line and column."""

from __future__ import annotations

import csv
import difflib
import io
import math
from pathlib import Path

import numpy as np

from ..limits import max_magnitude

__all__ = ["csv_table", "csv_number", "MAX_MAGNITUDE", "bounded_number"]

#: The largest |number| a file or option may hold (m, s, m/s): the float64 bound of
#: :mod:`llt_jax.limits` (0.125 m of resolution at 1e15 m, squared distances far from
#: overflow); beyond it a trace's positions and times lose the precision its intervals need.
MAX_MAGNITUDE = max_magnitude(np.float64)


def bounded_number(value: float, where: str, text=None) -> float:
    """``value`` when finite with |value| <= :data:`MAX_MAGNITUDE`; else ValueError
    starting with ``where`` (the file and line, or the option; "" when the caller names
    it, as argparse does) and quoting ``text``."""
    shown = repr(text) if text is not None else repr(value)
    lead = f"{where}: " if where else ""
    if not math.isfinite(value):
        raise ValueError(f"{lead}expected a finite number, got {shown}")
    if abs(value) > MAX_MAGNITUDE:
        raise ValueError(f"{lead}{shown} is too large; expected |value| <= "
                         f"{MAX_MAGNITUDE:g} (float64 loses the precision positions and "
                         "times need beyond it)")
    return value


def csv_table(path, columns, required, kind: str):
    """Header map and non-blank rows of a CSV file, with errors that name the line.

    Args:
      path: the file.
      columns: known column names (optional ones are mapped when present).
      required: the columns that must be in the header.
      kind: what the file holds, for messages ("swarm", "fixes").

    Returns:
      ({column: index}, [(line number, fields)]).

    Raises:
      ValueError: an unreadable or empty file, a missing, unknown (with the closest
        known name: a misspelt optional column must not silently become its default)
        or repeated column, or a row with the wrong number of fields.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")   # a spreadsheet's BOM is not a name
    except (OSError, UnicodeDecodeError) as e:
        why = e.strerror if isinstance(e, OSError) else "not UTF-8 text"
        raise ValueError(f"{path}: cannot read {kind} file ({why})") from None
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ValueError(f"{path}: empty file; expected header {','.join(columns)}") from None
    for k, name in enumerate(header):
        if name not in columns:
            hint = _closest(name, columns, [c for c in required if c not in header])
            raise ValueError(f"{path}: line 1: unknown column {name!r}{hint}; {kind} files "
                             f"have the columns {','.join(columns)}")
        if name in header[:k]:
            raise ValueError(f"{path}: line 1: column {name!r} appears twice")
    missing = [c for c in required if c not in header]
    if missing:
        raise ValueError(f"{path}: line 1: missing column(s) {', '.join(missing)}; expected "
                         f"header {','.join(columns)}")
    col = {name: k for k, name in enumerate(header)}
    rows = []
    for line_no, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ValueError(f"{path}: line {line_no}: expected {len(header)} fields, "
                             f"got {len(row)}")
        rows.append((line_no, row))
    return col, rows


def csv_number(path, line_no: int, name: str, cell: str, required: bool = True,
               default: float = math.nan) -> float:
    """A finite number from a CSV cell; an empty cell gives ``default`` unless required.

    Raises:
      ValueError: naming the file, line and column.
    """
    cell = cell.strip()
    if not cell:
        if required:
            raise ValueError(f"{path}: line {line_no}: column {name}: empty, expected a number")
        return default
    try:
        value = float(cell)
    except ValueError:
        raise ValueError(f"{path}: line {line_no}: column {name}: {cell!r} is not a "
                         "number") from None
    return bounded_number(value, f"{path}: line {line_no}: column {name}", cell)


def _closest(name: str, columns, missing) -> str:
    """' (did you mean 'x'?)' for an unknown column: the closest known name, or, for a
    short name difflib cannot place (``time`` for ``t``), the one required column that
    is missing."""
    close = difflib.get_close_matches(name, columns, n=1, cutoff=0.6)
    if not close and len(missing) == 1:
        close = missing
    return f" (did you mean {close[0]!r}?)" if close else ""
