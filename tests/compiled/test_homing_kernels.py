"""The homing gate's and the offsets' kernels: Python path = compiled path, and both blocks in
a small graph run interpreted and compiled (with each initial mask)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.omnimobot import homing

from .kernel_check import examples, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs


@examples
@given(vectors(6, st.sampled_from([0.0, 1.0])), vectors(6))
def test_gate(mask, tau):
    same_paths(homing.gate, np.array(mask), np.array(tau), np.zeros(6))


@examples
@given(vectors(6), vectors(6))
def test_add_offsets(offsets, q):
    same_paths(homing.add_offsets, np.array(offsets), np.array(q), np.zeros(6))


@needs_numba
@pytest.mark.parametrize("initial", ["all", "none", 3])
def test_homing_and_offset_graph(tmp_path, initial):
    runs = two_runs(tmp_path, f"""
tau: {{type: noise, params: {{seed: 1, std: 2.0, shape: 6}}}}
q: {{type: noise, params: {{seed: 2, std: 2.0, shape: 6}}}}
gate: {{type: homing, params: {{initial: {initial}}}, inputs: {{tau: tau.y}}}}
offset: {{type: offset, params: {{offsets: [0.5, -0.5, 1.0, -1.0, 2.0, -2.0]}},
         inputs: {{q: q.y}}}}
""", record=["gate.tau_out", "offset.out"])
    assert_compiled(runs, "gate", "offset")
    _, gated = runs.interpreted.signal("gate.tau_out")
    assert (gated != 0.0).any(axis=0).tolist() == [initial == "all" or i == initial
                                                   for i in range(6)]


@needs_numba
def test_actions_during_a_compiled_run(tmp_path):
    """select, release, pass_all, latch and reset change the mask and the offsets in place:
    the compiled run sees them at the next tick as the interpreted one does."""
    ms = 1_000_000
    actions = {50 * ms: lambda g: g.blocks["gate"].select(2),
               100 * ms: lambda g: g.blocks["gate"].release(),
               150 * ms: lambda g: g.blocks["gate"].pass_all(),
               70 * ms: lambda g: g.blocks["offset"].latch(1),
               120 * ms: lambda g: g.blocks["offset"].reset()}
    runs = two_runs(tmp_path, """
tau: {type: noise, params: {seed: 1, std: 2.0, shape: 6}}
q: {type: noise, params: {seed: 2, std: 2.0, shape: 6}}
gate: {type: homing, inputs: {tau: tau.y}}
offset: {type: offset, inputs: {q: q.y}}
""", record=["gate.tau_out", "offset.out", "q.y"], actions=actions)
    assert_compiled(runs, "gate", "offset")
    _, gated = runs.interpreted.signal("gate.tau_out")
    assert (gated[51:100] != 0.0).any(axis=0).tolist() == [i == 2 for i in range(6)]
    assert not gated[101:150].any() and gated[151:].all()
    _, out = runs.interpreted.signal("offset.out")
    _, q = runs.interpreted.signal("q.y")
    latched = homing.SENSOR_POSITIONS[1] - q[70, 1]
    np.testing.assert_array_equal(out[71:120, 1], q[71:120, 1] + latched)
    np.testing.assert_array_equal(out[121:], q[121:])
