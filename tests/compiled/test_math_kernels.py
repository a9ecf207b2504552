"""The gain's kernels: Python path = compiled path on any floats."""

from hypothesis import given

from blockflow.blocks.core.math import gain, gain_elementwise

from .kernel_check import FLOATS, examples, same_paths, vectors


@examples
@given(FLOATS, FLOATS)
def test_gain(k, u):
    same_paths(gain, k, u)


@examples
@given(vectors(3), vectors(3))
def test_gain_elementwise(k, u):
    import numpy as np
    same_paths(gain_elementwise, np.array(k), np.array(u), np.zeros(3))
