"""The shared defaults and option checks (llt_jax.engine.options): one value per default
wherever it is offered, one message per bad option whichever front end gets it, and no
JAX at import time (the command line reads the defaults before JAX is set up)."""

import argparse
import inspect
import subprocess
import sys

import numpy as np
import pytest

import llt_jax
from llt_jax.cli import demo, intervals as intervals_cli, lifetimes as lifetimes_cli, routes
from llt_jax.engine.options import (DEFAULT_HORIZON, DEFAULT_LANES, DEFAULT_MAX_STEPS,
                                    DEFAULT_TOL, positive_int)
from llt_jax.experiments.recompute import recompute_lifetimes
from llt_jax.routing.let import let_pairs


def default(fn, name):
    return inspect.signature(fn).parameters[name].default


def cli_default(module, flag):
    sub = argparse.ArgumentParser().add_subparsers()
    return module.add_parser(sub).get_default(flag)


def test_defaults_have_their_documented_values():
    # the values the README and the docstrings state: 1 cm, one hour, 2048 lanes, 2^16 steps
    assert (DEFAULT_TOL, DEFAULT_HORIZON, DEFAULT_LANES, DEFAULT_MAX_STEPS) == \
        (0.01, 3600.0, 2048, 65536)
    assert (llt_jax.DEFAULT_TOL, llt_jax.DEFAULT_HORIZON) == (0.01, 3600.0)


def test_every_front_end_offers_the_same_defaults():
    horizons = {default(f, "horizon") for f in (
        llt_jax.lifetime_matrix, llt_jax.lifetime_links, llt_jax.lifetime_pairs,
        llt_jax.pair_lifetime, llt_jax.lifetime_pairs_sharded,
        llt_jax.lifetime_links_distributed, llt_jax.pair_gradients, recompute_lifetimes,
        demo.run_demo)}
    horizons |= {cli_default(m, "horizon") for m in (lifetimes_cli, demo, routes)}
    assert horizons == {3600.0}
    tols = {default(f, "tol") for f in (
        llt_jax.lifetime_matrix, llt_jax.lifetime_pairs, llt_jax.link_intervals,
        llt_jax.plan_lifetimes, llt_jax.pair_gradients, recompute_lifetimes)}
    tols.add(cli_default(intervals_cli, "tol"))
    assert tols == {0.01}
    assert {default(f, "max_steps") for f in (llt_jax.lifetime_matrix,
                                              llt_jax.lifetime_pairs_sharded)} == {65536}


def test_options_and_the_let_baseline_import_without_jax():
    code = ("import sys, llt_jax.engine.options, llt_jax.routing.let, llt_jax.link_stats; "
            "assert 'jax' not in sys.modules, sorted(m for m in sys.modules if 'jax' in m)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("value", [1, 7, np.int64(3), np.int32(1)])
def test_positive_int_takes_counts(value):
    got = positive_int("lanes", value)
    assert got == int(value) and type(got) is int


@pytest.mark.parametrize("value", [0, -1, 2.0, True, np.bool_(True), "3", None, np.float64(2)])
def test_positive_int_refuses_the_rest(value):
    with pytest.raises(ValueError, match=r"^lanes: expected an integer >= 1, got "):
        positive_int("lanes", value)


def test_positive_int_none_when_allowed():
    assert positive_int("capacity", None, allow_none=True) is None


@pytest.mark.parametrize("comm_range", [np.nan, -1.0, [800.0, 0.0, 800.0], [800.0] * 2, 1e16])
def test_let_and_llt_refuse_a_bad_range_in_the_same_words(comm_range):
    swarm = llt_jax.standard_swarm(3, 0)
    pairs = np.array([[0, 1], [1, 2]])
    with pytest.raises(ValueError, match="^comm_range: ") as llt:
        llt_jax.lifetime_pairs(swarm, pairs, comm_range)
    with pytest.raises(ValueError, match="^comm_range: ") as let:
        let_pairs(swarm, pairs, comm_range)
    assert str(let.value) == str(llt.value)


@pytest.mark.parametrize("pairs", [[[0, 3]], [[-1, 0]], [[0, 1, 2]], [[0.0, 1.0]]])
def test_let_and_llt_refuse_bad_pairs_in_the_same_words(pairs):
    swarm = llt_jax.standard_swarm(3, 0)
    with pytest.raises(ValueError, match="^pairs: ") as llt:
        llt_jax.lifetime_pairs(swarm, np.array(pairs), 800.0)
    with pytest.raises(ValueError, match="^pairs: ") as let:
        let_pairs(swarm, np.array(pairs), 800.0)
    assert str(let.value) == str(llt.value)
