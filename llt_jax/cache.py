"""JAX's persistent compilation cache, on by default for llt_jax users.

The engine's kernels take seconds to compile; the cache stores the compiled programs on
disk so a later process loads them instead (the first ``lifetime_matrix`` call of a new
process then costs well under a second). :func:`enable_compile_cache` runs when
``llt_jax`` is imported and again when the command line sets up JAX:

* ``LLT_JAX_CACHE`` unset: the cache lives in ``~/.cache/llt_jax/xla``;
* ``LLT_JAX_CACHE=/some/dir``: it lives there;
* ``LLT_JAX_CACHE=""`` (empty): llt_jax leaves the cache off.

A cache the user configured (``JAX_COMPILATION_CACHE_DIR`` in the environment, or
``jax.config.update("jax_compilation_cache_dir", ...)`` before llt_jax is imported) is
left alone. The setting applies to the whole process (JAX has one cache), so the
user's own jitted functions are cached too. This module never imports JAX: before JAX
is imported it sets the environment defaults JAX reads at import; afterwards it uses
``jax.config.update``. A folder that cannot be created (read-only home) leaves the
cache off; it only costs compile time.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["enable_compile_cache", "cache_dir", "ENV", "MIN_COMPILE_TIME_S"]

#: The environment variable that moves (a path) or disables (empty) the cache.
ENV = "LLT_JAX_CACHE"

#: Programs compiling faster than this are not written. JAX's default is 1 s, but the
#: engine's helper kernels compile in 0.02-0.5 s each and loading them is faster still
#: (first call, N = 1000, warm cache: 0.87 s with 0, 0.95 s with 0.05, 1.24 s with 1).
MIN_COMPILE_TIME_S = 0.0

_JAX_DIR = "JAX_COMPILATION_CACHE_DIR"
_JAX_MIN_TIME = "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"
# Set beside _JAX_DIR when llt_jax (not the user) put it in the environment, so a child
# process that inherits it still follows its own LLT_JAX_CACHE.
_OURS = "LLT_JAX_CACHE_AUTO"


def cache_dir() -> Path | None:
    """The folder llt_jax would use from ``LLT_JAX_CACHE`` (None when it is empty)."""
    value = os.environ.get(ENV)
    if value is None:
        return Path.home() / ".cache" / "llt_jax" / "xla"
    return Path(value).expanduser() if value.strip() else None


def enable_compile_cache() -> Path | None:
    """Turn JAX's persistent compilation cache on unless the user configured or disabled
    it; returns the folder it now uses, or None when llt_jax left it alone / off."""
    ours = os.environ.get(_OURS)
    env_dir = os.environ.get(_JAX_DIR)
    if env_dir is not None and env_dir != ours:
        return None                       # the user's own setting, even an empty one
    jax = sys.modules.get("jax")
    imported = jax is not None and getattr(jax, "config", None) is not None
    current = jax.config.jax_compilation_cache_dir if imported else None
    if current is not None and current != ours:
        return None                       # configured in this process already
    folder = cache_dir()
    if folder is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            folder = None                 # a read-only home only costs compile time
    if folder is None:                    # off: undo what an llt_jax parent set
        if ours is not None:
            os.environ.pop(_JAX_DIR, None)
            os.environ.pop(_OURS, None)
            if current is not None:
                jax.config.update("jax_compilation_cache_dir", None)
        return None
    if imported:
        jax.config.update("jax_compilation_cache_dir", str(folder))
        if (_JAX_MIN_TIME not in os.environ
                and jax.config.jax_persistent_cache_min_compile_time_secs == 1.0):   # default
            jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_TIME_S)
    else:                                 # JAX reads these when it is imported
        os.environ[_JAX_DIR] = os.environ[_OURS] = str(folder)
        os.environ.setdefault(_JAX_MIN_TIME, str(MIN_COMPILE_TIME_S))
    return folder
