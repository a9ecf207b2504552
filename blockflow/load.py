"""YAML file → a flat list of blocks with resolved params and connections.

- `${a.b}` anywhere refers to the `params:` section (a subsystem file sees its own params,
  then its parent's); a whole-string reference keeps the value's type. Anything else in
  `${...}` is an arithmetic expression over params and numbers (`${K / tau}`,
  `${2 * pi * f0}`, `${sqrt(J / m)}`: blockflow.expr's whitelist), its errors at the column
  inside the string.
- `--set PATH=VALUE` (`load(path, overrides)`) reaches a param of the top file, of a
  subsystem's file (`control.mode`) or of any block (`control.pendulum.control.tip.f0`):
  a path the file's params have is theirs, any other goes to the block of its first part.
- A bad value is placed where it was written: following `${a.b}` to its definition, an
  including block's `params:`, or the `--set` argument (`FlatBlock.origin`).
- `type: subsystem` blocks include another file, nested to any depth; their blocks are
  flattened under the subsystem's name (`robot_control.inverse_jacobi`). Inside a subsystem
  file, `in.NAME` is an exposed input; `outputs: {NAME: block.port}` are its outputs.
- The graph's `safety:` file is read with the graph; the block outputs its inputs name are
  resolved here like every other reference (a flattened name, or as the top file names it).
- Every problem carries the file:line:col where it was written; all are reported at once.
"""

from __future__ import annotations

import copy
import linecache
import math
import os
import re
import shlex
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from . import expr
from .errors import ConfigError, Mark, Problem, Problems, did_you_mean
from .spec import BlockSpec, GraphSpec, validate
from .yamlfile import Doc, parse, read, readable

if TYPE_CHECKING:
    from .safety.spec import Levels

SUBSYSTEM = "subsystem"
EXPOSED_INPUTS = "in"


class _Undefined:
    """Stands in for a `${...}` that could not be resolved (reported once, where written)."""

    def __repr__(self):
        return "<undefined>"


UNDEFINED = _Undefined()
FILE_DIR = "file_dir"
"""`${file_dir}`: the folder of the file it is written in (for paths to data files)."""
_REF = re.compile(r"\$\{([^}]*)\}")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
RECORDING_TABLES = ("events", "gaps", "tuning")
"""The exported recording's tables beside one per domain: the safety events, the ticks not
recorded (the writer fell behind), the params retuned."""
_NAME_PATH = re.compile(r"\s*[A-Za-z_]\w*(?:\.\w+)*\s*")
"""`${a.b}`: a parameter by its path (anything else in `${...}` is an expression)."""
_PLAIN = re.compile(r"\s*\$\{\s*([A-Za-z_]\w*(?:\.\w+)*)\s*\}\s*")


@dataclass(frozen=True)
class Source:
    """Where an input comes from: output `port` of block `block` (full, flattened name)."""

    block: str
    port: str
    mark: Mark
    text: str = ""

    def __str__(self) -> str:
        return f"{self.block}.{self.port}"


@dataclass
class FlatBlock:
    name: str
    spec: BlockSpec
    domain: str | None
    doc: Doc
    path: tuple
    inputs: dict[str, Source] = field(default_factory=dict)
    bad_inputs: frozenset[str] = frozenset()
    """Inputs whose source could not be resolved (already reported)."""
    scope: "Scope | None" = field(default=None, repr=False)
    set_by: dict = field(default_factory=dict, repr=False)
    """Param path → the `--set` Override that gave it."""

    def mark(self, *sub) -> Mark:
        return self.doc.mark(self.path + sub)

    def origin(self, loc: tuple, key: bool = False) -> tuple[Mark, str | None]:
        """Where the value of param `loc` (a path in `params`; `key`: its key) was written
        — the block's own `params:`, the definition a `${a.b}` there names, or a `--set`
        argument — and that `a.b` (None when written directly)."""
        written, via = self.written(loc)
        return written.mark(key), via

    def written(self, loc: tuple) -> tuple["Written", str | None]:
        """`origin` as a place to write to: the file and key path, or the `--set`."""
        found = _set_by(self.set_by, tuple(loc))
        if found is not None:
            return found, None
        params = self.scope.params if self.scope is not None else None
        return _trace(self.doc, self.path + ("params",), tuple(loc), params)

    def key_mark(self, *sub) -> Mark:
        return self.doc.key_mark(self.path + sub)


@dataclass
class LoadedSafety:
    """The levels file a graph names with `safety:`, read and resolved with the graph."""

    path: str
    levels: Levels | None
    """The validated levels file; None when it has problems."""
    inputs: dict[str, Source] = field(default_factory=dict)
    """Safety input name → the leaf block output it reads (only the resolved ones)."""
    problems: list[Problem] = field(default_factory=list)
    """The file's own problems and its bad references; `graph.build` reports them."""


@dataclass
class LoadedGraph:
    path: str
    doc: Doc
    spec: GraphSpec
    blocks: dict[str, FlatBlock]
    record: list[Source]
    safety_path: str | None
    problems: list[Problem] = field(default_factory=list)
    """Problems that still let the graph be checked further (bad references …)."""
    scope: "Scope | None" = field(default=None, repr=False)
    safety: LoadedSafety | None = None

    def resolve(self, reference: str) -> Source:
        """'block.port' as the top file names it (a subsystem's exposed output too) → the
        leaf block's output; KeyError with the reason when there is none."""
        problems = Problems()
        source = resolve_source(self.scope, reference, Mark(self.path, 1, 1), problems)
        if source is None:
            raise KeyError(problems.items[0].message if problems else reference)
        return source

    def files(self) -> list[str]:
        """The files it was read from, absolute, each once: the top file, its subsystems'
        at every depth, its levels file and those that one extends."""
        files, scopes = [], [self.scope]
        while scopes:
            scope = scopes.pop()
            if scope is not None:
                files.append(scope.doc.path)
                scopes.extend(scope.subsystems.values())
        if self.safety_path:
            from .safety.spec import extends_chain
            try:
                files.extend(extends_chain(self.safety_path))
            except ConfigError:                       # unreadable: the build says so
                files.append(self.safety_path)
        return list(dict.fromkeys(os.path.abspath(f) for f in files))


# ---- parameters ------------------------------------------------------------------------

@dataclass(frozen=True)
class Written:
    """Where a value was written: the key `path` in `doc`, or inside a `--set` `override`."""

    doc: Doc | None
    path: tuple
    override: "Override | None" = None

    def mark(self, key: bool = False) -> Mark:
        """Where the value (`key`: its key) is written."""
        if self.override is not None:
            return self.override.mark(self.path, key)
        return self.doc.key_mark(self.path) if key else self.doc.mark(self.path)

    @property
    def exact(self) -> bool:
        """Is the value itself written there (not a default, not a nearer ancestor)?"""
        data = self.override.value if self.override else self.doc.data
        return _raw(data, self.path) is not _MISSING


@dataclass(frozen=True)
class Override:
    """One `--set NAME=VALUE`: the path it names (a param of the top file, of a subsystem's
    file, or of any block: `control.pendulum.control.tip.f0`), the value (read as YAML, as
    the files are) and the argument as given. Its problems are placed in the argument:
    `--set NAME=VALUE:1:COL`. A mapping given as text (`--set 'pd={kp: 80}'`) merges deeply
    into the one it overrides (pd.kd stays); a Python value (`overrides={"pd": {...}}`)
    replaces it, so that a script can say exactly what it wants."""

    path: tuple[str, ...]
    value: Any
    text: str
    doc: Doc | None = field(default=None, compare=False, repr=False)
    merge: bool = True
    unread: Problem | None = field(default=None, compare=False, repr=False)
    """Why the text is not YAML (then the value is the text itself)."""

    @property
    def name(self) -> str:
        return ".".join(self.path)

    def mark(self, sub: tuple = (), key: bool = False) -> Mark:
        """Where the value (or its part at `sub`, or that part's key) is written in the
        argument."""
        label = f"--set {shlex.quote(self.text)}"
        offset = self.text.find("=") + 1
        if self.doc is None:                # a Python value, or text that is not YAML
            col = self.unread.mark.col if self.unread is not None else 1   # (its error)
            return Mark(label, 1, offset + col if sub is not None else 1)
        mark = self.doc.key_mark(sub) if key and sub else self.doc.mark(sub)
        return Mark(label, mark.line, mark.col + offset if mark.line == 1 else mark.col)

    def name_mark(self) -> Mark:
        return Mark(f"--set {shlex.quote(self.text)}", 1, 1)


def overrides_from(values: dict[str, Any] | list[Override] | None) -> list[Override]:
    """`{NAME: VALUE}` → Overrides; a string value is read as YAML (core tags only), and
    stays the text itself when it is not YAML."""
    if not values:
        return []
    if isinstance(values, list):
        return values
    result = []
    for name, value in values.items():
        doc, merge, unread = None, isinstance(value, str), None
        if isinstance(value, str):
            text = f"{name}={value}"
            try:
                doc = parse(value, "--set")
                value = doc.data
            except ConfigError as error:
                unread = error.problems[0]
        else:
            text = f"{name}={value!r}"
        result.append(Override(tuple(str(name).strip().split(".")), value, text, doc, merge,
                               unread))
    return result


class ParamScope:
    """The params of one file, with the parent file's params behind them. `block` is the
    subsystem block that includes the file (None for the top file); `set_by` the `--set`
    overrides applied to these params, by path."""

    def __init__(self, params: dict, doc: Doc, base: tuple, parent: "ParamScope | None",
                 block: "FlatBlock | None" = None):
        self.raw, self.doc, self.base, self.parent = params, doc, base, parent
        self.block = block
        self.set_by: dict[tuple, Override] = {}
        self.resolved: dict[str, Any] = {}
        self._busy: list[str] = []   # the params being resolved, in order

    def defines(self, head: str) -> bool:
        scope = self
        while scope is not None and head not in scope.raw:
            scope = scope.parent
        return scope is not None

    def lookup(self, dotted: str, mark: Mark, problems: Problems):
        head, *rest = dotted.split(".")
        scope = self
        while scope is not None and head not in scope.raw:
            scope = scope.parent
        if scope is None and dotted == FILE_DIR:
            return os.path.dirname(self.doc.path) or "."
        if scope is None:
            known = self.names()
            problems.add(mark, f"undefined parameter '${{{dotted}}}'{did_you_mean(dotted, known)}")
            return UNDEFINED
        value = scope.top(head, problems)
        for i, part in enumerate(rest):
            if isinstance(value, dict) and part in value:
                value = value[part]
            else:
                prefix = ".".join([head, *rest[:i + 1]])
                hint = did_you_mean(dotted, self.names()) or f" (no '{prefix}')"
                problems.add(mark, f"undefined parameter '${{{dotted}}}'{hint}")
                return UNDEFINED
        return value

    def top(self, head: str, problems: Problems):
        if head not in self.resolved:
            if head in self._busy:
                chain = " -> ".join(self._busy[self._busy.index(head):] + [head])
                problems.add(self.doc.mark(self.base + (head,)),
                             f"parameter '{head}' refers to itself ({chain})")
                return UNDEFINED
            self._busy.append(head)
            self.resolved[head] = substitute(self.raw[head], self, self.doc,
                                             self.base + (head,), problems)
            self._busy.remove(head)
        return self.resolved[head]

    def names(self) -> list[str]:
        names = []

        def walk(prefix, value):
            names.append(prefix)
            if isinstance(value, dict):
                for key, sub in value.items():
                    walk(f"{prefix}.{key}", sub)

        scope = self
        while scope is not None:
            for key, value in scope.raw.items():
                walk(str(key), value)
            scope = scope.parent
        return names

    # ---- where a value was written ------------------------------------------------------
    def origin(self, parts: tuple, depth: int = 0) -> Mark | None:
        """Where param `parts` (head first, as `${a.b}` names it from this file) was
        written: a file's `params:`, an including block's `params:` or a `--set`."""
        written = self.written(parts, depth)
        return None if written is None else written.mark()

    def written(self, parts: tuple, depth: int = 0) -> "Written | None":
        scope = self
        while scope is not None and parts[0] not in scope.raw:
            scope = scope.parent
        if scope is None or depth > 32:
            return None
        found = _set_by(scope.set_by, parts)
        if found is not None:
            return found
        block = scope.block
        if block is not None and _given(_raw(block.doc.data, block.path + ("params",)), parts):
            return _trace(block.doc, block.path + ("params",), parts, block.scope.params,
                          depth + 1)[0]
        return _trace(scope.doc, scope.base, parts, scope, depth + 1)[0]


_MISSING = object()


def _raw(data, path: tuple):
    for part in path:
        data = _child(data, part)
        if data is _MISSING:
            return _MISSING
    return data


def _child(node, part):
    if isinstance(node, dict):
        return node.get(part, _MISSING)
    if isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
        return node[part]
    return _MISSING


def _plain_reference(value) -> str | None:
    """The name in a value written as just `${a.b}` (a parameter's path), else None."""
    if isinstance(value, str):
        match = _PLAIN.fullmatch(value)
        if match:
            return match.group(1)
    return None


def _given(raw, parts: tuple) -> bool:
    """Does this raw mapping give the value at `parts` (or a reference on the way to it)?"""
    node = raw
    for part in parts:
        if isinstance(node, str) and "${" in node:
            return True
        node = _child(node, part)
        if node is _MISSING:
            return False
    return True


def _set_by(set_by: dict, parts: tuple) -> Written | None:
    """Where in a `--set` argument `parts` is given (the longest prefix set)."""
    for n in range(len(parts), 0, -1):
        override = set_by.get(tuple(parts[:n]))
        if override is not None:
            rest = tuple(parts[n:])
            if _raw(override.value, rest) is not _MISSING:
                return Written(None, rest, override)
            return None
    return None


def _trace(doc: Doc, base: tuple, parts: tuple, params: ParamScope,
           depth: int = 0) -> tuple[Written, str | None]:
    """Where the value at `base + parts` of `doc` was written, following whole `${a.b}`
    references to their definitions, and the first such `a.b` (None: none)."""
    node = _raw(doc.data, base)
    for i in range(len(parts) + 1):
        name = _plain_reference(node)
        if name is not None and params is not None:
            found = params.written(tuple(name.split(".")) + tuple(parts[i:]), depth + 1)
            via = ".".join([name, *map(str, parts[i:])])
            return (found if found is not None else Written(doc, base + tuple(parts[:i]))), via
        if i == len(parts):
            break
        node = _child(node, parts[i])
        if node is _MISSING:
            break
    return Written(doc, base + tuple(parts)), None


def _origin(doc: Doc, loc, params: ParamScope, key: bool = False) -> tuple[Mark, str | None]:
    written, via = _trace(doc, (), tuple(loc), params)
    return written.mark(key), via


def substitute(value, scope: ParamScope, doc: Doc, path: tuple, problems: Problems):
    """Replace every `${...}` in `value` (recursively): `${a.b}` by the parameter (a whole
    string keeps the value's type), `${K / tau}` by the expression's value (blockflow.expr).
    A mapping or list without any is returned as it is, not copied (a 20,000-block graph is
    not held twice)."""
    if isinstance(value, (dict, list)):
        out = None
        for k, v in value.items() if isinstance(value, dict) else enumerate(value):
            if isinstance(v, (dict, list)) or (isinstance(v, str) and "${" in v):
                new = substitute(v, scope, doc, path + (k,), problems)
                if new is not v:
                    if out is None:
                        out = copy.copy(value)       # a shallow copy: only what changes
                    out[k] = new
        return value if out is None else out
    if not isinstance(value, str) or "${" not in value:
        return value
    matches = list(_REF.finditer(value))
    if len(matches) == 1 and matches[0].group(0) == value.strip():
        return copy.deepcopy(_reference(matches[0], value, scope, doc, path, problems))

    def text(match):
        return str(_reference(match, value, scope, doc, path, problems))

    return _REF.sub(text, value)


def _reference(match: re.Match, value: str, scope: ParamScope, doc: Doc, path: tuple,
               problems: Problems):
    """The value of one `${...}`: a parameter, or an expression over parameters and numbers."""
    text = match.group(1)
    mark = doc.mark(path)
    if _NAME_PATH.fullmatch(text):
        return scope.lookup(text.strip(), mark, problems)
    start = match.start(1)
    try:
        expression = expr.parse(text)
    except expr.ExpressionError as error:
        problems.add(_mark_in(doc, path, value, start + error.column - 1),
                     f"${{{text}}}: {error.message}")
        return UNDEFINED
    values = {}
    for name in expression.names:
        head = name.split(".")[0]
        if name in expr.CONSTANTS and not scope.defines(head):
            continue
        where = _mark_in(doc, path, value, start + max(text.find(head), 0))
        found = scope.lookup(name, where, problems)
        if found is UNDEFINED:
            return UNDEFINED
        if isinstance(found, bool) or not isinstance(found, (int, float)):
            written = scope.origin(tuple(name.split(".")))
            used = f", used at {where}" if written is not None and written != where else ""
            problems.add(written if used else where,
                         f"${{{text}}}: '{name}' is {found!r}, not a number (an expression "
                         f"computes with numbers only{used})")
            return UNDEFINED
        values[name] = found
    try:
        result = expression(values)
    except expr.ExpressionError as error:
        problems.add(_mark_in(doc, path, value, start), f"${{{text}}}: {error.message}")
        return UNDEFINED
    if isinstance(result, float) and not math.isfinite(result):
        given = ", ".join(f"{name} = {value!r}" for name, value in values.items())
        problems.add(_mark_in(doc, path, value, start),
                     f"${{{text}}} is {result} (not finite){f' with {given}' if given else ''}")
        return UNDEFINED
    return result


def _mark_in(doc: Doc, path: tuple, value: str, index: int) -> Mark:
    """The position of character `index` of the string `value` written at `path`, when the
    text up to it is on the value's first line as written (else the value's position)."""
    mark = doc.mark(path)
    linecache.checkcache(doc.path)
    line = linecache.getline(doc.path, mark.line)
    start = mark.col - 1
    if line[start:start + 1] in ("'", '"'):
        start += 1
    if index >= 0 and line[start:start + index + 1] == value[:index + 1]:
        return Mark(doc.path, mark.line, start + index + 1)
    return mark


def contains_undefined(value) -> bool:
    if isinstance(value, _Undefined):
        return True
    if isinstance(value, dict):
        return any(contains_undefined(v) for v in value.values())
    if isinstance(value, list):
        return any(contains_undefined(v) for v in value)
    return isinstance(value, str) and "<undefined>" in value


def _apply_overrides(params: ParamScope, overrides: list[Override], blocks: dict,
                     problems: Problems) -> dict[str, list[Override]]:
    """Apply the overrides that name this file's params (a mapping merges deeply into the
    one it replaces); return the others by the block they go to, with the block's name
    taken off their path. A path that names nothing is an error with did-you-mean."""
    routed: dict[str, list[Override]] = {}
    raw = params.raw
    for override in overrides:
        head, rest = override.path[0], override.path[1:]
        target = raw
        for part in override.path[:-1]:
            target = target.get(part) if isinstance(target, dict) else None
        if isinstance(target, dict) and override.path[-1] in target:     # a param first
            given = target[override.path[-1]]
            if override.merge and isinstance(given, dict) and not isinstance(override.value, dict):
                keys = ", ".join(map(str, given)) or "none"
                unread = override.unread
                problems.add(override.mark(), (f"{unread.message}: " if unread else "")
                             + f"'{override.name}' is a mapping in {params.doc.path} (keys: "
                             f"{keys}); give a mapping, {override.name}={{KEY: VALUE}}, or one "
                             f"of its keys, {override.name}.KEY=VALUE")
                continue
            unknown = _unknown_keys(given, override.value) if override.merge else []
            for sub in unknown:                   # a mapping merges only into what exists
                name = ".".join((*override.path, *sub))
                problems.add(override.mark(sub, key=True),
                             f"no parameter '{name}' in {params.doc.path}"
                             + did_you_mean(name, params.names()))
            if not unknown:
                _merge_into(target, override.path[-1], override.value, override.merge)
                params.set_by[override.path] = override
            continue
        if isinstance(blocks, dict) and head in blocks and rest:          # then a block's
            routed.setdefault(head, []).append(Override(rest, override.value, override.text,
                                                        override.doc, override.merge))
            continue
        names = params.names()
        for block, spec in (blocks if isinstance(blocks, dict) else {}).items():
            given = spec.get("params") if isinstance(spec, dict) else None
            names += [f"{block}.{key}" for key in (given if isinstance(given, dict) else ())]
        what = f"'{head}' is a block: give one of its parameters, {head}.NAME" \
            if isinstance(blocks, dict) and head in blocks and not rest else \
            f"no parameter '{override.name}' in {params.doc.path}"
        problems.add(override.name_mark(), what + did_you_mean(override.name, names))
    return routed


def _unknown_keys(into, update, path: tuple = ()) -> list[tuple]:
    """The key paths of the mapping `update` that the mapping `into` lacks (none when either
    is no mapping: the value replaces)."""
    if not (isinstance(into, dict) and isinstance(update, dict)):
        return []
    missing = []
    for key, value in update.items():
        if key not in into:
            missing.append((*path, key))
        else:
            missing += _unknown_keys(into[key], value, (*path, key))
    return missing


def _merge_into(target: dict, key, value, merge: bool = True) -> None:
    """`target[key] = value`, but a mapping merges into a mapping (keeps what it does not
    give) when `merge`."""
    if merge and isinstance(value, dict) and isinstance(target.get(key), dict):
        _deep_merge(target[key], copy.deepcopy(value))
    else:
        target[key] = copy.deepcopy(value)


def _override_block(flat: "FlatBlock", overrides: list[Override], problems: Problems) -> None:
    """`--set BLOCK.PARAM=VALUE`: into the block's (substituted) params; the parameter must be
    one its type declares (or one the file gives it)."""
    from . import registry
    cls = registry.get(flat.spec.type)
    model = getattr(cls, "Params", None)
    for override in overrides:
        target, current = flat.spec.params, model
        path = override.path
        for i, part in enumerate(path):
            fields = _model_fields(current)
            known = part in target if isinstance(target, dict) else False
            if not known and part not in fields:
                choices = set(fields) | set(target if isinstance(target, dict) else ())
                where = ".".join(path[:i]) or "its params"
                problems.add(override.name_mark(),
                             f"block '{flat.name}' ({flat.spec.type}) has no parameter "
                             f"'{'.'.join(path)}'{did_you_mean(part, choices)}; "
                             f"{where}: {', '.join(sorted(map(str, choices))) or 'none'}")
                break
            current = _model_in(fields.get(part))
            if i == len(path) - 1:
                _merge_into(target, part, override.value, override.merge)
                flat.set_by[path] = override
            else:
                if not isinstance(target.get(part), dict):
                    target[part] = {}
                target = target[part]


def _model_fields(model) -> dict:
    fields = getattr(model, "model_fields", None) or {}
    return {name: info.annotation for name, info in fields.items()}


def _model_in(annotation):
    from .spec import _model_in as find
    return find(annotation) if annotation is not None else None


# ---- files and subsystems -------------------------------------------------------------

class Scope:
    """The blocks of one file: leaf blocks by full name, subsystems by local name."""

    def __init__(self, doc: Doc, spec: GraphSpec, prefix: str, parent: "Scope | None",
                 block: FlatBlock | None):
        self.doc, self.spec, self.prefix, self.parent = doc, spec, prefix, parent
        self.block = block          # the subsystem block in the parent, if any
        self.leaves: dict[str, FlatBlock] = {}
        self.subsystems: dict[str, Scope] = {}
        self.failed: set[str] = set()
        """Subsystems whose file could not be loaded (already reported)."""
        self.params: ParamScope | None = None


def load(path: str, overrides: dict[str, Any] | list[Override] | None = None) -> LoadedGraph:
    """Load a graph file with its subsystems.

    Raises ConfigError when the files cannot be read as graphs at all; problems that leave a
    usable structure (a bad reference, a missing subsystem) are kept in `.problems` so that
    `graph.build` reports them together with its own.
    """
    problems = Problems()
    path = os.path.normpath(path) if not os.path.isabs(path) else path
    top = _load_file(path, "", None, None, None, overrides_from(overrides), problems, [path])
    if top is None:
        problems.raise_if_any()
    if (top.spec.inputs or top.spec.outputs) and not top.spec.domains:
        key = "inputs" if top.spec.inputs else "outputs"
        raise ConfigError([Problem(top.doc.key_mark((key,)),
                                   f"{path} is a subsystem file (it exposes {key} and declares "
                                   f"no domains): check the graph that includes it")])
    blocks: dict[str, FlatBlock] = {}
    _collect(top, blocks, problems)
    for block in blocks.values():
        for port, text in block.spec.inputs.items():
            source = resolve_source(block.scope, text, block.doc.mark(block.path + ("inputs", port)),
                                    problems)
            if source is not None:
                block.inputs[port] = source
            else:
                block.bad_inputs |= {port}
    record = []
    for text, _, where in top.spec.recorded():
        source = resolve_source(top, text, top.doc.mark(where), problems)
        if source is not None:
            record.append(source)
    safety_path = safety = None
    if top.spec.safety:
        safety_path = os.path.normpath(os.path.join(os.path.dirname(path), top.spec.safety))
        if not readable(safety_path):
            raise ConfigError([*problems.items, Problem(top.doc.mark(("safety",)),
                                                        f"safety file not found: {safety_path}")])
        safety = _load_safety(safety_path, top, blocks)
    return LoadedGraph(path, top.doc, top.spec, blocks, record, safety_path, problems.items, top,
                       safety)


def _load_safety(path: str, top: Scope, blocks: dict[str, FlatBlock]) -> LoadedSafety:
    """Read the levels file and resolve the outputs its inputs read: a flattened block name
    (`control.odometry.pose`) as is, else as the top file names it (`control.pose`). The
    indices (`port[i]`), output targets and entry actions are checked by the safety plan."""
    from .safety.spec import load_levels      # only graphs with a safety file import it
    try:
        levels = load_levels(path)
    except ConfigError as error:
        return LoadedSafety(path, None, problems=list(error.problems))
    problems = Problems()
    inputs = {}
    for name, ref in levels.inputs.items():
        text = f"{ref.block}.{ref.port}"
        what = f"input '{name}'"
        if ref.block in blocks:
            inputs[name] = Source(ref.block, ref.port, ref.mark, text)
            continue
        if "." in ref.block:        # a flattened name ('block.port' names have one dot)
            problems.add(ref.mark, f"{what}: no block '{ref.block}'{did_you_mean(ref.block, blocks)}")
            continue
        source = resolve_source(top, text, ref.mark, problems, what=what)
        if source is not None:
            inputs[name] = source
    return LoadedSafety(path, levels, inputs, problems.items)


def _collect(scope: Scope, into: dict[str, FlatBlock], problems: Problems) -> None:
    """All leaf blocks, depth first; check every exposed output even if nothing uses it."""
    for name, block in scope.leaves.items():
        into[name] = block
    for port, text in scope.spec.outputs.items():
        resolve_source(scope, text, scope.doc.mark(("outputs", port)), problems)
    for child in scope.subsystems.values():
        _collect(child, into, problems)


def _other_kind(data: dict, path: str) -> str | None:
    """What a file of blockflow's other kinds is, said instead of a graph's schema errors."""
    if "blockflow" in data:
        return None
    if data.get("safety") == 1:
        return (f"{path} is a safety levels file, not a graph: 'blockflow safety {path}' shows "
                f"it; a graph binds it with 'safety: FILE'")
    if "sweep" in data:
        return f"{path} is a sweep file, not a graph: run it with 'blockflow sweep {path}'"
    return None


def _included(block: "FlatBlock | None") -> str:
    """` (the subsystem of block 'x', FILE:LINE:COL)` for a problem of a file a block
    includes, which the file's own position does not tell."""
    if block is None:
        return ""
    return f" (the subsystem of block '{block.name}', {block.mark('file')})"


def _load_file(path: str, prefix: str, parent: Scope | None, parent_block: FlatBlock | None,
               parent_params: ParamScope | None, overrides: list[Override], problems: Problems,
               stack: list[str]) -> Scope | None:
    try:
        doc = read(path)
    except ConfigError as error:
        if parent_block is not None and error.problems[0].message == "file not found":
            problems.add(parent_block.mark("file"),
                         f"block '{parent_block.name}': subsystem file not found: {path}")
        else:
            problems.items.extend(Problem(p.mark, p.message + _included(parent_block))
                                  for p in error.problems)
        return None
    if not isinstance(doc.data, dict):
        problems.add(doc.mark(()), "a graph file must be a mapping with 'blockflow: 1' and "
                                   "'blocks:'" + _included(parent_block))
        return None
    data = doc.data
    other = _other_kind(data, path)
    if other is not None:
        problems.add(doc.mark(()), other + _included(parent_block))
        return None
    raw_params = data.get("params") or {}
    if not isinstance(raw_params, dict):
        problems.add(doc.mark(("params",)), "params must be a mapping")
        raw_params = {}
    raw_params = copy.deepcopy(raw_params)      # the file's data stays as written
    if parent_block is not None:
        sub_overrides = parent_block.spec.params
        for key in sub_overrides:
            if key not in raw_params:
                problems.add(parent_block.key_mark("params", key),
                             f"block '{parent_block.name}': subsystem {path} has no parameter "
                             f"'{key}'{did_you_mean(str(key), raw_params)}; its params: "
                             f"{', '.join(map(str, raw_params)) or 'none'}")
        _deep_merge(raw_params, {k: v for k, v in sub_overrides.items() if k in raw_params})
    params = ParamScope(raw_params, doc, ("params",), parent_params, parent_block)
    routed = _apply_overrides(params, overrides, data.get("blocks"), problems) if overrides else {}
    body = {k: (substitute(v, params, doc, (k,), problems) if k != "params" else raw_params)
            for k, v in data.items()}
    spec, found = validate(GraphSpec, body, doc,
                           origin=lambda loc, key=False: _origin(doc, loc, params, key))
    problems.items.extend(found)
    if spec is None:
        return None
    if spec.imports:
        from .imports import import_blocks
        problems.items.extend(import_blocks(spec.imports, path, doc))
    for name in spec.domains:
        if not _NAME.match(str(name)) or name in RECORDING_TABLES:
            problems.add(doc.key_mark(("domains", name)),
                         f"domain name '{name}' must be an identifier (letters, digits, _)"
                         + (f" other than {', '.join(RECORDING_TABLES)} (a recording's other "
                            f"tables)" if name in RECORDING_TABLES else "")
                         + ": it names the domain's table in a recording")
    if parent is not None:
        for key in ("domains", "safety", "record", "plots"):
            if getattr(spec, key):
                problems.add(doc.key_mark((key,)),
                             f"'{key}' belongs in the top-level graph, not in a subsystem file")
    scope = Scope(doc, spec, prefix, parent, parent_block)
    scope.params = params
    for name, bspec in spec.blocks.items():
        bpath = ("blocks", name)
        if not _NAME.match(str(name)) or name == EXPOSED_INPUTS:
            problems.add(doc.key_mark(bpath),
                         f"block name '{name}' must be an identifier (letters, digits, _)"
                         + (" and not the reserved 'in'" if name == EXPOSED_INPUTS else ""))
            continue
        domain = bspec.domain or (parent_block.domain if parent_block else None)
        flat = FlatBlock(prefix + name, bspec, domain, doc, bpath, scope=scope)
        if bspec.type == SUBSYSTEM:
            if not bspec.file:
                problems.add(doc.mark(bpath), f"block '{name}': a subsystem needs 'file:'")
                continue
            child_path = os.path.normpath(os.path.join(os.path.dirname(path), bspec.file))
            if child_path in stack:
                chain = " -> ".join(stack[stack.index(child_path):] + [child_path])
                problems.add(doc.mark(bpath + ("file",)),
                             f"block '{name}': subsystem includes itself ({chain})")
                scope.failed.add(name)
                continue
            child = _load_file(child_path, flat.name + ".", scope, flat, params,
                               routed.get(name, []), problems, stack + [child_path])
            if child is None:
                scope.failed.add(name)
            else:
                scope.subsystems[name] = child
                for port in bspec.inputs:
                    if port not in child.spec.inputs:
                        problems.add(doc.key_mark(bpath + ("inputs", port)),
                                     f"subsystem '{name}' has no input '{port}'"
                                     f"{did_you_mean(port, child.spec.inputs)}; "
                                     f"it exposes: {', '.join(child.spec.inputs) or 'none'}")
        else:
            if bspec.file:
                problems.add(doc.key_mark(bpath + ("file",)),
                             f"block '{name}': 'file' is only for type: subsystem")
            if name in routed:
                _override_block(flat, routed[name], problems)
            scope.leaves[flat.name] = flat
    return scope


def _deep_merge(into: dict, update: dict) -> None:
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _deep_merge(into[key], value)
        else:
            into[key] = value


def resolve_source(scope: Scope, text: str, mark: Mark, problems: Problems,
                   _depth: int = 0, what: str | None = None) -> Source | None:
    """'block.port' in `scope` → the leaf block and port that produce it. A problem's message
    starts with `what` (e.g. "input 'ok'"), else with the reference itself."""
    label = what or f"'{text}'"
    if _depth > 64:
        problems.add(mark, f"{label}: subsystem ports refer to each other in a circle")
        return None
    if not isinstance(text, str) or "." not in text:
        problems.add(mark, f"'{text}' is not a 'block.port' reference")
        return None
    name, port = text.split(".", 1)
    if name == EXPOSED_INPUTS and scope.block is not None:
        sub = scope.block
        if port not in sub.spec.inputs:
            if port in scope.spec.inputs:
                problems.add(sub.mark(), f"subsystem '{sub.name}': input '{port}' is not connected")
            else:
                problems.add(mark, f"'{text}': this file exposes no input '{port}'"
                                   f"{did_you_mean(port, scope.spec.inputs)}; declare it under 'inputs:'")
            return None
        parent_mark = sub.doc.mark(sub.path + ("inputs", port))
        return resolve_source(scope.parent, sub.spec.inputs[port], parent_mark, problems,
                              _depth + 1)
    if name in scope.failed:
        return None
    if scope.prefix + name in scope.leaves:
        return Source(scope.prefix + name, port, mark, text)
    if name in scope.subsystems:
        child = scope.subsystems[name]
        if port not in child.spec.outputs:
            problems.add(mark, f"{label}: subsystem '{name}' has no output '{port}'"
                               f"{did_you_mean(port, child.spec.outputs)}; "
                               f"it exposes: {', '.join(child.spec.outputs) or 'none'}")
            return None
        inner_mark = child.doc.mark(("outputs", port))
        return resolve_source(child, child.spec.outputs[port], inner_mark, problems, _depth + 1)
    local = [n[len(scope.prefix):] for n in scope.leaves] + list(scope.subsystems)
    problems.add(mark, f"{label}: no block '{name}'{did_you_mean(name, local)}")
    return None
