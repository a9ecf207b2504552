"""The safety system's build-time plan: the levels file checked against the graph, once.

`graph.build` calls, when a graph says `safety: levels.yaml`:
1. `prepare(loaded_safety, …)` with the levels file the loader read (its inputs already
   resolved to leaf block outputs, see `blockflow.load`): checks blocks, ports, shapes,
   domains and entry actions against the graph, and makes one gate Signal per targeted block
   input, which the builder binds to that input in place of its producer's Signal;
2. `SafetyPlan.attach(graph)` on the instantiated graph: binds every level's checks, writes,
   accepted events and entry actions to Signals and block methods (`CompiledLevel`), creates
   the `SafetySystem` (a Block named `safety`, recordable as `safety.level` and
   `safety.OUTPUT`; see `runtime` for what it does every tick) and adds it to the graph's
   dependencies; the builder orders its step after the producers of its checked inputs and
   gated sources and before the consumers of its gates.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..digraph import Digraph, shortest_path
from ..errors import Problems, did_you_mean, no_output
from ..signal import Signal
from .runtime import NAME, CompiledLevel, SafetySystem, write_value
from .spec import Levels, SourceRef

if TYPE_CHECKING:
    from ..load import LoadedSafety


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

    def attach(self, graph) -> SafetySystem:
        """Create the SafetySystem for the instantiated graph (before ordering)."""
        inputs = self._bind_inputs(graph)
        system = SafetySystem(self, graph.domains[self.domain].period, inputs,
                              self._compile(graph, inputs))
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

    def _bind_inputs(self, graph) -> dict[str, tuple[Signal, int | None]]:
        """Input name → (the Signal it reads, the element index or None)."""
        problems = Problems()
        inputs = {}
        for name, ref in self.inputs.items():
            signal = graph.signal(f"{ref.block}.{ref.port}")
            limit = self.levels.below.get(name)
            if limit is None:
                _check_index(ref, signal.shape, f"input '{name}'", problems)
                inputs[name] = (signal, ref.index)
            else:
                inputs[name] = (Below(signal, ref.index, limit), None)
        problems.raise_if_any()
        return inputs

    def _bound(self, graph, action) -> tuple:
        """An entry action as the tick calls it: (text, bound method, args, kwargs)."""
        block = self.levels.blocks.get(action.block, (action.block, None))[0]
        return str(action), getattr(graph.blocks[block], action.name), action.args, action.kwargs

    def _compile(self, graph, inputs) -> dict[str, CompiledLevel]:
        """Every level's checks, writes, accepted events and entry actions, bound."""
        compiled = {name: CompiledLevel(level) for name, level in self.levels.levels.items()}
        for level_table in compiled.values():
            level = level_table.level
            for name, check in level.checks.items():
                if check is not None:
                    signal, index = inputs[name]
                    kind = level_table.guard if name in level.requires else level_table.checks
                    kind.append((signal, index, check.expect, check.event, f"input {name}"))
            for name, expect in level.requires.items():
                signal, index = inputs[name]
                level_table.requires.append((signal, index, expect, name))
            for event in level.events:
                needs = self.levels.transition_requires.get((level.name, event))
                if needs:
                    level_table.transition[event] = [(*inputs[n], v, n) for n, v in needs.items()]
            for name, gate in self.outputs.items():
                rule = level.outputs[name]
                source = graph.signal(".".join(gate.source)) if gate.source else None
                level_table.writes.append((rule.kind, rule.value, gate.signal, source))
            level_table.accepts = {event: compiled[target] for event, target in level.events.items()}
            for action in level.entry:
                level_table.entry.append(self._bound(graph, action))
            for event, actions in level.transition_entry.items():
                level_table.transition_entry[event] = [self._bound(graph, a) for a in actions]
        return compiled


def prepare(safety: LoadedSafety, nodes: dict, connections: list, shapes: dict, domains: dict) -> SafetyPlan:
    """Check the levels file against the graph's blocks: `safety` is the loader's
    `LoadedSafety` (levels and resolved inputs); the rest is graph.build's stage data:
    `nodes` name → _Node, `connections` (dst, port, Source), output `shapes`."""
    levels, path = safety.levels, safety.path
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
        source = safety.inputs.get(name)
        if source is None:
            continue                  # reported by the loader
        ref = SourceRef(source.block, source.port, ref.index, ref.mark)
        node = block_of(ref, what)
        if node is None:
            continue
        ports = [p.name for p in node.outputs]
        if ref.port not in ports:
            problems.add(ref.mark, f"{what}: " + no_output(ref.block, node.flat.spec.type,
                                                            ref.port, ports))
            continue
        shape = shapes.get((ref.block, ref.port))
        limit = levels.below.get(name)
        if shape is not None and limit is None:
            _check_index(ref, tuple(shape), what, problems)
        elif shape is not None:
            picked = () if ref.index is not None else tuple(shape)
            if np.shape(limit) not in ((), picked):
                problems.add(ref.mark, f"{what}: below: {len(limit)} limits for "
                                       f"'{ref.block}.{ref.port}' of shape {tuple(shape)}")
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
            write_value(gate.signal, rule.value)
    return SafetyPlan(levels, domain, inputs, gates, outputs, reads, feeds)


class Below:
    """An input read as 'every |element| below its limit': `value` is 1.0 or 0.0."""

    __slots__ = ("signal", "index", "limit", "shape")

    def __init__(self, signal: Signal, index: int | None, limit):
        self.signal, self.index = signal, index
        self.limit = np.asarray(limit, dtype=float)
        self.shape = ()

    @property
    def value(self) -> float:
        v = self.signal.value if self.index is None else self.signal.value[self.index]
        return 1.0 if bool(np.all(np.abs(v) < self.limit)) else 0.0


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
        for action in [*level.entry, *(a for acts in level.transition_entry.values() for a in acts)]:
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
