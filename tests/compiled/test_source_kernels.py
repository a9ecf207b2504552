"""The sources' kernels: Python path = compiled path (hypothesis, any floats and times), and
small graphs of every source but noise run compiled and interpreted with equal outputs.
noise stays Python (numpy's generator's stream; `python_reason`)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.core import sources, tables
from blockflow.blocks.core.tables import CLIP, EXTEND, LINEAR, PREVIOUS

from .kernel_check import FLOATS, examples, finite, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

TIMES = st.integers(-(1 << 40), 1 << 40)
"""Clock times [ns] (±18 minutes)."""
CLOCKS = st.tuples(st.integers(0, 1), TIMES).map(list)
"""The clock state [started, t_0]."""


@examples
@given(CLOCKS, TIMES)
def test_elapsed(clock, t):
    same_paths(sources.elapsed, clock, t)


@examples
@given(CLOCKS, TIMES, st.integers(0, 1 << 40), FLOATS, FLOATS)
def test_step_value(clock, t, time, before, after):
    same_paths(sources.step_value, clock, t, time, before, after)


@examples
@given(CLOCKS, TIMES, st.integers(0, 1 << 40), vectors(3), vectors(3))
def test_step_vector(clock, t, time, before, after):
    same_paths(sources.step_vector, clock, t, time, np.array(before), np.array(after),
               np.zeros(3))


def sorted_times(n=4):
    return st.lists(st.integers(0, 1 << 34), min_size=n, max_size=n).map(sorted)


@examples
@given(CLOCKS, TIMES, st.lists(st.integers(-(1 << 34), 1 << 34), min_size=1, max_size=6),
       st.booleans(), st.data())
def test_profile_kernels(clock, t, times, repeat, data):
    times = sorted(times)
    period = times[-1] - times[0]
    repeat = repeat and period > 0
    n = len(times)
    rows = data.draw(vectors(n, finite()))
    slopes = data.draw(vectors(n, finite(-1e-3, 1e-3)))
    same_paths(sources.profile_time, clock, t, times, repeat, period)
    same_paths(sources.profile_value, clock, t, times, repeat, period, rows, slopes)
    table = np.array([rows, slopes]).T.copy()               # two channels
    same_paths(sources.profile_vector, clock, t, times, repeat, period, table,
               np.array([slopes, rows]).T.copy(), np.zeros(2))


@examples
@given(st.lists(st.integers(-100, 100), min_size=1, max_size=8), st.integers(-120, 120))
def test_at_or_before(xs, x):
    import bisect
    xs = sorted(xs)
    assert same_paths(tables.at_or_before, xs, x) == bisect.bisect_right(xs, x) - 1


PARAMS = finite(-1e6, 1e6)
"""The waveforms' constants: finite (BlockParams refuses inf and nan). Python's math.sin and
math.cos raise ValueError at ±inf where numba returns nan, math.pow raises OverflowError where
numba returns inf: with finite constants and τ within ±18 min the arguments stay finite."""


@examples
@given(CLOCKS, TIMES, PARAMS, PARAMS, PARAMS, PARAMS)
def test_sine_tick(clock, t, amplitude, omega, phase, offset):
    same_paths(sources.sine_tick, clock, t, amplitude, omega, phase, offset)


@examples
@given(CLOCKS, TIMES, FLOATS, FLOATS, FLOATS)
def test_ramp_tick(clock, t, slope, start, initial):
    same_paths(sources.ramp_tick, clock, t, slope, start, initial)


@examples
@given(CLOCKS, st.integers(-(1 << 36), 1 << 36), finite(0.1, 100.0), finite(0.1, 100.0),
       finite(1.0, 100.0), st.booleans(), PARAMS, PARAMS, PARAMS)
def test_chirp_tick(clock, t, f0, f1, t1, logarithmic, amplitude, offset, phase):
    same_paths(sources.chirp_tick, clock, t, f0, f1, t1, logarithmic, amplitude, offset,
               phase)


@examples
@given(CLOCKS, TIMES, st.integers(1, 1 << 40), st.integers(0, 1 << 40),
       st.integers(0, 1 << 40), FLOATS, FLOATS)
def test_pulse_tick(clock, t, period, width, delay, low, high):
    same_paths(sources.pulse_tick, clock, t, period, width, delay, low, high)


@examples
@given(CLOCKS, TIMES)
def test_clock_value(clock, t):
    same_paths(sources.clock_value, clock, t)


@examples
@given(CLOCKS, TIMES, st.lists(finite(-1e3, 1e3), min_size=1, max_size=6), st.booleans(),
       st.sampled_from([LINEAR, PREVIOUS]), st.data())
def test_replay_kernels(clock, t, times, repeat, mode, data):
    times = sorted(times)
    span = times[-1] - times[0]
    repeat = repeat and span > 0
    n = len(times)
    one = data.draw(vectors(n, FLOATS))
    two = data.draw(vectors(2 * n, FLOATS))
    same_paths(sources.replay_time, clock, t, times, repeat, span)
    same_paths(sources.replay_value, clock, t, times, one, 1, repeat, span, mode)
    same_paths(sources.replay_vector, clock, t, times, two, 2, repeat, span, mode, np.zeros(2))


@examples
@given(st.lists(finite(), min_size=1, max_size=6), st.data(), FLOATS,
       st.sampled_from([LINEAR, PREVIOUS]), st.sampled_from([CLIP, EXTEND]))
def test_interp1(xs, data, x, mode, extrapolation):
    xs = sorted(set(xs))
    table = data.draw(vectors(2 * len(xs), FLOATS))
    same_paths(tables.interp1, xs, table, 2, 1, x, mode, extrapolation)


# ---- graphs -----------------------------------------------------------------------------

@needs_numba
def test_sources_run_compiled_as_interpreted(tmp_path):
    data = tmp_path / "data.csv"
    data.write_text("t,a,b\n0,0,1\n0.05,1,-2\n0.1,0.5,3\n0.1,2,0\n0.15,-1,1\n")
    runs = two_runs(tmp_path, f"""
        step: {{type: step, params: {{time: 0.05, before: -1.0, after: 2.5}}}}
        step_v: {{type: step, params: {{time: 0.1, before: [1, 2], after: [3, -4]}}}}
        profile: {{type: profile, params: {{times: [0, 0.03, 0.03, 0.08], values: [0, 1, 2, -1],
                   repeat: true}}}}
        profile_v: {{type: profile, params: {{times: [0.01, 0.05, 0.09],
                     values: [[0, 1, 0], [2, 2, -2]]}}}}
        held: {{type: profile, params: {{times: [0.02], values: [3.5]}}}}
        sine: {{type: sine, params: {{amplitude: 2, frequency: 7, phase: 0.3, offset: 1}}}}
        ramp: {{type: ramp, params: {{slope: 3, start: 0.05, initial: 0.5}}}}
        chirp: {{type: chirp, params: {{f0: 1, f1: 30, duration: 0.1}}}}
        chirp_log: {{type: chirp, params: {{f0: 1, f1: 30, duration: 0.1, sweep: logarithmic}}}}
        pulse: {{type: pulse, params: {{period: 0.03, duty: 0.3, delay: 0.01, low: -1}}}}
        clock: {{type: clock}}
        replay: {{type: from_file, params: {{file: "{data}", columns: [b], repeat: true}}}}
        replay_v: {{type: from_file, params: {{file: "{data}", interpolation: previous}}}}
    """, seconds=0.2, resets=("step", "profile", "sine", "pulse", "clock", "replay_v"),
       reset_at=0.117)
    assert_compiled(runs, "step", "step_v", "profile", "profile_v", "held", "sine", "ramp",
                    "chirp", "chirp_log", "pulse", "clock", "replay", "replay_v")


@needs_numba
def test_noise_stays_python(tmp_path):
    runs = two_runs(tmp_path, """
        noise: {type: noise, params: {seed: 3, std: 0.5}}
        gain: {type: gain, params: {k: 2.0}, inputs: {u: noise.y}}
    """, seconds=0.05)
    assert "noise" not in runs.compiled and "noise" in runs.python
    assert_compiled(runs, "gain")


def test_a_chirp_far_past_its_sweep_is_nan_on_both_paths():
    """Hypothesis found it: (f1/f0)^(τ/t1) overflows (Python raised OverflowError, the
    compiled pow gave inf), and the cosine of inf (Python raised ValueError, compiled nan)."""
    for clock, t, f0, f1, t1, amplitude, phase in (
            ([1, 1_021_665_345_534], 0, 2.0, 1.0, 1.0, 0.0, 0.0),
            ([1, 955_280_522_556], 68_719_476_636, 100.0, 1.0, 4.0, 97.0, 610.0)):
        y = same_paths(sources.chirp_tick, clock, t, f0, f1, t1, True, amplitude, 0.0, phase)
        assert math.isnan(y)
