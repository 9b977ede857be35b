"""What every benchmark shares: the machine it ran on and how its result is saved."""

from __future__ import annotations

import json
import os
import platform
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def environment(note: str) -> dict:
    """Python, JAX, machine and CPU count, with a note on how to read the timings."""
    import jax

    return dict(python=platform.python_version(), jax=jax.__version__,
                machine=platform.machine(), cpus=os.cpu_count(), note=note)


def _plain(x):
    """JSON for what ``json`` does not know: NumPy scalars and arrays, else ``str``."""
    if hasattr(x, "tolist"):
        return x.tolist()
    return str(x)


def save_json(path, body) -> Path:
    """Write ``body`` as indented JSON, atomically, creating the folder; returns the path."""
    sys.path.insert(0, str(HERE.parent))
    from llt_jax.io.atomic import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, (json.dumps(body, indent=2, default=_plain) + "\n").encode())
    return path
