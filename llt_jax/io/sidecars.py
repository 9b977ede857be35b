"""Side files: the UAV ids beside a file that cannot hold them, and the rule for replacing a
side file the user did not name.

**Ids sidecar.** ``<file>.ids.csv`` beside ``<file>`` (the whole name, suffix included:
``l.npy.ids.csv``, ``t.movements.gz.ids.csv``, ``x.tcl.ids.csv``), UTF-8 CSV with the
header ``node,id`` and one row per UAV: ``node`` is the UAV's number in ``<file>``
(a ``.npy`` row, a BonnMotion line from 0, an ns-2 ``$node_(k)``), ``id`` the UAV's id as
text (quoted by CSV rules when it holds a comma, quote or line break). It is written
when the file's own numbering is not the ids (an ``.npy`` matrix always; BonnMotion
unless the ids are 0..N-1; ns-2 unless they are distinct non-negative integers), and
read back by :func:`~llt_jax.read_lifetimes` and :func:`~llt_jax.read_trace_file`.

**Replacing side files.** A writer replaces a side file it did not get as an argument
(BonnMotion ``NAME.params``, ns-2 ``NAME.ns_params``, an ids sidecar) only when that side
file is the one of the very file being rewritten: the named output exists already and
no other file that shares the side file does (``x.ns_movements`` and ``x.tcl`` share
``x.ns_params``). Otherwise it refuses, naming both, and writes nothing.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from .atomic import atomic_write

__all__ = ["IDS_HEADER", "ids_path", "check_text_ids", "write_ids", "read_ids",
           "check_side_files", "claim_ids_sidecar"]

IDS_HEADER = ("node", "id")


def ids_path(path) -> Path:
    """The ids sidecar of ``path``: ``<path>.ids.csv``."""
    path = Path(path)
    return path.with_name(path.name + ".ids.csv")


def check_text_ids(ids, n: int, name: str = "ids", labels=None) -> tuple:
    """``ids`` as ``n`` distinct non-empty strings that every format writes and reads back
    unchanged.

    Args:
      ids: the ids (anything ``str`` turns into the id).
      n: how many there must be.
      name: the argument or file, for messages.
      labels: what to call entry k in messages (default ``entry k``).

    Raises:
      ValueError: naming the entry: a wrong count, an empty or repeated id, an id with
        surrounding white space (CSV readers strip it) or a NUL character (NumPy string
        arrays drop trailing NULs).
    """
    out = tuple(str(v) for v in ids)
    if len(out) != n:
        raise ValueError(f"{name}: expected {n} ids (one per UAV), got {len(out)}")
    labels = [f"entry {k}" for k in range(n)] if labels is None else list(labels)
    seen: dict[str, int] = {}
    for k, uid in enumerate(out):
        if not uid.strip():
            raise ValueError(f"{name}: {labels[k]}: empty id; expected a non-empty string")
        if uid != uid.strip():
            raise ValueError(f"{name}: {labels[k]}: {uid!r} has surrounding white space, which "
                             "CSV readers strip; expected an id without it")
        if "\x00" in uid:
            raise ValueError(f"{name}: {labels[k]}: {uid!r} holds a NUL character; expected "
                             "text without one")
        if uid in seen:
            raise ValueError(f"{name}: {labels[k]}: duplicate id {uid!r} (also "
                             f"{labels[seen[uid]]})")
        seen[uid] = k
    return out


def ids_csv(nodes, ids) -> bytes:
    """The text of an ids sidecar (header ``node,id``)."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(IDS_HEADER)
    w.writerows(zip(nodes, ids))
    return out.getvalue().encode()


def write_ids(path, ids, nodes=None) -> Path:
    """Write the ids sidecar of ``path`` atomically; returns its path.

    Args:
      path: the file the ids belong to.
      ids: one id per UAV (checked with :func:`check_text_ids`).
      nodes: the UAVs' numbers in that file (default 0..N-1).
    """
    ids = check_text_ids(ids, len(ids))
    nodes = range(len(ids)) if nodes is None else [int(k) for k in nodes]
    side = ids_path(path)
    atomic_write(side, ids_csv(nodes, ids))
    return side


def read_ids(path, nodes) -> tuple | None:
    """The ids of ``path`` from its sidecar, in the order of ``nodes``; None without one.

    Args:
      path: the file the ids belong to.
      nodes: the UAV numbers the file holds (its rows 0..N-1, or ns-2 node ids).

    Raises:
      ValueError: naming the sidecar and line: not UTF-8, a wrong header, a row that is
        not ``node,id``, a node listed twice or not in the file, a node of the file
        missing, or ids that are empty or repeated.
    """
    side = ids_path(path)
    if not side.exists():
        return None
    try:
        text = side.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        why = e.strerror if isinstance(e, OSError) else "not UTF-8 text"
        raise ValueError(f"{side}: cannot read the ids of {Path(path).name} ({why})") from None
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as e:
        raise ValueError(f"{side}: not a CSV file ({e}); expected node,id rows") from None
    if not rows or tuple(c.strip() for c in rows[0]) != IDS_HEADER:
        raise ValueError(f"{side}: line 1: expected the header node,id (the ids of "
                         f"{Path(path).name})")
    want = [int(k) for k in nodes]
    found: dict[int, tuple[str, int]] = {}
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != 2 or not (row[0].strip().isascii() and row[0].strip().isdigit()):
            raise ValueError(f"{side}: line {line}: expected node,id with node a number "
                             f"from 0, got {row!r}")
        node = int(row[0])
        if node in found:
            raise ValueError(f"{side}: line {line}: node {node} listed twice (also line "
                             f"{found[node][1]})")
        found[node] = (row[1], line)
    extra = sorted(set(found) - set(want))
    if extra:
        raise ValueError(f"{side}: line {found[extra[0]][1]}: node {extra[0]} is not in "
                         f"{Path(path).name} ({len(want)} UAVs)")
    missing = [k for k in want if k not in found]
    if missing:
        raise ValueError(f"{side}: no id for node {missing[0]} of {Path(path).name}")
    return check_text_ids([found[k][0] for k in want], len(want), name=str(side),
                          labels=[f"line {found[k][1]}" for k in want])


def check_side_files(path, sides, siblings=()) -> None:
    """Refuse to replace a side file that is not ``path``'s own (module doc).

    Args:
      path: the output the user named.
      sides: the side files the writer is about to write or remove.
      siblings: other files that would share those side files (e.g. ``x.ns_movements``
        for ``x.tcl``).

    Raises:
      ValueError: naming the side file, whose it may be, and what to do.
    """
    path = Path(path)
    others = [s for s in map(Path, siblings) if s != path and s.exists()]
    for side in map(Path, sides):
        if not side.exists() or side == path:
            continue
        if not path.exists():
            raise ValueError(f"{side}: exists, and {path.name} does not: writing {path.name} "
                             f"would replace it; move {side.name} away or pick another "
                             "output name")
        if others:
            raise ValueError(f"{side}: also belongs to {others[0].name}: writing {path.name} "
                             f"would replace it; pick another output name")


def claim_ids_sidecar(path, ids, nodes=None, siblings=()):
    """The ids sidecar to write beside ``path`` (or to remove: a stale one of the file being
    replaced), checked with :func:`check_side_files`.

    Args:
      path: the output.
      ids: the ids to put beside it, or None when the file needs none.
      nodes: the UAV numbers in the file (default 0..N-1).
      siblings: as for :func:`check_side_files`.

    Returns:
      A function that does the write (or removal) and returns the sidecar's path (None
      when there is none), to call once every check of the output has passed.
    """
    side = ids_path(path)
    check_side_files(path, [side], siblings)
    if ids is None:
        def act():
            if side.exists():
                side.unlink()   # it described the file being replaced
            return None
    else:
        ids = check_text_ids(ids, len(ids))

        def act():
            return write_ids(path, ids, nodes)
    return act
