"""YAML file → a flat list of blocks with resolved params and connections.

- `${a.b}` anywhere refers to the `params:` section (a subsystem file sees its own params,
  then its parent's); a whole-string reference keeps the value's type.
- `type: subsystem` blocks include another file, nested to any depth; their blocks are
  flattened under the subsystem's name (`robot_control.inverse_jacobi`). Inside a subsystem
  file, `in.NAME` is an exposed input; `outputs: {NAME: block.port}` are its outputs.
- The graph's `safety:` file is read with the graph; the block outputs its inputs name are
  resolved here like every other reference (a flattened name, or as the top file names it).
- Every problem carries the file:line:col where it was written; all are reported at once.
"""

from __future__ import annotations

import copy
import os
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .errors import ConfigError, Mark, Problem, Problems, did_you_mean
from .spec import BlockSpec, GraphSpec, validate
from .yamlfile import Doc, parse, read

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
    bad_inputs: set[str] = field(default_factory=set)
    """Inputs whose source could not be resolved (already reported)."""
    scope: "Scope | None" = field(default=None, repr=False)

    def mark(self, *sub) -> Mark:
        return self.doc.mark(self.path + sub)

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


# ---- parameters ------------------------------------------------------------------------

class ParamScope:
    """The params of one file, with the parent file's params behind them."""

    def __init__(self, params: dict, doc: Doc, base: tuple, parent: "ParamScope | None"):
        self.raw, self.doc, self.base, self.parent = params, doc, base, parent
        self.resolved: dict[str, Any] = {}
        self._busy: list[str] = []   # the params being resolved, in order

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


def substitute(value, scope: ParamScope, doc: Doc, path: tuple, problems: Problems):
    """Replace every `${name}` in `value` (recursively). A mapping or list without any is
    returned as it is, not copied (a 20,000-block graph is not held twice)."""
    if isinstance(value, dict):
        out = None
        for k, v in value.items():
            if isinstance(v, (dict, list)) or (isinstance(v, str) and "${" in v):
                new = substitute(v, scope, doc, path + (k,), problems)
                if new is not v:
                    if out is None:
                        out = dict(value)
                    out[k] = new
        return value if out is None else out
    if isinstance(value, list):
        out = None
        for i, v in enumerate(value):
            if isinstance(v, (dict, list)) or (isinstance(v, str) and "${" in v):
                new = substitute(v, scope, doc, path + (i,), problems)
                if new is not v:
                    if out is None:
                        out = list(value)
                    out[i] = new
        return value if out is None else out
    if not isinstance(value, str) or "${" not in value:
        return value
    mark = doc.mark(path)
    whole = _REF.fullmatch(value.strip())
    if whole:
        return copy.deepcopy(scope.lookup(whole.group(1).strip(), mark, problems))

    def text(match):
        return str(scope.lookup(match.group(1).strip(), mark, problems))

    return _REF.sub(text, value)


def contains_undefined(value) -> bool:
    if isinstance(value, _Undefined):
        return True
    if isinstance(value, dict):
        return any(contains_undefined(v) for v in value.values())
    if isinstance(value, list):
        return any(contains_undefined(v) for v in value)
    return isinstance(value, str) and "<undefined>" in value


def apply_overrides(params: dict, overrides: dict[str, Any], doc: Doc) -> None:
    """`--set a.b=value`: replace existing params (a typo is an error, not a new param)."""
    problems = Problems()
    where = Mark("--set", 1, 1)
    for dotted, value in overrides.items():
        if isinstance(value, str):
            try:
                value = parse(value, "--set").data    # read as the files are (core tags only)
            except ConfigError:
                pass                                  # not YAML: the text itself
        *parents, last = dotted.split(".")
        target = params
        for part in parents:
            target = target.get(part) if isinstance(target, dict) else None
        if not isinstance(target, dict) or last not in target:
            names = ParamScope(params, doc, ("params",), None).names()
            problems.add(where, f"no parameter '{dotted}' in {doc.path}{did_you_mean(dotted, names)}")
            continue
        target[last] = value
    problems.raise_if_any()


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


def load(path: str, overrides: dict[str, Any] | None = None) -> LoadedGraph:
    """Load a graph file with its subsystems.

    Raises ConfigError when the files cannot be read as graphs at all; problems that leave a
    usable structure (a bad reference, a missing subsystem) are kept in `.problems` so that
    `graph.build` reports them together with its own.
    """
    problems = Problems()
    path = os.path.normpath(path) if not os.path.isabs(path) else path
    top = _load_file(path, "", None, None, None, overrides or {}, problems, [path])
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
                block.bad_inputs.add(port)
    record = []
    for i, text in enumerate(top.spec.record):
        source = resolve_source(top, text, top.doc.mark(("record", i)), problems)
        if source is not None:
            record.append(source)
    safety_path = safety = None
    if top.spec.safety:
        safety_path = os.path.normpath(os.path.join(os.path.dirname(path), top.spec.safety))
        if not os.path.isfile(safety_path):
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


def _load_file(path: str, prefix: str, parent: Scope | None, parent_block: FlatBlock | None,
               parent_params: ParamScope | None, overrides: dict, problems: Problems,
               stack: list[str]) -> Scope | None:
    try:
        doc = read(path)
    except ConfigError as error:
        if parent_block is not None and error.problems[0].message == "file not found":
            problems.add(parent_block.mark("file"),
                         f"block '{parent_block.name}': subsystem file not found: {path}")
        else:
            problems.extend(error)
        return None
    if not isinstance(doc.data, dict):
        problems.add(doc.mark(()), "a graph file must be a mapping with 'blockflow: 1' and 'blocks:'")
        return None
    data = doc.data
    raw_params = data.get("params") or {}
    if not isinstance(raw_params, dict):
        problems.add(doc.mark(("params",)), "params must be a mapping")
        raw_params = {}
    if overrides:
        try:
            apply_overrides(raw_params, overrides, doc)
        except ConfigError as error:
            problems.extend(error)
    if parent_block is not None:
        sub_overrides = parent_block.spec.params
        for key in sub_overrides:
            if key not in raw_params:
                problems.add(parent_block.key_mark("params", key),
                             f"block '{parent_block.name}': subsystem {path} has no parameter "
                             f"'{key}'{did_you_mean(str(key), raw_params)}; its params: "
                             f"{', '.join(map(str, raw_params)) or 'none'}")
        _deep_merge(raw_params, {k: v for k, v in sub_overrides.items() if k in raw_params})
    params = ParamScope(raw_params, doc, ("params",), parent_params)
    body = {k: (substitute(v, params, doc, (k,), problems) if k != "params" else raw_params)
            for k, v in data.items()}
    spec, found = validate(GraphSpec, body, doc)
    problems.items.extend(found)
    if spec is None:
        return None
    if parent is not None:
        for key in ("domains", "safety", "record"):
            if getattr(spec, key):
                problems.add(doc.key_mark((key,)),
                             f"'{key}' belongs in the top-level graph, not in a subsystem file")
    scope = Scope(doc, spec, prefix, parent, parent_block)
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
            child = _load_file(child_path, flat.name + ".", scope, flat, params, {}, problems,
                               stack + [child_path])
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
