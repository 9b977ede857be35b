"""Pairs split over four (forced CPU) devices give the single-device lifetimes.

Each case runs in a child process (the device count is fixed when JAX starts); the child
shares this session's compile cache (``LLT_JAX_CACHE`` is inherited).
"""

import os
import subprocess
import sys
import textwrap

import pytest

CHECK = textwrap.dedent("""
    import sys
    import numpy as np, jax
    jax.config.update("jax_enable_x64", True)
    import llt_jax as L
    assert len(jax.devices()) == 4, jax.devices()
    n, fraction, least = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    s = L.standard_swarm(n, key=2, climb_rate=1.0, ellipse_fraction=fraction)
    # a pair with itself and two far apart pad the list unevenly over the devices
    pairs = np.concatenate([L.linked_pairs(s, 800.0), [[0, 0], [1, n - 1], [5, 6]]])
    a = np.asarray(L.lifetime_pairs_sharded(s, pairs, 800.0))
    b = np.asarray(L.lifetime_pairs(s, pairs, 800.0))
    fin = np.isfinite(b)
    assert len(pairs) > least, len(pairs)
    assert np.array_equal(np.isinf(a), np.isinf(b)) and np.array_equal(a == 0, b == 0)
    assert np.abs(a[fin] - b[fin]).max() < 1e-9 * max(1.0, b[fin].max())
    print("ok")
""")


def run_sharded(n: int, ellipse_fraction: float, least: int):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4")
    r = subprocess.run([sys.executable, "-c", CHECK, str(n), str(ellipse_fraction),
                        str(least)], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]


def test_sharded_pairs_match_single_device():
    run_sharded(120, 0.0, 300)


@pytest.mark.slow
def test_sharded_pairs_match_single_device_at_size_with_ellipses():
    run_sharded(300, 0.0, 1000)
    run_sharded(300, 1 / 3, 1000)    # a third of the UAVs on ellipses: the same per device
