"""A small graph run interpreted and compiled: both recordings equal, bit for bit.

`two_runs(tmp_path, text, ...)` writes the graph, runs it once as Python and once with
`Executor(graph, compile=True)`, each on its own build, and asserts that every recorded
signal has the same times, stamps and values in both (NaN equals NaN, -0.0 is not 0.0).
`needs_numba` marks such a test: without numba (or with BLOCKFLOW_NO_NUMBA=1) nothing compiles.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import numpy as np
import pytest

from blockflow.compiler.domain import CompiledDomain
from blockflow.compiler.jit import COMPILED
from blockflow.graph import build_file
from blockflow.run import Executor, Result

needs_numba = pytest.mark.skipif(not COMPILED, reason="numba not installed or switched off")


@dataclass
class TwoRuns:
    """What the two runs gave; `compiled`, `python` and `report()` as a `CompiledDomain`'s,
    over all the compiled run's domains."""
    interpreted: Result
    domains: dict[str, CompiledDomain]
    """The compiled run's report per domain."""

    @property
    def compiled(self) -> set[str]:
        """The blocks that ran compiled."""
        return {name for domain in self.domains.values() for name in domain.compiled}

    @property
    def python(self) -> dict[str, str]:
        """Block → why it ran in Python."""
        return {name: why for domain in self.domains.values()
                for name, why in domain.python.items()}

    def report(self) -> str:
        return "\n".join(domain.report() for domain in self.domains.values())


def two_runs(tmp_path, text: str, *, whole_graph: bool = False, period: str = "1ms",
             domains: str = "", seconds: float = 0.2, record: list[str] | None = None,
             actions: dict | None = None, resets: tuple = (), reset_at: float = 0.1,
             tune: dict | None = None) -> TwoRuns:
    """`text`: the YAML of the graph's `blocks:` mapping (their default domain `control` ticks
    every `period`; `domains`: the YAML of more domains), or with `whole_graph` the whole graph.
    `record`: the outputs compared (default: every output of every block). After the tick of
    `control` at t_ns: `actions[t_ns](graph)`; after the one at `reset_at` s: the `reset` of
    each block in `resets`, then its compiled memory synced, as a safety entry action does.
    `tune` {param path: value}: retuned at the run's middle (a retune reaches the compiled
    memory)."""
    path = tmp_path / "graph.yaml"
    path.write_text(textwrap.dedent(text) if whole_graph else _graph(text, period, domains))
    actions = actions or {}
    reset_ns = int(round(reset_at * 1e9))

    def run(compile: bool):
        graph = build_file(str(path))
        executor = Executor(graph, compile=compile)
        if tune:
            reply = executor.tune(tune, at=seconds / 2)
            assert not reply.refused, reply.refused
        names = record if record is not None else \
            [signal.name for block in graph.blocks.values() for signal in block.output_signals]
        for name in names:
            executor.record(name)

        def after_tick(domain, t):
            if domain.name != "control":
                return
            if t in actions:
                actions[t](graph)
            if t == reset_ns:
                for name in resets:
                    block = graph.blocks[name]
                    block.reset()
                    for compiled_domain in executor.compiled.values():
                        compiled_domain.sync(block)

        executor.on_tick.append(after_tick)
        result = executor.run(seconds)
        assert result.error is None, f"{result.failed_block}: {result.error!r}"
        if tune:
            assert len(result.tuning) == len(tune), result.tuning
        return executor, result, names

    (_, interpreted, names), (executor, compiled, _) = run(False), run(True)
    for name in names:
        (times, values), (times_c, values_c) = interpreted.signal(name), compiled.signal(name)
        assert len(times) > 1 and np.array_equal(times, times_c), f"{name}: times"
        assert np.array_equal(interpreted.stamps(name), compiled.stamps(name)), f"{name}: stamps"
        _assert_identical(values, values_c, name)
    return TwoRuns(interpreted, executor.compiled)


def assert_compiled(ran: CompiledDomain | TwoRuns, *names: str) -> None:
    """The named blocks ran compiled (in this domain, or in any of the runs' domains)."""
    for name in names:
        assert name in ran.compiled, f"{name}: {ran.python.get(name)}\n{ran.report()}"


def _graph(blocks: str, period: str, domains: str) -> str:
    """The graph of a `blocks:` mapping, its domains `control` (the default) and `domains`."""
    lines = ["blockflow: 1", "name: kernels", "domains:",
             f"  control: {{period: {period}, default: true}}"]
    lines += ["  " + line for line in textwrap.dedent(domains).strip().splitlines()]
    lines += ["blocks:"] + ["  " + line for line in textwrap.dedent(blocks).strip().splitlines()]
    return "\n".join(lines) + "\n"


def _assert_identical(expected: np.ndarray, got: np.ndarray, name: str) -> None:
    """Bit for bit, but any NaN equals any NaN."""
    assert (expected.dtype, expected.shape) == (got.dtype, got.shape), \
        f"{name}: {expected.dtype} {expected.shape} != {got.dtype} {got.shape}"
    equal = ((expected == got) & (np.signbit(expected) == np.signbit(got))) \
        | (np.isnan(expected) & np.isnan(got))
    if not equal.all():
        at = tuple(int(i) for i in np.argwhere(~equal)[0])
        raise AssertionError(f"{name}{list(at)}: {expected[at]!r} != {got[at]!r}")
