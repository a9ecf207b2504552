"""A small graph run interpreted and compiled: every output recorded, values and stamps equal.

`both_paths(tmp_path, blocks, seconds)` writes a graph (domain `control`, 1 ms) of the given
`blocks:` text, runs it twice (interpreted, then `compile=True` on a fresh build) recording
every output of every block, asserts the recordings equal bit for bit (values and stamps) and
returns (the names of the blocks that ran compiled, the compiler's report, the interpreted
run's result).
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from blockflow.compiler import jit
from blockflow.graph import build_file
from blockflow.run import Executor

from .kernel_check import same

needs_numba = pytest.mark.skipif(not jit.COMPILED, reason="numba not installed or switched off")

HEADER = """\
blockflow: 1
name: kernels
domains:
  control: {{period: 1ms, default: true}}
  {domains}
blocks:
"""


def both_paths(tmp_path, blocks: str, seconds: float = 0.2, actions=None, domains: str = ""):
    """`actions`: {t_ns: fn(graph)} called after that tick of the domain 'control' (both
    runs alike); `domains`: more domains (YAML text)."""
    path = tmp_path / "g.yaml"
    path.write_text(HEADER.format(domains=domains)
                    + textwrap.indent(textwrap.dedent(blocks), "  "))
    results = []
    for compile in (False, True):
        graph = build_file(str(path))
        executor = Executor(graph, compile=compile)
        names = [s.name for b in graph.blocks.values() for s in b.output_signals]
        for name in names:
            executor.record(name)
        if actions:
            def on_tick(domain, t, graph=graph):
                if t in actions and domain.name == "control":
                    actions[t](graph)
            executor.on_tick.append(on_tick)
        result = executor.run(seconds)
        assert result.error is None, result.error
        results.append((executor, result, names))
    (_, plain, names), (executor, compiled, _) = results
    for name in names:
        (t0, v0), (t1, v1) = plain.signal(name), compiled.signal(name)
        assert len(t0) > 1 and np.array_equal(t0, t1), name
        same(np.asarray(v0, dtype=float), np.asarray(v1, dtype=float), where=name)
        assert np.array_equal(plain.stamps(name), compiled.stamps(name)), f"{name}: stamps"
    compiled_names = {n for c in executor.compiled.values() for n in c.compiled}
    report = "\n".join(c.report() for c in executor.compiled.values())
    return compiled_names, report, plain
