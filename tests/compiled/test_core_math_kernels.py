"""gain, sum, product, saturation: their kernels' Python path = compiled path on any floats, and
each block in a graph run compiled as interpreted."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.core.math import gain, gain_elementwise, product, product_array, quotient, saturate, \
    saturate_array, saturate_each, signed_sum, signed_sum_array

from .kernel_check import FLOATS, examples, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

signs = st.lists(st.booleans(), min_size=1, max_size=4)


@examples
@given(signs, st.data())
def test_signed_sum(negate, data):
    terms = data.draw(vectors(len(negate)))
    same_paths(signed_sum, negate, *terms)


@examples
@given(signs, st.data())
def test_signed_sum_array(negate, data):
    terms = [np.array(data.draw(vectors(3))) for _ in negate]
    with np.errstate(all="ignore"):
        same_paths(signed_sum_array, negate, np.zeros(3), *terms)


@examples
@given(FLOATS, FLOATS)
def test_quotient(a, b):
    same_paths(quotient, a, b)
    if b != 0.0 or math.isnan(b):
        assert same_or_nan(quotient(a, b), a / b)


def same_or_nan(x, y):
    return x == y or (math.isnan(x) and math.isnan(y))


def test_quotient_by_zero_is_ieee():
    assert quotient(1.0, 0.0) == math.inf and quotient(1.0, -0.0) == -math.inf
    assert quotient(-2.0, 0.0) == -math.inf and math.isnan(quotient(0.0, 0.0))
    assert math.isnan(quotient(math.nan, 0.0))


@examples
@given(signs, st.data())
def test_product(divide, data):
    factors = data.draw(vectors(len(divide)))
    same_paths(product, divide, *factors)


@examples
@given(signs, st.data())
def test_product_array(divide, data):
    factors = [np.array(data.draw(vectors(3))) for _ in divide]
    with np.errstate(all="ignore"):
        same_paths(product_array, divide, np.zeros(3), *factors)


limits = st.tuples(FLOATS, FLOATS).filter(lambda p: not (p[0] > p[1]))


@examples
@given(limits, FLOATS)
def test_saturate(bounds, u):
    same_paths(saturate, *bounds, u)


@examples
@given(st.lists(limits, min_size=3, max_size=3), vectors(3))
def test_saturate_array(bounds, u):
    lower, upper = [b[0] for b in bounds], [b[1] for b in bounds]
    y = same_paths(saturate_array, lower, upper, u, np.zeros(3))
    assert y is None


@examples
@given(st.lists(limits, min_size=6, max_size=6), vectors(6), st.sampled_from([(6,), (2, 3)]))
def test_saturate_each(bounds, u, shape):
    lower, upper = [np.reshape([b[i] for b in bounds], shape) for i in (0, 1)]
    same_paths(saturate_each, lower, upper, np.reshape(u, shape), np.zeros(shape))


MATRIX = """\
c: {type: constant, params: {value: [[1.0, -2.0, 0.5], [3.0, 0.0, -0.7]]}}
it: {type: integrator, params: {shape: [2, 3], lower: -0.004, upper: 0.01}, inputs: {u: c.y}}
rl: {type: rate_limiter, params: {rising: 10.0, falling: 5.0, initial: 0.0}, inputs: {u: c.y}}
"""


@needs_numba
def test_a_matrix_integrator_with_limits_and_rate_limiter_clamp_each_element(tmp_path):
    # (the clamp compared whole rows: "the truth value of an array ... is ambiguous")
    runs = two_runs(tmp_path, MATRIX, seconds=0.4, record=["it.y", "rl.y"])
    assert_compiled(runs, "it", "rl")
    u = np.array([[1.0, -2.0, 0.5], [3.0, 0.0, -0.7]])
    it, rl = (runs.interpreted.signal(name)[1] for name in ("it.y", "rl.y"))
    x, y = np.zeros((2, 3)), np.zeros((2, 3))
    for k in range(len(it)):     # forward Euler from 0, then clamped; y from `initial` 0
        x = np.clip(x + u * 0.001, -0.004, 0.01) if k else x
        y = y + np.clip(u - y, -5.0 * 0.001, 10.0 * 0.001)
        np.testing.assert_array_equal(it[k], x)
        np.testing.assert_allclose(rl[k], y, rtol=0, atol=1e-15)
    assert it[-1].tolist() == [[0.01, -0.004, 0.01], [0.01, 0.0, -0.004]]
    assert rl[-1].tolist() == [[1.0, -2.0, 0.5], [3.0, 0.0, -0.7]]     # reached u, 0.3 s


def test_saturate_array_lists_and_arrays_agree():
    # the interpreted block passes lists, the compiled domain arrays: one result
    lower, upper, u = [-1.0, 0.0, -0.0], [1.0, 0.0, 2.0], [5.0, -0.0, -0.0]
    a, b = np.zeros(3), np.zeros(3)
    saturate_array(lower, upper, u, a)
    saturate_array(np.array(lower), np.array(upper), np.array(u), b)
    assert a.tolist() == [1.0, -0.0, -0.0] and [math.copysign(1, v) for v in b] == [1, -1, -1]


GRAPH = """\
wave: {type: sine, params: {amplitude: 2.0, frequency: 7.0}}
away: {type: sine, params: {amplitude: 1.0, frequency: 3.0, offset: 2.5}}
wave3: {type: mux, params: {sizes: [1, 1, 1]}, inputs: {u0: wave.y, u1: away.y, u2: one.y}}
one: {type: constant, params: {value: 0.5}}
diff: {type: sum, params: {signs: "-+-"}, inputs: {u0: wave.y, u1: one.y, u2: wave.y}}
twice: {type: sum, inputs: {u0: wave3.y, u1: wave3.y}}
rest: {type: sum, params: {signs: "+-"}, inputs: {u0: wave3.y, u1: twice.y}}
ratio: {type: product, params: {ops: "*/"}, inputs: {u0: wave.y, u1: away.y}}
inverse: {type: product, params: {ops: "/*"}, inputs: {u0: away.y, u1: one.y}}
ratio3: {type: product, params: {ops: "/*/"}, inputs: {u0: away3.y, u1: twice.y, u2: away3.y}}
away3: {type: mux, params: {sizes: [1, 1, 1]}, inputs: {u0: away.y, u1: away.y, u2: one.y}}
clamp: {type: saturation, params: {lower: -1.0, upper: 0.5}, inputs: {u: wave.y}}
clamp3: {type: saturation, params: {lower: [-1, -0.5, 0], upper: [1, 0.5, 0.2]},
         inputs: {u: wave3.y}}
"""


@needs_numba
def test_the_blocks_run_compiled_as_interpreted(tmp_path):
    runs = two_runs(tmp_path, GRAPH)
    assert_compiled(runs, "diff", "twice", "rest", "ratio", "inverse", "ratio3", "clamp", "clamp3")


@examples
@given(FLOATS, FLOATS)
def test_gain(k, u):
    same_paths(gain, k, u)


@examples
@given(vectors(3), vectors(3))
def test_gain_elementwise(k, u):
    same_paths(gain_elementwise, np.array(k), np.array(u), np.zeros(3))
