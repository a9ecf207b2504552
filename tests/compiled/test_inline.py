"""One-expression kernels run in place in the interpreted tick (blockflow/compiler/inline.py,
`tickcode.straight_line`): the same numbers as calling them, and a failure still names its block."""

from __future__ import annotations

import math
import sys
import textwrap
from pathlib import Path

import numpy as np

from blockflow.blocks.core.math import gain, quotient, signed_sum
from blockflow.compiler.inline import inlined
from blockflow.graph import build_file
from blockflow.run import simulate
from blockflow.tickcode import straight_line

ROOT = Path(__file__).resolve().parents[2]
CHAIN = ROOT / "graphs" / "bench" / "chain50.yaml"


def sine(u):
    return math.sin(u)


def with_default(u, k=2.0):
    return k * u


def listed(u):
    return [u * i for i in range(3)]


def reads_r(u):
    return r * u  # noqa: F821  (the name a generated step uses for its results)


def test_a_one_expression_kernel_becomes_its_expression_over_the_arguments():
    assert inlined(gain, ["self._k", "s_u.value"], set()) == ("(self._k * s_u.value)", {})
    expression, names = inlined(sine, ["s_u.value"], set())
    assert expression == "(math.sin(s_u.value))" and names == {"math": math}


def test_kernels_that_are_not_one_plain_expression_are_called():
    assert inlined(quotient, ["s_a.value", "s_b.value"], set()) is None   # an if, two returns
    assert inlined(signed_sum, ["self._negate", "s_u0.value"], set()) is None   # *u
    assert inlined(with_default, ["s_u.value"], set()) is None
    assert inlined(listed, ["s_u.value"], set()) is None                 # a comprehension
    assert inlined(reads_r, ["s_u.value"], {"r"}) is None                 # a name of the step


def test_the_tick_runs_them_in_place_with_the_values_of_calling_them():
    inlined_graph, called_graph = build_file(str(CHAIN)), build_file(str(CHAIN))
    tick = straight_line(inlined_graph.domains["control"].calls)
    called = called_graph.domains["control"].calls
    steps = [c for c in tick.calls if getattr(c, "body", None) is not None]
    assert len(steps) == 50                                   # the fifty gains
    assert not {id(s) for s in steps} & {id(d) for d in tick.__defaults__}   # none called
    for t in range(0, 5_000_000, 1_000_000):
        tick(t)
        for call in called:
            call(t)
    for name, block in inlined_graph.blocks.items():
        for mine, theirs in zip(block.output_signals, called_graph.blocks[name].output_signals):
            assert np.asarray(mine.value).tobytes() == np.asarray(theirs.value).tobytes()
            assert mine.timestamp == theirs.timestamp


def test_a_kernel_that_raises_in_place_is_named_and_the_run_keeps_what_it_recorded(tmp_path):
    sys.path.insert(0, str(Path(__file__).parents[1]))
    import failing_block  # noqa: F401  (registers 'reciprocal', one expression: 1.0 / u)
    graph = tmp_path / "g.yaml"
    graph.write_text(textwrap.dedent("""
        blockflow: 1
        domains: {control: {period: 1ms}}
        blocks:
          switch: {type: step, params: {time: 5ms, before: 1.0, after: 0.0}}
          before: {type: gain, params: {k: 2.0}, inputs: {u: switch.y}}
          inverse: {type: reciprocal, inputs: {u: before.y}}
          after: {type: gain, params: {k: 3.0}, inputs: {u: inverse.y}}
    """))
    result = simulate(str(graph), 1.0, record=["after.y"])
    assert isinstance(result.error, ZeroDivisionError)
    assert result.failed_block == "inverse"
    assert result.stats["control"]["ticks"] == 5              # 1 / 0 in the tick at 5 ms
    np.testing.assert_array_equal(result.recorders["after.y"].values, [1.5] * 5)
