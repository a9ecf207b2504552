"""Faults: overruns (wall clock), exceptions in blocks, failing entry actions, the relay."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import safety_blocks  # noqa: F401
from blockflow.block import make
from blockflow.graph import build_file
from blockflow.run import Executor

FAULTS = str(Path(__file__).parent / "graphs" / "faults.yaml")
RECORD = ["safety.watchdog", "safety.level", "safety.duty_a", "relay.power", "plant.voltage",
          "plant.qd"]


def run(overrides, duration, clock="sim"):
    graph = build_file(FAULTS, overrides)
    executor = Executor(graph)
    for reference in RECORD:
        executor.record(reference)
    return executor.run(duration, clock), graph.safety


def changes(values):
    return np.flatnonzero(np.diff(values) != 0)


@pytest.mark.wall
def test_overruns_stop_the_watchdog_and_reach_the_emergency_level():
    """Wall clock, 5 ms period: from tick 31 on a block sleeps 12 ms; the third overrun in a
    row is a fault: the watchdog stops, the level drops, the relay cuts the motor power."""
    result, safety = run({"sleep": 0.012, "from_tick": 30}, 0.45, clock="wall")
    assert result.error is None
    assert result.stats["control"]["overruns"] >= 3
    assert safety.level_name == "Emergency"
    assert safety.faulted
    change = safety.log[0]
    assert (change.source, change.target, change.event) == ("Running (300)", "Emergency (100)", "Fault")
    assert "3 overruns in a row in domain 'control'" in change.origin
    t, watchdog = result.signal("safety.watchdog")
    _, level = result.signal("safety.level")
    running = level == 300
    assert running[:30].all() and level[-1] == 100
    # toggling while the ticks were in time: a change at (nearly) every tick
    assert len(changes(watchdog[:30])) >= 25
    # never again after the fault
    first_emergency = np.argmax(level == 100)
    assert len(changes(watchdog[first_emergency:])) == 0
    _, power = result.signal("relay.power")
    _, voltage = result.signal("plant.voltage")
    assert power[:30].max() == 1.0
    assert power[-1] == 0.0 and np.all(voltage[-1] == 0.0)


@pytest.mark.wall
def test_on_the_wall_clock_an_in_time_tick_ends_a_row_of_overruns():
    """Wall clock, 5 ms period: from tick 21 on the block sleeps 7 ms in every other tick:
    many overruns, never three in a row, so no fault (a machine that stopped the process
    for 5 ms inside one of the ticks between, which last microseconds, would make three).
    The ticks between them are counted on the wall clock only: a simulated run has no
    overruns."""
    result, safety = run({"sleep": 0.007, "from_tick": 20, "pattern": [True, False]},
                         0.4, clock="wall")
    assert result.error is None
    assert result.stats["control"]["overruns"] >= 6
    assert not safety.faulted and safety.level_name == "Running"


def test_an_exception_in_a_block_is_a_fault_and_the_relay_keeps_the_power_off():
    """Sim clock: a block raises once in tick 100. Same tick: Emergency and zero duty;
    the watchdog never toggles again, so even after Resume (duty left to the graph again)
    the relay keeps the motor power off and the plant gets no voltage."""
    graph = build_file(FAULTS, {"fail_at": 100})
    executor = Executor(graph)
    for reference in RECORD:
        executor.record(reference)
    safety = graph.safety
    resumed = []

    def resume(domain, t):        # the operator resumes 0.25 s after the fault
        if safety.faulted and not resumed and t >= 0.75e9:
            resumed.append(t)
            assert safety.operator_command("Resume").startswith("Resume queued")

    executor.on_tick.append(resume)
    result = executor.run(1.2)
    assert result.error is None                   # handled: the run went on
    assert [c.event for c in safety.log] == ["Fault", "Resume"]
    fault = safety.log[0]
    # 'trouble' steps after the safety system (not on its path): the next tick's start
    assert fault.t == pytest.approx(100 * 0.005)
    assert "exception in block 'trouble'" in fault.origin and "test failure" in fault.origin
    t, level = result.signal("safety.level")
    _, duty = result.signal("safety.duty_a")
    _, watchdog = result.signal("safety.watchdog")
    _, power = result.signal("relay.power")
    _, voltage = result.signal("plant.voltage")
    # the failing tick (t = 0.495 s) ran to its end in Running; Emergency from 0.5 s
    before, after = t < 0.5 - 1e-9, (t > 0.5 - 1e-9) & (t < 0.75)
    assert np.all(level[before] == 300) and np.all(level[after] == 100)
    assert np.all(duty[after] == 0.0)
    assert len(changes(watchdog[before])) == before.sum() - 1
    assert len(changes(watchdog[t > 0.5 - 1e-9])) == 0
    assert power[before][5:].min() == 1.0 and np.abs(voltage[before][-1]).max() > 1.0
    late = t > 0.5 + 0.015 + 0.001     # last watchdog change seen at 0.5 s; relay timeout 15 ms
    assert np.all(power[late] == 0.0) and np.all(voltage[late] == 0.0)
    resumed_mask = t >= resumed[0] * 1e-9 + 0.01
    assert np.all(level[resumed_mask] == 300)      # the level lets the duty through again …
    assert np.all(duty[resumed_mask] == [0.3, 0.3, 0.3, 0.2, 0.2, 0.2])
    assert np.all(voltage[resumed_mask] == 0.0)    # … but the motors have no power


def test_a_block_failing_every_tick_keeps_the_emergency_level():
    """Each failing tick is cut short after the failing block (the executor's rule), so the
    relay and plant ordered after it no longer run; the gates were zeroed at the fault and
    the watchdog is stopped, which on the robot makes the relay cut the power."""
    graph = build_file(FAULTS, {"fail_at": 20})
    graph.blocks["trouble"].p.once = False
    result = Executor(graph).run(0.5)
    safety = graph.safety
    assert result.error is None
    assert result.stats["control"]["ticks"] == 101            # t = 0 … 0.5 s, all handled
    assert safety.level_name == "Emergency"
    np.testing.assert_array_equal(safety.gates["duty_a"].value, 0.0)
    assert safety.gates["watchdog"].value == 0.0
    assert safety.fault_count == 101 - 19                     # one per failing tick
    assert len(safety.fault_reasons) == 32                    # the latest in a ring


def test_a_failing_entry_action_zeroes_the_gates_and_is_handled_in_the_next_tick():
    """One level change per tick: Break enters Broken, whose entry action fails; the gates
    of that tick are already safe (duty 0, the watchdog held), the Fault follows next tick."""
    graph = build_file(FAULTS)
    safety = graph.safety
    calls = graph.domains["control"].calls
    for call in calls:
        call(0)
    held = safety.gates["watchdog"].value
    safety.raise_event("Break")
    for call in calls:
        call(5_000_000)
    assert [c.event for c in safety.log] == ["Break"] and safety.faulted
    np.testing.assert_array_equal(safety.gates["duty_a"].value, 0.0)
    assert safety.gates["watchdog"].value == held              # not toggled
    for call in calls:
        call(10_000_000)
    assert [c.event for c in safety.log] == ["Break", "Fault"]
    assert safety.level_name == "Emergency"
    assert "entry action pwm.set('a', 'not-a-list') of level Broken failed" in safety.log[1].origin
    np.testing.assert_array_equal(safety.gates["duty_a"].value, 0.0)
    assert safety.faulted


def test_overruns_must_come_in_a_row():
    """Two overruns, an in-time tick, two more: no fault; a third in a row: fault. Another
    domain's overruns count on their own."""
    graph = build_file(FAULTS)
    safety = graph.safety
    control = SimpleNamespace(name="control", period_ns=5_000_000)
    laser = SimpleNamespace(name="laser", period_ns=170_000_000)

    def tick(overrun, domain=control):
        safety._on_tick(domain, 0)
        if overrun:
            safety._on_overrun(domain, 0, 2 * domain.period_ns)

    for overrun in (True, True, False, True, True, False, True):
        tick(overrun)
    tick(True, laser)
    tick(True, laser)
    assert not safety.faulted
    tick(True)
    tick(True)
    assert safety.faulted and "3 overruns in a row in domain 'control'" in safety._faults[0][1]


def test_the_watchdog_skips_the_tick_after_an_overrun():
    graph = build_file(FAULTS)
    safety = graph.safety
    control = graph.domains["control"]
    values = []
    for k in range(6):
        safety.step(k * 5_000_000)
        values.append(safety.gates["watchdog"].value)
        if k == 2:
            safety._on_overrun(control, k * 5_000_000, 7_000_000)
    assert values == [1.0, 0.0, 1.0, 1.0, 0.0, 1.0]


def test_watchdog_relay():
    """Power on while the watchdog changed within the timeout (10 ms), else y = 0."""
    relay, inputs = make("watchdog_relay", {"timeout": "10ms"}, u=[0.5, -0.2])
    inputs["u"].timestamp = 7
    seen = []
    for k in range(12):
        t = k * 2_000_000
        if k < 4:
            inputs["watchdog"].value = float(k % 2)   # toggles until t = 6 ms
        inputs["watchdog"].timestamp = t
        relay.step(t)
        seen.append((relay.power.value, relay.y.value.copy(), relay.y.timestamp))
    # k = 0: no change seen yet: off; k = 1..3 toggling; last change at 6 ms: on until 16 ms
    assert [p for p, _, _ in seen] == [0.0] + [1.0] * 8 + [0.0] * 3
    np.testing.assert_array_equal(seen[4][1], [0.5, -0.2])
    assert seen[4][2] == 7                                  # u's timestamp while on
    np.testing.assert_array_equal(seen[-1][1], [0.0, 0.0])
    assert seen[-1][2] == 11 * 2_000_000                    # the newer (watchdog's) while off
    assert relay.power.timestamp == 11 * 2_000_000
