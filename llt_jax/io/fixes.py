"""GPS fixes CSV: ``id,t,x,y,z`` (s, m), three or more fixes per UAV, any row order."""

from __future__ import annotations

from pathlib import Path

from .tables import csv_number, csv_table

__all__ = ["read_fixes", "FIX_COLUMNS"]

FIX_COLUMNS = ("id", "t", "x", "y", "z")


def read_fixes(path):
    """Read a fixes CSV.

    Returns:
      (ids, fixes): ids in order of first appearance, and for each a list of
      (t, x, y, z, line) sorted by t.

    Raises:
      ValueError: missing columns, a malformed number, fewer than three fixes
        for a UAV, or two fixes of one UAV at the same time, naming the file,
        line and column or id.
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
    for uid, rows in fixes.items():
        if len(rows) < 3:
            raise ValueError(f"{path}: id {uid!r}: {len(rows)} fix(es) (line "
                             f"{', '.join(str(r[4]) for r in rows)}); need at least 3")
        rows.sort(key=lambda r: r[0])
        for prev, cur in zip(rows, rows[1:]):
            if cur[0] == prev[0]:
                raise ValueError(f"{path}: line {cur[4]}: column t: id {uid!r} has two fixes "
                                 f"at t = {cur[0]!r} (also line {prev[4]})")
    return list(fixes), fixes
