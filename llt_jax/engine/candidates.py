"""Candidate pairs from a grid of cells: O(N log N + pairs) instead of N^2.

UAVs are sorted by cell, cells of side c >= w/2 (w >= every pair's range) numbered row
by row. A pair within range lies at most two cells apart in x and in y, so each UAV's
candidates are three contiguous runs of the sorted order: the later UAVs of its own row
up to two cells east, and the UAVs of the next two rows from two cells west to two
cells east. Every pair is listed once, and the candidate area per UAV is 3.125 w^2
(the linked area is pi w^2 / 2), wherever the UAVs are: a dense clump only fills its
few cells. The grid is a static table of ``budget`` cells; a swarm spread so wide that
cells of w/2 would not fit gets larger cells (more candidates, never a missed pair).

The list is a superset of the linked pairs; the exact test is the caller's. Indices
are positions in the sorted order (``Grid.order`` maps them back), so that a pair's two
UAVs, and neighbouring pairs, sit close in memory.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .prefix import compact, ranks

__all__ = ["Grid", "grid", "expand", "grid_budget"]

_ROWS = 3          # own row and the two above
_REACH = 2         # cells east and west


class Grid(NamedTuple):
    """The sorted UAVs and their candidate runs (all (N,), in sorted order)."""

    order: jnp.ndarray    # sorted position -> original index
    start: jnp.ndarray    # (3, N) first sorted index of each run
    length: jnp.ndarray   # (3, N) run lengths
    count: jnp.ndarray    # () total candidates


def grid_budget(n: int) -> int:
    """Static number of grid cells for n UAVs."""
    return 4 * n + 1024


def _cell_size(ext_x, ext_y, width, budget):
    """Smallest c >= width / 2 with (ext_x / c + 2 R + 1) (ext_y / c + R + 1) <= budget."""
    gx0, gy0 = 2 * _REACH + 1, _ROWS
    # (ext_x u + gx0)(ext_y u + gy0) <= budget in u = 1 / c: the positive root
    a = ext_x * ext_y
    b = ext_x * gy0 + ext_y * gx0
    c0 = gx0 * gy0 - budget
    u = jnp.where(a > 0, (-b + jnp.sqrt(b * b - 4 * a * c0)) / (2 * jnp.where(a > 0, a, 1.0)),
                  jnp.where(b > 0, -c0 / jnp.where(b > 0, b, 1.0), jnp.inf))
    # a hair larger than the root, so that rounding cannot overfill the table
    return jnp.maximum(0.5 * width, (1.0 + 1e-9) / u)


def _sort_by(key, n: int):
    """Permutation sorting ``key`` (int, < 2^30), ties by index: one sort of a packed
    int64 (key, index) when 64-bit integers are on, else a two-operand sort."""
    idx = jnp.arange(n, dtype=jnp.int32)
    if jax.config.jax_enable_x64:
        bits = max(1, (n - 1).bit_length())
        packed = jnp.sort((key.astype(jnp.int64) << bits) | idx.astype(jnp.int64))
        return (packed & ((1 << bits) - 1)).astype(jnp.int32)
    return jax.lax.sort((key.astype(jnp.int32), idx), num_keys=1)[1]


def grid(position, width, valid, budget: int) -> Grid:
    """Sort the UAVs into cells and list each one's candidate runs.

    Args:
      position: (N, 3) m (only x, y are used).
      width: m, at least the largest pair range (traced scalar).
      valid: (N,) bool; invalid rows take part in no pair.
      budget: static number of cells (:func:`grid_budget`).
    """
    n = position.shape[0]
    x, y = position[:, 0], position[:, 1]
    big = jnp.finfo(position.dtype).max
    x0, y0 = jnp.min(jnp.where(valid, x, big)), jnp.min(jnp.where(valid, y, big))
    ext_x = jnp.maximum(jnp.max(jnp.where(valid, x, -big)) - x0, 0.0)
    ext_y = jnp.maximum(jnp.max(jnp.where(valid, y, -big)) - y0, 0.0)
    c = _cell_size(ext_x, ext_y, width, budget)
    gx = jnp.floor(ext_x / c).astype(jnp.int32) + 2 * _REACH + 1
    gy = jnp.floor(ext_y / c).astype(jnp.int32) + _ROWS
    cx = jnp.clip(jnp.floor((x - x0) / c).astype(jnp.int32), 0, gx - 2 * _REACH - 1) + _REACH
    cy = jnp.clip(jnp.floor((y - y0) / c).astype(jnp.int32), 0, gy - _ROWS)
    cell = jnp.where(valid, cy * gx + cx, budget)     # invalid rows: a cell of their own
    order = _sort_by(cell, n)
    cell_s = cell[order]
    hist = jnp.zeros(budget + 1, jnp.int32).at[cell_s].add(1)
    first = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(hist, dtype=jnp.int32)])

    def at(k):   # first sorted index of cell k (k <= budget)
        return first[jnp.clip(k, 0, budget)]

    me = jnp.arange(n, dtype=jnp.int32)
    real = cell_s < budget
    starts = [me + 1] + [at(cell_s + r * gx - _REACH) for r in range(1, _ROWS)]
    ends = [at(cell_s + r * gx + _REACH + 1) for r in range(_ROWS)]
    start = jnp.stack(starts)
    length = jnp.where(real, jnp.maximum(jnp.stack(ends) - start, 0), 0)
    return Grid(order, start, length, jnp.sum(length, dtype=jnp.int32))


def expand(g: Grid, size: int):
    """The first ``size`` candidate pairs (a, b), a < b... in sorted positions, and the
    number of candidates.

    Slot k belongs to the sorted UAV whose cumulative run lengths cover k (found from
    the ranks of run-start marks, not by a search); slots past the count repeat (0, 0).

    Returns:
      (a (size,), b (size,), count).
    """
    n = g.order.shape[0]
    per = jnp.sum(g.length, axis=0)
    end = jnp.cumsum(per, dtype=jnp.int32)
    begin = end - per
    owners, _, _ = compact(per > 0, n)                 # UAVs with candidates, in order
    marks = jnp.zeros(size, bool).at[jnp.where(per > 0, begin, size)].set(True, mode="drop")
    run, _ = ranks(marks)
    run = run + marks.astype(jnp.int32) - 1            # inclusive rank - 1: whose slots
    k = jnp.arange(size, dtype=jnp.int32)
    used = k < g.count
    a = owners[jnp.clip(run, 0, n - 1)]
    local = k - begin[a]
    l0, l1 = g.length[0, a], g.length[1, a]
    b = jnp.where(local < l0, g.start[0, a] + local,
                  jnp.where(local < l0 + l1, g.start[1, a] + local - l0,
                            g.start[2, a] + local - l0 - l1))
    return jnp.where(used, a, 0), jnp.where(used, jnp.clip(b, 0, n - 1), 0), g.count
