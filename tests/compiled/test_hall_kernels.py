"""hall_calibration's kernel (blockflow/blocks/omnimobot/hall.py): Python path = compiled
path on any floats, and the block in a small graph records the same compiled as interpreted;
the simulated board (blockflow/sim/hall_board.py) reads its angles right from any source."""

import numpy as np
import pytest
from hypothesis import given

from blockflow.block import make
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


def test_the_simulated_board_reads_its_angles_as_floats_whatever_the_source_gives():
    """hall_sensor_sim calls its kernel through an entry point of fixed types, which reads
    an array argument as float64, C-contiguous, unchecked (a strided view's second angle
    was read as the element after the first, ints as nan). Angles that come as ints, as
    float32, as a list or as a strided view are taken as their values."""
    def counts(phi):
        board, inputs = make("hall_sensor_sim", {"noise": 0.0})
        board.start()
        inputs["phi"].value = phi
        board.step(0)
        return board.counts.value.tolist()

    floats = counts(np.array([0.02, -0.01]))
    assert counts(np.array([0.02, 9.0, -0.01])[::2]) == floats
    assert counts([0.02, -0.01]) == floats
    assert counts(np.array([1, -1])) == counts(np.array([1.0, -1.0]))
    as_float32 = np.array([0.02, -0.01], dtype=np.float32)
    assert counts(as_float32) == counts(as_float32.astype(float))
    with pytest.raises(ValueError):
        counts(np.zeros(3))
