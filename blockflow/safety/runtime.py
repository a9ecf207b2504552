"""The safety system at run time: every tick it checks inputs, switches levels, writes the
gated outputs and logs what it did.

`SafetySystem` is a Block named `safety` that steps in its domain like any other; it gets
its levels bound to Signals and block methods from the build-time plan (`plan`).

Every tick of its domain `step(t)`:
1. collects the events raised since the last tick, in this order of priority:
   a. a failed check of an input the current level requires (its guard, e.g. the e-stop),
   b. the fault events (`report(cause, reason)`: an exception in a block, N overruns in a
      row, missed ticks, a stalled domain, a device gone, a non-finite signal),
   c. failed input checks of the current level, in the order the inputs are declared,
   d. the current level's timeout,
   e. external events (`raise_event`, the operator channel) in the order they arrived;
2. applies the first one the current level accepts and whose target level's guard (and
   the transition's own `requires`) holds now: at most one level change per tick, whatever
   else happens in it. Events the level does not accept, or whose target's guard does not
   hold, change nothing and are logged (`ignored`, a ring); accepted external events that
   lose to a higher-priority one are logged too and dropped;
3. runs the transition's and the new level's entry actions, in order, in the middle of the
   tick: blocks ordered after the safety system see their effect in the same tick;
4. writes every gate as the level prescribes: a fixed value (stamped t), `leave` (a copy of
   the graph's own source, with its timestamp) or `toggle` (0/1, flipped every tick while
   the system is healthy: not after an overrun of its domain's previous tick, never again after a fault); if a fault came up during this step (an entry action
   failed) every gate but the toggled ones is written 0 instead, the fault event next tick.

So an e-stop failing in a checked level changes the level and zeroes the duty cycles in the
same tick, before any consumer of the gates runs, and no event of any source enters a level
whose guard does not hold. A fault from a block ordered before the safety system in its
domain takes effect in the same tick; from any other block, at the next tick's start.
Memory stays bounded in every fault path: counters and rings, no growing lists.
"""

from __future__ import annotations

import sys
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..block import Block
from ..errors import did_you_mean
from ..signal import Signal
from ..units import to_ns
from .answer import Answer, refusal
from .spec import CAUSES, TOGGLE, Level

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
    """A level bound to the graph (by `plan`): its guard (the checks of the inputs it
    requires: Signal, index, expected value, event, origin), its other checks, what entering
    it requires (Signal, index, expected value, text), the writes of its outputs (kind,
    value, gate Signal, source Signal), the levels its events lead to, its entry actions
    (text, bound method, args, kwargs)."""

    __slots__ = ("level", "name", "number", "label", "guard", "checks", "requires", "transition",
                 "transition_entry", "writes",
                 "writers", "safe_writers", "accepts", "entry", "timeout_ns", "timeout_event")

    def __init__(self, level: Level):
        self.level = level
        self.name = level.name
        self.number = float(level.number)
        self.label = f"{level.name} ({level.number})"
        self.guard: list = []
        self.checks: list = []
        self.requires: list = []
        self.transition: dict[str, list] = {}
        self.transition_entry: dict[str, list] = {}
        """Accepted event → the actions of that transition (run before the target's)."""
        """Accepted event → what that transition requires besides its target's guard."""
        self.writes: list = []
        self.writers: list = []
        """The per-tick write of every output (made from `writes` by the SafetySystem)."""
        self.safe_writers: list = []
        """The same with every output but the toggled ones at 0 (a fault in this tick)."""
        self.accepts: dict[str, CompiledLevel] = {}
        self.entry: list = []
        self.timeout_ns = None if level.timeout is None else to_ns(level.timeout[0])
        self.timeout_event = None if level.timeout is None else level.timeout[1]


def write_value(signal: Signal, value) -> None:
    if signal.shape == ():
        signal.value = float(value)
    else:
        signal.value[...] = value


RING = 32
"""How many of the latest fault reasons and ignored events are kept (the rest are counted)."""
LOG_RING = 10_000
"""How many of the latest level changes are kept (all are counted)."""
PENDING = 64
"""Faults, events from outside, and those of them not queued (`_not_queued`) waiting for the
next tick: beyond this many, counted, not queued."""


def _holds(signal: Signal, index, expect: bool) -> bool:
    value = signal.value if index is None else signal.value[index]
    return (value > 0.5) == expect


# ---- the running system -----------------------------------------------------------------

OWN_WORDS = ("help", "?", "level", "status", "log")
"""The operator's commands besides the levels file's events (`SafetySystem.operator_command`)."""


class SafetySystem(Block):
    """Declared safety levels, run every tick of its domain (see the module docstring)."""

    after_action = None
    """Called with the block after each of its entry actions ran (`blockflow.run`: the
    compiled domains copy the block's changed state in)."""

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
        self.fault_spec = plan.levels.fault
        self.level_signal = Signal(f"{NAME}.level", ())
        self.output_signals = [self.level_signal] + [g.signal for g in plan.outputs.values()]
        self.gates = {name: g.signal for name, g in plan.outputs.items()}
        self.input_signals = [s for s, _ in inputs.values()]
        self._compiled = levels
        for level in levels.values():
            level.writers = [_writer(kind, value, gate, source, self)
                             for kind, value, gate, source in level.writes]
            level.safe_writers = [w if kind == TOGGLE else _writer("value", 0.0, gate, None, self)
                                  for w, (kind, _, gate, _) in zip(level.writers, level.writes)]
        self.on_level_change: Callable[[LevelChange], None] | None = None
        """Called (from the domain's thread) after every level change; the CLI prints it."""
        self.on_ignored: Callable[[IgnoredEvent], None] | None = None
        self.origin_ns = 0
        """The run's start on its clock: every time shown (log, status) counts from it."""
        self._executor = None
        self._monitor = None
        self._external: deque[tuple[str, str]] = deque()
        self._faults: deque[tuple[str, str]] = deque()
        self._unqueued: list[tuple[CompiledLevel, str, str, str]] = []
        """Events from outside not queued (the level did not accept an operator's, or the
        queue was full): (level, event, origin, why), logged as ignored by the next tick, in
        its thread and at its time; beyond PENDING of them only counted (`_unqueued_more`)."""
        self._unqueued_more = 0
        self._unqueued_lock = threading.Lock()
        self._streaks: dict[str, list[int]] = {}
        self.reset()

    # ---- state -------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the start level, healthy, with an empty log (a new run)."""
        self.level = self._compiled[self.levels.start]
        self._entered_ns: int | None = None
        self._t = 0
        self.faulted = False
        self.fault_count = 0
        """Faults reported in this run (every cause)."""
        self.fault_counts = dict.fromkeys(CAUSES, 0)
        self.fault_reasons: deque[str] = deque(maxlen=RING)
        """The latest fault reasons (`fault_count` counts them all)."""
        self.first_fault: str | None = None
        self._prev_overran = False
        self.log: deque[LevelChange] = deque(maxlen=LOG_RING)
        self.changes = 0
        """Level changes in this run (`log` keeps the latest)."""
        self.ignored: deque[IgnoredEvent] = deque(maxlen=RING)
        self.ignored_count = 0
        self._external.clear()
        self._faults.clear()
        self._unqueued.clear()
        self._unqueued_more = 0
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
        """Queue an event for the next tick (thread-safe); any declared event. A level whose
        guard does not hold is not entered, whatever raised the event."""
        if name not in self.levels.events:
            raise KeyError(f"unknown event '{name}'{did_you_mean(name, self.levels.events)}; "
                           f"events: {', '.join(self.levels.events)}")
        if len(self._external) < PENDING:
            self._external.append((name, origin))
        else:
            self._not_queued(self.level, name, origin, "too many events queued")

    def _not_queued(self, level, event: str, origin: str, why: str) -> None:
        """An event from outside that is not queued: the next tick logs it as ignored."""
        with self._unqueued_lock:
            if len(self._unqueued) < PENDING:
                self._unqueued.append((level, event, origin, why))
            else:
                self._unqueued_more += 1

    def _log_unqueued(self, t: int) -> None:
        with self._unqueued_lock:
            unqueued, self._unqueued = self._unqueued, []
            more, self._unqueued_more = self._unqueued_more, 0
        for level, event, origin, why in unqueued:
            self._ignore(t, level, event, origin, why)
        self.ignored_count += more

    def operator_command(self, line: str, origin: str = "operator") -> Answer:
        """One line from the operator (keyboard, socket, a scripted operator_panel): an event
        name marked `operator: true`, or `help`, `level`, `log`. Returns the reply to show, an
        error (`Answer.error`) when nothing was done: an unknown word, an event the operator
        may not raise or the current level does not accept (not queued: the next tick logs
        it as ignored), words after the command. `origin` is logged with the event."""
        words = line.strip().split()
        if not words:
            return Answer("")
        word = words[0]
        allowed = [e for e, spec in self.levels.events.items() if spec.operator]
        match = {e.lower(): e for e in self.levels.events}.get(word.lower())
        if match is None and word.lower() not in OWN_WORDS:
            return refusal(f"unknown command '{word}'"
                           f"{did_you_mean(word, [*allowed, 'help', 'level', 'log'])}; type help")
        if len(words) > 1:
            return refusal(f"refused: '{word}' takes no arguments (got "
                           f"{' '.join(words[1:])!r}); type help")
        if word.lower() in ("help", "?"):
            return Answer("commands: help, level, log, or an operator event: "
                          + ", ".join(self._describe(e) for e in allowed))
        if word.lower() in ("level", "status"):
            return Answer(self.status())
        if word.lower() == "log":
            return Answer("\n".join(str(c) for c in self.log) or "no level changes yet")
        if match not in allowed:
            return refusal(f"event '{match}' cannot be raised by the operator (operator "
                           f"events: {', '.join(allowed)})")
        level = self.level
        if match not in level.accepts:            # refused: not queued, logged as ignored
            self._not_queued(level, match, origin, "the level does not accept it")
            here = [f"{e} -> {level.accepts[e].name}" for e in allowed if e in level.accepts]
            return refusal(f"refused: {match} is not accepted in {level.label} (operator "
                           f"events it accepts: {', '.join(here) or 'none'})")
        self.raise_event(match, origin)
        return Answer(f"{match} queued: {self._describe(match)}")

    def _describe(self, event: str) -> str:
        target = self.level.accepts.get(event)
        return f"{event} ({self.level.name} -> {target.name})" if target else \
            f"{event} (not accepted in {self.level.name})"

    def status(self) -> str:
        since = 0.0 if self._entered_ns is None else self._seconds(self._entered_ns)
        state = " FAULT: watchdog stopped" if self.faulted else ""
        accepts = ", ".join(f"{e} -> {l.name}" for e, l in self.level.accepts.items())
        return f"level {self.level.label} since {since:.3f} s{state}; accepts: {accepts or 'nothing'}"

    def _seconds(self, t: int) -> float:
        return (t - self.origin_ns) * 1e-9

    def report(self, cause: str, reason: str) -> None:
        """A fault (thread-safe; any cause of `CAUSES`): the watchdog stops for good and the
        cause's event (the levels file's `fault:`) is raised at the start of the next tick,
        with top priority after the current level's guard. Counted, and the latest reasons
        kept in a ring: memory stays bounded however often it comes."""
        if cause not in self.fault_counts:
            raise ValueError(f"unknown fault cause '{cause}'{did_you_mean(cause, CAUSES)}; "
                             f"causes: {', '.join(CAUSES)}")
        self.faulted = True
        self.fault_count += 1
        self.fault_counts[cause] += 1
        text = f"{cause}: {reason}"
        self.fault_reasons.append(text)
        if self.first_fault is None:
            self.first_fault = text
        if len(self._faults) < PENDING:
            self._faults.append((cause, reason))

    def fault(self, reason: str) -> None:
        """`report("error", reason)`."""
        self.report("error", reason)

    # ---- executor hooks -------------------------------------------------------------------
    def bind(self, executor) -> None:
        """Listen to the executor's start, overruns, missed ticks, block errors and (on the
        wall clock, where overruns exist) ticks."""
        self._executor = executor
        executor.on_overrun.append(self._on_overrun)
        executor.on_error.append(self._on_error)
        for name, listener in (("on_start", self._on_start), ("on_missed", self._on_missed)):
            getattr(executor, name, []).append(listener)

    def _on_start(self, clock: str, origin_ns: int) -> None:
        self.origin_ns = origin_ns
        executor = self._executor
        if clock == "wall" and executor is not None and self._on_tick not in executor.on_tick:
            executor.on_tick.append(self._on_tick)    # counts the ticks between overruns
        stall = self.fault_spec.stall_periods
        if clock == "wall" and stall is not None and executor is not None:
            from .liveness import StallMonitor
            self._monitor = StallMonitor(executor, stall, self.report)
            self._monitor.start()

    def close(self) -> None:
        monitor, self._monitor = self._monitor, None
        if monitor is not None:
            monitor.stop()

    def _on_tick(self, domain, t: int) -> None:
        streak = self._streaks.get(domain.name)
        if streak is None:
            streak = self._streaks[domain.name] = [0, -2, 0]   # in a row, last overrun tick, ticks
        streak[2] += 1
        if streak[1] != streak[2] - 1:
            streak[0] = 0

    def _on_overrun(self, domain, t: int, run_ns: int) -> None:
        streak = self._streaks.setdefault(domain.name, [0, -2, 0])
        streak[1] = streak[2]
        streak[0] += 1
        if domain.name == self.domain:
            self._prev_overran = True
        if streak[0] == self.fault_overruns:
            self.report("overrun", f"{streak[0]} overruns in a row in domain '{domain.name}' "
                                   f"(last {run_ns / 1e6:.2f} ms for a {domain.period_ns / 1e6:g} ms period)")

    def _on_missed(self, domain, t: int, missed: int) -> None:
        """`missed` deadlines of `domain` passed without a tick (the tick at t ended late)."""
        limit = self.fault_spec.missed
        if limit is not None and missed >= limit:
            self.report("missed", f"{missed} ticks missed in domain '{domain.name}' at "
                                  f"{self._seconds(t):.4f} s ({missed * domain.period_ns / 1e6:g} ms "
                                  f"without a tick)")

    def _on_error(self, domain, block: str | None, error: BaseException) -> bool:
        """An exception in a block: a fault, applied at the start of the next tick of the
        safety system's domain (or in this tick, if the safety system steps after the block:
        the safety-critical path). The rest of the tick runs on."""
        if block == NAME:
            return False            # the safety system itself failed: end the run
        self.report("error", f"exception in block '{block}' (domain '{domain.name}'): "
                             f"{type(error).__name__}: {error}")
        return True

    # ---- the tick ----------------------------------------------------------------------
    def step(self, t: int) -> None:
        self._t = t
        if self._entered_ns is None:
            self._enter(self.level, t)
        self._events(t)
        self._write(t, self.level.safe_writers if self._faults else self.level.writers)

    def _write(self, t: int, writers) -> None:
        """`writers`: the level's; its safe ones if a fault came up during this step (an
        entry action failed): every output but the toggled ones at 0 until the next tick."""
        self._healthy = not self.faulted and not self._prev_overran
        self._prev_overran = False
        for write in writers:
            write(t)
        self.level_signal.value = self.level.number
        self.level_signal.timestamp = t

    def _events(self, t: int) -> None:
        level = self.level
        if self._unqueued or self._unqueued_more:
            self._log_unqueued(t)
        raised = []
        for signal, index, expect, event, origin in level.guard:   # the guard first
            if not _holds(signal, index, expect):
                raised.append((event, origin))
                break
        faults = self._faults
        if faults:
            seen = set()
            while faults:
                cause, reason = faults.popleft()
                event = self.levels.cause_event(cause)
                if event not in seen:
                    seen.add(event)
                    raised.append((event, f"fault: {reason}"))
        for signal, index, expect, event, origin in level.checks:
            if not _holds(signal, index, expect):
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
        """`raised[:internal]`: guard, fault, check, timeout; the rest came from outside.
        The first event the level accepts and whose target's guard holds wins: at most one
        level change per tick."""
        winner = None
        for i, (event, origin) in enumerate(raised):
            target = level.accepts.get(event)
            if target is None:
                self._ignore(t, level, event, origin, "the level does not accept it")
            elif winner is not None:
                if i >= internal:
                    self._ignore(t, level, event, origin, f"{winner[0]} ({winner[1]}) came first")
            else:
                unmet = _unmet(target.requires)
                if unmet:
                    self._ignore(t, level, event, origin, f"{target.name} requires {unmet}")
                elif event in level.transition and _unmet(level.transition[event]):
                    self._ignore(t, level, event, origin, f"{level.name} -> {target.name} on "
                                 f"{event} requires {_unmet(level.transition[event])}")
                else:
                    winner = (event, origin, target)
        if winner is not None:
            event, origin, target = winner
            self._change(level, target, event, origin, t)

    def _ignore(self, t, level, event, origin, reason) -> None:
        item = IgnoredEvent(self._seconds(t), level.label, event, origin, reason)
        self.ignored.append(item)
        self.ignored_count += 1
        if self.on_ignored is not None:
            _call(self.on_ignored, item)

    def _change(self, source: CompiledLevel, target: CompiledLevel, event: str, origin: str, t: int) -> None:
        change = LevelChange(self._seconds(t), source.label, target.label, event, origin)
        self.log.append(change)
        self.changes += 1
        self._enter(target, t, source.transition_entry.get(event, ()))
        if self.on_level_change is not None:
            _call(self.on_level_change, change)

    def _enter(self, level: CompiledLevel, t: int, first=()) -> None:
        """`first`: the transition's own actions, run before the level's entry actions."""
        self.level = level
        self._entered_ns = t
        for text, method, args, kwargs in [*first, *level.entry] if first else level.entry:
            try:
                method(*args, **kwargs)
                if self.after_action is not None:      # a compiled block: its memory again
                    self.after_action(method.__self__)
            except Exception as error:   # a failing action is a block error: fault
                self.report("error", f"entry action {text} of level {level.name} failed: "
                                     f"{type(error).__name__}: {error}")
                break

    # ---- reporting -------------------------------------------------------------------
    def summary(self) -> dict:
        """For the run summary: final level, the level changes, ignored events, faults."""
        if self._unqueued or self._unqueued_more:     # (not queued after the last tick)
            self._log_unqueued(self._t)
        shown = "".join(f"\n    {c}" for c in self.log) or "none"
        if self.changes > len(self.log):
            shown = f"{self.changes} (the latest {len(self.log)}:){shown}"
        figures = {"level": self.level.label, "level changes": shown,
                   "ignored events": self.ignored_count}
        if self.fault_count:
            causes = ", ".join(f"{c} {n}" for c, n in self.fault_counts.items() if n)
            figures["faults"] = f"{self.fault_count} ({causes}), first: {self.first_fault}"
        return figures


def _unmet(requires) -> str:
    """What of a guard (Signal, index, expected, name) does not hold now ('' if all does)."""
    for signal, index, expect, name in requires:
        if not _holds(signal, index, expect):
            return f"{name}: {str(expect).lower()}"
    return ""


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
