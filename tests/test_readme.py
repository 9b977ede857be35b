"""Every Python snippet of the README runs as written, each in a fresh process.

The snippets are taken from the README itself (```python blocks), so a snippet that
loses an import or names a function that moved fails here. The trace snippet reads
``scenario.movements.gz``: the test writes one (a small smooth-turn plan as BonnMotion)
in the snippet's working folder first. The ns-3 snippet runs only where the ``ns3`` extra
is installed.
"""

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import llt_jax

README = Path(__file__).resolve().parent.parent / "README.md"
SNIPPETS = re.findall(r"^```python\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def test_readme_has_python_snippets():
    assert len(SNIPPETS) >= 3


@pytest.mark.slow
@pytest.mark.parametrize("k", range(len(SNIPPETS)))
def test_readme_snippet_runs(k, tmp_path):
    code = SNIPPETS[k]
    if "from ns import ns" in code and importlib.util.find_spec("ns") is None:
        pytest.skip("the ns-3 snippet needs the ns3 extra")
    if "scenario.movements.gz" in code:
        plan = llt_jax.smooth_turn_plan(0, 8, 120.0, llt_jax.SmoothTurn(area=(0, 0, 800, 800)))
        llt_jax.write_trace(plan, tmp_path / "scenario.movements.gz")
    env = dict(os.environ, PYTHONPATH=str(README.parent), JAX_PLATFORMS="cpu")
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, f"README snippet {k} failed:\n{code}\n{run.stderr[-3000:]}"
