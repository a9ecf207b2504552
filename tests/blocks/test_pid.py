"""pid: hand-computed sequences of each form, anti-windup in a saturated closed loop on a
transfer_function plant, bumpless transfer, reset, bad params, the kernel compiled."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from blockflow.block import make
from blockflow.blocks.core.pid import pid_step
from blockflow.compiler.jit import COMPILED

DT = 0.1


def run(block, inputs, measurements, ref=1.0, **values):
    out = []
    for k, y in enumerate(measurements):
        inputs["ref"].value, inputs["actual"].value = ref, y
        for name, value in values.items():
            inputs[name].value = value
        block.step(k)
        out.append(block.y.value)
    return out


def test_parallel_form_by_hand():
    """kp 2, ki 1, kd 0.5 on the error, no filter, r = 1, y = 0, 0.2, 0.5, dt 0.1:
    k0: P 2, D 0 (first sample), I 0 → 2; I = 0.1
    k1: P 1.6, D = 0.5 (0.8 − 1) / 0.1 = −1 → 1.6 + 0.1 − 1 = 0.7; I = 0.18
    k2: P 1.0, D = 0.5 (0.5 − 0.8) / 0.1 = −1.5 → 1.0 + 0.18 − 1.5 = −0.32."""
    block, inputs = make("pid", {"kp": 2, "ki": 1, "kd": 0.5, "derivative": "error"}, dt=DT)
    assert run(block, inputs, [0.0, 0.2, 0.5]) == pytest.approx([2.0, 0.7, -0.32], abs=1e-15)
    assert block.integral == pytest.approx(0.23, abs=1e-15)


def test_ideal_form_with_filter_and_setpoint_weight_by_hand():
    """kp 2, ti 0.5 (ki 4), td 0.25 (kd 0.5), N 5 (T_f = 0.05), b 0.5, on the measurement:
    k0: P = 2 (0.5 − 0) = 1, D 0 → 1; I = 0.4
    k1: P = 0.6, D = 0.5 (−0.2 − 0) / 0.15 = −2/3 → 0.6 + 0.4 − 2/3; I = 0.72
    k2: P = 0, D = (0.05 (−2/3) + 0.5 (−0.3)) / 0.15 = −11/9 → 0.72 − 11/9."""
    block, inputs = make("pid", {"form": "ideal", "kp": 2, "ti": 0.5, "td": 0.25, "n": 5,
                                 "b": 0.5}, dt=DT)
    assert run(block, inputs, [0.0, 0.2, 0.5]) == \
        pytest.approx([1.0, 0.6 + 0.4 - 2 / 3, 0.72 - 11 / 9], abs=1e-14)


def test_derivative_on_measurement_has_no_setpoint_kick():
    kick, kick_in = make("pid", {"kp": 0, "kd": 1, "derivative": "error"}, dt=DT)
    calm, calm_in = make("pid", {"kp": 0, "kd": 1}, dt=DT)
    assert run(kick, kick_in, [0.0, 0.0], ref=0.0) + run(kick, kick_in, [0.0], ref=1.0) == \
        [0.0, 0.0, 10.0]
    assert run(calm, calm_in, [0.0, 0.0], ref=0.0) + run(calm, calm_in, [0.0], ref=1.0) == \
        [0.0, 0.0, 0.0]


def test_limits_and_the_anti_windup_rules_by_hand():
    """kp 1, ki 10, limits ±1, r 5, y 0, dt 0.1: v = 5, u = 1.
    clamping: saturated and e drives it further: I stays 0.
    back_calculation, T_t 0.1: I = 10·0.1·5 + (0.1/0.1)(1 − 5) = 1.
    none: I = 5."""
    expected = {"clamping": 0.0, "back_calculation": 1.0, "none": 5.0}
    for rule, integral in expected.items():
        params = {"kp": 1, "ki": 10, "lower": -1, "upper": 1, "anti_windup": rule}
        if rule == "back_calculation":
            params["tt"] = 0.1
        block, inputs = make("pid", params, dt=DT)
        assert run(block, inputs, [0.0], ref=5.0) == [1.0]
        assert block.integral == pytest.approx(integral, abs=1e-15), rule


def closed_loop(rule, ticks=3000, dt=0.01):
    """The PID on the plant 1 / (s + 1) (zoh) with one tick of loop delay; r = 10 (the
    plant, driven by at most 1, cannot reach it) for 20 s, then r = 0.5.
    Returns (the integral's largest magnitude, ticks from the setpoint drop until the
    output leaves the upper limit; all the rest when it does not)."""
    params = {"kp": 2, "ki": 5, "lower": -1, "upper": 1, "anti_windup": rule}
    pid, pid_in = make("pid", params, dt=dt)
    plant, plant_in = make("transfer_function", {"num": [1], "den": [1, 1]}, dt=dt)
    delay, delay_in = make("unit_delay", {"initial": 0.0}, dt=dt)
    largest, leave = 0.0, None
    for k in range(ticks):
        delay.step(k)
        plant_in["u"].value = delay.y.value
        plant.step(k)
        pid_in["ref"].value = 10.0 if k < 2000 else 0.5
        pid_in["actual"].value = plant.y.value
        pid.step(k)
        delay_in["u"].value = pid.y.value
        delay.update(k)
        largest = max(largest, abs(pid.integral))
        if k >= 2000 and leave is None and pid.y.value < 1.0:
            leave = k - 2000
    return largest, ticks - 2000 if leave is None else leave


def test_anti_windup_keeps_the_integrator_bounded_in_a_saturated_loop():
    wound, wound_leave = closed_loop("none")
    assert wound > 500.0                    # ~ ki · 9 · 20 s: the integrator winds up
    for rule in ("clamping", "back_calculation"):
        largest, leave = closed_loop(rule)
        assert largest < 10.0, rule
        assert leave < 5 < wound_leave, rule    # leaves saturation at once, not after seconds


def test_bumpless_transfer_from_tracking_to_control():
    """enable 0: u follows track (0.3); at enable 1 u continues from 0.3 without a jump, then
    integrates: the next output adds ki dt e = 2 · 0.1 · 0.5."""
    block, inputs = make("pid", {"kp": 1.5, "ki": 2, "kd": 0.3, "n": 10}, dt=DT)
    manual = run(block, inputs, [0.5] * 5, ref=1.0, enable=0.0, track=0.3)
    assert manual == [0.3] * 5
    auto = run(block, inputs, [0.5] * 3, ref=1.0, enable=1.0, track=0.0)
    assert auto[0] == pytest.approx(0.3, abs=1e-15)
    assert auto[1] - auto[0] == pytest.approx(0.1, abs=1e-15)


def test_reset_restores_the_initial_integral():
    block, inputs = make("pid", {"kp": 1, "ki": 1, "initial": 0.25}, dt=DT)
    run(block, inputs, [0.0] * 4)
    assert block.integral != 0.25
    block.reset()
    assert block.integral == 0.25
    assert "reset" in type(block).actions()
    assert run(block, inputs, [1.0]) == [0.25]


@pytest.mark.parametrize("params, message", [
    ({"kp": 1, "ti": 1}, "not of the parallel form"),
    ({"form": "ideal", "kp": 1, "ki": 1}, "not of the ideal form"),
    ({"kp": 1, "n": 5, "tf": 0.1}, "not both"),
    ({"kp": 1, "lower": 1, "upper": 0}, "exceeds"),
    ({"kp": 0, "kd": 1, "n": 5}, "give tf"),
    ({"kp": 1, "ki": 1, "tt": 0.1}, "back_calculation only"),
    ({"kp": 1, "ki": 1, "lower": float("nan")}, "not nan"),
    ({"form": "ideal", "kp": 1, "ti": 0}, "greater than 0"),
])
def test_bad_params_are_refused(params, message):
    with pytest.raises(ValidationError, match=message):
        make("pid", params)


def test_the_kernel_compiled_equals_its_python_path():
    if not COMPILED:
        pytest.skip("numba not installed or BLOCKFLOW_NO_NUMBA=1")
    import numpy as np
    rng = np.random.default_rng(5)
    for mode in (0.0, 1.0, 2.0):
        k = [1.3, 2.0, 0.2, 0.05, 0.7, 0.0, -0.5, 0.5, mode, 4.0, 0.01]
        s_py, s_c = [0.0] * 4, np.zeros(4)
        for _ in range(50):
            r, y, track, enable = rng.normal(), rng.normal(), rng.normal(), float(rng.random() > 0.2)
            u_py = pid_step(k, s_py, r, y, track, enable)
            u_c = pid_step.compiled(np.array(k), s_c, r, y, track, enable)
            assert u_py == u_c and s_py == s_c.tolist()
