"""Issue 10, points 1-7 of its "Why": each a reproducer through the public API that failed
before the fix (the e-stop talked out of, a script powering the motors, two level changes in
a tick, a stall, an unplugged device, memory growing while a block fails, the operator script
on the wall clock)."""

import os
import re
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import safety_blocks  # noqa: F401
from blockflow.graph import build_file
from blockflow.run import Executor
from blockflow.sim.flink_emulator import FlinkEmulator
from safety_rig import Rig
from test_operator_panel import graph_with

GRAPHS = Path(__file__).parent / "graphs"
FAULTS, LIVE, FLINK = (str(GRAPHS / f) for f in ("faults.yaml", "live.yaml", "flink.yaml"))


def test_1_the_estop_cannot_be_talked_out_of_by_the_reset_button():
    """E-stop open while driving, the reset button held: Emergency stays, every tick, and
    the watchdog stops from the tick after (before: Ready <-> Emergency every tick, the
    watchdog toggling on)."""
    rig = Rig()
    rig.walk("Drive_joystick")
    rig.set_input("estop_ok", False)
    rig.set_input("emergency_reset", True)
    rig.tick()
    assert rig.safety.level_name == "Emergency"
    watchdog = []
    for _ in range(20):
        rig.tick()
        assert rig.safety.level_name == "Emergency"
        watchdog.append(rig.safety.gates["watchdog"].value)
        np.testing.assert_array_equal(rig.blocks["plant"].seen["duty_a"], 0.0)
    assert len(set(watchdog)) == 1
    refused = [i for i in rig.safety.ignored if i.event == "Emergency_reset"]
    assert refused and "Ready requires estop_ok: true" in refused[-1].reason
    rig.set_input("estop_ok", True)               # closed again: the reset is accepted
    rig.tick()
    assert rig.safety.level_name == "Ready"


@pytest.mark.parametrize("origin", ["script", "operator", "socket"])
def test_2_no_event_powers_the_motors_with_the_estop_open(origin):
    """Initialized, e-stop open: Estop_released raised from outside does not reach
    Power_on (before: one tick of duty 0.5 at the motors)."""
    rig = Rig()
    rig.walk("Initialized")
    rig.set_input("estop_ok", False)
    rig.safety.raise_event("Estop_released", origin)
    for _ in range(3):
        rig.tick()
        assert rig.safety.level_name == "Initialized"
        np.testing.assert_array_equal(rig.blocks["plant"].seen["duty_a"], 0.0)
    assert rig.safety.ignored[-1].reason == "Power_on requires estop_ok: true"


def test_3_one_level_change_per_tick_when_a_block_raises():
    """Break is accepted in the tick in which a block ordered after the safety system
    raises: Broken in that tick, Emergency at the next one (before: both in one tick, the
    second step in _on_error)."""
    graph = build_file(FAULTS, {"fail_at": 100})
    executor = Executor(graph)
    safety = graph.safety

    def break_it(domain, t):
        if t == 98 * 5_000_000:
            safety.raise_event("Break")

    executor.on_tick.append(break_it)
    result = executor.run(0.6)
    assert result.error is None
    times = [c.t for c in safety.log]
    assert [c.event for c in safety.log] == ["Break", "Fault"]
    assert len(set(times)) == len(times)
    assert times[1] - times[0] == pytest.approx(0.005)


@pytest.mark.wall
def test_4_missed_ticks_are_a_fault():
    """A block sleeps 300 ms once (60 periods): one overrun, 60 deadlines missed: a fault
    (before: one overrun, not 3 in a row, so nothing)."""
    graph = build_file(LIVE, {"sleep": 0.3, "from_tick": 20, "ticks": 1})
    result = Executor(graph).run(0.6, clock="wall")
    safety = graph.safety
    assert result.error is None
    assert result.stats["control"]["missed"] >= 10
    # the sleeper's gap (~60 ticks); a busy machine may add a gap of its own (>= 10 ticks)
    gaps = [int(re.match(r"missed: (\d+) ticks", r).group(1)) for r in safety.fault_reasons
            if r.startswith("missed: ")]
    assert safety.fault_counts["missed"] == len(gaps) and max(gaps) >= 55
    assert safety.level_name == "Emergency"
    assert "missed" in safety.summary()["faults"]


@pytest.mark.wall
def test_4_a_stalled_domain_is_a_fault_while_it_is_stalled():
    """The slow domain (10 ms) sleeps 0.6 s in its 10th tick: the control domain's safety
    system reaches Emergency before the slow domain ticks again (stall_periods: 20)."""
    graph = build_file(LIVE, {"slow_sleep": 0.6})
    result = Executor(graph).run(0.9, clock="wall")
    safety = graph.safety
    assert result.error is None
    assert safety.fault_counts["stall"] >= 1
    # said while it was asleep (a busy machine may add a missed-ticks fault before it)
    stalls = [r for r in safety.fault_reasons if "domain 'slow' had no tick for" in r]
    assert stalls and float(re.search(r"for ([\d.]+) ms", stalls[0]).group(1)) < 600
    change = safety.log[0]
    assert change.event == "Fault" and "stall" not in change.event
    woke = graph.blocks["other"].woke[0]
    assert change.t < (woke - safety.origin_ns) * 1e-9


def test_5_a_deleted_flink_device_file_is_a_device_fault(tmp_path):
    """The fLink image deleted mid-run: Device_lost, Emergency, the PWM block stops writing
    (before: Running on, writes to the deleted file)."""
    path = str(tmp_path / "flink0")
    with FlinkEmulator(path):
        graph = build_file(FLINK, {"device": path})
        executor = Executor(graph)
        executor.on_tick.append(lambda d, t: os.unlink(path) if t == 50 * 5_000_000 else None)
        result = executor.run(0.5)
    safety = graph.safety
    assert result.error is None
    assert [c.event for c in safety.log] == ["Device_lost"]
    # noticed by the PWM block at 0.255 s, after the safety system: Emergency at 0.26 s
    assert safety.log[0].t == pytest.approx(0.26)
    assert "the device file is gone" in safety.log[0].origin
    assert safety.fault_counts["device"] == 1


def test_5_a_truncated_flink_image_is_a_device_fault(tmp_path):
    path = str(tmp_path / "flink0")
    with FlinkEmulator(path):
        graph = build_file(FLINK, {"device": path})
        executor = Executor(graph)
        executor.on_tick.append(lambda d, t: os.truncate(path, 64) if t == 50 * 5_000_000 else None)
        result = executor.run(0.5)
    assert result.error is None
    assert graph.safety.level_name == "Emergency"
    assert "the image is short" in graph.safety.first_fault


def test_6_memory_stays_bounded_while_a_block_fails_every_tick():
    """A block raising in every tick for 3,000 ticks: the memory held at the end of the run
    (the collector is off during it) grows by less than 20 B a tick (before: ~424 B)."""
    graph = build_file(FAULTS, {"fail_at": 5})
    graph.blocks["trouble"].p.once = False
    executor = Executor(graph)
    sizes = {}

    def sample(domain, t):
        k = t // 5_000_000
        if k in (1000, 4000):
            sizes[k] = tracemalloc.get_traced_memory()[0]

    executor.on_tick.append(sample)
    tracemalloc.start()
    try:
        result = executor.run(4000 * 0.005)
    finally:
        tracemalloc.stop()
    assert result.error is None and graph.safety.level_name == "Emergency"
    assert (sizes[4000] - sizes[1000]) / 3000 < 20, sizes


@pytest.mark.wall
def test_7_the_operator_script_runs_on_the_runs_time_on_the_wall_clock(tmp_path):
    """Do_Init at 0.1 s on the wall clock: not in the first tick; the log's time counts
    from the run's start (before: the whole script in the first tick, seconds since boot)."""
    graph = build_file(str(graph_with(tmp_path, "[{at: 0.1s, command: Do_Init}]")))
    result = Executor(graph).run(0.3, clock="wall")
    assert result.error is None
    first = graph.safety.log[0]
    assert first.event == "Do_Init"
    assert 0.1 <= first.t <= 0.3
    (t, command, _), = graph.blocks["buttons"].replies
    assert command == "Do_Init" and 0.1 <= t <= 0.3


@pytest.mark.wall
def test_5_an_unplugged_joystick_is_a_device_fault(tmp_path):
    """The controller's device node goes away while driving: Device_lost at the next tick
    (before: zero velocity, but the safety system never heard of it)."""
    from io_helpers import init_state, open_pty_at, wait_for
    link = tmp_path / "js0"
    master, slave = open_pty_at(link)
    graph = build_file(str(GRAPHS / "joystick.yaml"), {"device": str(link)})
    calls, block = graph.domains["control"].calls, graph.blocks["joystick"]
    block.start()
    try:
        os.write(master, init_state(axes=[0, -32767, 0, 0], buttons=[1]))
        wait_for(lambda: block._device.events == 5)
        for k in range(3):
            for call in calls:
                call(k * 1_000_000)
        assert graph.safety.level_name == "Running" and block.connected.value == 1.0
        os.unlink(link)
        os.close(master)
        os.close(slave)
        wait_for(lambda: block._device.disconnects == 1)
        for k in range(3, 6):
            for call in calls:
                call(k * 1_000_000)
    finally:
        block.close()
    safety = graph.safety
    assert [c.event for c in safety.log] == ["Device_lost"]
    assert "joystick" in safety.log[0].origin and "unplugged" in safety.log[0].origin
    assert safety.fault_counts["device"] == 1
