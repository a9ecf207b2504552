"""blockflow/compiler/maths.py: CPython's math.hypot compiled gives math.hypot's bits."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from blockflow.compiler.maths import cpython_hypot

from .kernel_check import FLOATS, examples, same_paths


def bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


@examples
@given(FLOATS, FLOATS)
def test_cpython_hypot_is_math_hypot(x, y):
    got = same_paths(cpython_hypot, x, y)
    want = math.hypot(x, y)
    assert (math.isnan(got) and math.isnan(want)) or bits(got) == bits(want)


@examples
@given(st.floats(-1e-300, 1e-300), st.floats(-1e-300, 1e-300),
       st.floats(-1e300, 1e300), st.floats(1e-8, 1e8))
def test_cpython_hypot_at_the_ends_of_the_range(tiny_x, tiny_y, huge, ratio):
    for x, y in ((tiny_x, tiny_y), (huge, huge * ratio), (huge, tiny_x), (tiny_x * ratio, tiny_x)):
        assert bits(same_paths(cpython_hypot, x, y)) == bits(math.hypot(x, y))
