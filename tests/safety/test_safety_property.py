"""Property: whatever happens, every gated output is what the current level prescribes."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from blockflow.safety.runtime import _unmet
from property_runner import PROPERTIES, Runner
from safety_rig import Rig, shortest_paths

RIG = Rig()
LEVELS = RIG.levels
EVENTS = sorted(LEVELS.events)
INPUTS = sorted(LEVELS.inputs)
CONSUMERS = {"duty_a": ("plant", "duty_a"), "duty_b": ("plant", "duty_b")}

duty = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6)
operation = st.one_of(
    st.tuples(st.just("event"), st.sampled_from(EVENTS)),            # from a script
    st.tuples(st.just("natural"), st.integers(0, 99)),               # an accepted event, its way
    st.tuples(st.just("goto"), st.sampled_from(sorted(LEVELS.levels))),  # a path of those
    st.tuples(st.just("input"), st.sampled_from(INPUTS), st.booleans()),
    st.tuples(st.just("duty"), st.sampled_from(["a", "b"]), duty),
    st.tuples(st.just("tick"), st.integers(1, 4)),
    st.tuples(st.just("jump"), st.integers(1, 50_000)),              # ms, then a tick
    st.tuples(st.just("fault")),
)


def check_outputs(rig, previous):
    s = rig.safety
    assert s.level_name in LEVELS.levels
    assert s.level_signal.value == LEVELS.levels[s.level_name].number
    for name, gate in s.gates.items():
        rule = s.level.level.outputs[name]
        value = np.asarray(gate.value, dtype=float)
        if rule.kind == "value":
            np.testing.assert_array_equal(value, np.broadcast_to(rule.value, value.shape))
            assert gate.timestamp == rig.t - rig.period
        elif rule.kind == "leave":
            source = rig.graph.signal(".".join(s.plan.outputs[name].source))
            np.testing.assert_array_equal(value, source.value)
            assert gate.timestamp == source.timestamp
        else:  # toggle: flips every tick unless faulted
            assert value in (0.0, 1.0)
            flipped = 1.0 - previous[name] if previous[name] in (0.0, 1.0) else None
            if s.faulted:
                assert value == previous[name]
            elif flipped is not None:
                assert value == flipped
        if name in CONSUMERS:   # the consumer was given exactly the gate's value
            block, port = CONSUMERS[name]
            np.testing.assert_array_equal(rig.blocks[block].seen[port], value)
            if rule.kind == "value":
                np.testing.assert_array_equal(rig.blocks[block].seen[port], rule.value)


def check_inputs(rig):
    """A level that stayed through a tick found all its checks passing in that tick, or
    the check's event was refused (its target's guard did not hold)."""
    s = rig.safety
    for signal, index, expect, event, origin in [*s.level.guard, *s.level.checks]:
        value = signal.value if index is None else signal.value[index]
        target = s.level.accepts[event]
        refused = bool(_unmet(target.requires))
        assert (value > 0.5) == expect or refused, (s.level_name, origin, value)


def tick(rig, previous):
    before = {n: float(g.value) if g.shape == () else None for n, g in rig.safety.gates.items()}
    level, changes = rig.safety.level_name, len(rig.safety.log)
    rig.tick()
    check_outputs(rig, before)
    if rig.safety.level_name == level and len(rig.safety.log) == changes:
        check_inputs(rig)
    previous.update(before)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(operation, min_size=1, max_size=60))
def test_every_output_is_what_the_level_prescribes(operations):
    rig = RIG
    rig.reset()
    previous = {}
    tick(rig, previous)
    for op in operations:
        kind = op[0]
        if kind == "event":
            rig.safety.raise_event(op[1])
            tick(rig, previous)
        elif kind == "natural":
            accepted = sorted(rig.safety.level.level.events)
            if accepted:
                rig.trigger(accepted[op[1] % len(accepted)])
            tick(rig, previous)
        elif kind == "goto":
            for _, event in shortest_paths(LEVELS, rig.safety.level_name).get(op[1], []):
                rig.trigger(event)
                tick(rig, previous)
        elif kind == "input":
            rig.set_input(op[1], op[2])
        elif kind == "duty":
            rig.blocks["pwm"].set(op[1], op[2])
        elif kind == "tick":
            for _ in range(op[1]):
                tick(rig, previous)
        elif kind == "jump":
            rig.t += op[1] * 1_000_000
            tick(rig, previous)
        else:
            rig.safety.fault("property test")
            tick(rig, previous)
        # the log is consistent: each change starts where the previous one ended
        log = rig.safety.log
        for a, b in zip(log, list(log)[1:]):
            assert a.target == b.source and a.t <= b.t


def test_the_safety_properties_hold_over_2000_random_sequences():
    """bench/safety_property.py's properties (no duty in a level that forbids it; e-stop
    open: a level without it and duty 0 in that tick, the watchdog stopped after; one change
    per tick; guards hold) over 2,000 seeded sequences from every event source."""
    runner = Runner(RIG, seed=7)
    runner.run(2000, steps=8)
    assert runner.sequences == 2000 and runner.ticks > 20_000
    assert {p: runner.violations[p] for p in PROPERTIES} == dict.fromkeys(PROPERTIES, 0), \
        runner.report()
    assert len(runner.levels_seen) == len(LEVELS.levels), runner.report()


def test_the_property_runner_finds_a_level_entered_without_its_guard():
    """The runner can fail: with the guard check switched off (every target's `requires`
    emptied) the e-stop and guard properties are violated (point 1 and 2 of issue 10)."""
    rig = Rig()
    for level in rig.safety._compiled.values():
        level.requires = []
        level.checks = level.guard + level.checks
        level.guard = []
    runner = Runner(rig, seed=7)
    runner.run(300, steps=8)
    assert runner.violations["estop"] > 0 and runner.violations["guard"] > 0
