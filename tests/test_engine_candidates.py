"""llt_jax.engine.candidates: the cell grid lists every pair within reach, once, a < b.

Brute force over all N^2 / 2 pairs (NumPy) is the reference: every valid pair whose
horizontal distance is at most the width must be among the candidates; no candidate
repeats, pairs a UAV with itself or with an invalid row. One compiled shape (N = 64).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from llt_jax.engine.candidates import expand, grid, grid_budget

jax.config.update("jax_enable_x64", True)

N = 64
SIZE = N * (N - 1) // 2     # room for every pair: nothing is cut


@functools.partial(jax.jit, static_argnames=("budget",))
def candidates(position, width, valid, budget=grid_budget(N)):
    g = grid(position, width, valid, budget)
    a, b, count = expand(g, SIZE)
    return g.order, a, b, count


def check(position, width, valid):
    """The candidate list of ``position`` against brute force; returns (candidates,
    pairs within reach)."""
    order, a, b, count = (np.asarray(x) for x in candidates(jnp.asarray(position),
                                                            jnp.asarray(width),
                                                            jnp.asarray(valid)))
    count = int(count)
    assert 0 <= count <= SIZE
    assert np.all(a[count:] == 0) and np.all(b[count:] == 0)
    a, b = a[:count], b[:count]
    assert np.all(a < b)                                    # sorted positions, a < b
    assert sorted(order.tolist()) == list(range(N))         # a permutation
    i, j = order[a], order[b]
    assert valid[i].all() and valid[j].all()
    listed = set(zip(np.minimum(i, j).tolist(), np.maximum(i, j).tolist()))
    assert len(listed) == count                             # each pair once
    d = np.hypot(*(position[:, None, :2] - position[None, :, :2]).transpose(2, 0, 1))
    near = (d <= width) & valid[:, None] & valid[None, :]
    want = set(zip(*np.nonzero(np.triu(near, 1))))
    assert want <= listed, sorted(want - listed)[:5]
    return count, len(want)


def positions(rng, layout):
    if layout == "box":
        return rng.uniform(0.0, 3000.0, (N, 3))
    if layout == "clump":                 # most UAVs in one cell, a few far away
        p = rng.normal(0.0, 20.0, (N, 3))
        p[:5] += rng.uniform(-5e3, 5e3, (5, 3))
        return p
    if layout == "wide":                  # cells of w/2 would not fit the budget; pairs
        p = rng.uniform(-1e7, 1e7, (N, 3)) * np.array([1.0, 1e-4, 1.0])
        p[N // 2:] = p[:N // 2] + rng.uniform(-600.0, 600.0, (N // 2, 3))
        return p
    if layout == "line":                  # one row of cells, duplicates
        p = np.zeros((N, 3))
        p[:, 0] = np.round(rng.uniform(0.0, 4000.0, N), -2)
        return p
    raise ValueError(layout)


@pytest.mark.parametrize("layout", ["box", "clump", "wide", "line"])
def test_candidates_cover_every_pair_in_reach(layout):
    rng = np.random.default_rng(len(layout))
    p = positions(rng, layout)
    valid = rng.random(N) > 0.1
    count, want = check(p, 800.0, valid)
    assert want > 0
    if layout == "box":                    # a superset, but not everything
        assert count < valid.sum() * (valid.sum() - 1) // 2


def test_pairs_at_exactly_the_width_are_listed():
    p = np.zeros((N, 3))
    p[:, 0] = 400.0 * np.arange(N)        # neighbours exactly w / 2 and w apart
    p[:, 1] = 7.0
    count, want = check(p, 800.0, np.ones(N, bool))
    assert want == 2 * N - 3


@given(seed=st.integers(0, 2 ** 31 - 1), layout=st.sampled_from(["box", "clump", "wide", "line"]),
       width=st.floats(1.0, 5000.0), invalid=st.floats(0.0, 0.9))
def test_candidates_property(seed, layout, width, invalid):
    rng = np.random.default_rng(seed)
    check(positions(rng, layout), width, rng.random(N) >= invalid)
