"""dead_zone, quantizer, backlash, relay, lookup_table(_2d), zero_order_hold, moving_average,
min, max, abs, expression: values against hand computation; bad params refused; kernels
compiled equal to their Python path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockflow.block import make
from blockflow.blocks.core import nonlinear, tables
from blockflow.compiler.jit import COMPILED

MS = 1_000_000


def outputs(block, inputs, sequence, port="u"):
    out = []
    for k, value in enumerate(sequence):
        inputs[port].value = value if np.ndim(value) == 0 else np.asarray(value, float)
        block.step(k * MS)
        out.append(block.y.value if np.ndim(block.y.value) == 0 else block.y.value.tolist())
    return out


def test_dead_zone():
    block, inputs = make("dead_zone", {"lower": -1, "upper": 0.5})
    assert outputs(block, inputs, [-3, -1, 0, 0.5, 2]) == [-2, 0, 0, 0, 1.5]
    block, inputs = make("dead_zone", {"lower": -1, "upper": 0.5}, u=[0, 0])
    assert outputs(block, inputs, [[-3, 2]]) == [[-2, 1.5]]


def test_quantizer_rounds_to_the_nearest_multiple():
    block, inputs = make("quantizer", {"interval": 0.5})
    assert outputs(block, inputs, [0.2, 0.25, 0.74, -0.26, -0.25, 3.0]) == \
        [0.0, 0.5, 0.5, -0.5, 0.0, 3.0]


def test_backlash_by_hand():
    """width 1: the output follows once the input crosses an end of the gap."""
    block, inputs = make("backlash", {"width": 1.0})
    assert outputs(block, inputs, [0.3, 0.8, 1.5, 1.2, 0.6, 0.2, 1.0]) == \
        pytest.approx([0.0, 0.3, 1.0, 1.0, 1.0, 0.7, 0.7], abs=1e-15)
    block.reset()
    assert outputs(block, inputs, [0.4]) == [0.0]


def test_backlash_per_element():
    block, inputs = make("backlash", {"width": 2.0, "initial": 1.0}, u=[0, 0])
    assert outputs(block, inputs, [[3.0, -2.0], [2.5, 0.0]]) == [[2.0, -1.0], [2.0, -1.0]]


def test_relay_hysteresis():
    block, inputs = make("relay", {"on": 1.0, "off": -1.0, "on_value": 5, "off_value": -5})
    assert outputs(block, inputs, [0, 1, 0, -0.9, -1, 0, 0.99]) == [-5, 5, 5, 5, -5, -5, -5]
    block, inputs = make("relay", {"on": 1.0, "off": -1.0, "initial": "on"})
    assert outputs(block, inputs, [0.0]) == [1.0]


def test_lookup_table_clip_and_linear_extrapolation():
    params = {"breakpoints": [0, 1, 3], "values": [0, 2, 3]}
    block, inputs = make("lookup_table", params)
    assert outputs(block, inputs, [-1, 0, 0.5, 1, 2, 3, 5]) == [0, 0, 1, 2, 2.5, 3, 3]
    block, inputs = make("lookup_table", {**params, "extrapolation": "linear"})
    assert outputs(block, inputs, [-1, 5]) == [-2, 4]


def test_lookup_table_2d_bilinear():
    """table[i][j] = rows[i] + 10 columns[j] is bilinear: interpolation gives it exactly."""
    rows, columns = [0.0, 1.0, 2.0], [0.0, 2.0]
    table = [[r + 10 * c for c in columns] for r in rows]
    block, inputs = make("lookup_table_2d", {"rows": rows, "columns": columns, "table": table})
    for u, v in [(0.5, 1.0), (1.25, 0.5), (2.0, 2.0)]:
        inputs["u"].value, inputs["v"].value = u, v
        block.step(0)
        assert block.y.value == pytest.approx(u + 10 * v, abs=1e-14)
    inputs["u"].value, inputs["v"].value = 5.0, -1.0          # clipped to (2, 0)
    block.step(0)
    assert block.y.value == 2.0
    block, inputs = make("lookup_table_2d", {"rows": rows, "columns": columns, "table": table,
                                             "extrapolation": "linear"})
    inputs["u"].value, inputs["v"].value = 5.0, -1.0
    block.step(0)
    assert block.y.value == pytest.approx(5.0 - 10.0, abs=1e-14)


def test_zero_order_hold_samples_every_n_ticks_and_keeps_the_stamp():
    block, inputs = make("zero_order_hold", {"period": "3ms"}, dt=0.001)
    got, stamps = [], []
    for k in range(7):
        inputs["u"].value, inputs["u"].timestamp = float(k), k * MS - 100
        block.step(k * MS)
        got.append(block.y.value)
        stamps.append(block.y.timestamp)
    assert got == [0, 0, 0, 3, 3, 3, 6]
    assert stamps == [-100, -100, -100, 3 * MS - 100, 3 * MS - 100, 3 * MS - 100, 6 * MS - 100]


def test_zero_order_hold_refuses_a_period_that_is_not_a_multiple():
    with pytest.raises(ValueError, match="whole multiple"):
        make("zero_order_hold", {"period": "2.5ms"}, dt=0.001)


def test_moving_average_by_hand():
    block, inputs = make("moving_average", {"window": 3})
    assert outputs(block, inputs, [3, 6, 9, 12, 0]) == [3, 4.5, 6, 9, 7]
    block.reset()
    assert outputs(block, inputs, [1]) == [1]
    block, inputs = make("moving_average", {"window": 2}, u=[0, 0])
    assert outputs(block, inputs, [[1, 10], [3, 20], [5, 0]]) == [[1, 10], [2, 15], [4, 10]]


def test_min_max_abs():
    low, low_in = make("min", {"n": 3})
    high, high_in = make("max")
    for name, value in zip(("u0", "u1", "u2"), (2.0, -1.0, 0.5)):
        low_in[name].value = value
        if name in high_in:
            high_in[name].value = value
    low.step(0)
    high.step(0)
    assert (low.y.value, high.y.value) == (-1.0, 2.0)
    vec, vec_in = make("max", u0=[1, 5], u1=[3, 2])
    vec.step(0)
    assert vec.y.value.tolist() == [3, 5]
    block, inputs = make("abs", u=[-1.5, 2, -0.0])
    block.step(0)
    assert block.y.value.tolist() == [1.5, 2, 0.0]
    block, inputs = make("abs")
    assert outputs(block, inputs, [-3.0]) == [3.0]


def test_expression_of_named_inputs_and_constants():
    block, inputs = make("expression", {"formula": "k * sin(angle) + max(v, 0) - pi",
                                        "constants": {"k": 2.0}})
    assert sorted(inputs) == ["angle", "v"]
    inputs["angle"].value, inputs["v"].value = math.pi / 2, -3.0
    block.step(0)
    assert block.y.value == 2.0 - math.pi
    block, inputs = make("expression", {"formula": "1 if a > b else 0"})
    inputs["a"].value, inputs["b"].value = 2.0, 1.0
    block.step(0)
    assert block.y.value == 1.0 and isinstance(block.y.value, float)


@pytest.mark.parametrize("type_name, params, message", [
    ("dead_zone", {"lower": 1, "upper": 0}, "exceeds"),
    ("quantizer", {"interval": 0}, "greater than 0"),
    ("backlash", {"width": -1}, "greater than or equal"),
    ("relay", {"on": -1, "off": 1}, "exceeds on"),
    ("lookup_table", {"breakpoints": [0, 0], "values": [1, 2]}, "strictly increasing"),
    ("lookup_table", {"breakpoints": [0, 1], "values": [1]}, "values has 1"),
    ("lookup_table", {"breakpoints": [0, 1], "values": [1, 2], "extrapolation": "cubic"},
     "clip"),
    ("lookup_table_2d", {"rows": [0, 1], "columns": [0, 1], "table": [[1, 2]]}, "2 rows"),
    ("moving_average", {"window": 0}, "greater than or equal"),
    ("min", {"n": 1}, "greater than or equal"),
    ("expression", {"formula": "u.x + 1"}, "may not contain"),
    ("expression", {"formula": "open('f')"}, "not allowed"),
    ("expression", {"formula": ""}, "empty"),
])
def test_bad_params_are_refused(type_name, params, message):
    with pytest.raises(ValidationError, match=message):
        make(type_name, params)


def test_the_kernels_compiled_equal_their_python_path():
    if not COMPILED:
        pytest.skip("numba not installed or BLOCKFLOW_NO_NUMBA=1")
    rng = np.random.default_rng(4)
    xs, table = [0.0, 1.0, 3.0, 4.0], [0.0, 2.0, 3.0, -1.0]
    xs2, ys2 = [0.0, 1.0, 2.0], [0.0, 0.5]
    table2 = rng.normal(size=6).tolist()
    for u in rng.uniform(-3, 6, 40):
        for fn, args in [(nonlinear.dead_zone_value, (u, -1.0, 0.5)),
                         (nonlinear.quantize_value, (u, 0.3)),
                         (nonlinear.backlash_value, (u, 0.2, 1.0)),
                         (nonlinear.relay_state, (u, 1.0, -1.0, 0.0))]:
            assert fn(*args) == fn.compiled(*args), fn.__name__
        for mode in (0, 1):
            for extrapolation in (0, 1):
                assert tables.interp1(xs, table, 1, 0, u, mode, extrapolation) == \
                    tables.interp1.compiled(np.array(xs), np.array(table), 1, 0, u, mode,
                                            extrapolation)
            assert tables.interp2(xs2, ys2, table2, u, u / 4, mode) == \
                tables.interp2.compiled(np.array(xs2), np.array(ys2), np.array(table2), u,
                                        u / 4, mode)
    buffer, state = [0.0] * 6, [0.0, 0.0]
    buffer_c = np.zeros(6)
    for u in rng.normal(size=4):
        assert nonlinear.moving_average_step(buffer, state, 1, 2, u) == \
            nonlinear.moving_average_step.compiled(buffer_c, np.array(state), 1, 2, u)
        state = [min(state[0] + 1, 3), (state[1] + 1) % 3]
