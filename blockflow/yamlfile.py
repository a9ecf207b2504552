"""Read a YAML file into plain data plus the position of every key and value, safely.

`read(path)` returns a `Doc`: `data` (dicts, lists, scalars) and `mark(path)` giving the
file:line:col of any value by its key path, e.g. `("blocks", "tip_pd", "params", "kp")`,
or `key_mark(path)` for where the key itself was written. Every file a graph names (the
graph, its subsystems, its safety levels, a world of the laser emulator) is read here, so
that each problem in any of them is a `FILE:LINE:COL: message` (a `ConfigError`), never a
traceback:

- Parsed by libyaml (PyYAML's C parser) when PyYAML has it, else by PyYAML's own parser; the
  document is composed here, from the parser's events, without recursion.
- Limits: a file of at most `max_bytes` (default 16 MiB, or the environment variable
  `BLOCKFLOW_YAML_MAX_BYTES`), collections nested at most `max_depth` (64) deep, and at most
  `max_alias_values` (100,000) values added by aliases in one file: an alias bomb (a few
  hundred bytes that expand to billions of values) fails at the alias that would exceed it,
  before anything is expanded; an alias inside the collection it names (`&a [*a]`) is an
  error too.
- Only the YAML core tags: `!!str !!int !!float !!bool !!null !!seq !!map`; any other tag
  (`!foo`, `!!python/...`, `!!timestamp`, `!!binary`) is an error, and so is a value its
  tag cannot convert (`!!float abc`). Booleans are YAML 1.2's: only true/false, so that
  `off`, `on`, `yes`, `no` stay strings (a block named `off`, a mode `on`); a date stays
  a string.
- Merge keys: `<<: *defaults` (or `<<: [*a, *b]`) copies the keys of the anchored mappings
  that the mapping does not give itself (the first of a list wins); positions stay where the
  keys were written.
- Keys are the text written (`1ms:` or `null:` stay strings); a duplicate key is an error
  (PyYAML would silently keep the last one: a duplicate block name or an input connected
  twice).
"""

from __future__ import annotations

import contextlib
import contextvars
import gc
import math
import os
import re
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from yaml.events import (AliasEvent, DocumentEndEvent, MappingEndEvent, MappingStartEvent,
                         ScalarEvent, SequenceEndEvent, SequenceStartEvent, StreamEndEvent)

from .errors import ConfigError, Mark, Problem

KeyPath = tuple

MAX_BYTES_ENV = "BLOCKFLOW_YAML_MAX_BYTES"
DEFAULT_MAX_BYTES = 16 * 2**20
MAX_DEPTH = 64
MAX_ALIAS_VALUES = 100_000
_PYTHON_RETRY_BYTES = 256 * 2**10
"""A syntax error found by libyaml is parsed again by PyYAML's parser (whose messages say
what was expected and what was found) in files up to this size."""

_CParser = getattr(yaml, "CSafeLoader", None)
HAVE_LIBYAML = _CParser is not None


class Loader(yaml.SafeLoader):
    """PyYAML's own parser, where libyaml is missing (its events are composed here)."""


CORE = "tag:yaml.org,2002:"
STR, INT, FLOAT, BOOL, NULL = (CORE + t for t in ("str", "int", "float", "bool", "null"))
SEQ, MAP = CORE + "seq", CORE + "map"
CORE_TAGS = "!!str, !!int, !!float, !!bool, !!null, !!seq, !!map"
_BOOL_RE = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)\Z")
_NULL_RE = re.compile(r"^(?:~|null|Null|NULL|)\Z")
_INT_RE = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)\Z")
_FLOAT_RE = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                       r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))\Z")
_RESOLVERS: dict[str, list] = {}
"""A plain scalar's tag by the YAML 1.2 core schema, by its first character: `010` is 10
(not 1.1's octal 8), `1:30` and `1_000` stay strings (not 1.1's 90 and 1000), `1e-3` is a
float (1.1: a string); no timestamp, merge or value tags, no 1.1 booleans."""
for _tag, _regexp, _firsts in ((NULL, _NULL_RE, ["", "~", "n", "N"]), (BOOL, _BOOL_RE, "tTfF"),
                               (INT, _INT_RE, "-+0123456789"),
                               (FLOAT, _FLOAT_RE, "-+.0123456789")):
    for _first in _firsts:
        _RESOLVERS.setdefault(_first, []).append((_tag, _regexp))
_NULLS = {"", "~", "null", "Null", "NULL"}
_SPECIAL_FLOATS = {".inf": math.inf, "+.inf": math.inf, "-.inf": -math.inf, ".nan": math.nan}


def _core_int(value: str) -> int:
    """An !!int of the YAML 1.2 core schema (decimal, 0o octal, 0x hexadecimal)."""
    if value[:2] in ("0o", "0x"):
        return int(value[2:], 8 if value[1] == "o" else 16)
    return int(value)


def _core_float(value: str) -> float:
    """A !!float of the YAML 1.2 core schema (.inf, -.inf, .nan in any of their cases)."""
    special = _SPECIAL_FLOATS.get(value.lower())
    return float(value) if special is None else special


def _max_bytes() -> int:
    text = os.environ.get(MAX_BYTES_ENV, "").strip()
    if not text:
        return DEFAULT_MAX_BYTES
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise ConfigError([Problem(Mark(MAX_BYTES_ENV, 1, 1), f"{MAX_BYTES_ENV} must be a "
                                   f"positive number of bytes, got {text!r}")])
    return value


# ---- positions ---------------------------------------------------------------------------
# The positions of a document are one flat table of ints beside its data (8 bytes a value,
# not a tree of Python objects: a 20,000-block graph's positions take 3 MB, not 25). A
# position is line << 32 | column (0-based). A value is referred to by its position (a
# scalar) or by CONTAINER | i, where table[i] is the collection's position, table[i + 1] its
# length n, then, in the order of its data, n (key position, value reference) pairs for a
# mapping or n value references for a sequence. An alias refers to its anchor's value.

_CONTAINER = 1 << 63
_INDEX = _CONTAINER - 1
_INDEXED = 16
"""A mapping longer than this gets a key → index dict when first looked into."""


def _pos(mark) -> int:
    return mark.line << 32 | mark.column


@dataclass
class Doc:
    path: str
    data: object
    positions: int | None = None
    """The reference of the root value (see above)."""
    table: array | None = field(default=None, repr=False, compare=False)
    _indices: dict = field(default_factory=dict, repr=False, compare=False)

    def _position(self, ref: int) -> int:
        return self.table[ref & _INDEX] if ref & _CONTAINER else ref

    def _index(self, data: dict, base: int, part) -> int | None:
        """The index of key `part` in the mapping `data` (written at `base`), or None."""
        if not isinstance(part, (str, int)) or part not in data:
            return None
        if len(data) <= _INDEXED:
            for i, key in enumerate(data):
                if key == part:
                    return i
        indices = self._indices.get(base)
        if indices is None:
            indices = self._indices[base] = {key: i for i, key in enumerate(data)}
        return indices.get(part)

    def _at(self, path: KeyPath):
        """(position of the deepest written value on `path`, the position of the key of the
        last part when all of `path` was written (else None), the rest of the path)."""
        ref = self.positions
        if ref is None:
            return None, None, tuple(path)
        table, data = self.table, self.data
        pos = self._position(ref)
        key = None
        path = tuple(path)
        for i, part in enumerate(path):
            base = ref & _INDEX
            if not ref & _CONTAINER or not isinstance(data, (dict, list)) or \
                    table[base + 1] != len(data):
                return pos, None, path[i:]
            if isinstance(data, dict):
                index = self._index(data, base, part)
                if index is None:
                    return pos, None, path[i:]
                key, ref = table[base + 2 + 2 * index], table[base + 3 + 2 * index]
            else:
                if not isinstance(part, int) or not 0 <= part < len(data):
                    return pos, None, path[i:]
                key, ref = None, table[base + 2 + part]
            data = data[part]
            pos = self._position(ref)
        return pos, key, ()

    def _mark(self, pos) -> Mark:
        if pos is None:
            return Mark(self.path, 1, 1)
        return Mark(self.path, (pos >> 32) + 1, (pos & 0xFFFFFFFF) + 1)

    def mark(self, path: KeyPath) -> Mark:
        """Where the value at `path` (or its nearest written ancestor) starts."""
        return self._mark(self._at(path)[0])

    def key_mark(self, path: KeyPath) -> Mark:
        """Where the key of `path` was written (falls back to the value's mark)."""
        pos, key, rest = self._at(path)
        return self._mark(key if key is not None and not rest else pos)


# ---- composing -----------------------------------------------------------------------------

class _Stop(Exception):
    """A problem after which the rest of the file is not read (a limit, a recursive alias)."""

    def __init__(self, mark, message: str):
        super().__init__(message)
        self.pos, self.message = _pos(mark), message


_OPEN = object()            # an anchor whose collection is being composed
_MERGE = object()           # the pending key is `<<`
_DISCARD = object()         # the pending key was not a plain value: drop its value
_KEY = object()             # a collection is being read as a key


def _short(tag: str) -> str:
    return "!!" + tag[len(CORE):] if tag.startswith(CORE) else tag


def _copy(value):
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value


def _scalar(event, problems: list):
    value, tag = event.value, event.tag
    if tag is None:
        if not event.implicit[0]:
            return value                        # quoted: a string
        for resolved, regexp in _RESOLVERS.get(value[:1] or "", ()) or ():
            if regexp.match(value):
                tag = resolved
                break
        else:
            return value
    if tag == STR or tag == "!":
        return value
    if tag == NULL:
        if value in _NULLS:
            return None
    elif tag == BOOL:
        if _BOOL_RE.match(value):
            return value[0] in "tT"
    elif tag == INT or tag == FLOAT:
        try:                     # the core schema's forms only (Python's int() takes 1_000)
            if (_INT_RE if tag == INT else _FLOAT_RE).match(value):
                return _core_int(value) if tag == INT else _core_float(value)
        except (ValueError, OverflowError):
            pass
    else:
        problems.append((_pos(event.start_mark), _unknown_tag(tag)))
        return value
    problems.append((_pos(event.start_mark), f"{value!r} is not a valid {_short(tag)}"))
    return value


def _unknown_tag(tag: str) -> str:
    return f"unknown tag '{_short(tag)}': only the YAML core tags are allowed ({CORE_TAGS})"


class _Frame:
    __slots__ = ("seq", "value", "slots", "anchor", "key", "key_pos", "merges",
                 "size", "pos", "start")

    def __init__(self, event, seq: bool):
        self.seq = seq
        self.value = [] if seq else {}
        self.slots = []            # (key position,) value reference of each item, in order
        self.anchor = event.anchor
        self.key = None            # mapping: the key whose value comes next (None: a key comes)
        self.key_pos = None
        self.merges = None
        self.size = 1
        self.pos = _pos(event.start_mark)
        self.start = event.start_mark


def _compose(parser, max_depth: int, max_alias_values: int, problems: list):
    """The single document of `parser`'s event stream → (data, root reference, table)."""
    get = parser.get_event
    get()                                       # StreamStart
    event = get()
    if isinstance(event, StreamEndEvent):
        return None, None, None
    table = array("Q")
    anchors: dict = {}
    stack: list[_Frame] = []
    aliased = 0
    root = None
    names: dict[str, str] = {}
    while True:
        event = get()
        top = stack[-1] if stack else None
        kind = type(event)
        if kind is DocumentEndEvent:
            break
        # a key of a mapping
        if top is not None and not top.seq and top.key is None and \
                kind is not MappingEndEvent:
            top.key_pos = _pos(event.start_mark)
            if kind is ScalarEvent:
                if event.value == "<<" and event.tag is None and event.implicit[0]:
                    top.key = _MERGE
                else:
                    top.key = names.setdefault(event.value, event.value)   # one copy of each
                if event.anchor is not None:
                    anchors[event.anchor] = (event.value, top.key_pos, 1, event.value)
                continue
            problems.append((top.key_pos, "a mapping key must be a plain value"))
            if kind is AliasEvent:
                entry = anchors.get(event.anchor)
                if entry is None:
                    raise _Stop(event.start_mark, f"undefined alias '*{event.anchor}'")
                if entry is not _OPEN and entry[3] is not None:
                    problems.pop()
                    top.key = entry[3]
                else:
                    top.key = _DISCARD
                continue
            top.key = _KEY               # a collection as a key: read it, then drop its value
        # a value
        if kind is ScalarEvent:
            value, positions, size = _scalar(event, problems), _pos(event.start_mark), 1
            if event.anchor is not None:
                anchors[event.anchor] = (value, positions, 1, event.value)
        elif kind is MappingStartEvent or kind is SequenceStartEvent:
            if len(stack) >= max_depth:
                raise _Stop(event.start_mark, f"collections nested more than {max_depth} deep")
            frame = _Frame(event, kind is SequenceStartEvent)
            tag = event.tag
            if tag is not None and tag != "!" and tag != (SEQ if frame.seq else MAP):
                problems.append((frame.pos, _unknown_tag(tag) if tag not in (SEQ, MAP) else
                                 f"tag '{_short(tag)}' on a {'sequence' if frame.seq else 'mapping'}"))
            if frame.anchor is not None:
                anchors[frame.anchor] = _OPEN
            stack.append(frame)
            continue
        elif kind is MappingEndEvent or kind is SequenceEndEvent:
            frame = stack.pop()
            top = stack[-1] if stack else None
            if top is not None and top.key is _KEY:
                top.key = _DISCARD
                continue
            if frame.merges:
                _merge(frame, table, problems)
            value, size = frame.value, frame.size
            positions = _CONTAINER | len(table)
            table.append(frame.pos)
            table.append(len(value))
            table.extend(frame.slots)
            if frame.anchor is not None:
                anchors[frame.anchor] = (value, positions, size, None)
        elif kind is AliasEvent:
            name = event.anchor
            entry = anchors.get(name)
            if entry is None:
                raise _Stop(event.start_mark, f"undefined alias '*{name}'")
            if entry is _OPEN:
                raise _Stop(event.start_mark, f"alias '*{name}' is inside the collection "
                                              f"'&{name}' it names (a recursive structure)")
            value, positions, size, _ = entry
            aliased += size
            if aliased > max_alias_values:
                raise _Stop(event.start_mark,
                            f"alias '*{name}' ({size:,} values) brings what aliases add to "
                            f"this file to {aliased:,} values, more than the "
                            f"{max_alias_values:,} allowed (an alias bomb?)")
            if positions & _CONTAINER:
                value = _copy(value)
        else:                                    # pragma: no cover - nothing else in a document
            raise _Stop(event.start_mark, f"unexpected {kind.__name__}")
        # attach the value to its parent
        if top is None:
            root = (value, positions, table)
            continue
        top.size += size
        if top.seq:
            top.value.append(value)
            top.slots.append(positions)
            continue
        key, top.key = top.key, None
        if key is _DISCARD:
            continue
        if key is _MERGE:
            if top.merges is None:
                top.merges = []
            top.merges.append((value, positions, top.key_pos))
            continue
        if key in top.value:
            first = top.slots[2 * list(top.value).index(key)]
            problems.append((top.key_pos, f"duplicate key '{key}' (first given at line "
                                          f"{(first >> 32) + 1})"))
            continue
        top.value[key] = value
        top.slots.append(top.key_pos)
        top.slots.append(positions)
    event = get()
    if not isinstance(event, StreamEndEvent):
        raise _Stop(event.start_mark, "a second YAML document ('---'): a file holds one document")
    return root


def _merge(frame: _Frame, table: array, problems: list) -> None:
    """`<<: *defaults` / `<<: [*a, *b]`: the keys the mapping does not give itself."""
    sources = []
    for value, positions, key_pos in frame.merges:
        base = positions & _INDEX
        if isinstance(value, dict):
            sources.append((value, table[base + 2:base + 2 + 2 * len(value)]))
        elif isinstance(value, list) and all(isinstance(v, dict) for v in value):
            for i, item in enumerate(value):
                inner = table[base + 2 + i] & _INDEX
                sources.append((item, table[inner + 2:inner + 2 + 2 * len(item)]))
        else:
            problems.append((key_pos, "a merge key '<<' takes a mapping or a list of mappings "
                                      "(e.g. '<<: *defaults')"))
    value, slots = {}, {}
    for source, pairs in sources:
        for i, (key, item) in enumerate(source.items()):
            if key not in value:
                value[key], slots[key] = item, (pairs[2 * i], pairs[2 * i + 1])
    for i, (key, item) in enumerate(frame.value.items()):
        value[key], slots[key] = item, (frame.slots[2 * i], frame.slots[2 * i + 1])
    frame.value = value
    frame.slots = [ref for key in value for ref in slots[key]]


# ---- reading -------------------------------------------------------------------------------

def parse(text: str, path: str, *, max_depth: int = MAX_DEPTH,
          max_alias_values: int = MAX_ALIAS_VALUES, max_bytes: int | None = None) -> Doc:
    """Parse YAML text; raise ConfigError with the position of every problem."""
    limit = _max_bytes() if max_bytes is None else max_bytes
    if len(text) > limit:
        raise ConfigError([Problem(Mark(path, 1, 1), _too_big(len(text), limit))])
    problems: list = []
    enabled = gc.isenabled()
    gc.disable()                # the composed document is a tree: nothing for the GC to find
    try:
        try:
            result = _compose(_CParser(text) if HAVE_LIBYAML else Loader(text),
                              max_depth, max_alias_values, problems)
        except yaml.YAMLError as error:
            raise ConfigError([_syntax_problem(text, path, error, max_depth,
                                               max_alias_values)]) from None
        except _Stop as stop:
            raise ConfigError([Problem(Doc(path, None)._mark(stop.pos), stop.message)]) from None
        except UnicodeError as error:     # text that is not Unicode (a lone surrogate)
            raise ConfigError([Problem(Mark(path, 1, 1), f"not valid text: {error}")]) from None
    finally:
        if enabled:
            gc.enable()
    doc = Doc(path, *(result or (None, None, None)))
    if problems:
        raise ConfigError([Problem(doc._mark(pos), message) for pos, message in problems])
    return doc


def _syntax_problem(text: str, path: str, error: yaml.YAMLError, max_depth: int,
                    max_alias_values: int) -> Problem:
    """A parser's error as a Problem; libyaml's is parsed again by PyYAML, whose messages
    say what was expected and what was found."""
    from_c = HAVE_LIBYAML
    if from_c and len(text) <= _PYTHON_RETRY_BYTES:
        try:
            _compose(Loader(text), max_depth, max_alias_values, [])
        except yaml.YAMLError as python_error:
            error, from_c = python_error, False
        except _Stop as stop:       # our own cap, before libyaml's (0.2.6 stops at depth 1000)
            return Problem(Doc(path, None)._mark(stop.pos), stop.message)
        except RecursionError:
            pass
    if isinstance(error, yaml.reader.ReaderError):
        offset = error.position
        if from_c:                              # libyaml counts bytes of UTF-8
            offset = len(text.encode("utf-8")[:offset].decode("utf-8", "ignore"))
        line = text.count("\n", 0, offset)
        col = offset - (text.rfind("\n", 0, offset) + 1)
        code = error.character if isinstance(error.character, int) else None
        character = f"#x{code:04x}" if code is not None else repr(error.character)
        hint = f" (write it as \"\\x{code:02x}\" in a double-quoted string)" \
            if code is not None and code < 0x100 and error.encoding in (None, "unicode") else ""
        return Problem(Mark(path, line + 1, col + 1),
                       f"YAML syntax error: unacceptable character {character}: "
                       f"control characters are not allowed" + hint)
    if isinstance(error, yaml.MarkedYAMLError):
        where = error.problem_mark or error.context_mark
        mark = Mark(path, where.line + 1, where.column + 1) if where else Mark(path, 1, 1)
        message = error.problem or "invalid YAML"
        if error.context and error.context_mark is not None:
            message += f" ({error.context} at line {error.context_mark.line + 1})"
        return Problem(mark, f"YAML syntax error: {message}")
    return Problem(Mark(path, 1, 1), f"YAML syntax error: {error}")


def _too_big(size: int, limit: int) -> str:
    return (f"file too large: more than {limit:,} bytes (the limit for a YAML file; set "
            f"{MAX_BYTES_ENV} to change it)" if size > limit else "")


_IN_PLACE: contextvars.ContextVar[dict | None] = contextvars.ContextVar("in_place", default=None)


@contextlib.contextmanager
def texts_in_place(texts: dict[str, str]):
    """Within it (in this thread), `read` parses `texts[path]` (absolute paths) instead of
    the file: a graph loaded as it would be with some of its files edited, before they
    are (blockflow.tunefiles.save)."""
    token = _IN_PLACE.set({os.path.abspath(path): text for path, text in texts.items()})
    try:
        yield
    finally:
        _IN_PLACE.reset(token)


def readable(path: str | Path) -> bool:
    """Does `read(path)` find a text: a file there, or one held `texts_in_place`?"""
    in_place = _IN_PLACE.get()
    return bool(in_place and os.path.abspath(path) in in_place) or os.path.isfile(path)


def read(path: str | Path, *, max_bytes: int | None = None, max_depth: int = MAX_DEPTH,
         max_alias_values: int = MAX_ALIAS_VALUES) -> Doc:
    """Read and parse a YAML file; every problem is a ConfigError at FILE:LINE:COL."""
    path = str(path)
    limit = _max_bytes() if max_bytes is None else max_bytes
    in_place = _IN_PLACE.get()
    if in_place and os.path.abspath(path) in in_place:
        return parse(in_place[os.path.abspath(path)], path, max_depth=max_depth,
                     max_alias_values=max_alias_values, max_bytes=limit)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(limit + 1)
    except FileNotFoundError:
        raise ConfigError([Problem(Mark(path, 1, 1), "file not found")]) from None
    except OSError as error:
        raise ConfigError([Problem(Mark(path, 1, 1), f"cannot read file: {error}")]) from None
    if len(raw) > limit:
        raise ConfigError([Problem(Mark(path, 1, 1), _too_big(len(raw), limit))])
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        line = raw.count(b"\n", 0, error.start)
        col = error.start - (raw.rfind(b"\n", 0, error.start) + 1)
        raise ConfigError([Problem(Mark(path, line + 1, col + 1),
                                   f"cannot read file: not UTF-8 text ({error.reason})")]) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    return parse(text, path, max_depth=max_depth, max_alias_values=max_alias_values,
                 max_bytes=limit)
