"""Two processes through jax.distributed (gloo, loopback) give the single-process links."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np

import llt_jax

ROOT = Path(__file__).resolve().parent.parent
N, SEED = 3000, 1


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_equal_one(tmp_path):
    out = tmp_path / "links.npz"
    port = free_port()
    env = dict(os.environ, LLT_JAX_CACHE="", XLA_FLAGS="")
    cmd = [sys.executable, str(ROOT / "examples" / "multi_process.py"), "--processes", "2",
           "--coordinator", f"127.0.0.1:{port}", "--n", str(N), "--seed", str(SEED),
           "--out", str(out), "--timeout", "60"]
    procs = [subprocess.Popen(cmd + ["--process-id", str(k)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for k in range(2)]
    logs = []
    try:
        for p in procs:
            logs.append(p.communicate(timeout=150)[0])
    finally:
        for p in procs:        # never leave a process behind
            if p.poll() is None:
                p.kill()
                p.wait()
    assert all(p.returncode == 0 for p in procs), "\n".join(x[-2000:] for x in logs)
    got = np.load(out)
    swarm = llt_jax.standard_swarm(N, key=SEED)
    pairs, llt, status = (np.asarray(a) for a in
                          llt_jax.lifetime_links(swarm, 800.0, 3600.0, return_status=True))
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    pairs, llt = pairs[order], llt[order]
    np.testing.assert_array_equal(got["pairs"], pairs)
    assert len(pairs) > 10_000 and np.all(got["status"] == 0)
    assert np.array_equal(np.isinf(got["lifetimes"]), np.isinf(llt))
    fin = np.isfinite(llt)
    # each pair's arithmetic is the same; compiled kernels may round differently
    assert np.max(np.abs(got["lifetimes"][fin] - llt[fin])) <= 1e-9
