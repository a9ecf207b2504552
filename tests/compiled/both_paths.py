"""A small graph run interpreted and compiled: equal recordings, the blocks that ran compiled.

`run_both(text, tmp_path, duration, tune)` writes the graph (YAML text), runs it twice from a
fresh build, once as Python and once with `Executor(graph, compile=True)`, recording every
output of every block, each run retuned by `tune` ({param path: value} at the run's middle,
so a retune reaches the compiled memory), and asserts both recordings equal bit for bit
(values and stamps). Returns the compiled executor's report per domain (`CompiledDomain`),
for checks of what ran compiled. `compiled_only`: the mark of a test that compares the two
paths (without numba, or with BLOCKFLOW_NO_NUMBA=1, there is only one).
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from blockflow.compiler.jit import COMPILED
from blockflow.graph import build_file
from blockflow.run import Executor

compiled_only = pytest.mark.skipif(not COMPILED, reason="numba off: nothing runs compiled")


def _run(path: str, duration: float, compile: bool, tune: dict | None):
    graph = build_file(path)
    executor = Executor(graph, compile=compile)
    if tune:
        reply = executor.tune(tune, at=duration / 2)
        assert not reply.refused, reply.refused
    names = [s.name for b in graph.blocks.values() for s in b.output_signals]
    for name in names:
        executor.record(name)
    result = executor.run(duration, "sim")
    assert result.error is None, result.error
    if tune:
        assert len(result.tuning) == len(tune), result.tuning
    return executor, result, names


def run_both(text: str, tmp_path, duration: float, tune: dict | None = None) -> dict:
    path = tmp_path / "graph.yaml"
    path.write_text(textwrap.dedent(text))
    _, python, names = _run(str(path), duration, False, tune)
    executor, compiled, _ = _run(str(path), duration, True, tune)
    for name in names:
        times, values = python.signal(name)
        times_c, values_c = compiled.signal(name)
        assert len(times) == len(times_c) > 0, name
        assert values.tobytes() == values_c.tobytes(), name          # nan, -0.0 included
        assert np.array_equal(python.stamps(name), compiled.stamps(name)), name
    return executor.compiled
