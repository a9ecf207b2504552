"""The frame kernels (rotation, rotate, the rotate block's tick): Python path = compiled.

Bit for bit on any floats (nan, ±inf, -0.0): an infinite angle gives nan on both paths
(Python's math.cos raises for it, the compiled one returns nan; `rotation` makes them agree).
Then the rotate block (angle or pose, both signs) in a small graph, interpreted and compiled.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.omnimobot import frames

from .kernel_check import FLOATS, examples, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs


@examples
@given(FLOATS, FLOATS, FLOATS)
def test_rotation_and_rotate(phi, x, y):
    r = same_paths(frames.rotation, phi)
    same_paths(frames.rotate, x, y, r)
    same_paths(frames.rotate_back, x, y, r)


def test_an_infinite_angle_is_nan_like_a_nan_one():
    for phi in (math.inf, -math.inf, math.nan):
        c, s = frames.rotation(phi)
        assert math.isnan(c) and math.isnan(s)
    assert frames.rotation(-0.0) == (1.0, -0.0)


@examples
@given(st.sampled_from([1, -1]), vectors(2), FLOATS, vectors(3))
def test_turn(sign, u, angle, pose):
    same_paths(frames.turn, sign, u, angle, [0.0, 0.0])
    same_paths(frames.turn_by_pose, sign, u, pose, [0.0, 0.0])


@needs_numba
@pytest.mark.parametrize("angle", ["heading.y", "pose.y"])
@pytest.mark.parametrize("sign", [1, -1])
def test_rotate_graph(tmp_path, angle, sign):
    runs = two_runs(tmp_path, f"""
vector: {{type: noise, params: {{seed: 1, std: 0.5, shape: 2}}}}
heading: {{type: noise, params: {{seed: 2, std: 3.0}}}}
pose: {{type: noise, params: {{seed: 3, std: 3.0, shape: 3}}}}
block: {{type: rotate, params: {{sign: {sign}}}, inputs: {{u: vector.y, angle: {angle}}}}}
""", record=["block.y"])
    assert_compiled(runs, "block")
