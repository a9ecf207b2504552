"""sine, ramp, chirp, pulse, clock, noise, from_file: values against hand computation (chirp
against scipy.signal.chirp, noise against the seed's numpy sequence); all stamp with t."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockflow.block import make
from blockflow.blocks.core import sources
from blockflow.compiler.jit import COMPILED

MS = 1_000_000
S = 1_000_000_000


def values(block, times_ns):
    out = []
    for t in times_ns:
        block.step(t)
        out.append(np.copy(block.y.value))
        assert block.y.timestamp == t
    return out


def test_sine_by_hand_and_restart():
    block, _ = make("sine", {"amplitude": 2, "frequency": 1, "offset": 1})
    assert values(block, [0, S // 4, S // 2, 3 * S // 4]) == \
        pytest.approx([1.0, 3.0, 1.0, -1.0], abs=1e-15)
    block.reset()
    assert values(block, [10 * S + S // 4]) == [1.0]          # τ = 0 again


def test_sine_phase():
    block, _ = make("sine", {"frequency": 2, "phase": math.pi / 2})
    assert values(block, [0, S // 4]) == pytest.approx([1.0, -1.0], abs=1e-15)


def test_ramp_by_hand():
    block, _ = make("ramp", {"slope": 2, "start": "1s", "initial": 0.5})
    assert values(block, [0, S // 2, S, 2 * S]) == [0.5, 0.5, 0.5, 2.5]


@pytest.mark.parametrize("sweep", ["linear", "logarithmic"])
def test_chirp_equals_scipy(sweep):
    from scipy import signal
    params = {"f0": 1.0, "f1": 20.0, "duration": 2.0, "sweep": sweep, "amplitude": 1.5,
              "offset": 0.25, "phase": 0.3}
    block, _ = make("chirp", params)
    times = np.arange(0, 3 * S, 7 * MS)
    expected = 0.25 + 1.5 * signal.chirp(times * 1e-9, 1.0, 2.0, 20.0, method=sweep,
                                         phi=math.degrees(0.3))
    np.testing.assert_allclose(values(block, times), expected, rtol=0, atol=1e-12)


def test_pulse_by_hand():
    block, _ = make("pulse", {"period": 1, "duty": 0.25, "delay": "500ms", "low": -1,
                              "high": 2})
    times = [0, 400 * MS, 500 * MS, 740 * MS, 750 * MS, 1499 * MS, 1500 * MS, 1000 * S + 500 * MS]
    assert values(block, times) == [-1, -1, 2, 2, -1, -1, 2, 2]


def test_pulse_by_frequency_is_a_square_wave():
    block, _ = make("pulse", {"period": "2Hz"})
    assert values(block, [0, 249 * MS, 250 * MS, 499 * MS, 500 * MS]) == [1, 1, 0, 0, 1]


def test_clock_counts_seconds_from_its_first_tick():
    block, _ = make("clock")
    assert values(block, [5 * S, 5 * S + 250 * MS]) == [0.0, 0.25]


def test_noise_is_the_seeds_sequence_and_repeats_on_reset():
    block, _ = make("noise", {"seed": 42, "mean": 1.0, "std": 0.5})
    n = sources.BATCH + 100                  # across a refill
    expected = 1.0 + 0.5 * np.random.default_rng(42).standard_normal(n)
    got = values(block, range(n))
    np.testing.assert_array_equal(got, expected)
    block.reset()
    assert values(block, range(3)) == got[:3]
    other, _ = make("noise", {"seed": 43, "std": 0.5})
    assert values(other, [0]) != [got[0] - 1.0]


def test_band_limited_noise_has_variance_power_over_dt():
    block, _ = make("noise", {"power": 0.02, "shape": 2, "seed": 1}, dt=0.005)
    assert block.sigma == math.sqrt(0.02 / 0.005) == 2.0
    got = np.array(values(block, range(20000)))
    assert got.shape == (20000, 2)
    assert abs(np.std(got) - 2.0) < 0.05
    assert abs(np.corrcoef(got[:, 0], got[:, 1])[0, 1]) < 0.05     # independent elements


def write_csv(tmp_path, text):
    path = tmp_path / "signal.csv"
    path.write_text(text)
    return str(path)


def test_from_file_interpolates_linearly_and_holds_the_ends(tmp_path):
    path = write_csv(tmp_path, "t,a,b\n0,0,10\n1,2,10\n3,2,0\n")
    block, _ = make("from_file", {"file": path})
    assert block.y.shape == (2,)
    got = values(block, [0, S // 2, 2 * S, 3 * S, 9 * S])
    assert [v.tolist() for v in got] == [[0, 10], [1, 10], [2, 5], [2, 0], [2, 0]]


def test_from_file_one_column_previous_and_repeat(tmp_path):
    path = write_csv(tmp_path, "t,a,b\n0,0,10\n1,2,10\n3,2,0\n")
    block, _ = make("from_file", {"file": path, "columns": ["b"], "interpolation": "previous",
                                  "repeat": True})
    assert block.y.shape == ()
    assert values(block, [0, 2 * S, 3 * S, 4 * S, 5 * S]) == [10, 10, 10, 10, 10]
    assert values(block, [6 * S + S // 2]) == [10]      # τ 6.5 → 0.5 of the next period
    block.reset()
    assert values(block, [0, 3 * S - 1]) == [10, 10]


def test_from_file_repeat_reads_the_row_a_tick_lands_on(tmp_path):
    # rows 0, 0.2, 0.4 s (0.4 is not a binary fraction: in seconds 2.0 % 0.4 = 0.39999...,
    # and the tick at 2 s read the last segment's row 1, not row 0)
    path = write_csv(tmp_path, "t,a\n0,0\n0.2,1\n0.4,2\n")
    ms = S // 1000
    for interpolation, expected in (("previous", [0, 1, 1, 0, 1, 0]),
                                    ("linear", [0, 1, 1, 0, 1, 0.5])):
        block, _ = make("from_file", {"file": path, "interpolation": interpolation,
                                      "repeat": True})
        assert values(block, [0, 1000 * ms, 1800 * ms, 2000 * ms, 2600 * ms, 2900 * ms]) == \
            expected, interpolation


@pytest.mark.parametrize("text, message", [
    ("x,a\n0,1\n", "header"), ("t\n0\n", "names no signal"), ("t,a\n0,1\n1\n", "2 numbers"),
    ("t,a\n1,1\n0,2\n", "non-decreasing"), ("t,a\n0,abc\n", "could not convert")])
def test_from_file_refuses_bad_files(tmp_path, text, message):
    path = write_csv(tmp_path, text)
    with pytest.raises(ValueError, match=message):
        make("from_file", {"file": path})


def test_from_file_unknown_column_and_format(tmp_path):
    path = write_csv(tmp_path, "t,a\n0,1\n")
    with pytest.raises(ValueError, match="no column 'z'"):
        make("from_file", {"file": path, "columns": ["z"]})
    with pytest.raises(ValueError, match="no reader for '.mcap'"):
        make("from_file", {"file": str(tmp_path / "run.mcap")})


@pytest.mark.parametrize("type_name, params, message", [
    ("sine", {"frequency": 0}, "greater than 0"),
    ("chirp", {"f0": 1, "f1": 2, "duration": 0}, "greater than 0"),
    ("pulse", {"period": 1, "duty": 1.0}, "less than 1"),
    ("noise", {}, "give std"),
    ("noise", {"std": 1, "power": 1}, "one of them"),
    ("ramp", {"start": "1kHz"}, "frequency"),
])
def test_bad_params_are_refused(type_name, params, message):
    with pytest.raises(ValidationError, match=message):
        make(type_name, params)


def test_the_kernels_compiled_equal_their_python_path():
    if not COMPILED:
        pytest.skip("numba not installed or BLOCKFLOW_NO_NUMBA=1")
    rng = np.random.default_rng(2)
    for tau in rng.uniform(0, 5, 20):
        assert sources.sine_value(1.3, 7.0, 0.2, 0.1, tau) == \
            sources.sine_value.compiled(1.3, 7.0, 0.2, 0.1, tau)
        assert sources.ramp_value(2.0, 1.0, 0.5, tau) == \
            sources.ramp_value.compiled(2.0, 1.0, 0.5, tau)
        for log in (False, True):
            assert sources.chirp_value(1.0, 9.0, 2.0, log, 1.0, 0.0, 0.3, tau) == \
                sources.chirp_value.compiled(1.0, 9.0, 2.0, log, 1.0, 0.0, 0.3, tau)
        ns = int(tau * 1e9)
        assert sources.pulse_value(S, S // 4, S // 2, -1.0, 2.0, ns) == \
            sources.pulse_value.compiled(S, S // 4, S // 2, -1.0, 2.0, ns)
