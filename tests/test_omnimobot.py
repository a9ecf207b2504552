"""graphs/omnimobot.yaml against graphs/sim.yaml (issue 6: "the two top files differ only in
I/O, clock and rate"): both load the same control system file, whose flattened blocks must
match block by block (type, domain, inputs, params) except for the robot's gains (4.5); every
other top-level block is I/O (the robot's hardware, the simulation's stand-ins for it); the
domains differ in the control rate (and the robot's SCHED_FIFO priority), the run in the
clock; the two levels files are one set of levels with different bindings. Loading only: no
device is touched (tests/io/test_flink_omnimobot.py runs the robot graph)."""

import math
from pathlib import Path

import pytest

from blockflow.blocks.omnimobot.pendulum import Gains
from blockflow.graph import build_file
from blockflow.load import load
from blockflow.safety.spec import load_levels

ROOT = Path(__file__).resolve().parents[1]
SIM, ROBOT = str(ROOT / "graphs" / "sim.yaml"), str(ROOT / "graphs" / "omnimobot.yaml")

# the robot's hardware I/O: block -> type
ROBOT_IO = {"joystick": "joystick", "encoders": "flink_counter", "hall_board": "hall_adc",
            "buttons": "flink_din", "homing_sensors": "flink_din", "motors": "flink_pwm",
            "lamps": "flink_dout", "laser": "laser_scanner"}
# the simulation's stand-ins for it (and its figures of the run): block -> type
SIM_IO = {"trajectory": "trajectory", "command": "mux",                 # the joystick
          "plant": "robot_plant", "rod": "pendulum_plant",              # motors, encoders, homing sensors
          "board": "hall_sensor_sim", "rod_on_board": "rotate",         # Hall board (in {L})
          "relay": "watchdog_relay",                                    # watchdog
          "buttons": "operator_panel",                                  # buttons, the operator
          "laser_pose": "transition", "laser": "laser_scanner_sim",     # the emulated scanner
          "clearance": "world_clearance", "scenario": "scenario"}       # figures of the run
# where the control system's inputs come from
ROBOT_FEEDS = {"counts": "encoders.counts", "hall": "hall_board.counts",
               "command": "joystick.velocity", "ranges": "laser.ranges", "angles": "laser.angles"}
SIM_FEEDS = {"counts": "plant.counts", "hall": "board.counts", "command": "command.y",
             "ranges": "laser.ranges", "angles": "laser.angles"}
# the params allowed to differ inside the control system: the robot's rod gains (4.5) and the
# avoidance's blind side: the robot keeps control_system.yaml's safe 0 m/s, the simulation
# lifts it (null) because its scripted square backs into the side the scanner cannot see
GAINS = {("control.pendulum.control", "tip"), ("control.pendulum.control", "angle")}
SCENARIO = {("control.avoidance.limit", "blind_speed")}


@pytest.fixture(scope="module")
def both():
    return load(SIM), load(ROBOT)


def control_blocks(loaded):
    return {name: flat for name, flat in loaded.blocks.items() if name.startswith("control.")}


def test_both_include_the_same_control_system(both):
    sim, robot = both
    a, b = sim.spec.blocks["control"], robot.spec.blocks["control"]
    assert a.type == b.type == "subsystem"
    assert a.file == b.file == "control/control_system.yaml"
    assert dict(a.inputs) == SIM_FEEDS and dict(b.inputs) == ROBOT_FEEDS
    # the same flattened blocks, one by one
    ca, cb = control_blocks(sim), control_blocks(robot)
    assert len(ca) > 20 and set(ca) == set(cb)
    for name in ca:
        assert ca[name].spec.type == cb[name].spec.type, name
        assert ca[name].domain == cb[name].domain, name
        assert ca[name].doc.path == cb[name].doc.path, name     # from the same file
    # inputs: the same sources, except the I/O blocks feeding the control system's inputs
    io_inputs = set()
    for name in ca:
        sa = {port: str(s) for port, s in ca[name].inputs.items()}
        sb = {port: str(s) for port, s in cb[name].inputs.items()}
        assert set(sa) == set(sb), name
        for port in sa:
            if sa[port] != sb[port]:
                assert sa[port] in SIM_FEEDS.values() and sb[port] in ROBOT_FEEDS.values()
                io_inputs.add((sa[port], sb[port]))
    assert io_inputs == {("plant.counts", "encoders.counts"),
                         ("board.counts", "hall_board.counts"),
                         ("command.y", "joystick.velocity")}     # the laser is 'laser' in both


def test_inside_the_control_system_only_the_gains_differ(both):
    sim, robot = both
    ca, cb = control_blocks(sim), control_blocks(robot)
    differing = set()
    for name in ca:
        pa, pb = ca[name].spec.params, cb[name].spec.params
        for key in set(pa) | set(pb):
            if pa.get(key, "<absent>") != pb.get(key, "<absent>"):
                differing.add((name, key))
    assert differing == GAINS | SCENARIO
    # the joint controller's gains are the robot's in both (control_system.yaml's defaults)
    joint = "control.robot_control.joint_controller"
    assert cb[joint].spec.params == ca[joint].spec.params == {"kp_tilde": 51.02, "kv": 100.0}


def test_the_robots_gains_are_the_thesiss(both):
    """4.5: tip f0 = 0.196 Hz, D = 0.7 -> kp = 1.5125, kd = 0.77 (kd / sqrt 5); angle
    f0 = 1.194 Hz, D = 0.7 -> kp = 56.25, kd = 5.25 (kd / 2); joint f0 = 11.368 Hz, D = 0.7
    -> kp~ = 51.02, kv = 100. By hand with w0 = 2 pi f0, (2-35): kp = w0^2, kd = 2 D w0 / div;
    (2-37, 2-39): kv = 2 D w0, kp~ = w0 / (2 D):
      tip   w0 = 1.23150: kp = 1.5166, kd = 1.72410 / 2.23607 = 0.77105
      angle w0 = 7.50212: kp = 56.282, kd = 10.50297 / 2 = 5.2515
      joint w0 = 71.4276: kv = 99.999, kp~ = 51.020
    The thesis's kp, kd are given explicitly (they override f0, D); the f0, D, divisor kept
    beside them agree to 0.3 % (the thesis rounded f0)."""
    _, robot = both
    params = control_blocks(robot)["control.pendulum.control"].spec.params
    tip, angle = Gains(**params["tip"]), Gains(**params["angle"])
    assert tip.resolve() == (1.5125, 0.77)
    assert angle.resolve() == (56.25, 5.25)
    for gains, kp, kd in ((tip, 1.5166, 0.77105), (angle, 56.282, 5.2515)):
        implied = Gains(f0=gains.f0, D=gains.D, kd_divisor=gains.kd_divisor).resolve()
        assert implied == pytest.approx((kp, kd), rel=1e-4)
        assert implied == pytest.approx(gains.resolve(), rel=3e-3)
    w0 = 2 * math.pi * 11.368
    assert (w0 / (2 * 0.7), 2 * 0.7 * w0) == pytest.approx((51.02, 100.0), rel=1e-4)


def test_every_other_block_is_io(both):
    sim, robot = both
    assert {n: b.type for n, b in robot.spec.blocks.items() if n != "control"} == ROBOT_IO
    assert {n: b.type for n, b in sim.spec.blocks.items() if n != "control"} == SIM_IO
    # the robot's laser is the real scanner on the mainboard's RS-232 (Appendix D)
    assert robot.blocks["laser"].spec.params == {"port": "/dev/ttyPSC1"}
    assert robot.blocks["laser"].domain == sim.blocks["laser"].domain == "laser"


def test_domains_differ_in_the_rate_and_the_run_in_the_clock(both):
    sim, robot = both
    da, db = sim.spec.domains, robot.spec.domains
    assert set(da) == set(db) == {"control", "laser"}
    assert (da["control"].period, db["control"].period) == (pytest.approx(0.001),
                                                            pytest.approx(0.0025))   # 400 Hz
    assert da["control"].default and db["control"].default
    assert (da["control"].priority, db["control"].priority) == (None, 80)   # SCHED_FIFO
    assert da["laser"] == db["laser"] and da["laser"].period == pytest.approx(0.170)
    assert (sim.spec.run.clock, robot.spec.run.clock) == ("sim", "wall")


def test_one_set_of_levels_bound_to_each_graphs_blocks(both):
    sim, robot = both
    a, b = load_levels(sim.safety_path), load_levels(robot.safety_path)
    assert Path(robot.safety_path).name == "levels.yaml" and Path(sim.safety_path).name == "sim.yaml"
    assert a.levels == b.levels and a.events.keys() == b.events.keys()
    assert (a.start, a.fault_event, a.fault_overruns, a.domain) == \
        (b.start, b.fault_event, b.fault_overruns, b.domain)
    # bindings: only the I/O blocks differ
    inputs = {n for n in a.inputs if (a.inputs[n].block, a.inputs[n].port, a.inputs[n].index)
              != (b.inputs[n].block, b.inputs[n].port, b.inputs[n].index)}
    assert inputs == {"homing_sensor_1", "homing_sensor_2", "homing_sensor_3"}
    assert {n: str(b.inputs[n].block) for n in inputs} == {n: "homing_sensors" for n in inputs}
    targets = {n: (t.block if t else None) for n, t in b.output_targets.items()}
    assert targets == {"watchdog": "lamps", "duty_a": "motors", "duty_b": "motors",
                       "emergency_led": "lamps", "power_led": "lamps"}
    for name in ("estop_ok", "approval", "emergency_reset"):
        assert b.inputs[name].block == "buttons" and a.inputs[name].block == "buttons"


def test_the_robot_graph_builds_at_400_hz_without_devices():
    graph = build_file(ROBOT)                 # /dev/flink0, the joystick, /dev/ttyPSC1: unopened
    assert graph.domains["control"].period == pytest.approx(0.0025)
    assert graph.blocks["control.robot_control.joint_controller"].dt == pytest.approx(0.0025)
    assert graph.blocks["laser"].dt == pytest.approx(0.170)
    assert graph.safety is not None and graph.safety.level_name == "Off"
