"""Atomic file writes: a temporary file in the target folder, renamed at the end, so no
reader ever sees a half-written output. The file gets the permissions a plain ``open``
would give it (0666 less the umask), or keeps those of the file it replaces."""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

__all__ = ["atomic_write", "check_folder"]


def check_folder(path) -> Path:
    """``path`` as a Path whose folder exists; ValueError naming both otherwise."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"{path}: folder {folder} does not exist")
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, expected a file name")
    return path


def atomic_write(path, data: bytes) -> None:
    """Write bytes to ``path`` via a temporary file and an atomic rename."""
    path = check_folder(path)
    try:
        mode = stat.S_IMODE(path.stat().st_mode)
    except OSError:
        mode = 0o666 & ~_umask()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            os.fchmod(f.fileno(), mode)   # mkstemp makes 0600 whatever the umask
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0o022)   # reading the umask means setting it; put it straight back
    os.umask(mask)
    return mask
