"""graphs/sim.yaml records the same outputs as on main before the layout change.

tests/data/sim_reference.npz holds, for every output of every block, the SHA-256 of its whole
history (values and timestamps, every tick) and its values at every 50th tick; it was written
by tests/data/make_sim_reference.py on the commit before the change. The run itself is the
session's `sim_everything` (tests/conftest.py), shared with tests/test_sim_avoidance.py.
"""

from pathlib import Path

import numpy as np
import pytest

from tests.data.make_sim_reference import DECIMATION, digest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "sim_reference.npz"
pytestmark = pytest.mark.slow                  # the 23 s run, shared


@pytest.fixture(scope="module")
def now(sim_everything):
    return digest(sim_everything)


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {name: data[name] for name in data.files}


def test_same_signals(now, reference):
    assert sorted(now) == sorted(reference)


def test_every_output_bit_for_bit(now, reference):
    differ = [name.rpartition(":")[0] for name in reference if name.endswith(":sha256")
              and str(now[name]) != str(reference[name])]
    assert not differ, f"outputs that differ from the reference run: {differ}"


def test_every_output_within_1e12(now, reference):
    for name in reference:
        if name.endswith(f":every{DECIMATION}"):
            np.testing.assert_allclose(now[name], reference[name], rtol=0, atol=1e-12, err_msg=name)
