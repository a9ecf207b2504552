"""A small graph run twice, interpreted and compiled: equal recordings, the block compiled.

`same_runs(tmp_path, blocks, record, compiled=[...])` writes a graph of one 1 ms `control`
domain with the given blocks (YAML text), records `record` in both runs and asserts that
every recorded value and stamp is the same bit for bit, and that the compiled run's report
lists the blocks `compiled` as compiled. The inputs come from seeded vector noise, so the
blocks see varied values (signs, slips, states). `actions` {t_ns: fn(blocks)}: called after
the tick at t in both runs (a block's actions change its state in place, which a compiled
domain shares). Skipped without numba (or with BLOCKFLOW_NO_NUMBA=1: nothing compiles then).
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from blockflow.compiler.jit import COMPILED
from blockflow.graph import build_file
from blockflow.run import Executor

needs_numba = pytest.mark.skipif(not COMPILED, reason="numba not installed or switched off")


def run(path: str, record: list[str], compile: bool, seconds: float, actions: dict):
    executor = Executor(build_file(path), compile=compile)
    for reference in record:
        executor.record(reference)

    def act(domain, t):
        if t in actions:
            actions[t](executor.graph.blocks)

    executor.on_tick.append(act)
    result = executor.run(seconds)
    assert result.error is None, f"{result.failed_block}: {result.error!r}"
    return executor, result


def same_runs(tmp_path, blocks: str, record: list[str], compiled: list[str],
              seconds: float = 0.2, actions: dict | None = None):
    path = tmp_path / "graph.yaml"
    path.write_text("blockflow: 1\nname: kernel-check\ndomains:\n  control: {period: 1ms}\n"
                    "blocks:\n" + textwrap.indent(textwrap.dedent(blocks), "  "))
    _, python = run(str(path), record, False, seconds, actions or {})
    executor, fast = run(str(path), record, True, seconds, actions or {})
    report = executor.compiled["control"]
    for name in compiled:
        assert name in report.compiled, report.report()
    for reference in record:
        (t1, v1), (t2, v2) = python.signal(reference), fast.signal(reference)
        assert len(t1) == len(t2) > 0
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(python.stamps(reference), fast.stamps(reference))
        assert v1.tobytes() == v2.tobytes(), f"{reference}: the two runs differ"
    return python
