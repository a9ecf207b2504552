"""The safety system at run time: every tick it checks inputs, switches levels, writes the
gated outputs and logs what it did.

`SafetySystem` is a Block named `safety` that steps in its domain like any other; it gets
its levels bound to Signals and block methods from the build-time plan (`plan`).

Every tick of its domain `step(t)`:
1. collects the events raised since the last tick, in this order of priority:
   a. the fault event (N overruns in a row, or an exception in a block: see `bind`),
   b. failed input checks of the current level, in the order the inputs are declared,
   c. the current level's timeout,
   d. external events (`raise_event`, the operator channel) in the order they arrived;
2. applies the first one the current level accepts: at most one level change per tick
   (plus, if an entry action fails, the fault event at once). Events the level does not
   accept change nothing and are logged (`ignored`); accepted external events that lose
   to a higher-priority one are logged too and dropped;
3. runs the new level's entry actions, in order, in the middle of the tick: blocks ordered
   after the safety system see their effect in the same tick;
4. writes every gate as the level prescribes: a fixed value (stamped t), `leave` (a copy of
   the graph's own source, with its timestamp) or `toggle` (0/1, flipped every tick while
   the system is healthy: not after an overrun of its domain's previous tick, never again
   after a fault).

So an e-stop failing in a checked level changes the level and zeroes the duty cycles in the
same tick, before any consumer of the gates runs.
"""

from __future__ import annotations

import sys
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..block import Block
from ..errors import did_you_mean
from ..signal import Signal
from ..units import to_ns
from .spec import Level

if TYPE_CHECKING:
    from .plan import SafetyPlan

NAME = "safety"
"""The safety system's block name: record `safety.level` or `safety.<output>`."""


# ---- log ------------------------------------------------------------------------------

@dataclass(frozen=True)
class LevelChange:
    t: float
    """Time in s."""
    source: str
    target: str
    event: str
    origin: str
    """Where the event came from: 'fault: …', 'input NAME', 'timeout', 'operator', 'script'."""

    def __str__(self) -> str:
        return f"{self.t:10.4f} s  {self.source} -> {self.target}  on {self.event} ({self.origin})"


@dataclass(frozen=True)
class IgnoredEvent:
    t: float
    level: str
    event: str
    origin: str
    reason: str

    def __str__(self) -> str:
        return f"{self.t:10.4f} s  {self.event} ({self.origin}) ignored in {self.level}: {self.reason}"


# ---- the levels as the tick reads them ------------------------------------------------

class CompiledLevel:
    """A level bound to the graph (by `plan`): its checks (Signal, index, expected value,
    event, origin), the writes of its outputs (kind, value, gate Signal, source Signal), the
    levels its events lead to, its entry actions (text, bound method, args, kwargs)."""

    __slots__ = ("level", "name", "number", "label", "checks", "writes", "writers", "accepts",
                 "entry", "timeout_ns", "timeout_event")

    def __init__(self, level: Level):
        self.level = level
        self.name = level.name
        self.number = float(level.number)
        self.label = f"{level.name} ({level.number})"
        self.checks: list = []
        self.writes: list = []
        self.writers: list = []
        """The per-tick write of every output (made from `writes` by the SafetySystem)."""
        self.accepts: dict[str, CompiledLevel] = {}
        self.entry: list = []
        self.timeout_ns = None if level.timeout is None else to_ns(level.timeout[0])
        self.timeout_event = None if level.timeout is None else level.timeout[1]


def write_value(signal: Signal, value) -> None:
    if signal.shape == ():
        signal.value = float(value)
    else:
        signal.value[...] = value


# ---- the running system -----------------------------------------------------------------

class SafetySystem(Block):
    """Declared safety levels, run every tick of its domain (see the module docstring)."""

    type_name = NAME

    def __init__(self, plan: SafetyPlan, period: float, inputs: dict[str, tuple[Signal, int | None]],
                 levels: dict[str, CompiledLevel]):
        super().__init__(NAME, None, period)
        self.plan = plan
        self.levels = plan.levels
        self.domain = plan.domain
        self.reads, self.feeds = plan.reads, plan.feeds
        self.fault_event = plan.levels.fault_event
        self.fault_overruns = plan.levels.fault_overruns
        self.level_signal = Signal(f"{NAME}.level", ())
        self.output_signals = [self.level_signal] + [g.signal for g in plan.outputs.values()]
        self.gates = {name: g.signal for name, g in plan.outputs.items()}
        self.input_signals = [s for s, _ in inputs.values()]
        self._compiled = levels
        for level in levels.values():
            level.writers = [_writer(kind, value, gate, source, self)
                             for kind, value, gate, source in level.writes]
        self.on_level_change: Callable[[LevelChange], None] | None = None
        """Called (from the domain's thread) after every level change; the CLI prints it."""
        self.on_ignored: Callable[[IgnoredEvent], None] | None = None
        self._external: deque[tuple[str, str]] = deque()
        self._faults: deque[str] = deque()
        self._streaks: dict[str, list[int]] = {}
        self.reset()

    # ---- state -------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the start level, healthy, with an empty log (a new run)."""
        self.level = self._compiled[self.levels.start]
        self._entered_ns: int | None = None
        self._t = 0
        self._last_completed = -1
        self.faulted = False
        self.fault_reasons: list[str] = []
        self._prev_overran = False
        self.log: list[LevelChange] = []
        self.ignored: list[IgnoredEvent] = []
        self._external.clear()
        self._faults.clear()
        self._streaks.clear()
        self.level_signal.value = self.level.number
        for name, gate in self.plan.outputs.items():     # the start level's values, else 0
            rule = self.level.level.outputs[name]
            write_value(gate.signal, rule.value if rule.kind == "value" else 0.0)

    @property
    def level_name(self) -> str:
        return self.level.name

    @property
    def level_number(self) -> int:
        return self.level.level.number

    # ---- events from outside (any thread) ------------------------------------------------
    def raise_event(self, name: str, origin: str = "script") -> None:
        """Queue an event for the next tick (thread-safe); any declared event."""
        if name not in self.levels.events:
            raise KeyError(f"unknown event '{name}'{did_you_mean(name, self.levels.events)}; "
                           f"events: {', '.join(self.levels.events)}")
        self._external.append((name, origin))

    def operator_command(self, line: str, origin: str = "operator") -> str:
        """One line from the operator (keyboard, socket, a scripted operator_panel): an event
        name marked `operator: true`, or `help`, `level`, `log`. Returns the reply to show.
        `origin` is logged with the event."""
        words = line.strip().split()
        if not words:
            return ""
        word = words[0]
        allowed = [e for e, spec in self.levels.events.items() if spec.operator]
        if word.lower() in ("help", "?"):
            return ("commands: help, level, log, or an operator event: "
                    + ", ".join(self._describe(e) for e in allowed))
        if word.lower() in ("level", "status"):
            return self.status()
        if word.lower() == "log":
            return "\n".join(str(c) for c in self.log) or "no level changes yet"
        match = {e.lower(): e for e in self.levels.events}.get(word.lower())
        if match is None:
            return (f"unknown command '{word}'{did_you_mean(word, [*allowed, 'help', 'level', 'log'])};"
                    f" type help")
        if match not in allowed:
            return f"event '{match}' cannot be raised by the operator (operator events: {', '.join(allowed)})"
        self.raise_event(match, origin)
        return f"{match} queued: {self._describe(match)}"

    def _describe(self, event: str) -> str:
        target = self.level.accepts.get(event)
        return f"{event} ({self.level.name} -> {target.name})" if target else \
            f"{event} (not accepted in {self.level.name})"

    def status(self) -> str:
        since = 0.0 if self._entered_ns is None else self._entered_ns * 1e-9
        state = " FAULT: watchdog stopped" if self.faulted else ""
        accepts = ", ".join(f"{e} -> {l.name}" for e, l in self.level.accepts.items())
        return f"level {self.level.label} since {since:.3f} s{state}; accepts: {accepts or 'nothing'}"

    def fault(self, reason: str) -> None:
        """Latch a fault (thread-safe): the watchdog stops for good and the fault event is
        raised at the next tick with top priority."""
        self.faulted = True
        self._faults.append(reason)

    # ---- executor hooks -------------------------------------------------------------------
    def bind(self, executor) -> None:
        """Listen to the executor's overruns, block errors and ticks."""
        executor.on_overrun.append(self._on_overrun)
        executor.on_error.append(self._on_error)
        executor.on_tick.append(self._on_tick)

    def _on_tick(self, domain, t: int) -> None:
        streak = self._streaks.get(domain.name)
        if streak is None:
            streak = self._streaks[domain.name] = [0, -2, 0]   # in a row, last overrun tick, ticks
        streak[2] += 1
        if streak[1] != streak[2] - 1:
            streak[0] = 0
        if domain.name == self.domain:
            self._last_completed = t

    def _on_overrun(self, domain, t: int, run_ns: int) -> None:
        streak = self._streaks.setdefault(domain.name, [0, -2, 0])
        streak[1] = streak[2]
        streak[0] += 1
        if domain.name == self.domain:
            self._prev_overran = True
        if streak[0] == self.fault_overruns:
            self.fault(f"{streak[0]} overruns in a row in domain '{domain.name}' "
                       f"(last {run_ns / 1e6:.2f} ms for a {domain.period_ns / 1e6:g} ms period)")

    def _on_error(self, domain, block: str | None, error: BaseException) -> bool:
        if block == NAME:
            return False            # the safety system itself failed: end the run
        self.fault(f"exception in block '{block}' (domain '{domain.name}'): "
                   f"{type(error).__name__}: {error}")
        if domain.name == self.domain:
            # the tick was cut short: change the level and write the gates now (in this
            # thread; the tick's time is this step's, or the next one's if it had not run)
            self.step(self._t if self._t > self._last_completed else self._t + domain.period_ns)
        return True

    # ---- the tick ----------------------------------------------------------------------
    def step(self, t: int) -> None:
        self._t = t
        if self._entered_ns is None:
            self._enter(self.level, t)
        self._events(t)
        self._write(t)

    def _write(self, t: int) -> None:
        self._healthy = not self.faulted and not self._prev_overran
        self._prev_overran = False
        for write in self.level.writers:
            write(t)
        self.level_signal.value = self.level.number
        self.level_signal.timestamp = t

    def _events(self, t: int) -> None:
        level = self.level
        raised = []
        faults = self._faults
        while faults:
            reason = faults.popleft()
            self.fault_reasons.append(reason)
            raised.append((self.fault_event, f"fault: {reason}"))
        for signal, index, expect, event, origin in level.checks:
            value = signal.value if index is None else signal.value[index]
            if (value > 0.5) != expect:
                raised.append((event, origin))
                break                      # the first failed check wins over later ones
        if level.timeout_ns is not None and t - self._entered_ns >= level.timeout_ns:
            raised.append((level.timeout_event, "timeout"))
        internal = len(raised)
        external = self._external
        while external:
            raised.append(external.popleft())
        if raised:
            self._apply(level, raised, internal, t)

    def _apply(self, level: CompiledLevel, raised: list, internal: int, t: int) -> None:
        """`raised[:internal]`: fault, check, timeout; the rest came from outside."""
        winner = None
        for i, (event, origin) in enumerate(raised):
            target = level.accepts.get(event)
            if target is None:
                self._ignore(t, level, event, origin, "the level does not accept it")
            elif winner is None:
                winner = (event, origin, target)
            elif i >= internal:
                self._ignore(t, level, event, origin, f"{winner[0]} ({winner[1]}) came first")
        if winner is not None:
            event, origin, target = winner
            self._change(level, target, event, origin, t)
            if self._faults and self.fault_event in self.level.accepts:   # an entry action failed
                reason = self._faults.popleft()
                self.fault_reasons.append(reason)
                self._change(self.level, self.level.accepts[self.fault_event], self.fault_event,
                             f"fault: {reason}", t)

    def _ignore(self, t, level, event, origin, reason) -> None:
        item = IgnoredEvent(t * 1e-9, level.label, event, origin, reason)
        self.ignored.append(item)
        if self.on_ignored is not None:
            _call(self.on_ignored, item)

    def _change(self, source: CompiledLevel, target: CompiledLevel, event: str, origin: str, t: int) -> None:
        change = LevelChange(t * 1e-9, source.label, target.label, event, origin)
        self.log.append(change)
        self._enter(target, t)
        if self.on_level_change is not None:
            _call(self.on_level_change, change)

    def _enter(self, level: CompiledLevel, t: int) -> None:
        self.level = level
        self._entered_ns = t
        for text, method, args, kwargs in level.entry:
            try:
                method(*args, **kwargs)
            except Exception as error:   # a failing action is a block error: fault
                self.fault(f"entry action {text} of level {level.name} failed: "
                           f"{type(error).__name__}: {error}")
                break

    # ---- reporting -------------------------------------------------------------------
    def summary(self) -> dict:
        """For the run summary: final level, every level change, ignored events, faults."""
        faults = self.fault_reasons + list(self._faults)
        figures = {"level": self.level.label,
                   "level changes": "".join(f"\n    {c}" for c in self.log) or "none",
                   "ignored events": len(self.ignored)}
        if faults:
            figures["faults"] = f"{len(faults)}, first: {faults[0]}"
        return figures


def _call(callback, item) -> None:
    try:
        callback(item)
    except Exception as error:    # a display callback must not stop the safety system
        print(f"warning: safety callback failed: {type(error).__name__}: {error}", file=sys.stderr)


def _writer(kind: str, value, gate: Signal, source: Signal | None, system: SafetySystem):
    """One output's per-tick write for one level."""
    vector = gate.shape != ()
    if kind == "value":
        if vector:
            constant = np.broadcast_to(np.asarray(value, dtype=float), gate.shape).copy()

            def write(t):
                gate.value[...] = constant         # a copy (faster than np.copyto)
                gate.timestamp = t
        else:
            constant = float(value)

            def write(t):
                gate.value = constant
                gate.timestamp = t
    elif kind == "leave":
        if vector:
            def write(t):
                gate.value[...] = source.value
                gate.timestamp = source.timestamp
        else:
            def write(t):
                gate.value = float(source.value)
                gate.timestamp = source.timestamp
    else:  # toggle: 0 <-> 1 from whatever the gate holds
        def write(t):
            if system._healthy:
                gate.value = 1.0 if gate.value < 0.5 else 0.0
            gate.timestamp = t
    return write
