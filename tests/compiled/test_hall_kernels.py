"""hall_calibration's kernel (blockflow/blocks/omnimobot/hall.py): Python path = compiled
path on any floats, and the block in a small graph records the same compiled as interpreted."""

from hypothesis import given

from blockflow.blocks.omnimobot.hall import hall_angles

from .kernel_check import FLOATS, examples, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

pytestmark = needs_numba
"""Without numba `fn.compiled` is `fn` on numpy arrays (x / 0.0: nan, no exception): nothing
to compare."""


@examples
@given(FLOATS, FLOATS, FLOATS, FLOATS, FLOATS, FLOATS, vectors(4), vectors(4))
def test_hall_angles(scale, dx, dy, ox, oy, presence_sum, limits, counts):
    same_paths(hall_angles, scale, dx, dy, ox, oy, presence_sum, limits, counts, [0.0, 0.0])


HALL = """
    blockflow: 1
    domains: {control: {period: 1ms}}
    blocks:
      counts: {type: noise, params: {shape: 4, mean: 2100.0, std: 150.0, seed: 5}}
      hall:
        type: hall_calibration
        params: {presence_sum: 8400.0, limits: [1950, 1950, 1950, 1950]}
        inputs: {counts: counts.y}
"""


def test_hall_graph_compiled_records_as_interpreted(tmp_path):
    runs = two_runs(tmp_path, HALL, whole_graph=True, seconds=0.5)
    assert_compiled(runs, "hall")
