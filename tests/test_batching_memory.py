"""reuse_freed_memory: after it, megabyte temporaries reuse freed memory instead of
page-faulting fresh pages each time (glibc; counted by the kernel in a fresh process)."""

import platform
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import resource, sys
    import numpy as np
    from llt_jax.batching import reuse_freed_memory
    if sys.argv[1] == "on":
        reuse_freed_memory()
    def faults():
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    def temporaries():                  # 8 MiB each, made and dropped
        a = np.ones(1 << 20)
        b = a * 2.0
        c = b + a
        del a, b, c
    temporaries()                       # the first touch of the memory faults anyway
    f0 = faults()
    for _ in range(20):
        temporaries()
    print(faults() - f0)
""")


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
                    reason="glibc's dynamic mmap threshold")
def test_temporaries_reuse_memory_after_reuse_freed_memory():
    def faults(mode):
        out = subprocess.run([sys.executable, "-c", SCRIPT, mode], capture_output=True,
                             text=True, check=True)
        return int(out.stdout.split()[-1])
    off, on = faults("off"), faults("on")
    pages = 20 * 3 * (8 << 20) // 4096                  # every temporary on fresh pages
    assert off > pages // 8, off          # without: glibc trims its heap, faults again
    assert on < pages // 100, (on, off)   # with: a few at most
