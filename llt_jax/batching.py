"""Host-side batching: fixed-size chunks and padded sizes, so that one compiled kernel
serves every input size instead of one compile per size; and an ordered map over a
few threads for host work that NumPy runs without holding the GIL."""

from __future__ import annotations

import os

import numpy as np

from .engine.options import positive_int

__all__ = ["chunks", "padded", "bucket", "chunked_map", "available_cores", "resolve_threads",
           "thread_map", "owner_index", "run_positions", "spans", "reuse_freed_memory",
           "DEFAULT_THREADS", "REUSE_BYTES"]

#: Worker threads by default (at most the usable cores): on 2 idle cores link_intervals of
#: the 1000-UAV hour took 0.51 s with 2 against 0.74 s with 1; on a machine other jobs
#: keep busy the second is 10-20 % slower, so give ``threads=1`` there.
DEFAULT_THREADS = 2

#: Bytes of the one allocation :func:`reuse_freed_memory` makes and frees (24 MiB: below
#: glibc's 32 MiB cap on its dynamic mmap threshold).
REUSE_BYTES = 24 << 20


def chunks(count: int, size: int):
    """(start, stop) of consecutive chunks of ``size`` covering ``range(count)``."""
    for a in range(0, count, size):
        yield a, min(a + size, count)


def padded(a, size: int, fill):
    """``a`` (NumPy, leading axis <= size) padded with ``fill`` to ``size`` rows."""
    a = np.asarray(a)
    out = np.full((size,) + a.shape[1:], fill, a.dtype)
    out[:a.shape[0]] = a
    return out


def bucket(n: int) -> int:
    """Padded size: sizes of similar magnitude share one compiled kernel.

    Powers of two from 64 to 1024 (a small swarm costs nothing to pad, and a compile
    costs seconds), then steps of 1/8 (at most 12.5 % padding on big inputs).
    """
    if n <= 1024:
        return max(64, 1 << max(0, n - 1).bit_length())
    step = 1 << ((n - 1).bit_length() - 4)
    return -(-n // step) * step


def chunked_map(fn, m: int, *arrays, size: int, axis: int = 0):
    """``fn`` over the first m rows of host ``arrays`` in calls of exactly ``size`` rows
    (the last call padded with its own first row), so one compiled kernel serves every
    m; NumPy out: ``fn``'s leaves (a pytree) cut to the real rows and joined along
    ``axis`` (-1 for (F, M) tables). ``fn(*arrays)`` must give a leaf row per input row.
    m = 0 calls ``fn`` once on padding (zeros: for the output's structure) and returns
    empty leaves."""
    import jax

    def call(lo, hi):
        out = fn(*[padded(a[lo:hi], size, a[lo] if hi > lo else 0) for a in arrays])
        return jax.tree_util.tree_map(
            lambda x: np.take(np.asarray(x), np.arange(hi - lo), axis), out)

    parts = [call(lo, hi) for lo, hi in chunks(m, size)] or [call(0, 0)]
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis), *parts)


def available_cores() -> int:
    """CPU cores this process may run on (its affinity set where the OS tells, else
    ``os.cpu_count()``), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def resolve_threads(threads, name: str = "threads") -> int:
    """The worker count for ``threads``: None means :data:`DEFAULT_THREADS`; never more
    than :func:`available_cores`. ValueError naming ``name`` unless an integer >= 1."""
    threads = DEFAULT_THREADS if threads is None else positive_int(name, threads)
    return int(min(threads, available_cores()))


def thread_map(fn, items, threads: int):
    """``fn`` over ``items``, results yielded in the order of ``items`` (deterministic
    whatever the thread count), on ``threads`` worker threads (1: in this thread, lazily).

    Worth it for NumPy work on large arrays, which releases the GIL in its loops. The
    workers run under the caller's ``jax_enable_x64`` (a thread-local setting in JAX)."""
    items = list(items)
    if threads <= 1 or len(items) <= 1:
        yield from map(fn, items)
        return
    from concurrent.futures import ThreadPoolExecutor

    import jax

    x64 = bool(jax.config.jax_enable_x64)

    def call(item):
        with jax.enable_x64(x64):
            return fn(item)

    with ThreadPoolExecutor(min(threads, len(items)), thread_name_prefix="llt_jax") as pool:
        yield from pool.map(call, items)


def owner_index(counts) -> np.ndarray:
    """``np.repeat(np.arange(len(counts)), counts)``: index i repeated counts[i] times
    (counts >= 0), from operations that release the GIL (``np.repeat`` holds it, which
    serialises :func:`thread_map` workers); ``np.take(v, owner_index(c))`` is
    ``np.repeat(v, c)``."""
    counts = np.asarray(counts)
    nz = np.flatnonzero(counts)
    mark = np.zeros(int(counts.sum()), np.intp)
    mark[(np.cumsum(counts) - counts)[nz[1:]]] = 1      # where each later owner begins
    return np.take(nz, np.cumsum(mark))


def run_positions(counts, owner=None) -> np.ndarray:
    """0, 1, .., counts[i] - 1 for each run i, end to end (int64): each element's
    position within its run of a flat array of runs. ``owner``: :func:`owner_index` of
    ``counts`` when the caller has it already."""
    counts = np.asarray(counts, np.int64)
    owner = owner_index(counts) if owner is None else owner
    return np.arange(owner.shape[0], dtype=np.int64) - np.take(np.cumsum(counts) - counts,
                                                               owner)


def spans(lo, counts) -> np.ndarray:
    """The indices lo[i] .. lo[i] + counts[i] - 1 of every run i, concatenated (int64)."""
    owner = owner_index(counts)
    return np.take(np.asarray(lo, np.int64), owner) + run_positions(counts, owner)


def reuse_freed_memory(nbytes: int = REUSE_BYTES) -> None:
    """Let the C allocator reuse freed arrays of up to ``nbytes`` instead of mapping fresh
    pages for each: allocate that much and free it at once (no page is touched).

    Why: glibc maps every array above its mmap threshold (128 KiB at start) afresh and
    gives the heap's free top back to the OS past twice that threshold, so host code
    that makes and drops megabyte temporaries page-faults on most of them (on the shared
    VM, 16 000 faults per 1000-UAV-hour ``link_intervals`` call on one thread, about
    70 ms of system time and colder caches). Freeing a mapped block raises glibc's
    dynamic threshold to its size (and the trim threshold to twice that), as any large
    array of the process would; afterwards the process keeps up to 2 ``nbytes`` of freed
    memory for reuse. Other allocators: one allocation and free, nothing else."""
    np.empty(int(nbytes), np.uint8)
