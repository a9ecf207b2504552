"""Generated source → machine code (blockflow/compiler/machine.py): the functions of a module
not in the cache yet are compiled by worker processes side by side, and then load."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from blockflow.compiler.jit import COMPILED

REPO = Path(__file__).resolve().parents[2]

SCRIPT = r"""
import json, os
from blockflow.compiler import jit
from blockflow.compiler.machine import compile_side_by_side, machine_code, segment_signature
import numpy as np
numba = jit.load_numba()
source = "def segment0(m, t):\n    m[0] = t\n\n\ndef segment1(m, t):\n    m[1] = 2.0 * t\n"
module = jit.generated_module("domain", source)
functions = [(module, "segment0"), (module, "segment1")]
first = [name for _, name in compile_side_by_side(numba, functions)]
loaded = [machine_code(numba, module, name, segment_signature(numba))[1] for _, name in functions]
m = np.zeros(2)
for _, name in functions:
    machine_code(numba, module, name, segment_signature(numba))[0](m, 3)
print(json.dumps({"first": first, "loaded": loaded, "m": m.tolist(),
                  "again": [n for _, n in compile_side_by_side(numba, functions)]}))
"""


@pytest.mark.skipif(not COMPILED, reason="numba is not installed")
@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="one core: no workers")
def test_functions_not_cached_are_compiled_by_workers_side_by_side_then_load(tmp_path):
    env = dict(os.environ, BLOCKFLOW_CACHE=str(tmp_path))
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", SCRIPT], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["first"] == ["segment0", "segment1"]    # both missing: two workers compiled
    assert out["loaded"] == [True, True]    # this process found both in the cache they wrote
    assert out["m"] == [3.0, 6.0]
    assert out["again"] == []                          # nothing missing any more
