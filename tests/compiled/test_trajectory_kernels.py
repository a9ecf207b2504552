"""trajectory: its kernels' Python path = compiled path, the segment search = bisect for any
hint, and the block in a graph run compiled as interpreted."""

from bisect import bisect_right

from hypothesis import given
from hypothesis import strategies as st

import numpy as np

from blockflow.blocks.core.trajectory import Profile, _Piecewise, piecewise, trajectory

from .kernel_check import FLOATS, examples, finite, same_paths
from .two_runs import assert_compiled, needs_numba, two_runs

knots = st.lists(st.tuples(finite(0.0, 100.0), finite()), min_size=1, max_size=8).map(
    lambda pairs: _Piecewise(Profile(times=sorted(t for t, _ in pairs),
                                     values=[v for _, v in pairs])))


@examples
@given(knots, st.integers(0, 8), FLOATS)
def test_piecewise(profile, hint, s):
    hint = [min(hint, len(profile.times) - 1)]
    same_paths(piecewise, profile.times, profile.values, profile.area, hint, 0, s)


@examples
@given(knots, st.integers(0, 8), finite(0.0, 120.0))
def test_the_segment_is_bisects_for_any_hint(profile, start, s):
    hint = [min(start, len(profile.times) - 1)]
    value = piecewise(profile.times, profile.values, profile.area, hint, 0, s)[0]
    i = bisect_right(profile.times, s) - 1
    assert hint[0] == i
    assert value == piecewise(profile.times, profile.values, profile.area, [0], 0, s)[0]


@examples
@given(knots, knots, knots, st.tuples(finite(), finite()), st.integers(0, 200 * 10**9),
       st.tuples(st.sampled_from([0, 1]), st.integers(0, 200 * 10**9)).map(list))
def test_trajectory(x, y, w, start, t, clock):
    tables = [v for p in (x, y, w) for v in (p.times, p.values, p.area)]
    same_paths(trajectory, *tables, [0, 0, 0], clock, *start, t, np.zeros(2), np.zeros(2))


GRAPH = """\
path:
  type: trajectory
  params:
    vx: {times: [0.02, 0.05, 0.05, 0.1], values: [0.0, 0.3, -0.2, 0.0]}
    vy: {times: [0.0, 0.08], values: [0.1, -0.1]}
    w: {times: [0.03, 0.04, 0.15], values: [0.0, 1.0, 0.5]}
    start: [0.25, -0.5]
"""


@needs_numba
def test_the_block_runs_compiled_as_interpreted(tmp_path):
    runs = two_runs(tmp_path, GRAPH)
    assert_compiled(runs, "path")
    _, ref = runs.interpreted.signal("path.tip_ref")
    assert ref[0].tolist() == [0.25, -0.5] and ref[-1][0] != 0.25
