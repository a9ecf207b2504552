"""Read a YAML file into plain data plus the position of every key and value.

`read(path)` returns a `Doc`: `data` (dicts, lists, scalars) and `mark(path)` giving the
file:line:col of any value by its key path, e.g. `("blocks", "tip_pd", "params", "kp")`,
or `key_mark(path)` for where the key itself was written. Duplicate keys are errors (PyYAML
would silently keep the last one: a duplicate block name or an input connected twice).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .errors import ConfigError, Mark, Problem

KeyPath = tuple


class Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 booleans: only true/false, so that `off`, `on`, `yes`, `no`
    stay strings (a block named `off`, a mode `on`)."""


class FastLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """The same on libyaml's parser when PyYAML has it (5× faster); a syntax error is then
    parsed again by `Loader`, whose messages are PyYAML's own."""


for _loader in (Loader, FastLoader):
    _loader.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    _loader.add_implicit_resolver("tag:yaml.org,2002:bool",
                                  re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                                  list("tTfF"))


@dataclass
class Doc:
    path: str
    data: object
    marks: dict[KeyPath, Mark] = field(default_factory=dict)
    key_marks: dict[KeyPath, Mark] = field(default_factory=dict)

    def mark(self, path: KeyPath) -> Mark:
        """Where the value at `path` (or its nearest written ancestor) starts."""
        path = tuple(path)
        while path not in self.marks and path:
            path = path[:-1]
        return self.marks.get(path, Mark(self.path, 1, 1))

    def key_mark(self, path: KeyPath) -> Mark:
        """Where the key of `path` was written (falls back to the value's mark)."""
        return self.key_marks.get(tuple(path)) or self.mark(path)


def _mark(path: str, mark) -> Mark:
    return Mark(path, mark.line + 1, mark.column + 1)


def parse(text: str, path: str) -> Doc:
    """Parse YAML text; raise ConfigError with the position of a syntax error."""
    try:
        try:
            node = yaml.compose(text, Loader=FastLoader)
        except yaml.YAMLError:
            node = yaml.compose(text, Loader=Loader)
    except yaml.MarkedYAMLError as error:
        where = error.problem_mark or error.context_mark
        mark = _mark(path, where) if where else Mark(path, 1, 1)
        message = error.problem or "invalid YAML"
        if error.context and error.context_mark is not None:
            message += f" ({error.context} at line {error.context_mark.line + 1})"
        raise ConfigError([Problem(mark, f"YAML syntax error: {message}")]) from None
    doc = Doc(path, None)
    problems: list[Problem] = []
    constructor = FastLoader("")  # for scalar construction (ints, floats, bools …)

    def build(node, key_path):
        doc.marks[key_path] = _mark(path, node.start_mark)
        if isinstance(node, yaml.MappingNode):
            result = {}
            for key_node, value_node in node.value:
                # keys are names: a plain scalar key stays its text (`1ms:` or `null:` too)
                key = key_node.value if isinstance(key_node, yaml.ScalarNode) else \
                    constructor.construct_object(key_node, deep=True)
                if isinstance(key, (list, dict)):
                    problems.append(Problem(_mark(path, key_node.start_mark),
                                            "a mapping key must be a plain value"))
                    continue
                if key in result:
                    first = doc.key_marks[key_path + (key,)]
                    problems.append(Problem(_mark(path, key_node.start_mark),
                                            f"duplicate key '{key}' (first given at line {first.line})"))
                    continue
                doc.key_marks[key_path + (key,)] = _mark(path, key_node.start_mark)
                result[key] = build(value_node, key_path + (key,))
            return result
        if isinstance(node, yaml.SequenceNode):
            return [build(item, key_path + (i,)) for i, item in enumerate(node.value)]
        return constructor.construct_object(node)

    doc.data = build(node, ()) if node is not None else None
    if problems:
        raise ConfigError(problems)
    return doc


def read(path: str | Path) -> Doc:
    path = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError([Problem(Mark(path, 1, 1), "file not found")]) from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError([Problem(Mark(path, 1, 1), f"cannot read file: {error}")]) from None
    return parse(text, path)
