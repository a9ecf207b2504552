"""Random event sequences against a levels file on the stub graph, and the safety
properties checked after every tick (issue 10). Used by tests/safety/test_safety_property.py
(a few thousand sequences) and bench/safety_property.py (>= 100,000).

A sequence starts from the start level and does, between ticks, random things from every
source: inputs flipped (e-stop, buttons, sensors, standstill), an accepted event raised its
own way (a check, a timeout, the fault) so that deep levels are reached, any declared event
from a script, the socket or the keyboard, operator commands, faults of every cause
(`report`), overruns and missed ticks (the executor's hooks), a block raising before or
after the safety system in the tick (the executor's `on_error`, then the rest of the tick),
and time jumps (a stall: timeouts come due).

Properties, after every tick:
- `duty`: no duty > 0 at the motors (what the plant was given) in a level whose rule holds
  them at 0, nor in a tick in which a fault came up in the safety system's own step;
- `estop`: the e-stop read open ⇒ at the end of that tick a level that does not require it
  and duty 0 at the motors; the watchdog stays put from the next tick on while the e-stop
  stays open in the level it tripped to (and never toggles again after a fault);
- `one_change`: at most one level change per tick;
- `guard`: the level's `requires` hold at the end of every tick (entered and stayed only
  with its guard).
"""

from __future__ import annotations

import random
from collections import Counter

import numpy as np

from blockflow.safety.spec import CAUSES
from safety_rig import Rig, shortest_paths

ORIGINS = ("script", "socket", "keyboard", "operator")
PROPERTIES = ("duty", "estop", "one_change", "guard")


class Runner:
    def __init__(self, rig: Rig | None = None, seed: int = 1):
        self.rig = rig or Rig()
        self.rng = random.Random(seed)
        s = self.rig.safety
        self.levels = s.levels
        self.events = sorted(self.levels.events)
        self.inputs = sorted(self.levels.inputs)
        self.estop = "estop_ok"
        self.calls = self.rig.domain.calls
        self.safety_index = next(i for i, c in enumerate(self.calls)
                                 if getattr(c, "__self__", None) is s)
        self.sequences = self.ticks = 0
        self.violations = Counter()
        self.examples: dict[str, str] = {}
        self.levels_seen: set[str] = set()
        self.transitions_seen: set[tuple[str, str, str]] = set()
        self.paths = {name: shortest_paths(self.levels, name) for name in self.levels.levels}
        self.targets = sorted(self.levels.levels)
        self._zero = {n: all(l.outputs[d].kind == "value" and not np.any(l.outputs[d].value)
                             for d in ("duty_a", "duty_b")) for n, l in self.levels.levels.items()}
        self._plant_block = self.rig.blocks["plant"]
        self._watchdog_gate = s.gates["watchdog"]

    # ---- one tick, as the executor runs it --------------------------------------------
    def _tick(self, raise_at: int | None = None) -> None:
        rig, t = self.rig, self.rig.t
        for i, call in enumerate(self.calls):
            call(t)
            if i == raise_at:         # this block raised: on_error, then the rest of the tick
                rig.safety._on_error(rig.domain, "plant", RuntimeError("bench"))
        rig.t += rig.period

    def _read(self, name: str) -> bool:
        plan = self.rig.safety.plan
        ref = plan.inputs[name]
        if name in self.levels.below:
            value = self.rig.graph.signal(f"{ref.block}.{ref.port}").value
            return bool(np.all(np.abs(value) < np.asarray(self.levels.below[name])))
        value = self.rig.graph.signal(f"{ref.block}.{ref.port}").value
        value = value if ref.index is None else value[ref.index]
        return value > 0.5

    def tick(self, raise_at: int | None = None) -> None:
        s = self.rig.safety
        before_level, before_changes = s.level, s.changes
        faulted_before = s.faulted
        watchdog_before = float(s.gates["watchdog"].value)
        self._tick(raise_at)
        self.ticks += 1
        level = s.level.level
        if s.changes != before_changes:
            self.levels_seen.add(level.name)
            for change in list(s.log)[len(s.log) - (s.changes - before_changes):]:
                self.transitions_seen.add((change.source.split()[0], change.event,
                                           change.target.split()[0]))
        seen = self._plant_block.seen
        seen_a, seen_b = seen["duty_a"], seen["duty_b"]
        duty_on = max(seen_a.tolist()) > 0 or max(seen_b.tolist()) > 0
        watchdog = float(self._watchdog_gate.value)
        # duty
        if self._zero[level.name] and duty_on:
            self._violate("duty", f"{level.name}: duty {seen_a} {seen_b}")
        # estop
        estop_open = not self._read(self.estop)
        if estop_open:
            if level.requires.get(self.estop) or duty_on:
                self._violate("estop", f"e-stop open, end of tick in {level.name}, duty {duty_on}")
            if self._tripped is not None and self._tripped == level.name and \
                    watchdog != self._watchdog:
                self._violate("estop", f"watchdog toggled in {level.name} with the e-stop open")
            if before_level.level.requires.get(self.estop):
                self._tripped = level.name
            elif self._tripped != level.name:
                self._tripped = None
        else:
            self._tripped = None
        self._watchdog = watchdog
        if faulted_before and level.outputs["watchdog"].kind == "toggle" and \
                watchdog != watchdog_before:
            self._violate("estop", f"watchdog toggled after a fault in {level.name}")
        # one change
        if s.changes - before_changes > 1:
            self._violate("one_change", f"{s.changes - before_changes} changes: {list(s.log)[-2:]}")
        # guard
        for name, value in level.requires.items():
            if self._read(name) != value:
                self._violate("guard", f"{level.name} with {name} = {not value}")

    def _violate(self, prop: str, text: str) -> None:
        self.violations[prop] += 1
        self.examples.setdefault(prop, f"sequence {self.sequences}: {text}")

    # ---- one random sequence ------------------------------------------------------------
    def sequence(self, steps: int) -> None:
        rng, rig, s = self.rng, self.rig, self.rig.safety
        rig.reset()
        self._tripped, self._watchdog = None, 0.0
        self.levels_seen.add(s.level_name)
        self.tick()
        for _ in range(steps):
            r = rng.random()
            if r < 0.15:                                   # the way to a level, event by event
                for _, event in self.paths[s.level_name].get(rng.choice(self.targets), []):
                    rig.trigger(event)
                    self.tick()
                continue
            if r < 0.35:                                   # an accepted event, its own way
                accepted = sorted(s.level.level.events)
                if accepted:
                    rig.trigger(rng.choice(accepted))
            elif r < 0.55:                                 # an input flips
                rig.set_input(rng.choice(self.inputs), rng.random() < 0.5)
            elif r < 0.63:                                 # any event, from anywhere
                s.raise_event(rng.choice(self.events), rng.choice(ORIGINS))
            elif r < 0.67:                                 # an operator command
                s.operator_command(rng.choice(self.events), rng.choice(ORIGINS))
            elif r < 0.685:                                # a fault of any cause
                s.report(rng.choice(CAUSES), "bench")
            elif r < 0.70:
                s._on_overrun(rig.domain, rig.t, 2 * rig.period)
            elif r < 0.715:
                s._on_missed(rig.domain, rig.t, rng.randint(1, 50))
            elif r < 0.74:                                 # a block raises in this tick
                self.tick(raise_at=rng.randrange(len(self.calls)))
                continue
            elif r < 0.80:                                 # a stall: timeouts come due
                rig.t += rng.choice((10, 100, 2_000, 45_000)) * 1_000_000
            self.tick()
            if rng.random() < 0.3:
                self.tick()
        self.sequences += 1

    def run(self, sequences: int, steps: int = 25) -> None:
        for _ in range(sequences):
            self.sequence(steps)

    def report(self) -> str:
        declared = {(n, e, t) for n, l in self.levels.levels.items() for e, t in l.events.items()}
        lines = [f"sequences {self.sequences:,}, ticks {self.ticks:,}",
                 f"levels visited {len(self.levels_seen)}/{len(self.levels.levels)}, "
                 f"transitions {len(self.transitions_seen & declared)}/{len(declared)}",
                 "violations: " + ", ".join(f"{p} {self.violations[p]}" for p in PROPERTIES)]
        lines += [f"  first {p}: {text}" for p, text in self.examples.items()]
        missing = sorted(declared - self.transitions_seen)
        if missing:
            lines.append("transitions not visited: " + ", ".join(f"{a} -{e}-> {b}"
                                                                for a, e, b in missing))
        return "\n".join(lines)
