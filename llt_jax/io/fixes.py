"""GPS fixes CSV: ``id,t,x,y,z`` (s, m), three or more fixes per UAV, rows in any order.

No other column is allowed (an unknown one is an error naming it). UAVs come back in
a stable order that does not depend on the row order: ids sorted with their numbers
compared as numbers (``uav2`` before ``uav10``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .tables import csv_number, csv_table

__all__ = ["Fixes", "read_fixes", "natural_key", "FIX_COLUMNS"]

FIX_COLUMNS = ("id", "t", "x", "y", "z")


class Fixes(NamedTuple):
    """The fixes of a file, one entry per UAV in :func:`natural_key` order of the ids.

    Attributes:
      ids: tuple of str.
      times: tuple of (M_k,) float arrays, s, increasing.
      positions: tuple of (M_k, 3) float arrays, m.
    """

    ids: tuple
    times: tuple
    positions: tuple


def natural_key(uid: str):
    """Sort key that compares the digit runs of an id as numbers: uav2 < uav10."""
    parts = re.split(r"(\d+)", uid)
    return [int(p) if k % 2 else p for k, p in enumerate(parts)], uid


def read_fixes(path) -> Fixes:
    """Read a fixes CSV (NumPy only).

    Raises:
      ValueError: unknown or missing columns, a malformed number, an empty id, fewer
        than three fixes for a UAV, or two fixes of one UAV at the same time, naming
        the file, line and column or id.
    """
    path = Path(path)
    col, table = csv_table(path, FIX_COLUMNS, FIX_COLUMNS, "fixes")
    fixes: dict[str, list] = {}
    for line, row in table:
        uid = row[col["id"]].strip()
        if not uid:
            raise ValueError(f"{path}: line {line}: column id: empty")
        values = [csv_number(path, line, name, row[col[name]]) for name in FIX_COLUMNS[1:]]
        fixes.setdefault(uid, []).append((*values, line))
    if not fixes:
        raise ValueError(f"{path}: no fixes")
    ids = tuple(sorted(fixes, key=natural_key))
    times, positions = [], []
    for uid in ids:
        rows = sorted(fixes[uid], key=lambda r: r[0])
        if len(rows) < 3:
            raise ValueError(f"{path}: id {uid!r}: {len(rows)} fix(es) (line "
                             f"{', '.join(str(r[4]) for r in rows)}); need at least 3")
        for prev, cur in zip(rows, rows[1:]):
            if cur[0] == prev[0]:
                raise ValueError(f"{path}: line {cur[4]}: column t: id {uid!r} has two fixes "
                                 f"at t = {cur[0]:g} s (also line {prev[4]})")
        a = np.array([r[:4] for r in rows])
        times.append(a[:, 0])
        positions.append(a[:, 1:])
    return Fixes(ids, tuple(times), tuple(positions))
