"""Two processes through jax.distributed (gloo, loopback) give the single-process links.

Bounded so that it can never hang: every process gets ``--timeout`` for start-up and
shut-down and the whole run a wall-clock deadline, after which both are killed. Skipped
only when the installed jaxlib has no gloo collectives.
"""

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import llt_jax

ROOT = Path(__file__).resolve().parent.parent
N, SEED = 3000, 1
DEADLINE = 240.0   # s for both processes (about 20 s alone on 2 cores)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_two(out):
    """Start both processes on a fresh port; (return codes, logs)."""
    # this checkout's llt_jax, whatever the interpreter has installed
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    env = dict(os.environ, LLT_JAX_CACHE="", XLA_FLAGS="", JAX_PLATFORMS="cpu", PYTHONPATH=path)
    cmd = [sys.executable, str(ROOT / "examples" / "multi_process.py"), "--processes", "2",
           "--coordinator", f"127.0.0.1:{free_port()}", "--n", str(N), "--seed", str(SEED),
           "--out", str(out), "--timeout", "60"]
    procs = [subprocess.Popen(cmd + ["--process-id", str(k)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for k in range(2)]
    end = time.monotonic() + DEADLINE
    logs = []
    try:
        for p in procs:
            try:
                logs.append(p.communicate(timeout=max(1.0, end - time.monotonic()))[0])
            except subprocess.TimeoutExpired:
                logs.append(f"killed after the {DEADLINE:.0f} s deadline")
    finally:
        for p in procs:        # never leave a process behind
            if p.poll() is None:
                p.kill()
                p.wait()
    return [p.returncode for p in procs], logs


@pytest.mark.slow   # two cold processes (~20 s alone); the fast tier runs distributed.py in one
def test_two_processes_equal_one(tmp_path):
    out = tmp_path / "links.npz"
    codes, logs = run_two(out)
    text = "\n".join(log[-3000:] for log in logs)
    if "make_gloo_tcp_collectives" in text:
        pytest.skip("this jaxlib has no gloo CPU collectives")
    if any(codes) and "address already in use" in text.lower():
        codes, logs = run_two(out)     # the free port was taken in between: once more
        text = "\n".join(log[-3000:] for log in logs)
    assert codes == [0, 0], text
    got = np.load(out)
    swarm = llt_jax.standard_swarm(N, key=SEED)
    pairs, llt, status = (np.asarray(a) for a in
                          llt_jax.lifetime_links(swarm, 800.0, 3600.0, return_status=True))
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    pairs, llt = pairs[order], llt[order]
    np.testing.assert_array_equal(got["pairs"], pairs)
    assert len(pairs) > 10_000 and np.all(got["status"] == 0) and np.all(status == 0)
    assert np.array_equal(np.isinf(got["lifetimes"]), np.isinf(llt))
    fin = np.isfinite(llt)
    # each pair's arithmetic is the same; compiled kernels may round differently
    assert np.max(np.abs(got["lifetimes"][fin] - llt[fin])) <= 1e-9
    # the run really was split: each process saw two (else each would solve everything)
    for k, log in enumerate(logs):
        assert f"(jax: process {k} of 2)" in log, log[-2000:]
