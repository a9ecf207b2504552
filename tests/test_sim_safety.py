"""graphs/sim.yaml under safety/sim.yaml: Fig. 61 on the full simulated robot (issue 5,
"Done when", on the plant; issue 4: rod removed → motors off).

The operator panel's script (graphs/sim.yaml `operator`) starts the software, resets the
e-stop, the three steering axes are homed by the levels' entry actions, approval lets the
robot drive, the rod put on at T_B starts the balancing. Runs: one to 1 s into the
balancing with the e-stop opened then (5.3 s simulated, shared by the tests below), the
rod-removal run of tests/test_sim.py (the session's, tests/conftest.py), and `blockflow run` for 3.1 s.
"""

import math

import numpy as np
import pytest
import yaml

from blockflow.cli import format_summary, main
from blockflow.blocks.omnimobot.robot import HOMING_SENSOR_ANGLES
from blockflow.run import simulate
from test_sim import GRAPH, ODOMETRY, PRESENT, T_B
from test_sim import run as run_balancing

pytestmark = pytest.mark.slow                  # every test here is on a run of graphs/sim.yaml

with open(GRAPH) as file:
    SCRIPT = yaml.safe_load(file)["params"]["operator"]   # the graph's own operator
ESTOP_AT = T_B + 1.0                       # the e-stop opened 1 s into the balancing
LEVEL, DUTY_A, DUTY_B, WATCHDOG = "safety.level", "safety.duty_a", "safety.duty_b", \
    "safety.watchdog"
POWER, VOLTAGE, CURRENT = "relay.power", "plant.voltage", "plant.current"
TRUE_STEERING = "plant.phi_lr"
STEERING = "control.robot_control.joints.y1"            # the controller's (with offsets)
COMMAND, TIP_SETPOINT = "control.drive_mode.y", "control.tip_setpoint.y"
RECORD = [LEVEL, DUTY_A, DUTY_B, WATCHDOG, POWER, VOLTAGE, CURRENT, TRUE_STEERING, STEERING, COMMAND,
          TIP_SETPOINT, ODOMETRY, "rod.phi", "plant.homing_sensor"]

# Fig. 61 up to balancing: (from, to, event, origin) and when (s; None: checked below)
SEQUENCE = [("Off", "Initializing", "Do_Init", "buttons script", 0.1),
            ("Initializing", "Initialized", "Init_done", "timeout", 0.11),
            ("Initialized", "Power_on", "Estop_released", "input estop_ok", 0.3),
            ("Power_on", "Homing_Rad1", "Start_homing", "timeout", 0.4),
            ("Homing_Rad1", "Homing_Rad2", "Homing_Rad1_done", "input homing_sensor_1", None),
            ("Homing_Rad2", "Homing_Rad3", "Homing_Rad2_done", "input homing_sensor_2", None),
            ("Homing_Rad3", "Ready", "Homing_Rad3_done", "input homing_sensor_3", None),
            ("Ready", "Drive_joystick", "Approval", "input approval", 2.5),
            ("Drive_joystick", "Drive_joystick_Pendulum", "Rod_present", "input rod_present",
             T_B)]
NUMBERS = {"Off": 100, "Initializing": 110, "Initialized": 200, "Power_on": 220,
           "Homing_Rad1": 300, "Homing_Rad2": 310, "Homing_Rad3": 320, "Ready": 410,
           "Drive_joystick": 420, "Drive_joystick_Pendulum": 440, "Emergency": 400}


def wrap(angle):
    return (angle + np.pi) % (2 * np.pi) - np.pi


def changes(result):
    return [(c.source.split()[0], c.target.split()[0], c.event, c.origin, c.t)
            for c in result.blocks["safety"].log]


@pytest.fixture(scope="module", params=[False, True], ids=["interpreted", "compiled"])
def estop(request):
    """The e-stop run, interpreted and with every domain compiled (issue 16: the same)."""
    script = [*SCRIPT, {"at": ESTOP_AT, "set": {"estop_ok": False}}]
    result = simulate(GRAPH, duration=ESTOP_AT + 0.3, overrides={"operator": script},
                      record=RECORD, compile=request.param)
    assert result.error is None, result.error
    return result


def at(result, name, t):
    """The recorded value of `name` in the tick at time t."""
    times, values = result.signal(name)
    i = int(np.searchsorted(times, t - 1e-9))
    assert times[i] == pytest.approx(t, abs=1e-9)
    return values[i]


# ---- the sequence ----------------------------------------------------------------------------
def test_the_operator_walks_fig_61_up_to_balancing(estop):
    log = changes(estop)
    assert [c[:4] for c in log[:9]] == [s[:4] for s in SEQUENCE]
    for (*_, t), (*_, expected) in zip(log, SEQUENCE):
        if expected is not None:
            assert t == pytest.approx(expected, abs=1e-9)
    # the homing: each axis homed within 1 s at 0.2 rad/s (0.1 rad below its sensor at start)
    homing = [log[i][4] - log[i - 1][4] for i in (4, 5, 6)]
    assert all(0.0 < d < 1.0 for d in homing), homing
    assert log[6][4] < 2.5                         # Ready before the approval button
    assert len(estop.blocks["safety"].ignored) == 0
    # every tick's recorded level is the one the log says
    t, level = estop.signal(LEVEL)
    expected = np.full(len(t), 100.0)
    for _, target, _, _, when in log:
        expected[t >= when - 1e-9] = NUMBERS[target]
    np.testing.assert_array_equal(level, expected)


def test_each_homing_level_ends_at_its_sensor_and_the_offsets_are_within_a_milliradian(estop):
    log = changes(estop)
    for axis, change in enumerate(log[4:7]):
        # the level ended in the tick the sensor tripped: the true angle had just reached it
        # (0.2 rad/s: 0.2 mrad per tick)
        true = at(estop, TRUE_STEERING, change[4])[axis] % (2 * math.pi)
        assert HOMING_SENSOR_ANGLES[axis] <= true < HOMING_SENSOR_ANGLES[axis] + 1e-3, axis
        assert at(estop, "plant.homing_sensor", change[4])[axis] == 1.0
    ready = log[6][4]
    t, measured = estop.signal(STEERING)
    true = estop.signal(TRUE_STEERING)[1]
    error = np.abs(wrap(measured - true))
    # Ready's entry latches axis 3 in the middle of its tick: from the next one on, while
    # driving and balancing
    assert error[t > ready].max() < 1e-3
    assert error[t < ready - 0.01].max() > 0.05        # before homing: the offsets unknown


def test_the_motors_are_off_before_power_on_and_in_ready(estop):
    t, level = estop.signal(LEVEL)
    duties = np.hstack([estop.signal(DUTY_A)[1], estop.signal(DUTY_B)[1]])
    off = (level < 220) | (level == 410)               # Off, Initializing, Initialized, Ready
    assert np.all(duties[off] == 0.0)
    assert np.abs(duties[(level >= 300) & (level <= 320)]).max() > 0.01   # homing: driven
    # the relay: no power until the watchdog toggles (from Initializing on)
    power = estop.signal(POWER)[1]
    assert np.all(power[t < 0.1] == 0.0) and np.all(power[(t >= 0.1) & (t < ESTOP_AT)] == 1.0)


def test_balancing_starts_where_the_robot_stands(estop):
    # Drive_joystick_Pendulum's entry actions in the tick the rod arrives: tip setpoint
    # reset, the odometry's origin moved to the base (heading kept), balancing selected
    assert at(estop, TIP_SETPOINT, T_B + 0.001) == pytest.approx([0.0, 0.0], abs=1e-12)
    before, now = at(estop, ODOMETRY, T_B - 0.001), at(estop, ODOMETRY, T_B)
    assert np.abs(before[:2]).max() > 1e-3            # the homing moved the robot
    assert now[:2] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert now[2] == pytest.approx(before[2], abs=1e-5)
    t, command = estop.signal(COMMAND)
    assert np.all(command[t < T_B] == 0.0)             # the trajectory stands still until 11 s
    assert np.abs(command[(t > T_B) & (t < ESTOP_AT)]).max() > 0.01   # the rod is balanced
    phi = estop.signal("rod.phi")[1]
    assert np.abs(phi[(t >= T_B) & (t < ESTOP_AT)]).max() < 0.02


# ---- e-stop while balancing --------------------------------------------------------------------
def test_estop_while_balancing_is_an_emergency_in_the_same_tick(estop):
    log = changes(estop)
    assert log[9:] == [("Drive_joystick_Pendulum", "Emergency", "Do_Emergency",
                        "input estop_ok", pytest.approx(ESTOP_AT, abs=1e-9))]
    t, level = estop.signal(LEVEL)
    after = t >= ESTOP_AT - 1e-9
    assert np.all(level[after] == 400)
    for name in (DUTY_A, DUTY_B):
        duty = estop.signal(name)[1]
        assert np.abs(duty[(t > ESTOP_AT - 0.1) & ~after]).max() > 0.0   # balancing until then
        assert np.all(duty[after] == 0.0)                                 # from that tick on
    watchdog = estop.signal(WATCHDOG)[1]
    assert np.all(watchdog[after] == watchdog[after][0])                  # stopped toggling


def test_the_relay_cuts_the_motor_power_when_the_watchdog_stops(estop):
    t, power = estop.signal(POWER)
    dropped = t[np.argmax((power == 0.0) & (t > ESTOP_AT))]
    assert ESTOP_AT + 0.019 < dropped <= ESTOP_AT + 0.022      # watchdog_relay timeout 20 ms
    assert np.all(power[t >= dropped] == 0.0)
    voltage, current = estop.signal(VOLTAGE)[1], estop.signal(CURRENT)[1]
    assert np.abs(voltage[(t > ESTOP_AT - 0.1) & (t < ESTOP_AT)]).max() > 0.1
    assert np.all(voltage[t > ESTOP_AT] == 0.0)                 # duty 0 ...
    # ... with the bridge powered, the turning motors still brake (back-EMF current); once
    # the relay drops, no current flows: the motors are unpowered
    assert np.abs(current[(t > ESTOP_AT + 0.001) & (t < dropped)]).max() > 0.01
    assert np.all(current[t > dropped] == 0.0)


# ---- rod removed while balancing (the run of tests/test_sim.py) ---------------------------------
def test_rod_removed_while_balancing_brakes_then_ready_with_the_motors_off(rod_removed):
    """Decision 2 of safety/levels.yaml: Braking, then Ready once the robot stands. The rod
    is taken away at rest, so the robot stands within a few ticks."""
    run = rod_removed
    log = changes(run.result)
    assert log[9:11] == [("Drive_joystick_Pendulum", "Braking", "Rod_removed", "input rod_present",
                          pytest.approx(T_B + 3.0, abs=1e-9)),
                         ("Braking", "Ready", "Stopped", "input standstill", log[10][4])]
    assert len(log) == 11 and log[10][4] - log[9][4] < 0.5
    t, present = run.signal(PRESENT)
    ready = t >= log[10][4] - T_B - 1e-9
    # duty 0 on every motor from Ready; the plant reports the voltage applied during the
    # tick before (robot_plant), so 0 V from the next one on
    voltage = run.signal(VOLTAGE)[1]
    assert np.abs(voltage[(t > 2.9) & (t < 3.0)]).max() > 0.1
    assert np.all(voltage[t > t[ready][0]] == 0.0)
    # in Ready the watchdog still toggles: the power stays, the motors are off by duty 0
    assert np.all(run.signal(POWER)[1] == 1.0)
    assert run.blocks["control.drive_mode"].current == 0      # no balancing any more


@pytest.fixture(scope="module")
def rod_lost_driving():
    """Balancing, the tip driven at 0.5 m/s in x from 0.2 s (ramped over 0.5 s), the rod
    taken away 1.5 s into the balancing: the robot at speed when it loses the rod."""
    path = {"vx": {"times": [0.2, 0.7], "values": [0.0, 0.5]}, "vy": {}, "w": {}}
    return run_balancing(2.5, path, overrides={"rod": {"placed_at": T_B, "removed_at": T_B + 1.5}},
                         record=[LEVEL, DUTY_A, DUTY_B, "plant.twist", "plant.pose",
                                 "control.twist_g"])


def test_rod_lost_at_speed_the_robot_brakes_below_5_mm_s_before_the_duties_go_to_0(
        rod_lost_driving):
    """Decision 2 (the original's lost-stick branch): Braking with the motors driven to a
    standstill (|vx|, |vy| < 5 mm/s, |w| < 0.005 rad/s measured), then Ready, duty 0; the
    stopping distance is printed (pytest -s)."""
    result = rod_lost_driving.result
    log = [c for c in changes(result) if c[4] > T_B]
    assert [c[:4] for c in log] == [
        ("Drive_joystick_Pendulum", "Braking", "Rod_removed", "input rod_present"),
        ("Braking", "Ready", "Stopped", "input standstill")]
    lost, stopped = log[0][4], log[1][4]
    t, twist = result.signal("plant.twist")
    speed = np.hypot(twist[:, 0], twist[:, 1])
    at_loss = speed[np.searchsorted(t, lost - 1e-9)]
    assert at_loss > 0.3                                       # it was driving
    measured = result.signal("control.twist_g")[1][np.searchsorted(t, stopped - 1e-9)]
    assert np.all(np.abs(measured) < 0.005)
    braking = (t >= lost - 1e-9) & (t < stopped - 1e-9)
    duties = np.hstack([result.signal(DUTY_A)[1], result.signal(DUTY_B)[1]])
    assert np.abs(duties[braking]).max() > 0.05                 # driven while braking
    assert np.all(duties[t >= stopped - 1e-9] == 0.0)           # off from Ready on
    assert speed[np.searchsorted(t, stopped - 1e-9)] < 0.01     # the true speed, too
    pose = result.signal("plant.pose")[1]
    i, j = np.searchsorted(t, [lost - 1e-9, stopped - 1e-9])
    # the joint controller brakes to its setpoint, which stopped with the command: the base
    # overshoots it and comes back; the stopping distance is the farthest it got
    away = np.hypot(pose[i:j + 1, 0] - pose[i, 0], pose[i:j + 1, 1] - pose[i, 1])
    distance, net = float(away.max()), float(away[-1])
    print(f"\nrod lost at {at_loss:.3f} m/s: a standstill after {stopped - lost:.3f} s, "
          f"stopping distance {distance * 1e3:.1f} mm (at rest {net * 1e3:.1f} mm from the "
          f"point of loss), then Ready (duty 0)")
    assert 0.0 < distance < 0.1 and stopped - lost < 2.0


# ---- what a person sees ------------------------------------------------------------------------
def test_blockflow_run_prints_each_level_change_once_and_the_summary_counts_them(capsys):
    assert main(["run", GRAPH, "--duration", "3.1"]) == 0
    out = capsys.readouterr().out
    live, summary = out.split("ran 3.1 s simulated", 1)
    assert "safety: level Off (100)" in live
    for source, target, event, origin, _ in SEQUENCE:
        line = (f"{NUMBERS[source]}) -> {target} ({NUMBERS[target]})  on {event} ({origin})")
        assert f"s  {source} ({line}" in live, line
        assert line not in summary, line
    assert f"  level changes: {len(SEQUENCE)} (said above)\n" in summary
    assert "safety:     3.0000 s  Drive_joystick (420) -> Drive_joystick_Pendulum (440)" in live
    assert "  level: Drive_joystick_Pendulum (440)\n" in summary
    assert "scenario:\n  start_s: 3\n  duration_s: 0.1\n" in summary


def test_the_summary_of_the_estop_run_ends_in_emergency(estop):
    text = format_summary(estop)
    assert "  level: Emergency (400)\n" in text
    assert "Drive_joystick_Pendulum (440) -> Emergency (400)  on Do_Emergency (input estop_ok)" \
        in text
    assert "relay:\n  power: off" in text


def test_estop_while_homing_goes_down_to_off_by_itself():
    """Decision 3 of safety/levels.yaml (the original's LowEmergency): the e-stop opened
    while homing: LowEmergency in that tick, ControlStopping the next, Off 100 ms later;
    the motors off from the e-stop on, the watchdog stopped."""
    script = [*SCRIPT[:2], {"at": 0.6, "set": {"estop_ok": False}}]
    result = simulate(GRAPH, duration=0.9, overrides={"operator": script},
                      record=[LEVEL, DUTY_A, DUTY_B, WATCHDOG])
    assert result.error is None, result.error
    log = changes(result)
    assert [c[:3] for c in log[4:]] == [("Homing_Rad1", "LowEmergency", "Do_LowEmergency"),
                                        ("LowEmergency", "ControlStopping", "Do_Control_stop"),
                                        ("ControlStopping", "Off", "Control_Stopping_done")]
    assert log[4][4] == pytest.approx(0.6, abs=1e-9)
    assert log[5][4] == pytest.approx(0.601, abs=1e-9) and log[6][4] == pytest.approx(0.701, abs=1e-9)
    t = result.signal(LEVEL)[0]
    after = t >= 0.6 - 1e-9
    duties = np.hstack([result.signal(DUTY_A)[1], result.signal(DUTY_B)[1]])
    assert np.abs(duties[(t > 0.45) & ~after]).max() > 0.0 and np.all(duties[after] == 0.0)
    watchdog = result.signal(WATCHDOG)[1]
    assert np.all(watchdog[after] == 0.0)
