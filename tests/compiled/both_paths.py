"""A small graph run interpreted and compiled: equal recordings, the blocks that ran compiled.

`run_both(text, tmp_path, duration)` writes the graph (YAML text), runs it twice from a fresh
build, once as Python and once with `Executor(graph, compile=True)`, recording every output
of every block, and asserts both recordings equal bit for bit (values and stamps). Returns
the compiled executor's report per domain (`CompiledDomain`), for checks of what ran compiled.
"""

from __future__ import annotations

import textwrap

import numpy as np

from blockflow.graph import build_file
from blockflow.run import Executor


def _run(path: str, duration: float, compile: bool):
    graph = build_file(path)
    executor = Executor(graph, compile=compile)
    names = [s.name for b in graph.blocks.values() for s in b.output_signals]
    for name in names:
        executor.record(name)
    result = executor.run(duration, "sim")
    assert result.error is None, result.error
    return executor, result, names


def run_both(text: str, tmp_path, duration: float) -> dict:
    path = tmp_path / "graph.yaml"
    path.write_text(textwrap.dedent(text))
    _, python, names = _run(str(path), duration, compile=False)
    executor, compiled, _ = _run(str(path), duration, compile=True)
    for name in names:
        times, values = python.signal(name)
        times_c, values_c = compiled.signal(name)
        assert len(times) == len(times_c) > 0, name
        assert values.tobytes() == values_c.tobytes(), name          # nan, -0.0 included
        assert np.array_equal(python.stamps(name), compiled.stamps(name)), name
    return executor.compiled
