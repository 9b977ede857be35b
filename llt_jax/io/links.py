"""Lifetime files: the dense matrix (with the UAV ids in CSV) and pair lists.

* Matrix ``.npy``: the (N, N) float array, rows in swarm-file order; the ids in the
  sidecar ``NAME.npy.ids.csv`` (``node,id``, :mod:`llt_jax.io.sidecars`). A ``.npy``
  without one (written elsewhere) reads with ``ids=None``: callers that look UAVs up by
  id refuse it rather than take row numbers for ids.
* Matrix ``.csv``: header ``id,<id 1>,...,<id N>``, then one row per UAV, its id and its
  N lifetimes, s (``inf``: unbroken within the horizon, and the diagonal; 0: not
  linked). A CSV of numbers only (no header) also reads, with row numbers as ids.
* Pair list ``.pairs.csv`` (CSV): header ``id_i,id_j,llt``, one row per pair linked at
  t0 (``id_i`` before ``id_j`` in file order), rows sorted by (i, j); ``llt`` s, ``inf``
  when unbroken. Only linked UAVs appear.
* Pair list ``.npz``: arrays ``ids`` (N,) str (every UAV), ``i``, ``j`` (K,) int64 rows
  into ``ids`` (i < j), ``llt`` (K,) float.

All writes are atomic. Readers raise ValueError naming the file and line.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .atomic import atomic_write
from .sidecars import IDS_HEADER, check_text_ids, claim_ids_sidecar, read_ids
from .swarm_csv import is_swarm_csv
from .tables import csv_number

__all__ = ["LifetimeFile", "is_pairs_path", "write_matrix", "write_pairs", "read_lifetimes",
           "upper_links", "PAIR_COLUMNS"]

PAIR_COLUMNS = ("id_i", "id_j", "llt")


class LifetimeFile(NamedTuple):
    """A lifetime file read back as a dense matrix.

    Attributes:
      matrix: (N, N) float64 lifetimes, s (diagonal +inf, 0 where not linked).
      ids: (N,) tuple of str, or None for a file without ids (a ``.npy`` without its
        ids sidecar, a bare CSV).
    """

    matrix: np.ndarray
    ids: tuple | None


def is_pairs_path(path) -> bool:
    """True for names that mean a pair list: ``*.pairs.csv`` and ``*.npz``."""
    name = Path(path).name.lower()
    return name.endswith(".pairs.csv") or name.endswith(".npz")


def upper_links(matrix) -> tuple[np.ndarray, np.ndarray]:
    """The linked pairs of a dense lifetime matrix: ((K, 2) rows i < j, (K,) lifetimes)."""
    m = np.asarray(matrix)
    i, j = np.nonzero(np.triu(m > 0, 1))
    return np.stack([i, j], -1), m[i, j]


def write_matrix(llt, path, *, ids=None) -> Path | None:
    """Write an (N, N) lifetime matrix atomically: ``.npy`` with the ids in its sidecar
    ``NAME.npy.ids.csv``, or ``.csv`` with the ids as header and first column (bare
    numbers when ``ids`` is None).

    Args:
      llt: (N, N) lifetimes, s.
      path: the output file.
      ids: the N UAV ids (distinct non-empty strings without surrounding white space),
        or None (a ``.npy`` then gets no sidecar, and a stale one of the file being
        replaced is removed).

    Returns:
      The ids sidecar written, or None.

    Raises:
      ValueError: not square, bad ids, another suffix, or an ids sidecar that is not this
        file's (:func:`~llt_jax.io.sidecars.check_side_files`).
    """
    path = Path(path)
    m = np.asarray(llt)
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise ValueError(f"{path}: expected a square (N, N) matrix, got shape {m.shape}")
    suffix = path.suffix.lower()
    if ids is not None:
        ids = check_text_ids(ids, m.shape[0])
    if suffix == ".npy":
        sidecar = claim_ids_sidecar(path, ids)
        buf = io.BytesIO()
        np.save(buf, m)
        side = sidecar()           # first: a reader never meets the new matrix with old ids
        atomic_write(path, buf.getvalue())
        return side
    if suffix != ".csv":
        raise ValueError(f"{path}: unknown suffix {path.suffix!r}; expected .npy or .csv")
    out = io.StringIO()
    rows = [",".join("0" if x == 0 else repr(x) for x in row) + "\n"   # most cells are 0
            for row in m.astype(float).tolist()]
    if ids is None:
        out.writelines(rows)
    else:
        csv.writer(out, lineterminator="\n").writerow(["id", *ids])
        out.writelines(uid + "," + row for uid, row in zip(_cells(ids), rows))
    atomic_write(path, out.getvalue().encode())
    return None


def write_pairs(pairs, llt, ids, path) -> None:
    """Write a pair list (``.npz``, else CSV ``id_i,id_j,llt``), sorted by (i, j), atomically.

    Args:
      pairs: (K, 2) int row indices into ``ids``.
      llt: (K,) lifetimes, s.
      ids: the N UAV ids (distinct non-empty strings without surrounding white space).
      path: the output file.
    """
    path = Path(path)
    p = np.asarray(pairs, np.int64).reshape(-1, 2)
    life = np.asarray(llt, float).reshape(-1)
    if life.shape[0] != p.shape[0]:
        raise ValueError(f"{path}: {p.shape[0]} pairs but {life.shape[0]} lifetimes")
    lo, hi = np.minimum(p[:, 0], p[:, 1]), np.maximum(p[:, 0], p[:, 1])
    order = np.lexsort((hi, lo))
    lo, hi, life = lo[order], hi[order], life[order]
    ids = check_text_ids(ids, len(ids))
    if lo.size and (lo.min() < 0 or hi.max() >= len(ids) or np.any(lo == hi)):
        raise ValueError(f"{path}: pairs must be two different rows in [0, {len(ids)})")
    buf = io.BytesIO()
    if path.name.lower().endswith(".npz"):
        np.savez(buf, ids=np.array(ids, dtype=str), i=lo, j=hi, llt=life)
        atomic_write(path, buf.getvalue())
        return
    cells = _cells(ids)
    rows = [f"{cells[a]},{cells[b]},{x!r}" for a, b, x in zip(lo.tolist(), hi.tolist(),
                                                             life.tolist())]
    atomic_write(path, ("\n".join([",".join(PAIR_COLUMNS), *rows]) + "\n").encode())


def read_lifetimes(path) -> LifetimeFile:
    """Read any lifetime file above (matrix or pair list, by content) as a dense matrix.

    Raises:
      ValueError: naming the file (and line): unreadable, a swarm CSV, a malformed
        header or number, ids that do not match, a pair listed twice or with itself.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _read_npz(path)
    if suffix == ".npy":
        try:
            m = np.asarray(np.load(path, allow_pickle=False), float)
        except (OSError, ValueError, EOFError) as e:
            why = e.strerror if isinstance(e, OSError) and e.strerror else e
            raise ValueError(f"{path}: cannot read array ({why})") from None
        ids = read_ids(path, range(m.shape[0])) if m.ndim == 2 else None
        return LifetimeFile(m, ids)
    if suffix != ".csv":
        raise ValueError(f"{path}: unknown suffix {path.suffix!r}; expected .npy, .csv or "
                         ".npz")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        why = e.strerror if isinstance(e, OSError) else "not UTF-8 text"
        raise ValueError(f"{path}: cannot read lifetime file ({why})") from None
    rows = [(k, r) for k, r in enumerate(csv.reader(io.StringIO(text)), start=1)
            if r and any(c.strip() for c in r)]
    if not rows:
        raise ValueError(f"{path}: empty file, expected a lifetime matrix or pair list")
    header = [c.strip() for c in rows[0][1]]
    if tuple(header) == PAIR_COLUMNS:
        return _pairs_to_dense(path, rows[1:])
    if is_swarm_csv(path):
        raise ValueError(f"{path}: a swarm CSV, not a lifetime file")
    if tuple(header) == IDS_HEADER:
        raise ValueError(f"{path}: an ids sidecar (node,id), not a lifetime file; give the "
                         "file it belongs to")
    if header[0] == "id":
        return _read_matrix_csv(path, header[1:], rows[1:])
    return LifetimeFile(_numbers(path, rows, 0), None)   # a bare matrix of numbers


def _read_matrix_csv(path, ids, rows) -> LifetimeFile:
    ids = tuple(ids)
    if len(set(ids)) != len(ids) or not all(ids):
        raise ValueError(f"{path}: line 1: the header ids must be unique and non-empty")
    if len(rows) != len(ids):
        raise ValueError(f"{path}: {len(ids)} ids in the header but {len(rows)} rows")
    for (line, row), want in zip(rows, ids):
        if row[0].strip() != want:
            raise ValueError(f"{path}: line {line}: row id {row[0].strip()!r}, expected "
                             f"{want!r} (rows in header order)")
    return LifetimeFile(_numbers(path, rows, 1), ids)


def _numbers(path, rows, skip: int) -> np.ndarray:
    width = len(rows[0][1])
    out = np.empty((len(rows), width - skip))
    for k, (line, row) in enumerate(rows):
        if len(row) != width:
            raise ValueError(f"{path}: line {line}: expected {width} fields, got {len(row)}")
        try:
            out[k] = np.array(row[skip:], dtype=float)
        except ValueError:
            bad = next(c for c in row[skip:] if not _is_float(c))
            raise ValueError(f"{path}: line {line}: {bad.strip()!r} is not a number") from None
    return out


def _pairs_to_dense(path, rows) -> LifetimeFile:
    index: dict[str, int] = {}
    seen: dict[tuple, int] = {}
    ia, ib, life = [], [], []
    for line, row in rows:
        if len(row) != 3:
            raise ValueError(f"{path}: line {line}: expected 3 fields, got {len(row)}")
        a, b = row[0].strip(), row[1].strip()
        if not a or not b:
            raise ValueError(f"{path}: line {line}: empty id")
        if a == b:
            raise ValueError(f"{path}: line {line}: a pair of {a!r} with itself")
        key = (min(a, b), max(a, b))
        if key in seen:
            raise ValueError(f"{path}: line {line}: pair {a!r}, {b!r} listed twice (also "
                             f"line {seen[key]})")
        seen[key] = line
        ia.append(index.setdefault(a, len(index)))
        ib.append(index.setdefault(b, len(index)))
        life.append(_lifetime(path, line, row[2]))
    return LifetimeFile(_dense(len(index), ia, ib, life), tuple(index))


def _read_npz(path) -> LifetimeFile:
    try:
        with np.load(path, allow_pickle=False) as z:
            ids, i, j, llt = (z[k] for k in ("ids", "i", "j", "llt"))
    except KeyError as e:
        raise ValueError(f"{path}: a pair-list .npz needs arrays ids, i, j, llt; missing "
                         f"{e}") from None
    except (OSError, ValueError, EOFError) as e:
        why = e.strerror if isinstance(e, OSError) and e.strerror else e
        raise ValueError(f"{path}: cannot read pair list ({why})") from None
    n = ids.shape[0]
    if not (i.shape == j.shape == llt.shape and i.ndim == 1):
        raise ValueError(f"{path}: i, j and llt must be 1-D of one length")
    if i.size and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n):
        raise ValueError(f"{path}: pair indices must lie in [0, {n})")
    if np.any(i == j):
        raise ValueError(f"{path}: pair {int(np.flatnonzero(i == j)[0])}: a UAV with itself")
    bad = np.flatnonzero(~(llt >= 0))
    if bad.size:
        raise ValueError(f"{path}: pair {bad[0]}: expected a lifetime >= 0 s, got "
                         f"{float(llt[bad[0]])}")
    pair_ids = np.minimum(i, j) * n + np.maximum(i, j)
    if np.unique(pair_ids).size != pair_ids.size:
        raise ValueError(f"{path}: a pair is listed twice")
    return LifetimeFile(_dense(n, i, j, llt), tuple(str(u) for u in ids))


def _dense(n, i, j, llt) -> np.ndarray:
    m = np.zeros((n, n))
    m[i, j] = llt
    m[j, i] = llt
    np.fill_diagonal(m, np.inf)
    return m


def _lifetime(path, line, cell) -> float:
    text = cell.strip().lower()
    if text in ("inf", "+inf", "infinity"):
        return math.inf
    value = csv_number(path, line, "llt", cell)
    if value < 0:
        raise ValueError(f"{path}: line {line}: column llt: expected >= 0 s, got {value:g}")
    return value


def _is_float(cell) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False


def _cells(ids) -> list:
    """Each id as one CSV cell (quoted when it holds a comma or quote)."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    cells = []
    for uid in ids:
        out.seek(0)
        out.truncate()
        w.writerow([uid])
        cells.append(out.getvalue()[:-1])
    return cells
