"""A small graph run interpreted and compiled: equal recorded outputs, bit for bit.

`run_both(tmp_path, blocks, seconds)` writes a one-domain graph of `blocks` (the YAML of
its `blocks:` mapping), runs it once interpreted and once with `compile=True` (each on its
own build), records every output of every block and asserts that both runs recorded the
same values and timestamps (`resets`: blocks whose `reset` action runs after the tick at
`reset_at` s, as a safety entry action runs it). It returns the compiled run's
`CompiledDomain` (its `compiled` lists the blocks that ran compiled, `python` why the others
did not). Skipped without numba (or with BLOCKFLOW_NO_NUMBA=1).
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from blockflow.compiler.jit import COMPILED
from blockflow.graph import build_file
from blockflow.run import Executor


def _run(path, seconds: float, compile: bool, resets: tuple, reset_ns: int):
    graph = build_file(str(path))
    executor = Executor(graph, compile=compile)
    names = [signal.name for block in graph.blocks.values() for signal in block.output_signals]
    for name in names:
        executor.record(name)

    def reset(domain, t):
        """The action as the safety system runs it: the block's `reset`, then its domain's
        memory synced (`Executor._sync_compiled`)."""
        if t == reset_ns:
            for name in resets:
                block = graph.blocks[name]
                block.reset()
                if domain.name in executor.compiled:
                    executor.compiled[domain.name].sync(block)

    executor.on_tick.append(reset)
    result = executor.run(seconds)
    assert result.error is None, result.error
    return names, result, executor


def run_both(tmp_path, blocks: str, seconds: float = 0.2, period: str = "1ms",
             resets: tuple = (), reset_at: float = 0.1):
    if not COMPILED:
        pytest.skip("numba not installed or BLOCKFLOW_NO_NUMBA=1: no compiled run")
    path = tmp_path / "graph.yaml"
    path.write_text("blockflow: 1\nname: kernels\ndomains:\n"
                    f"  control: {{period: {period}}}\nblocks:\n"
                    + textwrap.indent(textwrap.dedent(blocks).strip(), "  ") + "\n")
    reset_ns = int(round(reset_at * 1e9))
    names, interpreted, _ = _run(path, seconds, False, resets, reset_ns)
    _, compiled, executor = _run(path, seconds, True, resets, reset_ns)
    for name in names:
        times, expected = interpreted.signal(name)
        times_c, got = compiled.signal(name)
        assert len(times) > 0, name
        np.testing.assert_array_equal(times, times_c, err_msg=name)
        np.testing.assert_array_equal(interpreted.stamps(name), compiled.stamps(name),
                                      err_msg=f"{name} stamps")
        assert expected.shape == got.shape, name
        for a, b in zip(np.ravel(expected), np.ravel(got)):
            assert (math.isnan(a) and math.isnan(b)) or \
                (a == b and math.copysign(1, a) == math.copysign(1, b)), f"{name}: {a} != {b}"
    return executor.compiled["control"]


def assert_compiled(domain, *names: str) -> None:
    """The named blocks ran compiled (the domain's report lists them)."""
    for name in names:
        assert name in domain.compiled, f"{name}: {domain.python.get(name)}\n{domain.report()}"
