"""Every transition of safety/levels.yaml, ignored events, the e-stop, the entry actions."""

from pathlib import Path

import numpy as np
import pytest

from safety_rig import LEVELS, STUB, Rig, shortest_paths, transitions
from blockflow.safety import load_levels

OMNIMOBOT = load_levels(str(LEVELS))
DUTIES = ("duty_a", "duty_b")


@pytest.fixture(scope="module")
def rig():
    return Rig()


@pytest.mark.parametrize("source,event,target", transitions(OMNIMOBOT),
                         ids=[f"{s}-{e}" for s, e, _ in transitions(OMNIMOBOT)])
def test_transition(rig, source, event, target):
    rig.reset()
    rig.walk(source)
    before = len(rig.safety.log)
    origin = rig.go(event)
    assert rig.safety.level_name == target
    change = rig.safety.log[-1]
    assert len(rig.safety.log) == before + 1
    number = {n: l.number for n, l in OMNIMOBOT.levels.items()}
    assert (change.source, change.target, change.event) == \
        (f"{source} ({number[source]})", f"{target} ({number[target]})", event)
    assert change.origin.startswith(origin)
    assert change.t == pytest.approx((rig.t - rig.period) * 1e-9)


def test_the_figure_61_sequence_is_declared():
    """The main line of Fig. 61 as the issue lists it, event by event."""
    expected = [("Off", "Initializing"), ("Initializing", "Initialized"),
                ("Initialized", "Power_on"), ("Power_on", "Homing_Rad1"),
                ("Homing_Rad1", "Homing_Rad2"), ("Homing_Rad2", "Homing_Rad3"),
                ("Homing_Rad3", "Ready"), ("Ready", "Drive_joystick"),
                ("Drive_joystick", "Drive_joystick_Pendulum"), ("Emergency", "Ready"),
                ("Drive_joystick_Pendulum", "Braking"), ("Braking", "Ready"),
                ("LowEmergency", "ControlStopping"), ("ControlStopping", "Off")]
    pairs = {(s, t) for s, _, t in transitions(OMNIMOBOT)}
    for pair in expected:
        assert pair in pairs, pair
    numbers = {n: l.number for n, l in OMNIMOBOT.levels.items()}
    assert numbers == {"Off": 100, "Initializing": 110, "Initialized": 200, "LowEmergency": 210,
                       "Power_on": 220, "Homing_Rad1": 300, "Homing_Rad2": 310,
                       "Homing_Rad3": 320, "Emergency": 400, "Ready": 410,
                       "Drive_joystick": 420, "Drive_joystick_Pendulum": 440,
                       "Braking": 450, "ControlStopping": 500}


STAYING = [n for n, l in OMNIMOBOT.levels.items() if l.timeout is None or l.timeout[0] > 0]
"""Levels that stay for a tick whatever happens (LowEmergency leaves after one)."""


@pytest.mark.parametrize("level", STAYING)
def test_events_a_level_does_not_accept_change_nothing_and_are_logged(rig, level):
    rig.reset()
    rig.walk(level)
    accepted = OMNIMOBOT.levels[level].events
    refused = [e for e in OMNIMOBOT.events if e not in accepted]
    assert refused
    before = len(rig.safety.log)
    for event in refused:
        rig.safety.raise_event(event)
    rig.tick()
    assert rig.safety.level_name == level
    assert len(rig.safety.log) == before
    logged = list(rig.safety.ignored)[-len(refused):]
    assert [i.event for i in logged] == refused
    assert all(i.level.startswith(level) and "does not accept" in i.reason for i in logged)


AFTER_ESTOP = {"Power_on": "LowEmergency", "Homing_Rad1": "LowEmergency",
               "Homing_Rad2": "LowEmergency", "Homing_Rad3": "LowEmergency",
               "Ready": "Emergency", "Drive_joystick": "Emergency",
               "Drive_joystick_Pendulum": "Emergency", "Braking": "Emergency"}
DOWN = {"LowEmergency": ["LowEmergency", "ControlStopping", "Off"], "Emergency": ["Emergency"]}
"""Where an e-stop leads, tick by tick: LowEmergency goes on to Off by itself (decision 3)."""


def test_the_estop_is_checked_in_every_powered_level():
    powered = {n for n, l in OMNIMOBOT.levels.items() if l.outputs["power_led"].value == 1.0}
    checked = {n for n, l in OMNIMOBOT.levels.items()
               if l.checks["estop_ok"] is not None and l.checks["estop_ok"].expect}
    assert powered == checked == set(AFTER_ESTOP)


@pytest.mark.parametrize("level,emergency", AFTER_ESTOP.items())
def test_estop_in_a_powered_level_zeroes_the_duty_cycles_in_the_same_tick(rig, level, emergency):
    rig.reset()
    rig.walk(level)
    rig.tick()
    plant, pwm = rig.blocks["plant"], rig.blocks["pwm"]
    leaves = OMNIMOBOT.levels[level].outputs["duty_a"].kind == "leave"
    if leaves:   # the controller's non-zero duty reaches the plant
        np.testing.assert_array_equal(plant.seen["duty_a"], pwm.values["a"])
        assert np.any(plant.seen["duty_a"] != 0)
    rig.set_input("estop_ok", False)
    t = rig.t
    rig.tick()
    assert rig.safety.level_name == emergency
    assert rig.safety.log[-1].t == pytest.approx(t * 1e-9)
    assert rig.safety.gates["emergency_led"].value == 1.0
    seen = []
    for _ in range(60):
        for name, port in zip(DUTIES, ("duty_a", "duty_b")):
            np.testing.assert_array_equal(rig.safety.gates[name].value, 0.0)
            np.testing.assert_array_equal(plant.seen[port], 0.0)   # what the plant was given
        if not seen or seen[-1] != rig.safety.level_name:
            seen.append(rig.safety.level_name)
        rig.tick()
    assert seen == DOWN[emergency]


def test_entry_actions_drive_the_homing_sequence(rig):
    """Fig. 61 with the homing hand-over of 4.3.1.2 done by entry actions."""
    rig.reset()
    s, blocks = rig.safety, rig.blocks
    homing, switch, offset = blocks["homing"], blocks["homing_switch"], blocks["offset"]
    q = blocks["q"].y.value
    rig.walk("Power_on")
    assert homing.selected == [] and switch.current == 1        # released, homing rates
    rig.go("Start_homing")
    assert s.level_name == "Homing_Rad1" and homing.selected == [3]
    q[3] = 0.7                                                  # axis 3 turned to its sensor
    rig.tick()
    rig.go("Homing_Rad1_done")
    assert s.level_name == "Homing_Rad2" and homing.selected == [4]
    # offset of axis 3 := -q + sensor position; axis 4 := -q (4.3.1.2)
    assert offset.offsets[3] == pytest.approx(1.776 - 0.7)
    q[4] = -0.25
    rig.tick()
    rig.go("Homing_Rad2_done")
    assert homing.selected == [5]
    assert offset.offsets[4] == pytest.approx(2.833 + 0.25)
    rig.go("Homing_Rad3_done")
    assert s.level_name == "Ready"
    assert homing.selected == [0, 1, 2, 3, 4, 5] and switch.current == 0
    assert offset.offsets[5] == pytest.approx(5.6997)
    rig.go("Approval")
    assert blocks["mode"].current == 0
    rig.go("Rod_present")
    assert s.level_name == "Drive_joystick_Pendulum" and blocks["mode"].current == 1


def test_rod_removed_while_balancing_switches_the_motors_off(rig):
    rig.reset()
    rig.walk("Drive_joystick_Pendulum")
    rig.tick()
    assert np.any(rig.blocks["plant"].seen["duty_a"] != 0)
    rig.set_input("rod_present", False)
    rig.set_input("standstill", False)                  # still moving
    rig.tick(10)
    assert rig.safety.level_name == "Braking"           # the controller brakes: duties left
    assert rig.blocks["mode"].current == 1              # (the rod control's command is 0)
    np.testing.assert_array_equal(rig.blocks["plant"].seen["duty_a"], rig.blocks["pwm"].values["a"])
    rig.set_input("standstill", True)
    rig.tick()
    assert rig.safety.level_name == "Ready"
    assert rig.safety.log[-1].event == "Stopped"
    np.testing.assert_array_equal(rig.blocks["plant"].seen["duty_a"], 0.0)
    np.testing.assert_array_equal(rig.blocks["plant"].seen["duty_b"], 0.0)
    assert rig.blocks["mode"].current == 0


def test_braking_that_does_not_stop_in_2_s_cuts_the_motors(rig):
    rig.reset()
    rig.walk("Drive_joystick_Pendulum")
    rig.set_input("rod_present", False)
    rig.set_input("standstill", False)
    rig.tick()
    assert rig.safety.level_name == "Braking"
    rig.t = rig.safety._entered_ns + 2_000_000_000
    rig.tick()
    assert rig.safety.level_name == "Emergency"
    assert rig.safety.log[-1].event == "Braking_failed"
    np.testing.assert_array_equal(rig.blocks["plant"].seen["duty_a"], 0.0)


def test_a_rod_leaning_too_far_is_lost_too(rig):
    """Hall sensors beyond their limits (4.3.1.1): the rod cannot be balanced any more."""
    rig.reset()
    rig.walk("Drive_joystick_Pendulum")
    rig.set_input("rod_angle_ok", False)          # the rod is still present, but leaning
    rig.tick()
    assert rig.safety.level_name == "Braking"
    assert rig.safety.log[-1].origin == "input rod_angle_ok"


def test_buttons_held_and_released(rig):
    """A button held for many ticks raises its event once the level checks it; a level
    that ignores it stays put."""
    rig.reset()
    rig.walk("Ready")
    panel = rig.blocks["buttons"]
    panel.set("approval", 1)
    rig.tick(5)
    assert rig.safety.level_name == "Drive_joystick"
    assert [c.event for c in rig.safety.log].count("Approval") == 1
    panel.set("approval", 0)
    panel.set("emergency_reset", 1)        # ignored outside the emergency levels
    rig.tick(5)
    assert rig.safety.level_name == "Drive_joystick"


def test_priority_failed_check_beats_timeout_and_operator(rig):
    """Power_on: e-stop failing, its timeout due and an operator stop in the same tick:
    the check wins; the operator's event is logged as not applied."""
    rig.reset()
    rig.walk("Power_on")
    rig.t = rig.safety._entered_ns + 200_000_000          # timeout (100 ms) due
    rig.safety.raise_event("Do_Control_stop", "operator")
    rig.set_input("estop_ok", False)
    rig.tick()
    assert rig.safety.level_name == "LowEmergency"
    assert rig.safety.log[-1].event == "Do_LowEmergency"
    assert rig.safety.ignored[-1].event == "Do_Control_stop"
    assert "came first" in rig.safety.ignored[-1].reason


def test_priority_the_guard_then_the_fault_beat_everything(rig):
    """The level's guard (e-stop closed) is looked at first, then the fault, then checks."""
    rig.reset()
    rig.walk("Ready")
    rig.set_input("approval", True)
    rig.set_input("estop_ok", False)
    rig.safety.fault("test")
    rig.tick()
    assert rig.safety.level_name == "Emergency"
    assert rig.safety.log[-1].event == "Do_Emergency"
    assert rig.safety.log[-1].origin == "input estop_ok"
    rig.reset()
    rig.walk("Ready")
    rig.set_input("approval", True)
    rig.safety.fault("test")
    rig.tick()
    assert rig.safety.level_name == "Emergency"
    assert rig.safety.log[-1].event == "Fault"
    assert rig.safety.log[-1].origin == "fault: test"


def test_timeout_counts_from_entering_the_level(rig):
    rig.reset()
    rig.walk("Power_on")
    entered = rig.safety._entered_ns
    while rig.t < entered + 100_000_000:                    # 100 ms timeout, 2.5 ms ticks
        rig.tick()
        assert rig.safety.level_name == "Power_on"
    rig.tick()
    assert rig.safety.level_name == "Homing_Rad1"
    assert rig.safety.log[-1].t == pytest.approx((entered + 100_000_000) * 1e-9)


def test_paths_reach_every_level():
    assert set(shortest_paths(OMNIMOBOT)) == set(OMNIMOBOT.levels)


def test_balancing_starts_where_the_robot_stands(rig):
    """Drive_joystick_Pendulum's entry: tip setpoint := (0, 0), the odometry's origin moved
    to the base with its heading kept, the rod control restarted."""
    rig.reset()
    blocks = rig.blocks
    rig.walk("Drive_joystick")
    blocks["tip_vel"].y.value[:] = [1.0, -2.0]     # the setpoint runs away while driving
    blocks["odometry"].set_pose(0.5, 0.25, 0.3)
    rig.tick(4)          # the integrator's output: the state before this tick's input
    assert blocks["tip_setpoint"].y.value == pytest.approx([0.0075, -0.015])   # 3 × 2.5 ms
    blocks["tip_vel"].y.value[:] = 0.0
    rig.trigger("Rod_present")
    rig.tick()
    assert rig.safety.level_name == "Drive_joystick_Pendulum"
    assert blocks["odometry"].pose.value == pytest.approx([0.0, 0.0, 0.3])
    # rod_control is the stub's `pendulum` signals here: its reset put rod_present back to 0
    assert blocks["pendulum"].values["rod_present"] == 0.0
    rig.satisfy()
    rig.tick()
    assert blocks["tip_setpoint"].y.value == pytest.approx([0.0, 0.0])
    assert rig.safety.level_name == "Drive_joystick_Pendulum"


def test_decision_1_the_originals_pendulum_approval_is_one_line(tmp_path):
    """safety/levels.yaml, decision 1: with `Rod_present: {to: Drive_joystick_Pendulum,
    requires: {approval: true}}` (the original's approval-pendulum button) the rod alone
    does not start the balancing; the rod and the button do."""
    root = LEVELS.parent
    text = LEVELS.read_text()
    old = "events: {Rod_present: Drive_joystick_Pendulum,"
    assert old in text
    (tmp_path / "levels.yaml").write_text(text.replace(old, "events: {Rod_present: {to: "
                                          "Drive_joystick_Pendulum, requires: {approval: true}},"))
    (tmp_path / "sim.yaml").write_text((root / "sim.yaml").read_text())
    flat = (Path(__file__).parent / "levels" / "flat.yaml").read_text()
    (tmp_path / "flat.yaml").write_text(flat.replace("../../../safety/sim.yaml", "sim.yaml"))
    stub = STUB.read_text().replace("safety: ../levels/flat.yaml",
                                    f"safety: {tmp_path / 'flat.yaml'}")
    (tmp_path / "stub.yaml").write_text(stub)
    rig = Rig(tmp_path / "stub.yaml")
    rig.walk("Drive_joystick")
    rig.set_input("approval", False)
    rig.set_input("rod_present", True)
    rig.tick(5)
    assert rig.safety.level_name == "Drive_joystick"
    assert rig.safety.ignored[-1].reason == ("Drive_joystick -> Drive_joystick_Pendulum on "
                                             "Rod_present requires approval: true")
    rig.set_input("approval", True)
    rig.tick()
    assert rig.safety.level_name == "Drive_joystick_Pendulum"
