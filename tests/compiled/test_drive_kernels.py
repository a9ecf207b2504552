"""The drive's kernels (blockflow/blocks/omnimobot/drive.py): Python path = compiled path on
any floats, and joint_controller, motor_model, voltage_to_pwm and encoder in a small graph
record the same compiled as interpreted."""

from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.omnimobot.drive import (clamp, counter_delta, duty_cycles, encoder_step,
                                              joint_control, motor_voltage, positive_part,
                                              rate_scale)

from .kernel_check import FLOATS, STAMPS, examples, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

pytestmark = needs_numba
"""Without numba `fn.compiled` is `fn` on numpy arrays (x / 0.0: nan, no exception): nothing
to compare."""

BITS = st.integers(2, 64)
"""The encoder's counter widths: modulus 2^bits, half 2^(bits - 1) (the block's only ones)."""


@examples
@given(FLOATS, FLOATS, FLOATS)
def test_clamp(x, lo, hi):
    same_paths(clamp, x, lo, hi)


@examples
@given(FLOATS)
def test_positive_part(x):
    same_paths(positive_part, x)


@examples
@given(vectors(6), vectors(6))
def test_rate_scale(qd_soll, limits):
    same_paths(rate_scale, qd_soll, limits)


@examples
@given(FLOATS, FLOATS, st.booleans(), BITS)
def test_counter_delta(count, previous, wrap, bits):
    same_paths(counter_delta, count, previous, wrap, float(2 ** bits), float(2 ** (bits - 1)))


@examples
@given(st.booleans(), vectors(6), vectors(6), FLOATS, FLOATS, st.sampled_from([0.0, 1.0]),
       FLOATS, vectors(6), vectors(6), vectors(6), vectors(6))
def test_joint_control(scale_mode, limits, m_kv, kp, dt, windup, max_error, setpoint, qd_soll,
                       q, qd):
    same_paths(joint_control, scale_mode, limits, m_kv, kp, dt, windup, max_error, setpoint,
               qd_soll, q, qd, [0.0] * 6, [0.0] * 6)


@examples
@given(vectors(6), vectors(6), FLOATS, FLOATS, vectors(6), vectors(6))
def test_motor_voltage(inv_gear, emf, r_km, limit, tau, qd):
    same_paths(motor_voltage, inv_gear, emf, r_km, limit, tau, qd, [0.0] * 6)


@examples
@given(FLOATS, FLOATS, vectors(6))
def test_duty_cycles(scale, limit, voltage):
    same_paths(duty_cycles, scale, limit, voltage, [0.0] * 6, [0.0] * 6)


@examples
@given(vectors(6), st.booleans(), BITS, st.booleans(), st.booleans(), FLOATS, FLOATS,
       vectors(6), st.sampled_from([0, 1]), STAMPS, vectors(6), STAMPS, vectors(6), vectors(6),
       st.booleans())
def test_encoder_step(scale, wrap, bits, by_stamps, lowpass, weight, dt, previous, started,
                      last_stamp, counts, stamp, q, qd, same_stamp):
    stamp = last_stamp if same_stamp else stamp
    same_paths(encoder_step, scale, wrap, float(2 ** bits), float(2 ** (bits - 1)), by_stamps,
               lowpass, weight, dt, previous, [started, last_stamp], counts, stamp, q, qd)


DRIVE = """
    blockflow: 1
    domains: {control: {period: 2ms}}
    blocks:
      rates: {type: noise, params: {shape: 6, std: 30.0, seed: 1}}
      q: {type: noise, params: {shape: 6, std: 0.5, seed: 2}}
      qd: {type: noise, params: {shape: 6, std: 5.0, seed: 3}}
      counts: {type: noise, params: {shape: 6, std: 300.0, seed: 4}}
      scaled: {type: joint_controller, inputs: {qd_soll: rates.y, q: q.y, qd: qd.y}}
      clipped:
        type: joint_controller
        params: {rate_limit_mode: clip, max_position_error: 0.05, f0: 8.0}
        inputs: {qd_soll: rates.y, q: q.y, qd: qd.y}
      motor_model: {type: motor_model, inputs: {tau: scaled.tau, qd: qd.y}}
      pwm: {type: voltage_to_pwm, inputs: {voltage: motor_model.voltage}}
      encoder: {type: encoder, params: {counter_bits: 8}, inputs: {counts: counts.y}}
      filtered:
        type: encoder
        params: {counter_bits: null, lowpass: true, dt_source: period}
        inputs: {counts: counts.y}
"""


def test_drive_graph_compiled_records_as_interpreted(tmp_path):
    retune = {"scaled.damping": 0.9, "clipped.max_position_error": 0.02, "pwm.duty_limit": 0.5}
    runs = two_runs(tmp_path, DRIVE, whole_graph=True, seconds=0.5, tune=retune)
    assert_compiled(runs, "scaled", "clipped", "motor_model", "pwm", "encoder", "filtered")
