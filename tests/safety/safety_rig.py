"""A built graph with a safety system, ticked by hand, and ways to raise each event."""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np

import safety_blocks  # noqa: F401  (registers the test blocks)
from blockflow.sim.operator import OperatorPanel
from blockflow.graph import build_file
from blockflow.units import to_ns

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
LEVELS = ROOT / "safety" / "levels.yaml"
STUB = HERE / "graphs" / "stub.yaml"


class Rig:
    def __init__(self, path=STUB):
        self.graph = build_file(str(path))
        self.safety = self.graph.safety
        self.levels = self.safety.levels
        self.blocks = self.graph.blocks
        self.domain = self.graph.domains[self.safety.domain]
        self.period = self.domain.period_ns
        self.t = 0

    # ---- time -------------------------------------------------------------------------
    def reset(self):
        for block in self.blocks.values():
            block.reset()
        self.t = 0

    def tick(self, n: int = 1) -> None:
        for _ in range(n):
            for call in self.domain.calls:
                call(self.t)
            self.t += self.period

    # ---- inputs ---------------------------------------------------------------------
    def set_input(self, name: str, value: bool) -> None:
        ref = self.safety.plan.inputs[name]
        block = self.blocks[ref.block]
        if name in self.levels.below:        # |twist| below its limits: the robot stands
            self.blocks["motion"].set("twist", [0.0, 0.0, 0.0] if value else [0.1, 0.1, 0.1])
        elif isinstance(block, OperatorPanel):
            block.set(ref.port, value)
        elif ref.index is None:
            block.set(ref.port, float(value))
        else:
            block.set_element(ref.port, ref.index, float(value))

    def satisfy(self, skip: str | None = None) -> None:
        """Set every input the current level checks to the value it expects."""
        for name, check in self.safety.level.level.checks.items():
            if check is not None and name != skip:
                self.set_input(name, check.expect)

    def trigger(self, event: str) -> str:
        """Raise `event` the way the current level would get it: a failing input check, its
        timeout (time jumps to it), the fault, or from outside; with the inputs the target
        level requires (its guard) set to hold."""
        level = self.safety.level.level
        target = self.levels.levels.get(level.events.get(event))
        for name, check in level.checks.items():
            if check is not None and check.event == event:
                self.satisfy(skip=name)
                self._guard(target, skip=name)
                self.set_input(name, not check.expect)
                return f"input {name}"
        self.satisfy()
        self._guard(target)
        if level.timeout is not None and level.timeout[1] == event:
            self.t = max(self.t, self.safety._entered_ns + to_ns(level.timeout[0]))
            return "timeout"
        if event == self.levels.fault_event:
            self.safety.fault("raised by the test")
            return "fault"
        self.safety.raise_event(event)
        return "script"

    def _guard(self, target, skip=None) -> None:
        for name, value in (target.requires if target is not None else {}).items():
            if name != skip:
                self.set_input(name, value)

    def go(self, event: str) -> str:
        """Raise `event`, run one tick, then satisfy the new level's checks."""
        origin = self.trigger(event)
        self.tick()
        self.satisfy()
        return origin

    def walk(self, level: str) -> list[tuple[str, str]]:
        """From the start, along the shortest event path to `level`; returns the path."""
        path = shortest_paths(self.levels)[level]
        for _, event in path:
            self.go(event)
        assert self.safety.level_name == level, (level, path, self.safety.log)
        return path

    # ---- outputs ---------------------------------------------------------------------
    def expected(self, output: str):
        """What the current level's rule says the gate holds now (toggle: 0 or 1)."""
        rule = self.safety.level.level.outputs[output]
        gate = self.safety.plan.outputs[output]
        if rule.kind == "leave":
            return np.asarray(self.graph.signal(".".join(gate.source)).value, dtype=float)
        if rule.kind == "toggle":
            return None
        return np.broadcast_to(np.asarray(rule.value, dtype=float), gate.shape)


def shortest_paths(levels, start: str | None = None) -> dict[str, list[tuple[str, str]]]:
    """Level → [(level, event), …] from `start` (the start level; events in file order)."""
    start = start or levels.start
    paths = {start: []}
    queue = deque([start])
    while queue:
        name = queue.popleft()
        for event, target in levels.levels[name].events.items():
            if target not in paths:
                paths[target] = paths[name] + [(name, event)]
                queue.append(target)
    return paths


def transitions(levels) -> list[tuple[str, str, str]]:
    return [(name, event, target) for name, level in levels.levels.items()
            for event, target in level.events.items()]
