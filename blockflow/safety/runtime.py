"""The safety system at run time: checks inputs, switches levels, gates outputs.

Building (called by `graph.build` when a graph says `safety: levels.yaml`):
`prepare(path, …)` validates the levels file against the graph (blocks, ports, shapes,
domains, actions) and makes one gate Signal per targeted block input, which the builder binds
to that input in place of its producer's Signal; `SafetyPlan.attach(graph)` then creates the
`SafetySystem` (a Block named `safety`, recordable as `safety.level` and `safety.OUTPUT`)
and the builder orders its step after the producers of its checked inputs and gated sources
and before the consumers of its gates.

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

import inspect
import sys
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..block import Block
from ..digraph import Digraph, shortest_path
from ..errors import Problems, did_you_mean
from ..load import resolve_source
from ..signal import Signal
from ..units import to_ns
from .spec import Level, Levels, SourceRef, load_levels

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


# ---- building ---------------------------------------------------------------------------

@dataclass
class _Gate:
    name: str
    signal: Signal
    shape: tuple
    target: tuple[str, str] | None        # (consumer block, input port)
    source: tuple[str, str] | None        # the graph's own producer of that input (for leave)


@dataclass
class SafetyPlan:
    levels: Levels
    domain: str
    inputs: dict[str, SourceRef]
    """Input name → the (flat) block output it reads."""
    gates: dict[tuple[str, str], Signal]
    """(consumer block, input port) → the gate Signal to bind in place of its producer's."""
    outputs: dict[str, _Gate]
    reads: set[str]
    feeds: set[str]

    def attach(self, graph) -> "SafetySystem":
        """Create the SafetySystem for the instantiated graph (before ordering)."""
        system = SafetySystem(self, graph)
        graph.safety = system
        graph.blocks[NAME] = system
        graph.domain_of[NAME] = self.domain
        deps = graph.dependencies
        deps.add_node(NAME, index=len(deps), domain=self.domain)
        for name, ref in self.inputs.items():
            deps.add_edge(ref.block, NAME, src_port=ref.port, dst_port=name, mark=ref.mark)
        for gate in self.outputs.values():
            if gate.source is not None:
                deps.add_edge(gate.source[0], NAME, src_port=gate.source[1], dst_port=gate.name,
                              mark=self.levels.mark("outputs", gate.name))
            if gate.target is not None:
                deps.add_edge(NAME, gate.target[0], src_port=gate.name, dst_port=gate.target[1],
                              mark=self.levels.mark("outputs", gate.name))
        problems = Problems()
        for name, block in graph.blocks.items():    # e.g. an operator_panel with a script
            hook = getattr(block, "attach_safety", None)
            if hook is None or block is system:
                continue
            try:
                hook(system)
            except ValueError as error:
                flat = graph.loaded.blocks.get(name)
                mark = flat.mark("params") if flat is not None else self.levels.mark("levels")
                problems.add(mark, str(error))
        problems.raise_if_any()
        return system


def prepare(path: str, nodes: dict, connections: list, shapes: dict, domains: dict) -> SafetyPlan:
    """Load the levels file and check it against the graph's blocks (graph.build's stage
    data: `nodes` name → _Node, `connections` (dst, port, Source), output `shapes`)."""
    levels = load_levels(path)
    problems = Problems()
    if NAME in nodes:
        problems.add(nodes[NAME].flat.key_mark(), f"block name '{NAME}' is reserved for the "
                                                  f"safety system ({path}); rename the block")
    domain = levels.domain
    if domain is None:
        if len(domains) == 1:
            domain = next(iter(domains))
        else:
            problems.add(levels.mark("levels"), f"the graph has several time domains "
                                                f"({', '.join(domains)}); give the safety system's "
                                                f"with 'domain:'")
    elif domain not in domains:
        problems.add(levels.domain_mark, f"domain: the graph has no time domain '{domain}'"
                                            f"{did_you_mean(domain, domains)}; declared: {', '.join(domains)}")
    problems.raise_if_any()
    feeds_of = {(dst, port): source for dst, port, source in connections}
    reads: set[str] = set()

    def block_of(ref: SourceRef, what: str):
        node = nodes.get(ref.block)
        if node is None:
            problems.add(ref.mark, f"{what}: no block '{ref.block}'{did_you_mean(ref.block, nodes)}")
            return None
        if node.domain != domain:
            problems.add(ref.mark, f"{what}: block '{ref.block}' runs in domain '{node.domain}', the "
                                   f"safety system in '{domain}'; pass the value through a transition")
            return None
        return node

    inputs: dict[str, SourceRef] = {}
    for name, ref in levels.inputs.items():
        what = f"input '{name}'"
        ref = _resolve(ref, nodes)
        node = block_of(ref, what)
        if node is None:
            continue
        ports = [p.name for p in node.outputs]
        if ref.port not in ports:
            problems.add(ref.mark, f"{what}: block '{ref.block}' ({node.flat.spec.type}) has no output "
                                   f"'{ref.port}'{did_you_mean(ref.port, ports)}; outputs: {', '.join(ports)}")
            continue
        shape = shapes.get((ref.block, ref.port))
        if shape is not None:
            _check_index(ref, tuple(shape), what, problems)
        reads.add(ref.block)
        inputs[name] = ref

    outputs: dict[str, _Gate] = {}
    gates: dict[tuple[str, str], Signal] = {}
    feeds: set[str] = set()
    for name in levels.outputs:
        gate = _output(name, levels, nodes, feeds_of, shapes, block_of, problems)
        if gate is None:
            continue
        if gate.target is not None:
            if gate.target in gates:
                other = next(o for o, g in outputs.items() if g.target == gate.target)
                problems.add(levels.output_targets[name].mark,
                             f"output '{name}': input '{'.'.join(gate.target)}' is already driven "
                             f"by output '{other}'")
                continue
            gates[gate.target] = gate.signal
            feeds.add(gate.target[0])
        if gate.source is not None:
            reads.add(gate.source[0])
        outputs[name] = gate
    _check_actions(levels, nodes, problems)
    problems.raise_if_any()
    _check_loops(inputs, levels, nodes, connections, outputs, problems)
    problems.raise_if_any()
    start = levels.levels[levels.start]
    for gate in outputs.values():       # safe values before the first tick
        rule = start.outputs[gate.name]
        if rule.kind == "value":
            _write_value(gate.signal, rule.value)
    return SafetyPlan(levels, domain, inputs, gates, outputs, reads, feeds)


def _resolve(ref: SourceRef, nodes: dict) -> SourceRef:
    """A flat block name as is; otherwise 'subsystem.output' as the graph file would read it."""
    if ref.block in nodes or not nodes:
        return ref
    scope = next(iter(nodes.values())).flat.scope
    while scope is not None and scope.parent is not None:
        scope = scope.parent
    if scope is None:
        return ref
    source = resolve_source(scope, f"{ref.block}.{ref.port}", ref.mark, Problems())
    return ref if source is None else SourceRef(source.block, source.port, ref.index, ref.mark)


def _check_index(ref: SourceRef, shape: tuple, what: str, problems: Problems) -> None:
    if ref.index is None and shape != ():
        problems.add(ref.mark, f"{what}: '{ref.block}.{ref.port}' has shape {shape}; a safety input is "
                               f"a scalar: pick one element, e.g. '{ref.block}.{ref.port}[0]'")
    elif ref.index is not None and (len(shape) != 1 or ref.index >= shape[0]):
        problems.add(ref.mark, f"{what}: index [{ref.index}] does not fit '{ref.block}.{ref.port}' "
                               f"of {'scalar' if shape == () else f'shape {shape}'}")


def _output(name, levels: Levels, nodes, feeds_of, shapes, block_of, problems) -> _Gate | None:
    what = f"output '{name}'"
    ref = levels.output_targets[name]
    rules = {level.name: level.outputs[name] for level in levels.levels.values()}
    target = source = None
    if ref is None:
        shapes_given = {np.shape(r.value) for r in rules.values() if r.kind == "value"}
        shape = max(shapes_given, key=len) if shapes_given else ()
        for level, rule in rules.items():
            if rule.kind == "leave":
                problems.add(rule.mark, f"level '{level}': {what} has no target, so there is no "
                                        f"graph signal to leave it to")
                return None
    else:
        node = block_of(ref, what)
        if node is None:
            return None
        specs = {p.name: p for p in node.inputs}
        port = specs.get(ref.port)
        if port is None:
            problems.add(ref.mark, f"{what}: block '{ref.block}' ({node.flat.spec.type}) has no input "
                                   f"'{ref.port}'{did_you_mean(ref.port, specs)}; inputs: {', '.join(specs) or 'none'}")
            return None
        if node.cls.transition:
            problems.add(ref.mark, f"{what}: '{ref.block}' is a transition; gate the input of a block "
                                   f"in domain '{node.domain}' instead")
            return None
        feed = feeds_of.get((ref.block, ref.port))
        if feed is not None:
            source = (feed.block, feed.port)
        shape = port.shape
        if shape is None:
            shape = shapes.get(source) if source else np.shape(port.default)
        shape = tuple(shape) if shape is not None else ()
        target = (ref.block, ref.port)
        for level, rule in rules.items():
            if rule.kind == "leave" and source is None:
                problems.add(rule.mark, f"level '{level}': {what}: input '{ref.block}.{ref.port}' is not "
                                        f"connected in the graph, so there is nothing to leave it to")
                return None
    for level, rule in rules.items():
        if rule.kind == "toggle" and shape != ():
            problems.add(rule.mark, f"level '{level}': {what}: toggle needs a scalar, the target has "
                                    f"shape {shape}")
            return None
        if rule.kind == "value" and np.shape(rule.value) not in ((), shape):
            problems.add(rule.mark, f"level '{level}': {what}: value of shape {np.shape(rule.value)} does "
                                    f"not fit the target's shape {shape}")
            return None
    return _Gate(name, Signal(f"{NAME}.{name}", shape), shape, target, source)


def _check_actions(levels: Levels, nodes, problems: Problems) -> None:
    for level in levels.levels.values():
        for action in level.entry:
            where = f"level '{level.name}': entry action '{action.block}.{action.name}'"
            block, alias_mark = levels.blocks.get(action.block, (action.block, None))
            node = nodes.get(block)
            if node is None:
                if alias_mark is not None:
                    problems.add(alias_mark, f"blocks: '{action.block}' (for {where}): no block "
                                             f"'{block}'{did_you_mean(block, nodes)}")
                else:
                    problems.add(action.mark, f"{where}: no block '{block}'"
                                              f"{did_you_mean(block, nodes)}")
                continue
            actions = node.cls.actions()
            if action.name not in actions:
                problems.add(action.mark, f"{where}: block '{block}' ({node.flat.spec.type}) has "
                                          f"no action '{action.name}'{did_you_mean(action.name, actions)}; "
                                          f"actions: {', '.join(sorted(actions))}")
                continue
            try:
                inspect.signature(actions[action.name]).bind(None, *action.args, **action.kwargs)
            except TypeError as error:
                params = list(inspect.signature(actions[action.name]).parameters)[1:]
                problems.add(action.mark, f"{where}: {error}; it takes ({', '.join(params)})")


def _check_loops(inputs, levels: Levels, nodes, connections, outputs: dict[str, _Gate],
                 problems) -> None:
    """A gated consumer that (through blocks without state) feeds a signal the safety system
    reads would need its own output before it is computed: an algebraic loop."""
    ordering = Digraph()
    for dst, port, source in connections:
        if nodes[dst].cls.feedthrough and not nodes[dst].cls.transition:
            ordering.add_edge(source.block, dst)
    read_from = {ref.block: f"input '{name}'" for name, ref in inputs.items()}
    for gate in outputs.values():
        if gate.source is not None:
            read_from.setdefault(gate.source[0], f"output '{gate.name}' (its graph source)")
    for gate in outputs.values():
        if gate.target is None or not nodes[gate.target[0]].cls.feedthrough:
            continue
        consumer = gate.target[0]
        for producer, what in read_from.items():
            path = [consumer] if consumer == producer else shortest_path(ordering, consumer, producer)
            if path is not None:
                problems.add(levels.output_targets[gate.name].mark,
                             f"output '{gate.name}': algebraic loop through the safety system: it "
                             f"drives '{consumer}', and {' -> '.join(path)} feeds its {what}; put a "
                             f"block with state (unit_delay) on the way")
                return


def _write_value(signal: Signal, value) -> None:
    if signal.shape == ():
        signal.value = float(value)
    else:
        signal.value[...] = value


# ---- running ---------------------------------------------------------------------------

class _Compiled:
    """A level prepared for the tick: checks and writers resolved to Signals."""

    __slots__ = ("level", "name", "number", "label", "checks", "writers", "accepts", "entry",
                 "timeout_ns", "timeout_event")

    def __init__(self, level: Level):
        self.level = level
        self.name = level.name
        self.number = float(level.number)
        self.label = f"{level.name} ({level.number})"
        self.checks: list = []
        self.writers: list = []
        self.accepts: dict[str, _Compiled] = {}
        self.entry: list = []
        self.timeout_ns = None if level.timeout is None else to_ns(level.timeout[0])
        self.timeout_event = None if level.timeout is None else level.timeout[1]


class SafetySystem(Block):
    """Declared safety levels, run every tick of its domain (see the module docstring)."""

    type_name = NAME

    def __init__(self, plan: SafetyPlan, graph):
        domain = graph.domains[plan.domain]
        super().__init__(NAME, None, domain.period)
        self.plan = plan
        self.levels = plan.levels
        self.domain = plan.domain
        self.reads, self.feeds = plan.reads, plan.feeds
        self.fault_event = plan.levels.fault_event
        self.fault_overruns = plan.levels.fault_overruns
        self.level_signal = Signal(f"{NAME}.level", ())
        self.output_signals = [self.level_signal] + [g.signal for g in plan.outputs.values()]
        self.gates = {name: g.signal for name, g in plan.outputs.items()}
        problems = Problems()
        self._inputs = {}
        for name, ref in plan.inputs.items():
            signal = graph.signal(f"{ref.block}.{ref.port}")
            _check_index(ref, signal.shape, f"input '{name}'", problems)
            self._inputs[name] = (signal, ref.index)
        problems.raise_if_any()
        self.input_signals = [s for s, _ in self._inputs.values()]
        self._compiled = {name: _Compiled(level) for name, level in plan.levels.levels.items()}
        for compiled in self._compiled.values():
            self._compile(compiled, graph)
        self.on_level_change: Callable[[LevelChange], None] | None = None
        """Called (from the domain's thread) after every level change; the CLI prints it."""
        self.on_ignored: Callable[[IgnoredEvent], None] | None = None
        self._external: deque[tuple[str, str]] = deque()
        self._faults: deque[str] = deque()
        self._streaks: dict[str, list[int]] = {}
        self.reset()

    # ---- compile ----------------------------------------------------------------------
    def _compile(self, compiled: _Compiled, graph) -> None:
        level = compiled.level
        for name, check in level.checks.items():
            if check is not None:
                signal, index = self._inputs[name]
                compiled.checks.append((signal, index, check.expect, check.event, f"input {name}"))
        for name, gate in self.plan.outputs.items():
            rule = level.outputs[name]
            source = graph.signal(".".join(gate.source)) if gate.source else None
            compiled.writers.append(_writer(rule.kind, rule.value, gate.signal, source, self))
        compiled.accepts = {event: self._compiled[target] for event, target in level.events.items()}
        for action in level.entry:
            block = self.levels.blocks.get(action.block, (action.block, None))[0]
            method = getattr(graph.blocks[block], action.name)
            compiled.entry.append((str(action), method, action.args, action.kwargs))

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
            _write_value(gate.signal, rule.value if rule.kind == "value" else 0.0)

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

    def _apply(self, level: _Compiled, raised: list, internal: int, t: int) -> None:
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

    def _change(self, source: _Compiled, target: _Compiled, event: str, origin: str, t: int) -> None:
        change = LevelChange(t * 1e-9, source.label, target.label, event, origin)
        self.log.append(change)
        self._enter(target, t)
        if self.on_level_change is not None:
            _call(self.on_level_change, change)

    def _enter(self, level: _Compiled, t: int) -> None:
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
