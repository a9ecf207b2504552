"""When numba is loaded: not to build or validate a graph (~1 s of `blockflow validate`
otherwise), but before the first tick of a run whose blocks call compiled kernels from
Python (the plants), and by then the Python blocks' own compiled kernels are made too."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from blockflow.compiler.jit import COMPILED

REPO = Path(__file__).resolve().parents[2]
needs_numba = pytest.mark.skipif(not COMPILED, reason="numba is not installed")


def _python(code: str) -> str:
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


@pytest.mark.parametrize("graph", ["sim", "omnimobot"])
def test_validate_loads_no_numba(graph):
    out = _python("import sys\nfrom blockflow.cli import main\n"
                  f"status = main(['validate', 'graphs/{graph}.yaml'])\n"
                  "print(status, 'numba' in sys.modules)")
    assert out.splitlines()[-1] == "0 False"


@needs_numba
def test_a_run_loads_numba_and_the_blocks_kernels_before_its_first_tick():
    out = _python(
        "from blockflow.graph import build_file\nfrom blockflow.run import Executor\n"
        "from blockflow.compiler import jit\n"
        "graph = build_file('graphs/sim.yaml')\n"
        "board = graph.blocks['board']\n"
        "transition = graph.blocks['control.avoidance.obstacles']\n"
        "seen = []\n"
        "ex = Executor(graph)\n"
        "ex.on_start.append(lambda clock, t: seen.append((jit._numba is not None,\n"
        "    board._hall_counts.__name__, transition._carry.__name__)))\n"
        "print(jit._numba is not None)\n"
        "ex.run(0.002)\n"
        "print(*seen[0])")
    built, started = out.splitlines()[-2:]
    assert built == "False"                          # the build loaded nothing
    loaded, board, transition = started.split()
    assert loaded == "True"
    assert "first_call" not in board and "first_call" not in transition


@needs_numba
@pytest.mark.parametrize("compile", [False, True])
def test_the_plants_kernels_are_loaded_before_the_first_tick_and_none_in_the_ticks(compile):
    """The blocks that call their kernels compiled from Python (the plants, the clearance):
    each kernel's machine code is there when the run starts, and no tick loads another
    (loading them from the cache took 240 ms of the first tick of a wall-clock run). In a
    compiled run they tick inside the segments."""
    out = _python(
        "import json\nfrom blockflow.graph import build_file\n"
        "from blockflow.run import Executor\nfrom blockflow.compiler import contract\n"
        "graph = build_file('graphs/sim.yaml')\n"
        "fns = [d.fn for b in graph.blocks.values() if b.calls_compiled_kernels\n"
        "       for d in contract.kernels_of(b).values()]\n"
        "loaded = lambda: [len(f.compiled.overloads) for f in fns]\n"
        "seen = []\n"
        f"ex = Executor(graph, compile={compile})\n"
        "ex.on_start.append(lambda clock, t: seen.append(loaded()))\n"
        "ex.run(0.05)\n"
        "print(json.dumps([seen[0], loaded()]))")
    at_start, at_end = json.loads(out.splitlines()[-1])
    assert len(at_start) == 5                 # robot and rod: step, update; the clearance
    assert at_start == at_end
    if not compile:
        assert all(at_start)


def _assign_middle(y, u):
    y[1:3] = u


@needs_numba
def test_a_compiled_slice_assignment_still_refuses_another_size():
    """numba loaded by blockflow (`jit._slice_assignment_errors_unformatted`) compiles the
    size check of `y[a:b] = u` with a constant message: it still copies, and still refuses
    an input of another size (instead of writing past the slice)."""
    from blockflow.compiler import jit
    assign = jit.load_numba().njit(_assign_middle)
    y = np.zeros(4)
    assign(y, np.array([1.0, 2.0]))
    assert y.tolist() == [0.0, 1.0, 2.0, 0.0]
    with pytest.raises(ValueError, match="cannot assign slice from input of different size"):
        assign(y, np.ones(3))
    assert y.tolist() == [0.0, 1.0, 2.0, 0.0]
