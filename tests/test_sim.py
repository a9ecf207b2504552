"""graphs/sim.yaml: the whole OmniMoBot control system (Fig. 57) balancing the rod on the
simulated robot at 1 kHz, under the safety levels (issue 4, "Done when").

Everything here runs the real chain: robot_plant (six motors at their torque limit, exact
caster constraints, encoder counters) → control system (encoders, direct Jacobi, odometry,
Hall block, pendulum control, drive_mode switch, inverse Jacobi, joint controller, motor
model, PWM) → safety system (safety/sim.yaml: Fig. 61, gating the duty cycles, the watchdog
relay cutting the plant's power) → duty cycles, and the rod (pendulum_plant, driven by the
plant's true acceleration) on a Hall board with 0.5 count noise. Figures are of the true rod
and tip.

Every run first walks the safety levels up to balancing (the operator panel's script: start,
e-stop reset, homing of the three steering axes, approval; tests/test_sim_safety.py checks
that part); the rod is put on at T_B = 3 s and balancing starts in that tick. The scenario's
times are from there: `run(duration, path, disturbance)` takes them relative to the start of
balancing and `Balancing.signal()` gives the balancing part with times from its start and
the true positions in the controller's {G} (the safety levels reset the tip setpoint and
move the odometry's origin to the base then; its heading stays).

Runs: 20 s of balancing at rest with the 5 s tap (shared by four tests), the square path
with and without rotation and with the first-guess gains (11 s each), for determinism the
turning square's first 1.5 s again and 0.5 s with another seed, 4 s with the rod taken away
(the session's, tests/conftest.py), 6.5 s without anti-windup, 10 s at 400 Hz, each after
the 3 s of start-up: about 102 s simulated.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from blockflow.cli import format_summary
from blockflow.run import simulate

ROOT = Path(__file__).resolve().parents[1]
GRAPH = str(ROOT / "graphs" / "sim.yaml")
CONTROL = str(ROOT / "graphs" / "control" / "control_system.yaml")
T_B = 3.0                    # graphs/sim.yaml: rod.placed_at, the start of balancing

PHI, FALLEN, POSE, TIP, TIP_ERROR = ("rod.phi", "rod.fallen", "plant.pose", "scenario.tip",
                                     "scenario.tip_error")
COMMAND = "control.drive_mode.y"                 # the twist the robot control is asked for
ODOMETRY = "control.odometry.pose"
DUTY_A, DUTY_B = "safety.duty_a", "safety.duty_b"  # what the plant gets (the gates)
RECORD = [PHI, FALLEN, POSE, TIP, TIP_ERROR, COMMAND, "control.tip_setpoint.y",
          ODOMETRY, "plant.twist", "plant.counts", "board.counts",
          "control.robot_control.pwm.duty_a", "control.robot_control.pwm.duty_b",
          "control.direct_jacobi.slip", "safety.level", DUTY_A, DUTY_B]

AT_REST = {"vx": {}, "vy": {}, "w": {}}
NO_TAP = None


def segments(starts, signs, ramp=0.5, length=2.0, v=0.5):
    """0.5 m/s segments of `length` s, each ramped up and down over `ramp` s."""
    times, values = [], []
    for start, sign in zip(starts, signs):
        times += [start, start + ramp, start + length - ramp, start + length]
        values += [0.0, sign * v, sign * v, 0.0]
    return {"times": times, "values": values}


# the tip drives a square: +x (1-3 s), +y (3-5 s), -x (5-7 s), -y (7-9 s), then stands
SQUARE = {"vx": segments([1.0, 5.0], [1, -1]), "vy": segments([3.0, 7.0], [1, -1])}
TURNING = {"times": [1.0, 1.5, 8.5, 9.0], "values": [0.0, 0.5, 0.5, 0.0]}     # 0.5 rad/s
# (2-63, 2-64); kd_divisor: 1 because params merge into the control system's defaults
# (whose angle kd is divided by 20)
FIRST_GUESS = {"pendulum.tip": {"f0": 0.159, "D": 0.7, "kd_divisor": 1},   # kp = 1, kd = 1.4
               "pendulum.angle": {"f0": 1.59, "D": 0.7, "kd_divisor": 1}}  # kp = 100, kd = 14


class Balancing:
    """A run's balancing part: times from its start (T_B), the true pose (POSE) in the
    controller's {G} from then on, as the scenario block takes it: the safety levels moved
    the odometry's origin to the base, its axes (heading) stayed."""

    def __init__(self, result):
        self.result, self.blocks = result, result.blocks
        t, pose = result.signal(POSE)
        self.first = int(np.searchsorted(t, T_B - 1e-9))
        self.origin = pose[self.first].copy()
        heading = result.signal(ODOMETRY)[1][self.first, 2]
        self.turn = self.origin[2] - heading      # the controller's {G} seen in the plant's

    def signal(self, name):
        t, values = self.result.signal(name)
        t, values = t[self.first:] - T_B, values[self.first:]
        if name == POSE:
            (x0, y0, h0), c, s = self.origin, math.cos(self.turn), math.sin(self.turn)
            dx, dy = values[:, 0] - x0, values[:, 1] - y0
            values = np.column_stack([c * dx + s * dy, c * dy - s * dx, values[:, 2] - h0])
        return t, values

    def stamps(self, name):
        return self.result.stamps(name)[self.first:]


def shift(profile):
    return {**profile, "times": [T_B + t for t in profile["times"]]} if profile else profile


def run(duration, path, disturbance=NO_TAP, record=RECORD, overrides=None):
    """`duration` s of balancing after the start-up; the times in `path` and `disturbance`
    count from the start of balancing."""
    if disturbance is not None:
        disturbance = {**disturbance, "start": T_B + disturbance.get("start", 5.0)}
    overrides = {"path": {axis: shift(p) for axis, p in path.items()},
                 "disturbance": disturbance, **(overrides or {})}
    result = simulate(GRAPH, duration=T_B + duration, overrides=overrides,
                      record=list(dict.fromkeys([*record, ODOMETRY])))
    assert result.error is None, result.error
    log = result.blocks["safety"].log
    assert log[8].target == "Drive_joystick_Pendulum (440)", log
    assert log[8].t == pytest.approx(T_B, abs=1e-9), log
    return Balancing(result)


def tilt(result):
    """(t, max over both axes of |phi|) of the true rod."""
    t, phi = result.signal(PHI)
    return t, np.max(np.abs(phi), axis=1)


def rms(values):
    return math.sqrt(np.mean(np.square(values)))


# ---- at rest, tapped at 5 s ------------------------------------------------------------
@pytest.fixture(scope="module")
def rest():
    """20 s at rest with the best gains; the thesis's tap: 0.1 rad at 5 s for 0.24 s (3.2)."""
    return run(20.0, AT_REST, disturbance={"start": 5.0, "duration": "0.24s",
                                           "angle": [0.1, 0.0]})


@pytest.mark.slow
def test_at_rest_the_rod_stays_up_for_20s(rest):
    t, phi = tilt(rest)
    assert rest.signal(FALLEN)[1].max() == 0.0
    assert t[-1] == pytest.approx(20.0)
    assert phi[t < 5.0].max() < 0.01                  # calm before the tap, noise and all


@pytest.mark.slow
def test_the_tap_at_5s_is_recovered_within_2s(rest):
    t, phi = tilt(rest)
    assert phi[(t >= 5.0) & (t < 5.5)].max() > 0.05   # the tap really tilted the rod
    after = np.nonzero((t >= 5.0) & (phi >= 0.01))[0]
    last_above = t[after[-1]]
    assert 5.0 < last_above < 7.0                      # |phi| < 0.01 rad from then on, for good
    # the scenario block says the same in the run summary
    recovery = rest.blocks["scenario"].recovery_time
    assert recovery is not None and recovery < 2.0
    assert recovery == pytest.approx(last_above - 5.0, abs=0.002)


@pytest.mark.slow
def test_the_robot_stays_within_half_a_metre(rest):
    _, pose = rest.signal(POSE)
    excursion = np.hypot(pose[:, 0], pose[:, 1])
    assert excursion.max() < 0.5
    assert excursion[-1000:].max() < 0.02             # and is back home at the end
    assert rest.blocks["scenario"].metrics()["max_excursion_m"] == pytest.approx(
        excursion.max())


@pytest.mark.slow
def test_the_run_summary_reads_like_a_report(rest):
    text = format_summary(rest.result)       # the run's times: balancing from 3 s
    for line in ("duration_s: 20", "max_tip_error_m:", "rms_tip_error_square_m:", "max_phi_rad:",
                 "disturbance: at 8 s, recovered (|phi| < 0.01 rad for 1 s) at 9.",
                 "recovery: recovered", "rod: stayed up", "run p50/p99/max"):
        assert line in text, text


# ---- driving -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def turning():
    return run(11.0, {**SQUARE, "w": TURNING})


@pytest.fixture(scope="module")
def straight():
    return run(11.0, {**SQUARE, "w": {}})


@pytest.mark.slow
def test_the_tip_follows_the_square_while_the_robot_turns(turning):
    """Bound: with the inner loops ideal the tip error obeys e'' + kd e' + kp e = r'' (2-35,
    D = 1); each ramp is a step of r'' = 0.5 m/s / 0.5 s = 1 m/s^2, and a critically damped
    error driven by a step never exceeds r'' / kp = 1 / 33.06 = 0.030 m. 0.04 m leaves a
    third on top for the angle loop, the drive's lag and the Hall noise (the error at rest
    is ~3 mm)."""
    assert turning.signal(FALLEN)[1].max() == 0.0
    t, error = turning.signal(TIP_ERROR)
    assert error.max() < 0.04
    assert error[t > 10.0].max() < 0.005                  # settled when the path is done
    _, tip = turning.signal(TIP)
    assert tip[-1] == pytest.approx([0.0, 0.0], abs=0.005)   # the square is closed
    _, tip_ref = turning.signal("control.tip_setpoint.y")
    assert np.abs(tip_ref).max() == pytest.approx(0.75, abs=0.002)   # 1.5 s at 0.5 m/s
    _, pose = turning.signal(POSE)
    assert pose[-1, 2] == pytest.approx(0.5 * 7.5, abs=0.05)        # it did turn, 3.75 rad
    # the pendulum control's base position: odometry from the quantised encoders, within a
    # millimetre of the truth, and no encoder count mistaken for slip (slip_threshold)
    _, odometry = turning.signal("control.odometry.pose")
    assert np.abs(odometry[:, :2] - pose[:, :2]).max() < 0.001
    assert turning.signal("control.direct_jacobi.slip")[1].max() == 0.0


@pytest.mark.slow
def test_rotation_does_not_disturb_the_tip(turning, straight):
    # 3.2: "Auch auf die Ausregelung der Stabspitze hat die Drehung keinen Einfluss."
    _, pose = straight.signal(POSE)
    assert abs(pose[-1, 2]) < 0.05
    e_turning, e_straight = turning.signal(TIP_ERROR)[1], straight.signal(TIP_ERROR)[1]
    assert rms(e_turning) == pytest.approx(rms(e_straight), rel=0.05)
    assert e_turning.max() == pytest.approx(e_straight.max(), rel=0.1)
    # the two tips' paths lie within the noise floor (~3 mm) of each other
    gap = np.linalg.norm(turning.signal(TIP)[1] - straight.signal(TIP)[1], axis=1)
    assert gap.max() < 0.003


@pytest.mark.slow
def test_first_guess_gains_balance_but_track_clearly_worse(turning):
    sluggish = run(11.0, {**SQUARE, "w": TURNING}, overrides=FIRST_GUESS)
    k = sluggish.blocks["control.pendulum.control"].constants
    assert (k["kp_tip"], k["kd_tip"]) == pytest.approx((1.0, 1.4), abs=0.002)
    assert (k["kp_phi"], k["kd_phi"]) == pytest.approx((100.0, 14.0), abs=0.2)
    assert sluggish.signal(FALLEN)[1].max() == 0.0        # it does balance (3.2.1) ...
    _, phi = tilt(sluggish)
    assert phi.max() < 0.1                                # ... gently (best gains: 0.16 rad)
    best, worse = rms(turning.signal(TIP_ERROR)[1]), rms(sluggish.signal(TIP_ERROR)[1])
    assert worse > 3 * best, (best, worse)                # clearly worse (Fig. 44 vs 45)


# ---- determinism, rod removed, other rate ------------------------------------------------------
@pytest.mark.slow
def test_the_same_run_twice_is_bit_identical(turning):
    # the first 4.5 s of `turning` again, start-up included and into the square's first
    # ramp and the turn (from 1 s of balancing): the same ticks, bit for bit (and the run's
    # length changes none of them)
    again = run(1.5, {**SQUARE, "w": TURNING})
    for name in RECORD:
        n = len(again.result.stamps(name))
        assert n == 4501, name                          # every tick of the 1 kHz domain
        assert np.array_equal(turning.result.signal(name)[1][:n], again.result.signal(name)[1]), name
        assert np.array_equal(turning.result.stamps(name)[:n], again.result.stamps(name)), name
    assert [str(c) for c in turning.blocks["safety"].log if c.t <= 4.5] == \
        [str(c) for c in again.blocks["safety"].log]
    # another seed of the board's noise: another run, from the first ticks of balancing on
    other_seed = run(0.5, {**SQUARE, "w": TURNING}, overrides={"hall": {"noise": 0.5, "seed": 2}})
    n = len(other_seed.signal(COMMAND)[1])
    assert not np.array_equal(again.signal(COMMAND)[1][:n], other_seed.signal(COMMAND)[1])


PRESENT = "control.pendulum.hall.rod_present"


def rod_removed_run():
    """Balancing for 3 s, then the rod is taken away: the session's `rod_removed` (conftest),
    shared with tests/test_sim_safety.py."""
    return run(4.0, AT_REST, overrides={"rod": {"placed_at": T_B, "removed_at": T_B + 3.0}},
               record=[PRESENT, COMMAND, "plant.twist", "safety.level", DUTY_A, DUTY_B,
                       "plant.voltage", "relay.power"])


@pytest.mark.slow
def test_rod_removed_while_balancing_the_command_goes_to_zero_and_the_motors_off(rod_removed):
    result = rod_removed
    t, rod_present = result.signal(PRESENT)
    _, command = result.signal(COMMAND)
    gone = t >= 3.0
    assert rod_present[~gone].min() == 1.0 and rod_present[gone].max() == 0.0
    assert np.any(command[(t > 2.9) & ~gone] != 0.0)            # it was balancing
    assert np.all(command[gone] == 0.0)                          # from the same tick on
    # the safety system: Braking (the zero command, the motors braking) in the same tick,
    # then Ready (no balancing, motors off) once the robot stands (safety/levels.yaml)
    _, level = result.signal("safety.level")
    ready = gone & (level == 410)
    assert np.all(level[~gone] == 440) and level[gone][0] == 450 and ready.any()
    assert np.all(level[gone & ~ready] == 450) and np.all(level[t >= t[ready][0]] == 410)
    for duty in (DUTY_A, DUTY_B):
        assert np.any(result.signal(duty)[1][(t > 2.9) & ~gone] != 0.0)
        assert np.all(result.signal(duty)[1][ready] == 0.0)
    _, twist = result.signal("plant.twist")
    assert np.abs(twist[t > 3.5]).max() < 0.01                   # and the robot stopped


@pytest.mark.slow
def test_without_anti_windup_the_tap_topples_the_rod_and_the_robot_stops():
    # velocity_window off: the tap's command (~1.8 m/s within 20 ms) saturates the drive at
    # its torque limit (~13.7 m/s^2), the command runs away from the robot and the rod falls;
    # once the sensors read it beyond their limits (angle_ok 0) the command is zero
    ok = "control.pendulum.hall.angle_ok"
    result = run(6.5, AT_REST, {"start": 5.0}, record=[FALLEN, ok, COMMAND, "plant.twist"],
                 overrides={"pendulum.velocity_window": None})
    t, fallen = result.signal(FALLEN)
    assert 5.0 < t[np.argmax(fallen)] < 5.3
    figures = result.blocks["scenario"].metrics()
    assert figures["rod"] == "fell" and 5.0 < figures["time_to_fall_s"] < 5.3   # from 3 s
    lost = t >= 5.3                                   # lying at 0.5 rad, the pulse over
    assert result.signal(ok)[1][lost].max() == 0.0
    assert np.all(result.signal(COMMAND)[1][lost] == 0.0)
    assert np.abs(result.signal("plant.twist")[1][t > 6.0]).max() < 0.01
    assert figures["max_excursion_m"] < 0.2


@pytest.mark.slow
def test_the_same_graph_balances_at_the_robots_400Hz():
    # only the rate changes (4.3.1: the robot runs at 400 Hz); every gain is in Hz, 1/s or s
    result = run(10.0, {**SQUARE, "w": TURNING}, overrides={"rate": "400Hz"})
    t, phi = tilt(result)
    assert len(t) == 4001 and len(result.result.signal(PHI)[0]) == 1200 + 4001
    assert result.signal(FALLEN)[1].max() == 0.0
    assert result.signal(TIP_ERROR)[1].max() < 0.05
    assert phi[t > 9.5].max() < 0.05


# ---- the control system alone, from the hardware's signals -----------------------------
HARDWARE_SHAPED = """
blockflow: 1
name: control-on-constants
domains: {control: {period: 2.5ms, default: true}, laser: {period: 10ms}}
blocks:
  counters: {type: constant, params: {value: [0, 0, 0, 0, 0, 0]}}      # flink_counter.counts
  hall_adc: {type: constant, params: {value: HALL}}                    # hall_adc.counts
  joystick: {type: constant, params: {value: COMMAND}}                 # joystick.velocity
  ranges: {type: constant, domain: laser, params: {value: [5.0, 5.0, 5.0]}}  # laser_scanner:
  angles: {type: constant, domain: laser, params: {value: [-1.0, 0.0, 1.0]}} # nothing near
  control:
    type: subsystem
    file: CONTROL
    params: {mode: MODE}
    inputs: {counts: counters.y, hall: hall_adc.y, command: joystick.y, ranges: ranges.y,
             angles: angles.y}
"""


@pytest.mark.parametrize("mode, hall, command, moves", [
    (1, [2020, 2013, 2044, 2028], [0.3, 0.0, 0.0], False),   # balancing, but no rod: still
    (0, [2020, 2013, 2044, 2028], [0.3, 0.0, 0.0], True),    # driving: the wheels are driven
    (0, [2020, 2013, 2044, 2028], [0.0, 0.0, 0.0], False),   # driving at zero command
])
def test_the_control_system_runs_on_hardware_shaped_signals(tmp_path, mode, hall, command,
                                                            moves):
    graph = tmp_path / "hw.yaml"
    graph.write_text(HARDWARE_SHAPED.replace("CONTROL", CONTROL).replace("MODE", str(mode))
                     .replace("HALL", str(hall)).replace("COMMAND", str(command)))
    result = simulate(str(graph), duration=0.05,
                      record=["control.robot_control.pwm.duty_a",
                              "control.robot_control.pwm.duty_b",
                              "control.pendulum.hall.rod_present"])
    assert result.error is None
    _, a = result.signal("control.robot_control.pwm.duty_a")
    _, b = result.signal("control.robot_control.pwm.duty_b")
    assert a.shape[1] == b.shape[1] == 6
    assert result.signal("control.pendulum.hall.rod_present")[1].max() == 0.0
    assert np.any(a[:, :3] + b[:, :3] > 0) == moves
    assert np.all(a * b == 0.0)                                    # one channel per motor
