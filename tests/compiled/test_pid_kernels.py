"""The PID's kernel: Python path = compiled path (hypothesis, any inputs and states, every
anti-windup mode), and a small loop with the PID run compiled and interpreted."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.core.pid import pid_step

from .kernel_check import FLOATS, examples, finite, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

GAINS = finite(-1e3, 1e3)


@st.composite
def constants(draw):
    """K_FIELDS: kp, ki, kd, tf, b, c, lower, upper, mode, kb, dt."""
    kp, ki, kd, b = (draw(GAINS) for _ in range(4))
    tf = draw(finite(0.0, 1.0))
    c = draw(st.sampled_from([0.0, 1.0]))
    lower, upper = sorted((draw(st.floats(allow_nan=False)), draw(st.floats(allow_nan=False))))
    mode = draw(st.sampled_from([0.0, 1.0, 2.0]))
    return [kp, ki, kd, tf, b, c, lower, upper, mode, draw(finite(0.0, 1e3)),
            draw(finite(1e-6, 0.1))]


@examples
@given(constants(), vectors(3, FLOATS), st.sampled_from([0.0, 1.0]), FLOATS, FLOATS, FLOATS,
       st.sampled_from([0.0, 1.0, 0.5]))
def test_pid_step(k, s3, started, r, y, track, enable):
    same_paths(pid_step, k, s3 + [started], r, y, track, enable)


@needs_numba
def test_pid_loop_runs_compiled_as_interpreted(tmp_path):
    runs = two_runs(tmp_path, """
        ref: {type: step, params: {time: 0.02, before: 0.0, after: 1.0}}
        gate: {type: pulse, params: {period: 0.1, duty: 0.7}}
        pid: {type: pid, params: {kp: 2.0, ki: 5.0, kd: 0.05, n: 10, lower: -3, upper: 3,
              anti_windup: back_calculation}, inputs: {ref: ref.y, actual: plant.y,
              enable: gate.y, track: ref.y}}
        ideal: {type: pid, params: {form: ideal, kp: 1.0, ti: 0.2, td: 0.01, tf: 0.002,
                derivative: error, upper: 0.5}, inputs: {ref: ref.y, actual: plant.y}}
        plant: {type: unit_delay, params: {initial: 0.0}, inputs: {u: pid.y}}
    """, seconds=0.3, resets=("pid", "ideal"), reset_at=0.15)
    assert_compiled(runs, "pid", "ideal")
