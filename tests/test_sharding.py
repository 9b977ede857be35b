"""Pairs split over four (forced CPU) devices give the single-device lifetimes."""

import os
import subprocess
import sys
import textwrap


def test_sharded_pairs_match_single_device():
    code = textwrap.dedent("""
        import numpy as np, jax
        jax.config.update("jax_enable_x64", True)
        import llt_jax as L
        assert len(jax.devices()) == 4, jax.devices()
        s = L.standard_swarm(300, key=2, climb_rate=1.0)
        pairs = np.concatenate([L.linked_pairs(s, 800.0), [[0, 0], [1, 299], [5, 6]]])
        a = np.asarray(L.lifetime_pairs_sharded(s, pairs, 800.0))
        b = np.asarray(L.lifetime_pairs(s, pairs, 800.0))
        fin = np.isfinite(b)
        assert len(pairs) > 1000 and np.isinf(a[-3])
        assert np.array_equal(np.isinf(a), np.isinf(b)) and np.array_equal(a == 0, b == 0)
        assert np.abs(a[fin] - b[fin]).max() < 1e-9
        # a third of the UAVs on ellipses: the same per device
        m = L.standard_swarm(300, key=2, climb_rate=1.0, ellipse_fraction=1 / 3)
        pairs = L.linked_pairs(m, 800.0)
        a = np.asarray(L.lifetime_pairs_sharded(m, pairs, 800.0))
        b = np.asarray(L.lifetime_pairs(m, pairs, 800.0))
        fin = np.isfinite(b)
        assert len(pairs) > 1000 and np.array_equal(np.isinf(a), np.isinf(b))
        assert np.abs(a[fin] - b[fin]).max() < 1e-9 * max(1.0, b[fin].max())
        print("ok")
    """)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               LLT_JAX_CACHE="")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]
