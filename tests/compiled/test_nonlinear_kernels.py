"""The nonlinear blocks' kernels (and the tables'): Python path = compiled path (hypothesis,
any floats, nan/inf/-0.0 included), and small graphs of every nonlinear block but expression,
scalar and vector, run compiled and interpreted with equal outputs. expression stays Python
(its formula is a Python function made at build time)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.core import nonlinear as nl
from blockflow.blocks.core import tables
from blockflow.blocks.core.tables import CLIP, EXTEND

from .kernel_check import FLOATS, STAMPS, examples, finite, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

SHAPE = (2, 3)
"""The vector kernels run on a matrix (their loops are over the flattened elements)."""


def matrix(values):
    return np.array(values, dtype=float).reshape(SHAPE)


SIX = vectors(6)


@examples
@given(FLOATS, FLOATS, FLOATS, SIX)
def test_dead_zone(u, lower, upper, us):
    same_paths(nl.dead_zone_value, u, lower, upper)
    same_paths(nl.dead_zone_vector, matrix(us), lower, upper, np.zeros(SHAPE))


@examples
@given(FLOATS, FLOATS, SIX)
def test_quantize(u, interval, us):
    same_paths(nl.quantize_value, u, interval)
    same_paths(nl.quantize_vector, matrix(us), interval, np.zeros(SHAPE))


def test_quantize_keeps_whole_and_nonfinite_quotients():
    for u in (2.0 ** 60, -(2.0 ** 53) - 2.0, np.inf, -np.inf):
        assert nl.quantize_value(u, 1.0) == nl.quantize_value.compiled(u, 1.0) == u
    assert np.isnan(nl.quantize_value(np.nan, 0.5)) and np.isnan(nl.quantize_value(1.0, np.nan))
    assert (nl.quantize_value(0.25, 0.5), nl.quantize_value(-0.25, 0.5)) == (0.5, 0.0)  # halves up


@examples
@given(FLOATS, FLOATS, FLOATS, SIX, SIX)
def test_backlash(u, y, width, us, ys):
    same_paths(nl.backlash_value, u, y, width)
    same_paths(nl.backlash_step, u, [y], width)
    same_paths(nl.backlash_vector, matrix(us), ys, width, np.zeros(SHAPE))


@examples
@given(FLOATS, st.sampled_from([0.0, 1.0]), FLOATS, FLOATS, FLOATS, FLOATS, SIX,
       vectors(6, st.sampled_from([0.0, 1.0])))
def test_relay(u, state, on, off, on_value, off_value, us, states):
    same_paths(nl.relay_state, u, on, off, state)
    same_paths(nl.relay_step, u, [state], on, off, on_value, off_value)
    same_paths(nl.relay_vector, matrix(us), states, on, off, on_value, off_value,
               np.zeros(SHAPE))


def increasing(n_min=2, n_max=6):
    return st.lists(finite(), min_size=n_min, max_size=n_max, unique=True).map(sorted)


@examples
@given(increasing(), st.data(), FLOATS, st.sampled_from([CLIP, EXTEND]), SIX)
def test_lookup(xs, data, u, extrapolation, us):
    table = data.draw(vectors(len(xs)))
    same_paths(nl.lookup_value, xs, table, extrapolation, u)
    same_paths(nl.lookup_vector, xs, table, extrapolation, matrix(us), np.zeros(SHAPE))


@examples
@given(increasing(), increasing(), st.data(), FLOATS, FLOATS, st.sampled_from([CLIP, EXTEND]))
def test_interp2(xs, ys, data, x, y, extrapolation):
    table = data.draw(vectors(len(xs) * len(ys)))
    same_paths(tables.interp2, xs, ys, table, x, y, extrapolation)




@examples
@given(st.integers(0, 4), st.integers(1, 5), FLOATS, STAMPS, FLOATS, STAMPS, SIX, SIX)
def test_hold(count, n, u, u_stamp, y, y_stamp, us, ys):
    count %= n
    same_paths(nl.hold_value, [count], n, u, u_stamp, y, y_stamp)
    same_paths(nl.hold_vector, [count], n, matrix(us), u_stamp, matrix(ys), y_stamp)


@examples
@given(st.integers(1, 5), st.data(), FLOATS, SIX)
def test_moving_average(window, data, u, us):
    filled = data.draw(st.integers(0, window))
    row = data.draw(st.integers(0, window - 1))
    state = [float(filled), float(row)]
    same_paths(nl.moving_average_advance, list(state), window)
    same_paths(nl.moving_average_tick, data.draw(vectors(window)), list(state), window, u)
    same_paths(nl.moving_average_vector, data.draw(vectors(6 * window)), list(state), window,
               matrix(us), np.zeros(SHAPE))


@examples
@given(st.booleans(), st.lists(FLOATS, min_size=2, max_size=4))
def test_extreme_value(largest, u):
    got = same_paths(nl.extreme_value, largest, *u)
    if any(np.isnan(u)):
        assert np.isnan(got)
    else:
        assert got == (max(u) if largest else min(u))


@examples
@given(st.booleans(), st.lists(SIX, min_size=2, max_size=4))
def test_extreme_vector(largest, u):
    same_paths(nl.extreme_vector, largest, np.zeros(SHAPE), *(matrix(v) for v in u))


@examples
@given(FLOATS, SIX)
def test_abs(u, us):
    same_paths(nl.abs_value, u)
    same_paths(nl.abs_vector, matrix(us), np.zeros(SHAPE))


# ---- graphs -----------------------------------------------------------------------------

@needs_numba
def test_nonlinear_blocks_run_compiled_as_interpreted(tmp_path):
    runs = two_runs(tmp_path, """
        u: {type: sine, params: {frequency: 9.0, amplitude: 2.0}}
        w: {type: chirp, params: {f0: 3.0, f1: 20.0, duration: 0.2, offset: -0.3}}
        uv: {type: mux, params: {sizes: [1, 1]}, inputs: {u0: u.y, u1: w.y}}
        dead: {type: dead_zone, params: {lower: -0.5, upper: 1.0}, inputs: {u: u.y}}
        dead_v: {type: dead_zone, params: {lower: -0.5, upper: 1.0}, inputs: {u: uv.y}}
        quant: {type: quantizer, params: {interval: 0.25}, inputs: {u: u.y}}
        quant_v: {type: quantizer, params: {interval: 0.25}, inputs: {u: uv.y}}
        play: {type: backlash, params: {width: 0.4, initial: 0.1}, inputs: {u: u.y}}
        play_v: {type: backlash, params: {width: 0.4}, inputs: {u: uv.y}}
        relay: {type: relay, params: {on: 0.5, off: -0.5, on_value: 2, off_value: -1},
                inputs: {u: u.y}}
        relay_v: {type: relay, params: {on: 0.5, off: -0.5, initial: "on"}, inputs: {u: uv.y}}
        table: {type: lookup_table, params: {breakpoints: [-1, 0, 1], values: [2, 0, 1],
                extrapolation: linear}, inputs: {u: u.y}}
        table_v: {type: lookup_table, params: {breakpoints: [-1, 0, 1], values: [2, 0, 1]},
                  inputs: {u: uv.y}}
        table_2d: {type: lookup_table_2d, params: {rows: [-1, 1], columns: [0, 1, 2],
                   table: [[0, 1, 2], [3, 4, 6]]}, inputs: {u: u.y, v: w.y}}
        hold: {type: zero_order_hold, params: {period: 3ms}, inputs: {u: u.y}}
        hold_v: {type: zero_order_hold, params: {period: 5ms}, inputs: {u: uv.y}}
        mean: {type: moving_average, params: {window: 4}, inputs: {u: u.y}}
        mean_v: {type: moving_average, params: {window: 3}, inputs: {u: uv.y}}
        low: {type: min, params: {n: 3}, inputs: {u0: u.y, u1: w.y, u2: dead.y}}
        high_v: {type: max, inputs: {u0: uv.y, u1: dead_v.y}}
        size: {type: abs, inputs: {u: u.y}}
        size_v: {type: abs, inputs: {u: uv.y}}
    """, seconds=0.2, resets=("play", "play_v", "relay", "relay_v", "hold_v", "mean",
                              "mean_v"), reset_at=0.093)
    assert_compiled(runs, "dead", "dead_v", "quant", "quant_v", "play", "play_v", "relay",
                    "relay_v", "table", "table_v", "table_2d", "hold", "hold_v", "mean",
                    "mean_v", "low", "high_v", "size", "size_v")


@needs_numba
def test_expression_stays_python(tmp_path):
    runs = two_runs(tmp_path, """
        u: {type: sine, params: {frequency: 9.0}}
        f: {type: expression, params: {formula: "k * u * u", constants: {k: 3.0}},
            inputs: {u: u.y}}
        g: {type: abs, inputs: {u: f.y}}
    """, seconds=0.05)
    assert "f" in runs.python
    assert_compiled(runs, "u", "g")
