"""The safety levels file: pydantic models, and the checks that need the whole file.

A levels file (`safety/levels.yaml`) declares, EEROS-style:

- `inputs`: safety-critical inputs, each bound to a block output (`block.port`, or one element
  of a vector output `block.port[i]`); values are read as booleans (true: value > 0.5).
- `outputs`: safety-critical outputs, each the block input it drives (`target: block.port`,
  e.g. the PWM block's duty input); the safety system takes that input over.
- `events`: names; `operator: true` lets the operator raise one from the command channel.
- `levels`: by name, each with a unique `number`; for every input `ignore` or
  `{check: true|false, event: E}` (the check fails when the value differs: E is raised);
  for every output a fixed value, `leave` (the control graph drives it) or `toggle`
  (alternates 0/1 every tick: the watchdog); the events the level accepts and their target
  levels; `entry` actions (`block.action` or `{block.action: args}`); an optional `timeout`
  (`{after: 2s, event: E}`).
- `start`: the level at the first tick; `fault:` the event the runtime raises on a fault
  (`SafetySystem.report(cause, reason)`): N overruns in a row (`overruns`), N deadlines
  passed without a tick (`missed`), a domain without a tick for N periods (`stall_periods`),
  a device gone, a non-finite signal, an exception in a block; `events:` gives a cause an
  event of its own (default: `event`).
- `requires` of a level: inputs that must hold to enter it and to stay in it (a guard); an
  event into a level whose guard does not hold is refused, whatever its source, and the
  level's own check of a required input is its way out, to a level that requires nothing
  (so that it is open whatever else failed in that tick). `powered: {outputs, requires}`: a
  level in which one of those outputs is not held at 0 must require those inputs. A level
  that leaves or toggles an output, or holds a powered one (any output, without `powered:`)
  not at 0, must accept the fault event.

- `blocks`: short names for the entry actions' blocks (`offset: control.robot_control.offset`);
  an entry action's block is looked up there first, then in the graph as written.

A file with `extends: other.yaml` takes all of that from the other file and only rebinds
inputs (`inputs: {NAME: {source: …}}`), outputs (`outputs: {NAME: {target: … | null}}`) and
block names (`blocks: {NAME: graph.name}`): one set of levels for the real robot and the
simulated one.

`load_levels(path)` returns a validated `Levels`; every problem is a ConfigError with
file:line:col. Names of blocks, ports and actions are checked later, against a graph
(`plan.prepare`).
"""

from __future__ import annotations

import os
import re
from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from ..errors import ConfigError, Mark, Problem, Problems, did_you_mean
from ..spec import Strict, validate
from ..units import Seconds
from ..yamlfile import Doc, read

LEAVE, TOGGLE, IGNORE = "leave", "toggle", "ignore"
_SOURCE = re.compile(r"^(?P<block>[A-Za-z_][\w.]*)\.(?P<port>[A-Za-z_]\w*)(?:\[(?P<index>\d+)\])?$")


# ---- the file's shape (pydantic) ----------------------------------------------------------

class InputSpec(Strict):
    source: str = Field(description="block output 'block.port' or 'block.port[i]'")
    below: float | list[float] | None = Field(None, description="true while every "
                                              "element's magnitude is below this (per element "
                                              "with a list; the source may be a vector); "
                                              "else true when the value > 0.5")
    description: str = ""


class OutputSpec(Strict):
    target: str | None = Field(None, description="the block input 'block.port' this output "
                                                 "drives; none: only recorded as safety.NAME")
    description: str = ""


class EventSpec(Strict):
    description: str = ""
    operator: bool = Field(False, description="may be raised from the operator command channel")


class TimeoutSpec(Strict):
    after: Seconds = Field(description="time in the level before the event is raised")
    event: str


class TransitionSpec(Strict):
    to: str = Field(description="the level the event leads to")
    requires: dict[str, bool] = Field(default_factory=dict, description="inputs that must hold "
                                      "for this transition (besides the target's guard)")
    entry: list[Any] = Field(default_factory=list, description="actions run on this "
                             "transition, before the target level's entry actions")


class LevelSpec(Strict):
    number: int
    description: str = ""
    requires: dict[str, bool] = Field(default_factory=dict, description="inputs that must hold "
                                      "(true/false) to enter and to stay in the level")
    inputs: dict[str, Any] = Field(default_factory=dict)
    outputs: dict[str, Any] = Field(default_factory=dict)
    events: dict[str, str | TransitionSpec] = Field(default_factory=dict, description="accepted "
                                                    "event: target level, or {to, requires}")
    entry: list[Any] = Field(default_factory=list, description="actions run on entering the level")
    timeout: TimeoutSpec | None = None
    tuning: Literal["allowed", "forbidden"] = Field(
        "allowed", description="may params be retuned while in this level (blockflow tune)")


CAUSES = ("error", "overrun", "missed", "stall", "device", "nonfinite")
"""What `SafetySystem.report(cause, reason)` accepts: an exception in a block, N overruns in
a row, N deadlines passed without a tick, a domain without a tick for N periods, a device
gone or silent, a signal gone non-finite."""


class FaultSpec(Strict):
    event: str = Field(description="raised on a fault (every cause without its own event)")
    overruns: int = Field(3, ge=1, description="overruns in a row that count as a fault")
    missed: int | None = Field(None, ge=1, description="deadlines passed without a tick, in "
                               "one gap, that count as a fault (wall clock); none: not a fault")
    stall_periods: float | None = Field(None, gt=1, description="a domain without a tick for "
                                        "this many of its periods is a fault (wall clock)")
    events: dict[str, str] = Field(default_factory=dict, description="cause -> its own event "
                                   f"(causes: {', '.join(CAUSES)})")


class PoweredSpec(Strict):
    outputs: list[str] = Field(description="a level in which one of these outputs is not held "
                                           "at 0 is powered")
    requires: dict[str, bool] = Field(description="what every powered level must require")


class BoundInput(Strict):
    source: str


class BoundOutput(Strict):
    target: str | None


BLOCKS_DOC = "names the entry actions use → the graph's (flattened) block names"


class BindingsSpec(Strict):
    """A levels file that takes its levels from another and binds them to other blocks."""

    safety: Literal[1] = Field(description="format version")
    extends: str = Field(description="the levels file whose levels, events and rules apply")
    name: str = ""
    description: str = ""
    domain: str | None = None
    inputs: dict[str, BoundInput] = Field(default_factory=dict)
    outputs: dict[str, BoundOutput] = Field(default_factory=dict)
    blocks: dict[str, str] = Field(default_factory=dict, description=BLOCKS_DOC)


class LevelsSpec(Strict):
    safety: Literal[1] = Field(description="format version")
    name: str = ""
    description: str = ""
    domain: str | None = Field(None, description="the time domain the safety system runs in")
    start: str
    fault: FaultSpec
    powered: PoweredSpec | None = None
    inputs: dict[str, InputSpec] = Field(default_factory=dict)
    outputs: dict[str, OutputSpec] = Field(default_factory=dict)
    events: dict[str, EventSpec] = Field(default_factory=dict)
    blocks: dict[str, str] = Field(default_factory=dict, description=BLOCKS_DOC)
    levels: dict[str, LevelSpec]


# ---- the validated file ---------------------------------------------------------------

@dataclass(frozen=True)
class SourceRef:
    block: str
    port: str
    index: int | None
    mark: Mark

    def __str__(self) -> str:
        return f"{self.block}.{self.port}" + ("" if self.index is None else f"[{self.index}]")


@dataclass
class Check:
    input: str
    expect: bool
    event: str
    mark: Mark


@dataclass
class Rule:
    """How a level sets an output: kind 'value' (with value), 'leave' or 'toggle'."""

    kind: str
    value: float | np.ndarray | None
    mark: Mark

    def __str__(self) -> str:
        if self.kind != "value":
            return self.kind
        if isinstance(self.value, np.ndarray):
            return "[" + ", ".join(f"{v:g}" for v in self.value) + "]"
        return f"{self.value:g}"


@dataclass
class Action:
    block: str
    name: str
    args: tuple
    kwargs: dict
    mark: Mark

    def __str__(self) -> str:
        parts = [repr(a) for a in self.args] + [f"{k}={v!r}" for k, v in self.kwargs.items()]
        return f"{self.block}.{self.name}({', '.join(parts)})"


@dataclass
class Level:
    name: str
    number: int
    description: str
    checks: dict[str, Check | None]          # input -> check, None = ignore
    outputs: dict[str, Rule]
    events: dict[str, str]                   # accepted event -> target level
    event_marks: dict[str, Mark]
    entry: list[Action]
    timeout: tuple[float, str] | None
    mark: Mark
    requires: dict[str, bool] = None
    """Inputs that must hold to enter and to stay in the level (its guard)."""
    transition_entry: dict[str, list[Action]] = None
    """Accepted event → the actions of that transition (before the target's entry)."""
    tuning: str = "allowed"


@dataclass
class Levels:
    path: str
    doc: Doc
    name: str
    description: str
    domain: str | None
    start: str
    fault_event: str
    fault_overruns: int
    inputs: dict[str, SourceRef]
    input_descriptions: dict[str, str]
    outputs: dict[str, OutputSpec]
    output_targets: dict[str, SourceRef | None]
    events: dict[str, EventSpec]
    levels: dict[str, Level]
    domain_mark: Mark | None = None
    fault: FaultSpec | None = None
    """The whole `fault:` section (thresholds, the events of the causes)."""
    powered: PoweredSpec | None = None
    below: dict[str, float | list[float]] = None
    """Inputs read as 'every |element| below a limit' → the limit (`InputSpec.below`)."""
    transition_requires: dict[tuple[str, str], dict[str, bool]] = None
    """(level, event) → what that transition requires besides its target's guard."""
    blocks: dict[str, tuple[str, Mark]] = None
    """Entry actions' block names → (the graph's block name, where that was written)."""
    extends: str | None = None
    """The file this one's levels come from (it binds them to other blocks)."""

    def cause_event(self, cause: str) -> str:
        """The event a fault of this cause raises."""
        return self.fault.events.get(cause, self.fault_event)

    def fault_events(self) -> set[str]:
        return {self.fault_event, *self.fault.events.values()}

    def mark(self, *path) -> Mark:
        return self.doc.mark(path)

    def key_mark(self, *path) -> Mark:
        return self.doc.key_mark(path)


def parse_ref(text: str, mark: Mark, problems: Problems, what: str, allow_index: bool) -> SourceRef | None:
    match = _SOURCE.match(text.strip()) if isinstance(text, str) else None
    if not match or (match.group("index") is not None and not allow_index):
        form = "'block.port' or 'block.port[i]'" if allow_index else "'block.port'"
        problems.add(mark, f"{what}: '{text}' is not a {form} reference")
        return None
    index = match.group("index")
    return SourceRef(match.group("block"), match.group("port"),
                     None if index is None else int(index), mark)


def extends_chain(path: str) -> list[str]:
    """A levels file and the files it `extends:`, in turn (each read for its `extends:`
    only; a cycle ends the chain, `load_levels` reports it)."""
    from ..yamlfile import read

    chain = []
    while path is not None and path not in chain:
        chain.append(path)
        data = read(path).data
        base = data.get("extends") if isinstance(data, dict) else None
        path = os.path.normpath(os.path.join(os.path.dirname(path), base)) \
            if isinstance(base, str) else None
    return chain


def load_levels(path: str, _stack: tuple = ()) -> Levels:
    """Read and validate a levels file on its own (no graph); raise ConfigError."""
    doc = read(path)
    if isinstance(doc.data, dict) and "extends" in doc.data:
        return _load_bindings(doc, _stack + (os.path.normpath(path),))
    if not isinstance(doc.data, dict):
        raise ConfigError([Problem(doc.mark(()), "a levels file must be a mapping with "
                                                 "'safety: 1', 'start:', 'fault:' and 'levels:'")])
    spec, found = validate(LevelsSpec, doc.data, doc)
    if spec is None:
        raise ConfigError(found)
    problems = Problems()
    levels = _build(spec, doc, problems)
    problems.raise_if_any()
    _check_graph_of_levels(levels, problems)
    problems.raise_if_any()
    return levels


def _load_bindings(doc: Doc, stack: tuple) -> Levels:
    """A file that `extends` another: the same levels, other sources and targets (the
    simulated robot's blocks instead of the real one's)."""
    spec, found = validate(BindingsSpec, doc.data, doc)
    if spec is None:
        raise ConfigError(found)
    base_path = os.path.normpath(os.path.join(os.path.dirname(doc.path), spec.extends))
    if base_path in stack:
        chain = " -> ".join([*stack, base_path])
        raise ConfigError([Problem(doc.mark(("extends",)), f"extends: the files extend each other "
                                                           f"({chain})")])
    try:
        levels = load_levels(base_path, stack)
    except ConfigError as error:
        if error.problems[0].message == "file not found":
            raise ConfigError([Problem(doc.mark(("extends",)),
                                       f"extends: file not found: {base_path}")]) from None
        raise
    problems = Problems()
    for name, item in spec.inputs.items():
        if name not in levels.inputs:
            problems.add(doc.key_mark(("inputs", name)), _unknown("input", name, levels.inputs)
                         + f" (in {base_path})")
            continue
        ref = parse_ref(item.source, doc.mark(("inputs", name, "source")), problems,
                        f"input '{name}'", allow_index=True)
        if ref is not None:
            levels.inputs[name] = ref
    for name, item in spec.outputs.items():
        if name not in levels.outputs:
            problems.add(doc.key_mark(("outputs", name)), _unknown("output", name, levels.outputs)
                         + f" (in {base_path})")
            continue
        ref = None
        if item.target is not None:
            ref = parse_ref(item.target, doc.mark(("outputs", name, "target")), problems,
                            f"output '{name}'", allow_index=False)
            if ref is None:
                continue
        levels.output_targets[name] = ref
    for alias, name in spec.blocks.items():
        if alias not in levels.blocks:
            problems.add(doc.key_mark(("blocks", alias)), _unknown("block name", alias, levels.blocks)
                         + f" (in {base_path}'s blocks:)")
            continue
        levels.blocks[alias] = (name, doc.mark(("blocks", alias)))
    problems.raise_if_any()
    if spec.domain is not None:
        levels.domain, levels.domain_mark = spec.domain, doc.mark(("domain",))
    levels.extends = levels.path
    levels.path = doc.path
    levels.name = spec.name or levels.name
    levels.description = spec.description or levels.description
    return levels


def _unknown(kind: str, name: str, known) -> str:
    known = list(known)
    return (f"unknown {kind} '{name}'{did_you_mean(str(name), known)}; "
            f"declared: {', '.join(map(str, known)) or 'none'}")


def _build(spec: LevelsSpec, doc: Doc, problems: Problems) -> Levels:
    inputs = {}
    for name, item in spec.inputs.items():
        ref = parse_ref(item.source, doc.mark(("inputs", name, "source")), problems,
                        f"input '{name}'", allow_index=True)
        if ref is not None:
            inputs[name] = ref
    targets = {}
    for name, item in spec.outputs.items():
        targets[name] = None
        if item.target is not None:
            targets[name] = parse_ref(item.target, doc.mark(("outputs", name, "target")), problems,
                                      f"output '{name}'", allow_index=False)
    if spec.fault.event not in spec.events:
        problems.add(doc.mark(("fault", "event")), "fault: " + _unknown("event", spec.fault.event,
                                                                        spec.events))
    for cause, event in spec.fault.events.items():
        if cause not in CAUSES:
            problems.add(doc.key_mark(("fault", "events", cause)),
                         "fault: events: " + _unknown("cause", cause, CAUSES))
        if event not in spec.events:
            problems.add(doc.mark(("fault", "events", cause)),
                         f"fault: events: {cause}: " + _unknown("event", event, spec.events))
    if spec.powered is not None:
        for i, name in enumerate(spec.powered.outputs):
            if name not in spec.outputs:
                problems.add(doc.mark(("powered", "outputs", i)),
                             "powered: " + _unknown("output", name, spec.outputs))
        for name in spec.powered.requires:
            if name not in spec.inputs:
                problems.add(doc.key_mark(("powered", "requires", name)),
                             "powered: requires: " + _unknown("input", name, spec.inputs))
    if spec.start not in spec.levels:
        problems.add(doc.mark(("start",)), "start: " + _unknown("level", spec.start, spec.levels))
    below = {}
    for name, item in spec.inputs.items():
        if item.below is not None:
            limits = np.atleast_1d(np.asarray(item.below, dtype=float))
            if limits.size == 0 or not np.all(np.isfinite(limits)) or np.any(limits <= 0):
                problems.add(doc.mark(("inputs", name, "below")), f"input '{name}': below: "
                                                                  f"give positive limits")
            below[name] = item.below
    transition_requires = {}
    for lname, lspec in spec.levels.items():
        for event, target in lspec.events.items():
            if isinstance(target, TransitionSpec):
                transition_requires[(lname, event)] = dict(target.requires)
                for input_name in target.requires:
                    if input_name not in spec.inputs:
                        problems.add(doc.key_mark(("levels", lname, "events", event, "requires",
                                                   input_name)),
                                     f"level '{lname}': event '{event}': requires: "
                                     + _unknown("input", input_name, spec.inputs))
    numbers: dict[int, str] = {}
    levels = {}
    for name, lspec in spec.levels.items():
        base = ("levels", name)
        if lspec.number in numbers:
            problems.add(doc.mark(base + ("number",)),
                         f"level '{name}': number {lspec.number} is already level '{numbers[lspec.number]}'")
        numbers.setdefault(lspec.number, name)
        levels[name] = _level(name, lspec, spec, doc, base, problems)
    return Levels(doc.path, doc, spec.name, spec.description, spec.domain, spec.start,
                  spec.fault.event, spec.fault.overruns, inputs,
                  {n: i.description for n, i in spec.inputs.items()}, dict(spec.outputs), targets,
                  dict(spec.events), levels, doc.mark(("domain",)), spec.fault, spec.powered,
                  below=below, transition_requires=transition_requires,
                  blocks={alias: (name, doc.mark(("blocks", alias)))
                          for alias, name in spec.blocks.items()})


def _missing(problems, mark, level, kind, stated, declared, how):
    missing = [n for n in declared if n not in stated]
    if missing:
        problems.add(mark, f"level '{level}' does not state {kind} {', '.join(repr(m) for m in missing)}"
                           f" (every level states every {kind}: {how})")


def _level(name: str, lspec: LevelSpec, spec: LevelsSpec, doc: Doc, base: tuple,
           problems: Problems) -> Level:
    where = f"level '{name}'"
    checks: dict[str, Check | None] = {}
    for input_name, rule in lspec.inputs.items():
        path = base + ("inputs", input_name)
        if input_name not in spec.inputs:
            problems.add(doc.key_mark(path), f"{where}: " + _unknown("input", input_name, spec.inputs))
            continue
        if rule == IGNORE:
            checks[input_name] = None
            continue
        if not (isinstance(rule, dict) and set(rule) == {"check", "event"}
                and isinstance(rule["check"], bool) and isinstance(rule["event"], str)):
            problems.add(doc.mark(path), f"{where}: input '{input_name}': expected 'ignore' or "
                                         f"{{check: true|false, event: EVENT}}, got {rule!r}")
            continue
        event = rule["event"]
        if event not in spec.events:
            problems.add(doc.mark(path + ("event",)),
                         f"{where}: input '{input_name}': " + _unknown("event", event, spec.events))
        elif event not in lspec.events:
            problems.add(doc.mark(path + ("event",)),
                         f"{where}: input '{input_name}' raises '{event}', which this level does "
                         f"not accept; add it under the level's 'events:'")
        checks[input_name] = Check(input_name, rule["check"], event, doc.mark(path))
    _missing(problems, doc.mark(base + (("inputs",) if lspec.inputs else ())), name, "input",
             lspec.inputs, spec.inputs, "ignore or {check: true|false, event: E}")

    outputs: dict[str, Rule] = {}
    for output_name, rule in lspec.outputs.items():
        path = base + ("outputs", output_name)
        if output_name not in spec.outputs:
            problems.add(doc.key_mark(path), f"{where}: " + _unknown("output", output_name, spec.outputs))
            continue
        parsed = _rule(rule, doc.mark(path))
        if parsed is None:
            problems.add(doc.mark(path), f"{where}: output '{output_name}': expected a number, "
                                         f"true/false, a list of numbers, 'leave' or 'toggle', "
                                         f"got {rule!r}")
            continue
        outputs[output_name] = parsed
    _missing(problems, doc.mark(base + (("outputs",) if lspec.outputs else ())), name, "output",
             lspec.outputs, spec.outputs, "a value, leave or toggle")

    event_marks = {}
    targets = {e: (t.to if isinstance(t, TransitionSpec) else t) for e, t in lspec.events.items()}
    for event, target in targets.items():
        path = base + ("events", event)
        event_marks[event] = doc.mark(path)
        if event not in spec.events:
            problems.add(doc.key_mark(path), f"{where}: " + _unknown("event", event, spec.events))
        if target not in spec.levels:
            problems.add(doc.mark(path), f"{where}: event '{event}' leads to an "
                                         + _unknown("level", target, spec.levels))

    for input_name, value in lspec.requires.items():
        path = base + ("requires", input_name)
        if input_name not in spec.inputs:
            problems.add(doc.key_mark(path), f"{where}: requires: " + _unknown("input", input_name,
                                                                             spec.inputs))
            continue
        check = checks.get(input_name)
        if check is None or check.expect != value:
            problems.add(doc.mark(path), f"{where} requires {input_name}: {str(value).lower()} "
                                         f"but does not check it: give it "
                                         f"'{input_name}: {{check: {str(value).lower()}, event: E}}' "
                                         f"under inputs:, E leading out of the level")

    entry = []
    for i, item in enumerate(lspec.entry):
        action = _action(item, doc.mark(base + ("entry", i)), where, problems)
        if action is not None:
            entry.append(action)
    transition_entry = {}
    for event, target in lspec.events.items():
        if isinstance(target, TransitionSpec) and target.entry:
            actions = [_action(item, doc.mark(base + ("events", event, "entry", i)),
                               f"{where}: event '{event}'", problems)
                       for i, item in enumerate(target.entry)]
            transition_entry[event] = [a for a in actions if a is not None]

    timeout = None
    if lspec.timeout is not None:
        tpath = base + ("timeout",)
        event = lspec.timeout.event
        if lspec.timeout.after < 0:
            problems.add(doc.mark(tpath + ("after",)), f"{where}: timeout: 'after' must not be negative")
        if event not in spec.events:
            problems.add(doc.mark(tpath + ("event",)), f"{where}: timeout: " + _unknown("event", event, spec.events))
        elif event not in lspec.events:
            problems.add(doc.mark(tpath + ("event",)),
                         f"{where}: timeout raises '{event}', which this level does not accept; "
                         f"add it under the level's 'events:'")
        timeout = (lspec.timeout.after, event)
    return Level(name, lspec.number, lspec.description, checks, outputs, targets,
                 event_marks, entry, timeout, doc.mark(base), dict(lspec.requires),
                 transition_entry, lspec.tuning)


_MAX_EXACT = 2 ** 53
"""The largest integer a float holds exactly: an output written as a larger one is a typo."""


def _number(value) -> bool:
    """A finite number an output can take (a float64 holds an int up to 2**53 exactly)."""
    if isinstance(value, int):
        return abs(value) <= _MAX_EXACT
    return isinstance(value, float) and bool(np.isfinite(value))


def _rule(rule, mark: Mark) -> Rule | None:
    if rule in (LEAVE, TOGGLE):
        return Rule(rule, None, mark)
    if isinstance(rule, bool):
        return Rule("value", 1.0 if rule else 0.0, mark)
    if _number(rule):
        return Rule("value", float(rule), mark)
    if isinstance(rule, list) and rule and all(_number(v) and not isinstance(v, bool) for v in rule):
        return Rule("value", np.array(rule, dtype=float), mark)
    return None


def _action(item, mark: Mark, where: str, problems: Problems) -> Action | None:
    """`block.action`, or `{block.action: args}` (a list: positional, a mapping: keywords,
    a single value: one argument)."""
    args, kwargs = (), {}
    if isinstance(item, dict) and len(item) == 1:
        text, value = next(iter(item.items()))
        if isinstance(value, list):
            args = tuple(value)
        elif isinstance(value, dict):
            kwargs = dict(value)
        elif value is not None:
            args = (value,)
    elif isinstance(item, str):
        text = item
    else:
        problems.add(mark, f"{where}: entry action: expected 'block.action' or "
                           f"{{block.action: arguments}}, got {item!r}")
        return None
    block, _, name = str(text).strip().rpartition(".")
    if not block or not re.fullmatch(r"[A-Za-z_]\w*", name) or not re.fullmatch(r"[A-Za-z_][\w.]*", block):
        problems.add(mark, f"{where}: entry action '{text}' is not 'block.action'")
        return None
    return Action(block, name, args, kwargs, mark)


def _check_graph_of_levels(levels: Levels, problems: Problems) -> None:
    """Reachability from the start level, events that lead nowhere, fault handling."""
    seen, queue = {levels.start}, deque([levels.start])
    while queue:
        for target in levels.levels[queue.popleft()].events.values():
            if target not in seen:
                seen.add(target)
                queue.append(target)
    for name, level in levels.levels.items():
        if name not in seen:
            problems.add(level.mark, f"level '{name}' cannot be reached from the start level "
                                     f"'{levels.start}'")
    accepted = {event for level in levels.levels.values() for event in level.events}
    for event in levels.events:
        if event not in accepted:
            problems.add(levels.key_mark("events", event),
                         f"event '{event}' leads nowhere: no level accepts it")
    fault_events = levels.fault_events()
    drives = set(levels.powered.outputs) if levels.powered is not None else set(levels.outputs)
    for name, level in levels.levels.items():
        live = [o for o, rule in level.outputs.items() if rule.kind != "value"
                or (o in drives and not _held_at_zero(rule))]
        for event in sorted(fault_events):
            if live and event not in level.events:
                problems.add(level.mark, f"level '{name}' leaves, toggles or holds not at 0 "
                                         f"{', '.join(map(repr, live))} but does not accept the "
                                         f"fault event '{event}'")
            elif event in level.events:             # a fault is raised once: it must land
                target = levels.levels[level.events[event]]
                needs = {**target.requires, **levels.transition_requires.get((name, event), {})}
                if needs:
                    need = ", ".join(f"{i}: {str(v).lower()}" for i, v in needs.items())
                    problems.add(level.event_marks.get(event, level.mark),
                                 f"level '{name}': the fault event '{event}' leads to "
                                 f"'{target.name}' only if {need}: a fault's level must require "
                                 f"nothing (a fault is raised once; when the guard fails it is "
                                 f"ignored and the level stays)")
        for input_name in level.requires:           # a failing guard's way out is always open
            check = level.checks.get(input_name)
            if check is None or check.event not in level.events:
                continue
            target = levels.levels[level.events[check.event]]
            needs = {**target.requires, **levels.transition_requires.get((name, check.event), {})}
            if needs:
                need = ", ".join(f"{i}: {str(v).lower()}" for i, v in needs.items())
                problems.add(check.mark, f"level '{name}': input '{input_name}' failing raises "
                                         f"'{check.event}', which leads to '{target.name}' only "
                                         f"if {need}: the level a failing guard leaves for must "
                                         f"require nothing (else the level stays when both fail)")
    powered = levels.powered
    if powered is not None:
        for name, level in levels.levels.items():
            on = [o for o in powered.outputs if o in level.outputs and not _held_at_zero(level.outputs[o])]
            missing = {i: v for i, v in powered.requires.items() if level.requires.get(i) != v}
            if on and missing:
                need = ", ".join(f"{i}: {str(v).lower()}" for i, v in missing.items())
                problems.add(level.mark, f"level '{name}' is powered ({', '.join(on)} not held at "
                                         f"0) but can be entered without its guard: add "
                                         f"'requires: {{{need}}}' (powered: in {levels.path})")


def _held_at_zero(rule: Rule) -> bool:
    return rule.kind == "value" and not np.any(rule.value)
