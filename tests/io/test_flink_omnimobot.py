"""graphs/omnimobot.yaml on emulated hardware, on the wall clock at 400 Hz (issues 4, 5, 6).

The fLink FPGA is a register image (flink_emulator), the Xbox controller a FIFO carrying
joydev events, the URG-04LX an UrgEmulator on a pty read by the real SCIP driver. A
listener after every control tick plays the hardware and the operator: it walks Fig. 61
(Do_Init, e-stop reset, the three homing sensors, approval), drops the e-stop while the
joystick drives, then resets the emergency; and it samples the PWM high times and the
digital output pins the graph wrote in that tick. One run of ~1 s (it ends with the
script) serves every test.

Channels (the graph's assumptions, see its description): PWM A/B of motor k on 2k/2k+1,
digital inputs e-stop OK 0, approval 1, emergency reset 2, homing sensors 6, 7, 8; digital
outputs watchdog 3, emergency LED 4, power LED 5.
"""

import builtins
import os
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

from blockflow.cli import main
from blockflow.graph import build_file
from blockflow.sim.flink_emulator import PWM_BASE_CLOCK_HZ, FlinkEmulator
from blockflow.sim.urg import UrgEmulator
from blockflow.sim.world import World
from blockflow.blocks.omnimobot.robot import SCANNER_MOUNT
from blockflow.run import Executor
from blockflow.safety.spec import load_levels

ROOT = Path(__file__).resolve().parents[2]
GRAPH = str(ROOT / "graphs" / "omnimobot.yaml")
LEVELS = load_levels(str(ROOT / "safety" / "levels.yaml"))
LIVENESS = "fault: {event: Fault, overruns: 3, missed: 10, stall_periods: 40}"
EVENT = struct.Struct("=IhBB")                       # joydev's js_event
ESTOP, APPROVAL, RESET, HOMING = 0, 1, 2, (6, 7, 8)  # digital inputs
WATCHDOG, LED_EMERGENCY, LED_POWER = 3, 4, 5         # digital outputs
PERIOD = round(PWM_BASE_CLOCK_HZ / 20_000)           # 1650 base clock ticks at 20 kHz
HOLD = 20                                            # ticks the operator waits per step
BOX_FACE = 1.2075    # [m] the box's face from the robot centre: 1 m from the scanner


class Bench:
    """The hardware and the operator, after each control tick (in the control thread; the
    laser thread never touches the fLink image, so pins and the graph's writes alternate).

    The script: per step the level waited for, the input pin released on reaching it, the
    ticks to stay there, then the action."""

    def __init__(self, graph, executor, fpga):
        self.graph, self.executor, self.fpga = graph, executor, fpga
        self.safety = graph.safety
        self.velocity = graph.signal("joystick.velocity")
        self.duty_a, self.duty_b = graph.signal("control.duty_a"), graph.signal("control.duty_b")
        self.q = graph.signal("control.q")
        self.nearest = graph.signal("control.nearest")
        self.stats = executor.stats["control"]
        self.level = graph.signal("safety.level")
        self.numbers = []           # per tick: safety.level, the level's number
        self.ticks = []             # per tick: level, PWM high times, pins 3..5, duties, q
        self.overruns = []          # per tick: overruns of the ticks before it
        self.nearest_last = np.inf
        self.estop_dropped = None   # index of the tick after which the e-stop opened
        pin = fpga.set_input
        self.script = [
            # the control system asks for torque (see asking): Do_Init, typed at the keyboard
            ("Off", None, 10, lambda: self.safety.raise_event("Do_Init", origin="operator")),
            ("Initialized", None, HOLD, lambda: pin(ESTOP, True)),   # the e-stop reset
            ("Homing_Rad1", None, HOLD, lambda: pin(HOMING[0], True)),  # wheel at its sensor
            ("Homing_Rad2", HOMING[0], HOLD, lambda: pin(HOMING[1], True)),
            ("Homing_Rad3", HOMING[1], HOLD, lambda: pin(HOMING[2], True)),
            ("Ready", HOMING[2], HOLD, lambda: pin(APPROVAL, True)),
            ("Drive_joystick", APPROVAL, 2 * HOLD, self.hit_the_estop),
            ("Emergency", None, HOLD, lambda: (pin(ESTOP, True), pin(RESET, True))),
            ("Ready", RESET, HOLD, executor.stop),
        ]
        self.step = 0
        self.count = None           # ticks in the current step's level

    def asking(self):
        """The stick is read and the control system asks for torque (the avoidance passes
        the command once the first scan is in; the wheels do not turn, so it grows)."""
        return self.velocity.value[1] == 0.5 and self.ticks[-1][3].max() > 0.1

    def hit_the_estop(self):
        self.fpga.set_input(ESTOP, False)
        self.estop_dropped = len(self.ticks) - 1

    def __call__(self, domain, t):
        if domain.name != "control":
            return
        fpga = self.fpga
        level = self.safety.level_name
        self.ticks.append((level, [fpga.pwm_hightime(c) for c in range(12)],
                           [fpga.pin(c) for c in (WATCHDOG, LED_EMERGENCY, LED_POWER)],
                           np.concatenate([self.duty_a.value, self.duty_b.value]),
                           self.q.value.copy()))
        self.overruns.append(self.stats.overruns)
        self.numbers.append(self.level.value)
        self.nearest_last = float(self.nearest.value)
        if self.step == len(self.script):
            return
        wanted, release, hold, action = self.script[self.step]
        if level != wanted or (self.step == 0 and not self.asking()):
            return
        if self.count is None:
            self.count = 0
            if release is not None:
                fpga.set_input(release, False)
        self.count += 1
        if self.count == hold:
            action()
            self.step, self.count = self.step + 1, None


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("omnimobot")
    # the robot's files, but for the liveness faults: a freeze of the test process of 25 ms
    # (a container's CPU quota, a busy host) is 10 missed ticks at 400 Hz, a fault, and the
    # walk through Fig. 61 stuck (tests/safety/test_safety_reproducers.py tests those faults)
    shutil.copytree(ROOT / "graphs", tmp / "graphs")
    shutil.copytree(ROOT / "safety", tmp / "safety")
    levels = tmp / "safety" / "levels.yaml"
    assert LIVENESS in levels.read_text()
    levels.write_text(levels.read_text().replace(LIVENESS, "fault: {event: Fault}"))
    image, fifo = str(tmp / "flink0.img"), tmp / "js0"
    os.mkfifo(fifo)
    # a writer (O_RDWR does not wait for a reader) queues joydev's init events: left stick
    # fully left (axis 0 = -32767) -> vy = +0.5 m/s in {G} (the scanner sees that way)
    stick = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)
    os.write(stick, b"".join(EVENT.pack(0, v, 0x82, n) for n, v in enumerate([-32767, 0])))
    # a 0.5 m box whose face is 1.2 m in front of the scanner side (-x of {L}), no walls
    world = World.from_dict({"walls": [], "boxes": [{"center": [-BOX_FACE - 0.25, 0.0],
                                                      "size": [0.5, 0.5]}]})
    x, y, phi = SCANNER_MOUNT                            # the robot stands at the origin
    urg = UrgEmulator(world, pose=(x, y, phi))
    pty = urg.serve_pty()
    fpga = FlinkEmulator(image)
    try:
        for channel, counts in enumerate([2020, 2013, 2044, 2028]):   # no rod (4.3.1.1)
            fpga.set_analog(channel, counts)
        graph = build_file(str(tmp / "graphs" / "omnimobot.yaml"),
                           {"flink": image, "joystick.device": str(fifo), "laser.port": pty})
        executor = Executor(graph)
        bench = Bench(graph, executor, fpga)
        executor.on_tick.append(bench)
        # the script's last step stops the run (~1 s); 30 s is for a machine so busy that
        # most ticks are missed (the steps count the ticks that ran: 2 s ran out once)
        result = executor.run(30.0, "wall")
        final = ([fpga.pwm_hightime(c) for c in range(12)],
                 [fpga.pin(c) for c in (WATCHDOG, LED_EMERGENCY, LED_POWER)])
        yield result, bench, final
    finally:
        os.close(stick)
        fpga.close()
        urg.close()


def levels_of(bench):
    return [tick[0] for tick in bench.ticks]


@pytest.mark.wall
@pytest.mark.slow
def test_the_run_walks_fig_61_and_ends_cleanly(run):
    result, bench, (pwm, pins) = run
    assert result.error is None, result.error
    assert bench.step == len(bench.script), f"script stuck at {bench.script[bench.step][0]}"
    assert result.stats["control"]["period_us"] == 2500.0
    log = [(c.source.split()[0], c.target.split()[0], c.event, c.origin)
           for c in result.blocks["safety"].log]
    assert log == [
        ("Off", "Initializing", "Do_Init", "operator"),
        ("Initializing", "Initialized", "Init_done", "timeout"),
        ("Initialized", "Power_on", "Estop_released", "input estop_ok"),
        ("Power_on", "Homing_Rad1", "Start_homing", "timeout"),
        ("Homing_Rad1", "Homing_Rad2", "Homing_Rad1_done", "input homing_sensor_1"),
        ("Homing_Rad2", "Homing_Rad3", "Homing_Rad2_done", "input homing_sensor_2"),
        ("Homing_Rad3", "Ready", "Homing_Rad3_done", "input homing_sensor_3"),
        ("Ready", "Drive_joystick", "Approval", "input approval"),
        ("Drive_joystick", "Emergency", "Do_Emergency", "input estop_ok"),
        ("Emergency", "Ready", "Emergency_reset", "input emergency_reset")]
    # the levels' numbers (Fig. 61), as the safety system reports them
    visited = [n for i, n in enumerate(bench.numbers) if i == 0 or n != bench.numbers[i - 1]]
    assert visited == [100, 110, 200, 220, 300, 310, 320, 410, 420, 400, 410]
    # closing the blocks: high time 0 everywhere, watchdog and LEDs low
    assert pwm == [0] * 12 and pins == [False] * 3


@pytest.mark.wall
@pytest.mark.slow
def test_no_motor_moves_before_the_levels_allow_it(run):
    _, bench, _ = run
    early = [t for t in bench.ticks if t[0] in ("Off", "Initializing", "Initialized")]
    asking = [t for t in early if t[3].max() > 0.1]
    # the control system asks for torque (the stick is pushed, the wheels do not turn): the
    # bench's 10 ticks in Off, every tick of Initializing (10 ms of the wall clock: 4 ticks,
    # fewer when a busy machine skips one) and its HOLD ticks in Initialized ...
    initializing = sum(t[0] == "Initializing" for t in early)
    assert initializing >= 1
    assert len(asking) >= 10 + initializing + HOLD
    # ... but the PWM registers stay 0
    assert all(pwm == [0] * 12 for _, pwm, *_ in early)
    assert len(early) > len(asking)             # before the first scan: no command at all


@pytest.mark.wall
@pytest.mark.slow
def test_pwm_follows_the_level_table(run):
    """Every tick: where the level fixes the duty cycles the registers hold that value;
    where it leaves them to the control graph they are the control system's duties
    (high time = round(D * period), D held in [0, 0.95]); LEDs and the watchdog pin as the
    level says (the watchdog: below)."""
    _, bench, _ = run
    pin_of = {"emergency_led": 1, "power_led": 2}
    seen = set()
    for level, pwm, pins, duty, _ in bench.ticks:
        rules = LEVELS.levels[level].outputs
        seen.add(level)
        assert rules["duty_a"].kind == rules["duty_b"].kind
        if rules["duty_a"].kind == "value":
            assert pwm == [round(rules["duty_a"].value * PERIOD)] * 12, level
        else:
            a = [round(min(max(d, 0.0), 0.95) * PERIOD) for d in duty[:6]]
            b = [round(min(max(d, 0.0), 0.95) * PERIOD) for d in duty[6:]]
            assert pwm == [v for pair in zip(a, b) for v in pair], level
        for name, index in pin_of.items():
            assert pins[index] == bool(rules[name].value), (level, name)
        if rules["watchdog"].kind == "value":
            assert pins[0] == bool(rules["watchdog"].value), level
    assert seen == {"Off", "Initializing", "Initialized", "Power_on", "Homing_Rad1",
                    "Homing_Rad2", "Homing_Rad3", "Ready", "Drive_joystick", "Emergency"}


@pytest.mark.wall
@pytest.mark.slow
def test_homing_turns_only_the_axis_being_homed_and_latches_its_offset(run):
    _, bench, _ = run
    # The entry action homing.select(axis) runs in the safety system's step, after the
    # control system's: its first tick still passes the previous selection's torque
    # (Power_on: homing.release, none)
    for level, axis, before in (("Homing_Rad1", 3, set()), ("Homing_Rad2", 4, {3}),
                                ("Homing_Rad3", 5, {4})):
        ticks = [t for t in bench.ticks if t[0] == level]
        moving = [{c // 2 for c in range(12) if pwm[c]} for _, pwm, *_ in ticks]
        assert moving[0] == before, level
        assert set().union(*moving[1:]) == {axis}, level   # turning towards its sensor
        assert all(moving[1:]), level
    # the encoders never moved: each steering axis reads its sensor position once homed
    # (4.3.1.2: offset := -(encoder integrator) + sensor position)
    q = [t[4] for t in bench.ticks if t[0] == "Drive_joystick"][-1]
    assert q[3:].tolist() == pytest.approx([1.776, 2.833, 5.6997])


@pytest.mark.wall
@pytest.mark.slow
def test_the_joystick_drives_only_after_approval(run):
    _, bench, _ = run
    ready = [pwm for level, pwm, *_ in bench.ticks if level == "Ready"]
    driving = [pwm for level, pwm, *_ in bench.ticks if level == "Drive_joystick"]
    assert len(ready) >= 2 * HOLD and all(pwm == [0] * 12 for pwm in ready)
    assert len(driving) >= 2 * HOLD - 2
    assert sum(any(pwm) for pwm in driving) > 0.9 * len(driving)


@pytest.mark.wall
@pytest.mark.slow
def test_the_watchdog_toggles_only_in_the_powered_levels(run):
    result, bench, _ = run
    toggling = {name for name, level in LEVELS.levels.items()
                if level.outputs["watchdog"].kind == "toggle"}
    assert toggling >= {"Initializing", "Initialized", "Power_on", "Ready", "Drive_joystick"}
    pairs = skipped = 0
    for k, (before, now) in enumerate(zip(bench.ticks, bench.ticks[1:])):
        if before[0] in toggling and now[0] in toggling:
            if bench.overruns[k + 1] != bench.overruns[k]:   # tick k overran: no toggle
                skipped += 1
                continue
            assert now[2][0] != before[2][0], (before[0], now[0])
            pairs += 1
        if now[0] not in toggling:
            assert not now[2][0], now[0]           # Off, Emergency: held low
    # Initializing ... Drive_joystick and the last Ready: ~200 pairs of ticks, some of them
    # after an overrun (how many depends on the machine's load, not on blockflow); most of
    # them toggled
    assert pairs > 100 and skipped < pairs


@pytest.mark.wall
@pytest.mark.slow
def test_an_estop_drop_zeroes_every_pwm_in_the_same_tick(run):
    _, bench, _ = run
    k = bench.estop_dropped                        # the pin opened after tick k
    level, pwm, pins, *_ = bench.ticks[k]
    assert level == "Drive_joystick" and any(pwm)
    level, pwm, pins, *_ = bench.ticks[k + 1]      # the next tick reads it
    assert level == "Emergency"
    assert pwm == [0] * 12
    assert pins == [False, True, False]            # watchdog low, emergency LED, no power LED


@pytest.mark.wall
@pytest.mark.slow
def test_the_laser_reads_the_emulated_scanner_through_the_driver(run):
    result, bench, _ = run
    assert result.blocks["laser"].summary()["scans"] >= 2
    assert result.blocks["laser"].summary()["failures"] == 0
    # The avoidance knows the box. Its face is 1.000 m from the scanner along the front ray
    # (step 384, angle 0); collision_detection moves it by P_OS = 0.2075 m into {S'} (4-6)
    # and reports it 10 mm (tangent_tolerance) nearer: 1.000 + 0.2075 - 0.010 = 1.1975 m
    assert bench.nearest_last == pytest.approx(1.000 + 0.2075 - 0.010, abs=1e-9)


def test_validation_opens_no_device(monkeypatch):
    """`blockflow validate` and building the graph touch neither /dev/flink0 nor the
    joystick nor /dev/ttyPSC1 (they need not exist)."""
    opened = []
    real_open, real_os_open = builtins.open, os.open

    def spy(path, *args, **kwargs):
        if str(path).startswith("/dev/"):
            opened.append(str(path))
        return real_open(path, *args, **kwargs)

    def os_spy(path, *args, **kwargs):
        if str(path).startswith("/dev/"):
            opened.append(str(path))
        return real_os_open(path, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", spy)
    monkeypatch.setattr(os, "open", os_spy)
    assert main(["validate", GRAPH]) == 0
    graph = build_file(GRAPH)
    assert graph.blocks["motors"].p.device == "/dev/flink0"
    assert graph.blocks["laser"].p.port == "/dev/ttyPSC1"
    assert graph.blocks["joystick"].p.device == "/dev/input/js0"
    assert opened == []
