"""Tunable parameters: change a running block's params at a tick boundary of its domain.

The anchor is Simulink's External Mode (tunable parameters on a running target). A change
names a parameter by its path, the block's flattened name and the param's path inside the
block's params: `control.pendulum.control.tip.f0`. One command may set several together.

- What is tunable is declared: `BlockParams.tunable` (default: every float field, also
  `float | None` while it stays a number: one left out, None, stays out; never shapes,
  sizes, names, files, modes), and the block must be able to take it: it defines
  `retune(changed)` (recomputing what `setup()` derived), or does not override `setup()`
  (it reads `self.p` every tick). A Params model's `switchable` names the optional params
  whose None is another form of the same computation (pd: kp, kd or f0, D): they may go
  from None to a number and back, in one command with the params of the other form (the
  model's validator says which go together).
- A value equal to the param's current one is no change ("unchanged: PATH = VALUE"), as
  `None` for a param left out (`None` is read as YAML's null, as `get` prints it).
- A command is checked whole before anything changes: every path known and tunable, the
  new params valid for the block's `Params` model, the block's ports unchanged, tuning
  allowed in the safety system's current level (`tuning: forbidden` in a levels file).
  Any refusal refuses the whole command, with its reasons; nothing changes.
- An accepted command waits in the queue of each domain it touches. The first call of
  every tick of a domain (`boundary`) applies what waits there before any block steps:
  `block.p` replaced and `block.retune(changed)` called, so a tick never sees half of a
  command's values in that domain (a command touching two domains lands in each at its
  next tick). The level is checked again at each landing: a domain whose tick finds
  tuning forbidden refuses its part, and the reply says what was applied where and what
  was refused ("partly applied: ...; refused: ..."). A block retuned by another command
  since the check is checked again; a refusal there, or a retune hook that raises, leaves
  that domain's blocks as they were.
- A change that would alter what running code fixed (`Tuner.fixed`: an int or bool a
  compiled domain's code holds as a literal) is refused, when checked and where it lands.
- Every applied change is logged as `(t_ns, block, param, old, new)` (`Tuner.log`), t_ns
  being the time of the first tick that used the new value.
- `Tuner.command` (the socket's and the keyboard's language) replies with an `Answer`
  (blockflow.safety.answer) whose `error` says the command was not done as asked: a
  refusal (also "partly applied: ...; refused: ..."), an unknown path or word, a wrong
  argument, a value `save` did not write. `blockflow tune` exits 1 on it; on a `set`
  still queued when its wait (`SET_WAIT`) ends (`Answer.pending`: no tick of its domain
  came, it lands at the next) `EXIT_QUEUED`, 4.
"""

from __future__ import annotations

import math
import threading
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel, ValidationError

from .block import Block
from .errors import ConfigError, did_you_mean
from .graph import setup_error
from .safety.answer import Answer, refusal
from .tickcode import in_place
from .units import MAX_SECONDS

TUNE_WORDS = ("get", "set", "list", "save", "log")
SET_WAIT = 2.0
"""How long a `set` command waits for its change to land (s): still queued then, its reply
says so (`Answer.pending`; `blockflow tune` exits blockflow.safety.answer.EXIT_QUEUED)."""
MAX_PATHS = 64
"""The most paths one `get` or `set` command may name: each costs time in the socket's
thread, which the domains' threads wait for (the GIL); a line of thousands stalled them."""


@dataclass
class Reply:
    """What became of one tune command: `applied` changes (filled when they land),
    `refused` reasons (a command refused when it was checked changed nothing; a part refused
    where it landed leaves the parts applied in other domains), `pending` while queued."""

    applied: list[tuple] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)
    unchanged: list[str] = field(default_factory=list)
    """'path = value' of the values given that the params have already (nothing queued)."""
    pending: bool = False
    done: threading.Event = field(default_factory=threading.Event, repr=False)
    origin_ns: int = 0
    """The run's start on its clock: the times said count from it."""

    @property
    def ok(self) -> bool:
        return not self.refused

    def __str__(self) -> str:
        applied = "; ".join(f"{block}.{param}: {_text(old)} -> {_text(new)} at "
                            f"{(t - self.origin_ns) * 1e-9:.4f} s"
                            for t, block, param, old, new in self.applied)
        if self.refused:
            refused = "refused: " + "; ".join(self.refused)
            return f"partly applied: {applied}; {refused}" if applied else refused
        unchanged = f"unchanged: {', '.join(self.unchanged)}" if self.unchanged else ""
        if self.pending:
            applied = "queued (applied at the next tick of its domain)"
        return "; ".join(filter(None, [applied, unchanged])) or "nothing to change"


@dataclass
class _Group:
    """The part of one command that lands in one domain."""

    reply: Reply
    blocks: list[tuple[Block, BaseModel, dict[str, Any], BaseModel]]
    """block, its new params, path → new value, the params they were checked against"""
    domain: str = ""
    at_ns: int | None = None
    texts: dict[tuple[str, str], str] = field(default_factory=dict)
    """(block, param) → the value as typed (the command's), kept in `Tuner.texts` for the
    changes that land."""


def _text(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


# ---- what is tunable ----------------------------------------------------------------------

def _number_annotation(annotation) -> str | None:
    """'float' for a float field, 'optional' for float | None, else None."""
    if annotation is float:
        return "float"
    args = typing.get_args(annotation)
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _number_annotation(args[0])
    if origin in (typing.Union, types.UnionType):
        kinds = {_number_annotation(a) if a is not type(None) else "none" for a in args}
        if kinds == {"float", "none"}:
            return "optional"
    return None


def _nested_model(annotation):
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    return None


def tunable_fields(model: type[BaseModel], prefix: str = "") -> list[str]:
    """The tunable param paths of a Params model (nested models by their own rule)."""
    declared = getattr(model, "tunable", None)
    paths = []
    for name, info in model.model_fields.items():
        nested = _nested_model(info.annotation)
        if nested is not None:
            paths += tunable_fields(nested, f"{prefix}{name}.")
        elif declared is not None:
            if name in declared:
                paths.append(prefix + name)
        elif _number_annotation(info.annotation) is not None:
            paths.append(prefix + name)
    return paths


def optional_fields(model: type[BaseModel], prefix: str = "") -> list[str]:
    """The tunable param paths of a Params model that are tunable only while they have a
    value: `float | None` ones its model does not let switch (`switchable`), left out (None)
    they stay out while running (`Tuner._validated` refuses None -> a number)."""
    paths = []
    for name, info in model.model_fields.items():
        nested = _nested_model(info.annotation)
        if nested is not None:
            paths += optional_fields(nested, f"{prefix}{name}.")
        elif _number_annotation(info.annotation) == "optional" and \
                name not in getattr(model, "switchable", ()):
            paths.append(prefix + name)
    return [p for p in paths if p in tunable_fields(model, prefix)]


def retunable(cls: type[Block]) -> bool:
    """Can blocks of this type take new params while running: a retune hook, or no setup
    that derives from them (it reads `self.p` every tick)."""
    return cls.retune is not None or cls.setup is Block.setup


def fixed_reason(block: Block) -> str | None:
    """Why this block's params cannot change while it runs (None: they can)."""
    cls = type(block)
    if retunable(cls):
        return None
    return (f"block '{block.name}' ({cls.type_name}) derives its state from its params when "
            f"it is set up and has no retune hook: its params are fixed while it runs")


# ---- the tuner ------------------------------------------------------------------------------

class Tuner:
    """The tunable params of a built graph; `boundary` calls at the head of every domain's
    call list apply the queued changes (`Tuner.of(graph)` installs them once)."""

    def __init__(self, graph):
        self.graph = graph
        self.log: list[tuple[int, str, str, Any, Any]] = []
        """Every applied change: (t_ns, block, param, old, new)."""
        self.origin_ns = 0
        """The run's start on its clock (the executor sets it): `at` counts from it."""
        self.in_files: dict[tuple[str, str], Any] = {}
        """(block, param) → the value the graph's files hold now, where a `save` or a
        watched edit put it since the start (else they hold the value at the start)."""
        self.texts: dict[tuple[str, str], str] = {}
        """(block, param) → the value as it was typed (for `save`), when the change that
        landed last was given as text."""
        self._lock = threading.Lock()
        self._queues: dict[str, list[_Group]] = {}
        self.on_change: list = []
        """Listeners `(changes)` called in the domain's thread after a group landed."""
        self.fixed: list = []
        """Checks `(block, candidate) -> reason | None` of a change against what the running
        code fixed (a compiled domain's int and bool literals): `candidate` is a trial
        instance with the new params when the command is checked, the block itself after its
        retune hook where it lands; a reason refuses it (the block as before)."""
        for name, domain in graph.domains.items():
            queue: list[_Group] = []
            self._queues[name] = queue
            domain.calls.insert(0, self._boundary(name, queue))

    @classmethod
    def of(cls, graph) -> "Tuner":
        tuner = getattr(graph, "_tuner", None)
        if tuner is None:
            tuner = graph._tuner = cls(graph)
        return tuner

    # ---- reading -------------------------------------------------------------------------
    def resolve(self, path: str) -> tuple[Block, str]:
        """'block.param.path' → (the block, 'param.path'); KeyError with the reason."""
        parts = path.split(".")
        for n in range(len(parts) - 1, 0, -1):
            block = self.graph.blocks.get(".".join(parts[:n]))
            if block is not None:
                return block, ".".join(parts[n:])
        raise KeyError(f"no block in '{path}'{did_you_mean(path, self.paths())}")

    def get(self, path: str):
        block, param = self.resolve(path)
        value = block.p
        for part in param.split("."):
            if not isinstance(value, BaseModel) or part not in type(value).model_fields:
                known = [p for b, p in self._block_params(block)]
                raise KeyError(f"block '{block.name}' has no param '{param}'"
                               f"{did_you_mean(param, known)}")
            value = getattr(value, part)
        return value

    def _block_params(self, block: Block):
        """The block's tunable params in this run: an optional one left out (None) only when
        its model lets it switch (`switchable`)."""
        for param in tunable_fields(type(block.p)):
            if _value(block.p, param) is not None or _switchable(block.p, param):
                yield block, param

    def paths(self, prefix: str = "", tunable_only: bool = True) -> list[str]:
        """The tunable params of the graph (their full paths) that start with `prefix`."""
        result = []
        for name, block in self.graph.blocks.items():
            if tunable_only and fixed_reason(block) is not None:
                continue
            for _, param in self._block_params(block):
                path = f"{name}.{param}"
                if path.startswith(prefix):
                    result.append(path)
        return result

    # ---- changing --------------------------------------------------------------------------
    def tune(self, changes: dict[str, Any], *, wait: float | None = None,
             at: float | None = None) -> Reply:
        """Check `changes` (path → value; a string is read as YAML, `5ms` as a unit) and
        queue them for the next tick boundary of each block's domain (`at`: not before
        this time in s since the run's start, on either clock). `wait`: seconds to wait for
        them to land (a wall-clock run).
        Returns the Reply: refused with reasons (nothing changed), or applied/pending."""
        reply = Reply()
        if at is not None and not (math.isfinite(at) and abs(at) <= MAX_SECONDS):
            reply.refused.append(f"at {at}: not a time (seconds since the run's start, at "
                                 f"most a year)")
            reply.done.set()
            return reply
        by_block: dict[str, tuple[Block, dict[str, Any]]] = {}
        texts: dict[tuple[str, str], str] = {}
        for path, value in changes.items():
            try:
                block, param = self.resolve(path)
                self.get(path)
            except KeyError as error:
                reply.refused.append(f"{path}: {error.args[0]}")
                continue
            reason = self._not_tunable(block, param)
            if reason:
                reply.refused.append(f"{path}: {reason}")
                continue
            if isinstance(value, str):
                texts[(block.name, param)] = value.strip()
                value = _read(value)
            by_block.setdefault(block.name, (block, {}))[1][param] = value
        level = self._forbidden()
        if level:
            reply.refused.append(f"tuning is forbidden in safety level {level}")
        groups: dict[str, _Group] = {}
        for name, (block, values) in by_block.items():
            new, problems = self._validated(block, values)
            if problems:
                reply.refused.extend(problems)
                continue
            same = [p for p in values if _same(_value(new, p), _value(block.p, p))]
            reply.unchanged += [f"{name}.{p} = {_text(_value(block.p, p))}" for p in same]
            values = {p: v for p, v in values.items() if p not in same}
            if not values:
                continue
            domain = self.graph.domain_of[name]
            group = groups.setdefault(domain, _Group(reply, [], domain, None if at is None
                                                     else int(round(at * 1e9)), texts))
            group.blocks.append((block, new, values, block.p))
        if reply.refused or not groups:
            reply.done.set()
            return reply
        reply.pending = True
        reply._left = reply._domains = len(groups)
        with self._lock:
            for domain, group in groups.items():
                self._queues[domain].append(group)
        if wait:
            reply.done.wait(wait)
        return reply

    def _not_tunable(self, block: Block, param: str) -> str | None:
        reason = fixed_reason(block)
        if reason:
            return reason
        if param not in tunable_fields(type(block.p)):
            tunable = [p for _, p in self._block_params(block)]
            return (f"not tunable (a structural param of {type(block).type_name}; tunable: "
                    f"{', '.join(tunable) or 'none'})")
        return None

    def _validated(self, block: Block, values: dict[str, Any]):
        """The block's new Params with `values`, or the problems (model, None, ports)."""
        data = block.p.model_dump()
        for param, value in values.items():
            *parents, last = param.split(".")
            target = data
            for part in parents:
                target = target[part]
            if (target[last] is None) != (value is None) and not _switchable(block.p, param):
                return None, [f"{block.name}.{param}: {_text(target[last])} -> {_text(value)} "
                              f"changes what the block computes (set it in the file and "
                              f"restart)"]
            target[last] = value
        try:
            new = type(block.p).model_validate(data)
        except ValidationError as error:
            hint = ""
            if any(_switchable(block.p, param) for param in values):
                hint = (" (to switch the form, give the params of the other one null in the "
                        "same command)")
            return None, [f"{'.'.join([block.name, *map(str, e['loc'])])}: "
                          f"{e['msg'].removeprefix('Value error, ')}{hint if not e['loc'] else ''}"
                          for e in error.errors(include_url=False)]
        cls = type(block)
        try:
            same = _ports(cls, new) == _ports(cls, block.p)
        except (ValueError, TypeError) as error:
            return None, [f"{block.name}: {error}"]
        if not same:
            return None, [f"{block.name}: the change would change the block's ports"]
        try:
            trial = _trial_setup(block, new)
        except (ValueError, TypeError, KeyError) as error:
            return None, [f"{block.name}: {setup_error(error, type(block))}"]
        reason = self._fixed(block, trial, values)
        return (None, [reason]) if reason else (new, [])

    def _fixed(self, block: Block, candidate, values: dict) -> str | None:
        """The first `fixed` check's reason, after the params changed (`values`)."""
        reason = next(filter(None, (check(block, candidate) for check in self.fixed)), None)
        return reason and f"{', '.join(f'{block.name}.{p}' for p in values)}: {reason}"

    def _forbidden(self) -> str | None:
        """The current safety level's label when it forbids tuning."""
        safety = self.graph.safety
        level = getattr(safety, "level", None) if safety is not None else None
        if level is not None and getattr(level.level, "tuning", "allowed") == "forbidden":
            return level.label
        return None

    def _boundary(self, domain: str, queue: list):
        """The first call of each tick of `domain`: apply what waits for it."""
        return in_place(f"tune boundary ({domain})", ["queue and apply(queue, t)"],
                        {"queue": queue, "apply": self._apply})

    def _apply(self, queue: list, t: int) -> None:
        with self._lock:
            due = [g for g in queue if g.at_ns is None or g.at_ns <= t - self.origin_ns]
            for group in due:
                queue.remove(group)
        for group in due:
            reply = group.reply
            reply.origin_ns = self.origin_ns
            level = self._forbidden()
            if level:
                where = f" in domain {group.domain}" if reply._domains > 1 else ""
                reply.refused.append(f"tuning became forbidden (level {level}) before it "
                                     f"landed{where}")
            changes = [] if level else self._change(group, t)
            self.log.extend(changes)
            reply.applied.extend(changes)
            self._land(reply)
            if changes:
                for listener in self.on_change:
                    listener(changes)

    def _change(self, group: _Group, t: int) -> list:
        """Replace the group's blocks' params and call their retune hooks: the changes, or
        none (the reply refused) when a block's params changed since the check and the new
        values no longer fit them, or a retune hook raised (the blocks as before)."""
        done, changes = [], []
        for block, new, values, checked in group.blocks:
            if block.p is not checked:         # another command changed it since: check again
                try:
                    new, problems = self._validated(block, values)
                except Exception as error:     # (a setup that raises what it should not)
                    problems = [f"{block.name}: {type(error).__name__}: {error}"]
                if problems:
                    self._undo(done)
                    group.reply.refused.extend(problems)
                    return []
            old = block.p
            block.p = new
            done.append((block, old, values))
            try:
                if block.retune is not None:
                    block.retune(tuple(values))
            except Exception as error:
                self._undo(done)
                group.reply.refused.append(f"{block.name}: its retune raised "
                                           f"{type(error).__name__}: {error}")
                return []
            reason = self._fixed(block, block, values)
            if reason:
                self._undo(done)
                group.reply.refused.append(reason)
                return []
        for block, old, values in done:
            for param in values:
                changes.append((t, block.name, param, _value(old, param), _value(block.p, param)))
                text = group.texts.get((block.name, param))
                if text is None:
                    self.texts.pop((block.name, param), None)
                else:
                    self.texts[(block.name, param)] = text
        return changes

    @staticmethod
    def _undo(done: list) -> None:
        """The blocks' params as they were, their retune hooks called on them again."""
        for block, old, values in reversed(done):
            block.p = old
            if block.retune is not None:
                try:
                    block.retune(tuple(values))
                except Exception:              # its first call raised already: said there
                    pass

    def _land(self, reply: Reply) -> None:
        with self._lock:                 # the domains of one command land in their threads
            reply._left -= 1
            left = reply._left
        if left <= 0:
            reply.pending = False
            reply.done.set()

    # ---- the command language (socket, keyboard) -----------------------------------------
    def command(self, line: str, save=None) -> Answer:
        """`get PATH...`, `set PATH=VALUE...`, `list [PREFIX]`, `log`, `save [--patch] [FILE]`
        (a leading `tune` is optional): the reply line(s), an error when the command was not
        done as asked (blockflow.safety.answer.Answer)."""
        words = line.split()
        if words and words[0] == "tune":
            words = words[1:]
        usage = "tune commands: get PATH..., set PATH=VALUE..., list [PREFIX], log, save " \
                "[--patch FILE]"
        if not words:
            return Answer(usage)
        if words[0] not in TUNE_WORDS:
            return refusal(f"unknown tune command '{words[0]}'"
                           f"{did_you_mean(words[0], TUNE_WORDS)}; {usage}")
        word, rest = words[0], words[1:]
        if word == "get":
            if not rest:
                return refusal("get expects PATH... (list shows the tunable ones)")
            if len(rest) > MAX_PATHS:
                return refusal(f"refused: get takes at most {MAX_PATHS} paths in one command")
            lines, error = [], False
            for path in rest:
                try:
                    lines.append(f"{path} = {_text(self.get(path))}")
                except KeyError as problem:
                    lines.append(f"{path}: {problem.args[0]}")
                    error = True
            return Answer("\n".join(lines), error)
        if word == "list":
            if len(rest) > 1:
                return refusal(f"list takes one PREFIX at most (got {' '.join(rest)!r})")
            prefix = rest[0] if rest else ""
            listed = "\n".join(f"{p} = {_text(self.get(p))}" for p in self.paths(prefix))
            if listed:
                return Answer(listed)
            if prefix:
                return refusal(f"no tunable params under {prefix!r}"
                               f"{did_you_mean(prefix, [*self.graph.blocks, *self.paths()])}")
            return Answer("no tunable params")
        if word == "log":
            if rest:
                return refusal(f"log takes no arguments (got {' '.join(rest)!r})")
            return Answer("\n".join(format_change((c[0] - self.origin_ns, *c[1:]))  # since start
                                    for c in self.log) or "no changes yet")
        if word == "set":
            pairs = _pairs(" ".join(rest))
            if len(pairs) > MAX_PATHS:
                return refusal(f"refused: set takes at most {MAX_PATHS} values in one command")
            changes = {}
            for pair in pairs:
                name, sep, value = pair.partition("=")
                if not sep:
                    return refusal(f"set expects PATH=VALUE, got {pair!r}")
                changes[name.strip()] = value
            if not changes:
                return refusal("set expects PATH=VALUE ...")
            reply = self.tune(changes, wait=SET_WAIT)
            return Answer(str(reply), error=not reply.ok, pending=reply.pending)
        if save is None:
            return refusal("save: not available here")
        answer = save(rest)
        return answer if isinstance(answer, Answer) else Answer(answer)


def format_change(change: tuple) -> str:
    t, block, param, old, new = change
    return f"{t * 1e-9:10.4f} s  {block}.{param}: {_text(old)} -> {_text(new)}"


def _pairs(text: str) -> list[str]:
    """`a=1 b={x: 1, y: 2}`: split at spaces outside brackets and quotes."""
    pairs, depth, quote, current = [], 0, None, ""
    for char in text:
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == " " and depth == 0:
            if current:
                pairs.append(current)
            current = ""
            continue
        current += char
    if current:
        pairs.append(current)
    return pairs


def _read(text: str):
    """A value typed by a person: YAML (core tags, as the files; `None` as `get` prints
    it: null), else the text itself."""
    from .yamlfile import parse
    if text.strip() == "None":
        return None
    try:
        return parse(text, "tune").data
    except ConfigError:
        return text


def _switchable(params: BaseModel, param: str) -> bool:
    """May this optional param go from None to a number and back while running (its model's
    `switchable`)?"""
    *parents, last = param.split(".")
    model = _value(params, ".".join(parents)) if parents else params
    return last in getattr(type(model), "switchable", ())


def _same(a, b) -> bool:
    try:
        return type(a) is type(b) and bool(a == b)
    except (ValueError, TypeError):     # (arrays: elementwise)
        return False


def _value(params: BaseModel, param: str):
    value = params
    for part in param.split("."):
        value = getattr(value, part)
    return value


def _ports(cls, params) -> list:
    inputs, outputs = cls.ports(params)
    return [(p.name, p.shape, p.like) for p in [*inputs, *outputs]]


def _trial_setup(block: Block, params: BaseModel) -> Block:
    """Set up a throwaway instance with the new params on the block's inputs and fresh
    outputs (returned): what `setup()` refuses (a limit list for a scalar input) is refused
    here, in the thread that asked, not at the boundary inside a tick."""
    from .block import instantiate
    from .signal import Signal
    cls = type(block)
    inputs, outputs = cls.ports(params)
    given = {p.name: getattr(block, p.name) for p in inputs}
    fresh = {p.name: Signal(p.name, getattr(block, p.name).shape) for p in outputs}
    return instantiate(cls, block.name, params, given, block.dt, fresh)


def console(tuner: Tuner, safety=None, save=None):
    """One `command(line) -> Answer` for the keyboard and the control socket: the tune
    commands (`get`, `set`, `list`, `log`, `save`, or any of them after `tune`), everything
    else to the safety system's operator commands (`SafetySystem.operator_command`)."""
    def command(line: str) -> Answer:
        words = line.split()
        if not words:
            return Answer("")
        if words[0] in ("tune", *TUNE_WORDS):
            return tuner.command(line, save)
        helped = words[0].lower() in ("help", "?") and len(words) == 1
        if safety is None:
            if helped:
                return tuner.command("tune")
            return refusal(f"unknown command '{words[0]}'; {tuner.command('tune')}")
        reply = safety.operator_command(line)
        if helped:
            return Answer(reply + "\n" + tuner.command("tune"), reply.error)
        return reply
    return command
