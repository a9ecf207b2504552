"""joint_controller (2-37 … 2-39, 2-55), motor_model (0-5), voltage_to_pwm (4-1), encoder (0-7)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pydantic import ValidationError

from blockflow.block import make
from blockflow.blocks.omnimobot.drive import JointController

M = [0.03426] * 3 + [0.06672] * 3          # (2-55)
GEAR = [18.0] * 3 + [36.75] * 3


def _set(inputs, stamp, **values):
    for name, value in values.items():
        inputs[name].value[:] = value
        inputs[name].timestamp = stamp


# ---- joint_controller -------------------------------------------------------------------
def test_gains_of_the_robot_follow_from_f0_and_damping():
    # 4.5: f0 = 11.368 Hz, D = 0.7; (2-39): w0 = 2π·11.368 = 71.428 rad/s,
    # kp~ = 71.428 / 1.4 = 51.02, kv = 1.4 · 71.428 = 100.0
    block, _ = make("joint_controller", {"f0": 11.368, "damping": 0.7}, dt=0.0025)
    assert block.kp == pytest.approx(51.02, abs=0.005)
    assert block.kv_gain == pytest.approx(100.0, abs=0.01)


def test_gains_from_the_design_rule_2_37():
    # (2-37) at 1 kHz: f0 = 1 / (2 · 0.7 · 0.001 · 2 · 2π) = 56.84 Hz, w0 = 357.1 rad/s
    kp, kv = JointController.gains(JointController.Params(), 0.001)
    w0 = 1.0 / (2 * 0.7 * 0.001 * 2)
    assert w0 == pytest.approx(357.1, abs=0.1)
    assert kp == pytest.approx(w0 / 1.4) and kv == pytest.approx(1.4 * w0)
    # the robot at 400 Hz used s = 4: f0 = 400 / (4π · 0.7 · 4) = 11.368 Hz
    kp4, kv4 = JointController.gains(JointController.Params(safety_factor=4), 0.0025)
    assert kv4 == pytest.approx(100.0, abs=0.01) and kp4 == pytest.approx(51.02, abs=0.005)


def test_cascade_with_feed_forward_and_rate_limits():
    block, inp = make("joint_controller", {"kp_tilde": 51.02, "kv": 100.0,
                                           "rate_limit_mode": "clip"}, dt=0.0025)
    qd_soll = [1.0, -2.0, 50.0, -30.0, 0.5, -0.5]     # 50 → 41.8, -30 → -20.5
    q = [0.1, -0.2, 0.0, 1.0, -1.0, 3.0]
    qd = [0.5, -1.0, 40.0, -20.0, 0.0, 0.0]
    _set(inp, 7_000, qd_soll=qd_soll, q=q, qd=qd)
    inp["q"].timestamp = 9_000
    block.step(10_000)
    # first tick: q_soll = 0;  tau = M kv (kp~ (0 − q) + qd_lim − qd)          (2-38)
    hand = [0.03426 * 100 * (51.02 * -0.1 + 1.0 - 0.5),
            0.03426 * 100 * (51.02 * 0.2 - 2.0 + 1.0),
            0.03426 * 100 * (51.02 * 0.0 + 41.8 - 40.0),
            0.06672 * 100 * (51.02 * -1.0 - 20.5 + 20.0),
            0.06672 * 100 * (51.02 * 1.0 + 0.5 - 0.0),
            0.06672 * 100 * (51.02 * -3.0 - 0.5 - 0.0)]
    np.testing.assert_allclose(block.tau.value, hand, rtol=1e-12)
    np.testing.assert_allclose(block.q_soll.value, 0.0)
    assert block.tau.timestamp == 9_000 and block.q_soll.timestamp == 9_000
    # second tick: q_soll = qd_lim · dt
    block.step(12_500)
    q_soll = np.array([1.0, -2.0, 41.8, -20.5, 0.5, -0.5]) * 0.0025
    np.testing.assert_allclose(block.q_soll.value, q_soll, rtol=1e-12)
    assert block.tau.value[3] == pytest.approx(
        0.06672 * 100 * (51.02 * (-20.5 * 0.0025 - 1.0) - 20.5 + 20.0), rel=1e-12)


def test_scale_mode_keeps_the_rates_of_one_twist():
    block, inp = make("joint_controller", {"kp_tilde": 51.02, "kv": 100.0}, dt=0.001)
    qd_soll = np.array([1.0, -2.0, 50.0, -30.0, 0.5, -0.5])
    # largest |qd_j| / limit_j: 30 / 20.5 = 1.4634 (50 / 41.8 = 1.196 is less)
    _set(inp, 1, qd_soll=qd_soll, q=[0.0] * 6, qd=[0.0] * 6)
    block.step(1)
    block.step(2)
    rate = qd_soll / (30 / 20.5)
    np.testing.assert_allclose(block.q_soll.value, rate * 0.001, rtol=1e-12)
    assert rate[3] == pytest.approx(-20.5) and abs(rate[2]) < 41.8
    # within the limits nothing changes
    _set(inp, 3, qd_soll=[40.0, 0, 0, 20.0, 0, 0])
    block.step(3)
    before = block.q_soll.value.copy()
    block.step(4)
    np.testing.assert_allclose(block.q_soll.value - before, [0.04, 0, 0, 0.02, 0, 0], rtol=1e-12)


def test_anti_windup_bounds_the_position_error():
    block, inp = make("joint_controller", {"kp_tilde": 50.0, "kv": 100.0,
                                           "max_position_error": 0.1})
    _set(inp, 1, qd_soll=[10.0] * 6, q=[0.0] * 6, qd=[0.0] * 6)
    for k in range(100):                      # the joints do not move: setpoint would be 1 rad
        block.step(k)
    np.testing.assert_allclose(block.q_soll.value, 0.1)
    # tau = M kv (kp~ 0.1 + 10 - 0)
    np.testing.assert_allclose(block.tau.value, np.array(M) * 100.0 * (50.0 * 0.1 + 10.0))


def test_reset_sets_the_setpoint_to_the_measured_position():
    block, inp = make("joint_controller", {"kp_tilde": 50.0, "kv": 100.0})
    _set(inp, 1, qd_soll=[2.0] * 6, q=[0.0] * 6, qd=[0.0] * 6)
    for k in range(10):
        block.step(k)
    _set(inp, 2, q=[0.3, -0.3, 1.0, 1.776, -2.0, 0.5], qd=[0.0] * 6, qd_soll=[0.0] * 6)
    block.reset()
    block.step(20)
    np.testing.assert_allclose(block.q_soll.value, [0.3, -0.3, 1.0, 1.776, -2.0, 0.5])
    np.testing.assert_allclose(block.tau.value, 0.0, atol=1e-15)   # bumpless


def test_joint_controller_rejects_half_given_gains_and_mismatched_lists():
    with pytest.raises(ValidationError, match="both kp_tilde and kv"):
        JointController.Params(kp_tilde=5.0)
    with pytest.raises(ValidationError, match="same length"):
        JointController.Params(mass=[1.0] * 6, rate_limits=[1.0] * 5)
    with pytest.raises(ValidationError, match="either kp_tilde/kv or f0"):
        JointController.Params(kp_tilde=5.0, kv=1.0, f0=3.0)


# ---- motor_model --------------------------------------------------------------------------
def test_motor_model_0_5_with_torque_limit():
    block, inp = make("motor_model")
    tau = [1.0, -2.0, 9.0, 0.5, -30.0, 0.0]
    qd = [10.0, -5.0, 0.0, 2.0, 1.0, -20.0]
    _set(inp, 3, tau=tau, qd=qd)
    inp["tau"].timestamp = 5
    block.step(5)
    r, km = 0.299, 0.0302
    # u = R tau_m / km + km omega_m,  tau_m = tau / i (limited to ±0.531 Nm), omega_m = qd i
    hand = [r * (1.0 / 18) / km + km * 10.0 * 18,          # 0.5500 + 5.436
            r * (-2.0 / 18) / km + km * -5.0 * 18,
            r * 0.5 / km + km * 0.0,                        # 9/18 = 0.5 < 0.531
            r * (0.5 / 36.75) / km + km * 2.0 * 36.75,
            r * -0.531 / km + km * 1.0 * 36.75,             # -30/36.75 = -0.816 → -0.531
            0.0 + km * -20.0 * 36.75]
    np.testing.assert_allclose(block.voltage.value, hand, rtol=1e-12)
    assert block.voltage.value[0] == pytest.approx(5.986, abs=1e-3)
    assert block.voltage.timestamp == 5


# ---- voltage_to_pwm -----------------------------------------------------------------------
def test_voltage_to_pwm_4_1():
    block, inp = make("voltage_to_pwm")
    _set(inp, 42, voltage=[12.0, -12.0, 30.0, -30.0, 0.0, 22.8])
    block.step(50)
    # D = u / 24, |D| ≤ 0.95; A = positive part, B = magnitude of the negative part
    np.testing.assert_allclose(block.duty_a.value, [0.5, 0.0, 0.95, 0.0, 0.0, 0.95])
    np.testing.assert_allclose(block.duty_b.value, [0.0, 0.5, 0.0, 0.95, 0.0, 0.0])
    assert block.duty_a.timestamp == 42 and block.duty_b.timestamp == 42


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=6, max_size=6))
def test_pwm_channels_never_both_on(voltages):
    block, inp = make("voltage_to_pwm")
    _set(inp, 1, voltage=voltages)
    block.step(1)
    a, b = block.duty_a.value, block.duty_b.value
    assert np.all(a * b == 0.0) and np.all(a >= 0) and np.all(b >= 0)
    np.testing.assert_allclose(a - b, np.clip(np.array(voltages) / 24.0, -0.95, 0.95))


# ---- encoder --------------------------------------------------------------------------------
def test_encoder_positions_and_rates_at_the_gear_output():
    block, inp = make("encoder", dt=0.001)
    _set(inp, 1_000_000, counts=[100, -5, 7, 0, 3, 1e6])      # first sample: reference only
    block.step(1_000_000)
    np.testing.assert_allclose(block.q.value, 0.0)
    # one wheel revolution = 1024 · 18 = 18432 counts, one steering revolution = 37632
    _set(inp, 2_000_000, counts=[100 + 18432, -5 - 9216, 7 + 1, 37632, 3 - 18816, 1e6 + 10])
    block.step(2_000_000)
    q = [2 * math.pi, -math.pi, 2 * math.pi / 18432, 2 * math.pi, -math.pi,
         10 * 2 * math.pi / 37632]
    np.testing.assert_allclose(block.q.value, q, rtol=1e-12)
    np.testing.assert_allclose(block.qd.value, np.array(q) / 0.001, rtol=1e-9)
    assert block.q.timestamp == 2_000_000 and block.qd.timestamp == 2_000_000
    # next sample 2 ms later (a missed tick): the rate uses the timestamp difference
    _set(inp, 4_000_000, counts=[100 + 18432 + 36, -5 - 9216, 8, 37632, 3 - 18816, 1e6 + 10])
    block.step(4_000_000)
    assert block.qd.value[0] == pytest.approx(36 * 2 * math.pi / 18432 / 0.002, rel=1e-12)
    assert block.q.value[0] == pytest.approx(2 * math.pi * (1 + 36 / 18432), rel=1e-12)
    # a repeated timestamp is no new sample: outputs unchanged
    before = block.q.value.copy()
    _set(inp, 4_000_000, counts=[0] * 6)
    block.step(5_000_000)
    np.testing.assert_array_equal(block.q.value, before)


def test_encoder_period_mode_uses_the_domain_period():
    block, inp = make("encoder", {"dt_source": "period"}, dt=0.0025)
    _set(inp, 0, counts=[0] * 6)
    block.step(0)
    _set(inp, 10_000_000, counts=[18] * 6)
    block.step(10_000_000)
    assert block.qd.value[0] == pytest.approx(18 * 2 * math.pi / 18432 / 0.0025)


def test_encoder_counter_wraps_around():
    block, inp = make("encoder", {"counter_bits": 16})
    _set(inp, 0, counts=[32760, -32760, 0, 0, 0, 0])
    block.step(0)
    _set(inp, 1_000_000, counts=[-32766, 32766, 0, 0, 0, 0])   # +10 and -10 through the wrap
    block.step(1_000_000)
    np.testing.assert_allclose(block.q.value[:2], [10 * 2 * math.pi / 18432,
                                                   -10 * 2 * math.pi / 18432])


def test_encoder_lowpass_0_7():
    block, inp = make("encoder", {"lowpass": True})
    _set(inp, 0, counts=[0] * 6)
    block.step(0)
    rates = []
    for k in range(1, 4):
        _set(inp, k * 1_000_000, counts=[100 * k] * 6)
        block.step(k * 1_000_000)
        rates.append(block.qd.value[0])
    new = 100 * 2 * math.pi / 18432 / 0.001
    # w_f = (99 w_old + w_new) / 100 from w_old = 0
    w1 = new / 100
    w2 = (99 * w1 + new) / 100
    w3 = (99 * w2 + new) / 100
    np.testing.assert_allclose(rates, [w1, w2, w3], rtol=1e-12)
    # the position is not filtered
    assert block.q.value[0] == pytest.approx(300 * 2 * math.pi / 18432)


def test_encoder_reset_restarts_the_integrator():
    block, inp = make("encoder")
    _set(inp, 0, counts=[5] * 6)
    block.step(0)
    _set(inp, 1_000_000, counts=[500] * 6)
    block.step(1_000_000)
    block.reset()
    _set(inp, 2_000_000, counts=[900] * 6)
    block.step(2_000_000)
    np.testing.assert_allclose(block.q.value, 0.0)
    _set(inp, 3_000_000, counts=[901] * 6)
    block.step(3_000_000)
    assert block.q.value[3] == pytest.approx(2 * math.pi / 37632)
