"""llt_jax.engine.prefix: population-count ranks, compaction and the pools' refill against
NumPy's cumsum and a lane-by-lane loop."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from llt_jax.engine.prefix import compact, ranks, refill

jax.config.update("jax_enable_x64", True)

LENGTHS = (1, 31, 32, 33, 64, 100, 1000)
ranks_jit = jax.jit(ranks)
compact_jit = jax.jit(compact, static_argnums=1)


def check_ranks(mask):
    rank, total = ranks_jit(jnp.asarray(mask))
    want = np.cumsum(mask) - mask                      # exclusive running count
    assert rank.dtype == jnp.int32 and total.dtype == jnp.int32
    np.testing.assert_array_equal(np.asarray(rank), want)
    assert int(total) == int(mask.sum())


@pytest.mark.parametrize("n", LENGTHS)
def test_ranks_match_cumsum(n):
    rng = np.random.default_rng(n)
    for mask in (rng.random(n) < 0.3, np.ones(n, bool), np.zeros(n, bool),
                 np.arange(n) % 32 == 31):            # the word's top bit
        check_ranks(mask)


@given(n=st.sampled_from(LENGTHS), p=st.floats(0.0, 1.0), seed=st.integers(0, 2 ** 31 - 1))
def test_ranks_property(n, p, seed):
    check_ranks(np.random.default_rng(seed).random(n) < p)


@pytest.mark.parametrize("size", [1, 16, 100, 150])
def test_compact_matches_flatnonzero(size):
    mask = np.random.default_rng(size).random(100) < 0.5
    idx, count, rank = (np.asarray(a) for a in compact_jit(jnp.asarray(mask), size))
    want = np.flatnonzero(mask)
    assert int(count) == want.size
    kept = min(size, want.size)
    np.testing.assert_array_equal(idx[:kept], want[:kept])
    assert np.all(idx[kept:] == 0)
    np.testing.assert_array_equal(rank, np.cumsum(mask) - mask)


refill_jit = jax.jit(refill)


@pytest.mark.parametrize("ptr,available", [(0, 0), (0, 5), (3, 40), (17, 200), (50, 50)])
def test_refill_hands_out_the_next_entries_in_lane_order(ptr, available):
    free = np.random.default_rng(ptr + available).random(64) < 0.4
    take, entry, after = (np.asarray(a) for a in refill_jit(jnp.asarray(free), ptr, available))
    want_take, want_entry, nxt = np.zeros(64, bool), {}, ptr
    for lane in range(64):                # one lane at a time, in order
        if free[lane] and nxt < available:
            want_take[lane], want_entry[lane] = True, nxt
            nxt += 1
    np.testing.assert_array_equal(take, want_take)
    assert {k: int(entry[k]) for k in np.flatnonzero(take)} == want_entry
    assert int(after) == min(ptr + int(free.sum()), available)
