"""graphs/examples/dc_motor.yaml: its response (the angle and the controller's voltage) to
the setpoint step and the disturbance noise equals python-control's closed loop of the same
discretised system, with the same loop delay, within 1e-9.

The reference is built independently of the blocks: the plant by control.c2d (zoh), the PID
as the transfer functions of its difference equations (blockflow/blocks/core/pid.py, with
derivative on the measurement and setpoint weight b = 1): P = kp (r − y), I = ki dt/(z − 1) e,
D = −kd (z − 1) / ((T_f + dt) z − T_f) y, T_f = (kd / kp) / N; the loop delay 1/z; the
disturbance added at the motor's input; joined by control.interconnect. The output limits
(±100 V) stay inactive (asserted), so the loop is linear.
"""

from pathlib import Path

import numpy as np

from blockflow.load import load
from blockflow.run import simulate

GRAPH = Path(__file__).resolve().parents[1] / "graphs" / "examples" / "dc_motor.yaml"


def reference_loop(ct, params, dt):
    motor, pid = params["motor"], params["pid"]
    kp, ki, kd, n = pid["kp"], pid["ki"], pid["kd"], pid["n"]
    tf = (kd / kp) / n

    def named(system, inputs, outputs):
        return ct.ss(system, inputs=inputs, outputs=outputs)

    plant = named(ct.c2d(ct.ss(ct.tf(motor["num"], motor["den"])), dt, "zoh"), "v", "y")
    parts = [plant,
             named(ct.tf([kp], [1], dt), "r", "p_r"),
             named(ct.tf([-kp], [1], dt), "y", "p_y"),
             named(ct.tf([ki * dt], [1, -1], dt), "e", "i"),
             named(ct.tf([-kd, kd], [tf + dt, -tf], dt), "y", "d"),
             named(ct.tf([1], [1, 0], dt), "u", "u_late"),
             ct.summing_junction(["r", "-y"], "e", dt=dt),
             ct.summing_junction(["p_r", "p_y", "i", "d"], "u", dt=dt),
             ct.summing_junction(["u_late", "n"], "v", dt=dt)]
    return ct.interconnect(parts, inputs=["r", "n"], outputs=["y", "u"], dt=dt)


def test_step_response_matches_python_controls_closed_loop():
    # python-control (with the matplotlib it imports: ~1.3 s) is imported here, not at the
    # top: every xdist worker imports every test file to collect it
    import control as ct
    result = simulate(str(GRAPH))
    assert result.error is None
    dt = result.graph.domains["control"].period
    _, angle = result.signal("motor.y")
    _, setpoint = result.signal("setpoint.y")
    _, noise = result.signal("disturbance.y")
    _, voltage = result.signal("pid.y")
    assert np.max(np.abs(voltage)) < 100.0                       # the limits stay inactive
    assert np.std(noise) > 0.4 and setpoint[-1] == 0.5           # a step and noise
    loop = reference_loop(ct, load(str(GRAPH)).spec.params, dt)
    expected = ct.forced_response(loop, T=np.arange(len(angle)) * dt,
                                  U=np.vstack([setpoint, noise])).outputs
    assert np.max(np.abs(angle - expected[0])) < 1e-9
    assert np.max(np.abs(voltage - expected[1])) < 1e-9
    # and it is a position controller: the angle settles near the setpoint
    assert abs(np.mean(angle[-500:]) - 0.5) < 0.05
