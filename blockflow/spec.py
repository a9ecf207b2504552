"""The YAML format as pydantic models, and pydantic errors mapped back to file:line:col."""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from pydantic import (BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError,
                      field_validator, model_validator)
from pydantic.dataclasses import dataclass

from .errors import Mark, Problem, did_you_mean
from .units import Duration, Period
from .yamlfile import Doc


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class DomainSpec(Strict):
    """A time domain: blocks in it run once per period."""

    period: Period = Field(description="tick period, e.g. 1ms, 2.5ms, 400Hz")
    priority: int | None = Field(None, ge=1, le=99,
                                 description="SCHED_FIFO priority on the wall clock (Linux)")
    cpu: int | None = Field(None, ge=0, description="pin the domain's thread to this CPU")
    default: bool = Field(False, description="blocks without 'domain:' run here (at most one "
                          "domain; with a single domain it is the default anyway)")
    compile: bool | None = Field(None, description="run the blocks that have kernels as "
                                 "compiled machine code (numba, the [fast] extra; "
                                 "blockflow.compiler); false: not even with --compile")

    @field_validator("period")
    @classmethod
    def _positive(cls, value: float) -> float:
        if value <= 0:
            raise ValueError("period must be positive")
        return value


@dataclass(slots=True, config=ConfigDict(extra="forbid", allow_inf_nan=False))
class BlockSpec:
    """One block as written. A pydantic dataclass with slots, not a model: a graph has
    thousands (a model instance costs ~4x the memory and twice the time to build)."""

    type: str
    domain: str | None = None
    description: str = ""
    params: dict[str, Any] = Field(default_factory=dict)
    inputs: dict[str, str] = Field(default_factory=dict)
    file: str | None = Field(None, description="subsystem: the YAML file to include")


class RunSpec(Strict):
    duration: Duration | None = Field(None, gt=0)
    clock: Literal["sim", "wall"] = "sim"


class RecordEntry(Strict):
    """A recorded signal with its decimation."""

    signal: str = Field(description="the output 'block.port'")
    every: int = Field(1, ge=1, description="record every N-th tick of its domain")


def by_shape(other, mapping):
    """`other | mapping`, the alternative taken by the value's shape (a mapping or not): a
    bad value gets that alternative's errors only (not also "should be a valid list")."""
    return Annotated[Annotated[other, Tag("other")] | Annotated[mapping, Tag("mapping")],
                     Discriminator(lambda value: "mapping" if isinstance(value, dict) else "other")]


class RecordSpec(Strict):
    """The `record:` section as a mapping: the file, how often it is flushed, the signals."""

    file: str | None = Field(None, description="the recording (.mcap), relative to the "
                                               "current directory; `-o` overrides it")
    flush: Duration = Field(1.0, gt=0, description="write a chunk at least this often")
    stamps: bool = Field(False, description="keep each signal's timestamp too (the time its "
                                            "data was taken; costs the tick about as much "
                                            "as the values)")
    signals: list[by_shape(str, RecordEntry)] = Field(default_factory=list)

    @field_validator("file")
    @classmethod
    def _known_format(cls, file):
        if file is not None:
            from .record import file_format
            file_format(file)                     # ValueError: the formats there are
        return file


class PlotGroup(Strict):
    """One subplot of a figure: signals over time (setpoints dashed), or paths in the plane.
    A signal is 'block.port' (every component), 'block.port[i]' or 'block.port.NAME'."""

    title: str = ""
    signals: list[str] = Field(default_factory=list, description="over time, solid")
    setpoints: list[str] = Field(default_factory=list, description="over time, dashed")
    paths: list[tuple[str, str]] = Field(default_factory=list,
                                         description="(x, y) signal pairs drawn in the plane")
    world: str | None = Field(None, description="a world file whose walls and boxes are "
                                                "drawn with the paths")

    @model_validator(mode="after")
    def _one_kind(self):
        over_time = bool(self.signals or self.setpoints)
        if over_time == bool(self.paths):
            raise ValueError("a plot group has signals/setpoints (over time) or paths (in the "
                             "plane), not both and not neither")
        if self.world is not None and not self.paths:
            raise ValueError("world: goes with paths")
        return self


class PlotSpec(Strict):
    """A figure: one subplot per group (`blockflow plot --figure NAME`, `run --plots DIR`)."""

    title: str = ""
    groups: list[PlotGroup] = Field(min_length=1)


class GraphSpec(Strict):
    blockflow: Literal[1] = Field(description="format version")
    name: str = ""
    description: str = ""
    params: dict[str, Any] = Field(default_factory=dict)
    domains: dict[str, DomainSpec] = Field(default_factory=dict)
    safety: str | None = None
    imports: list[str] = Field(default_factory=list,
                               description="Python modules or files (relative to this file) "
                               "whose @register blocks the graph uses")
    run: RunSpec = Field(default_factory=RunSpec)
    record: by_shape(list[by_shape(str, RecordEntry)], RecordSpec) = Field(
        default_factory=list, description="signals 'block.port' recorded every tick (or "
                                          "{signal, every}), or {file, flush, signals}")
    blocks: dict[str, BlockSpec] = Field(default_factory=dict)
    inputs: list[str] = Field(default_factory=list,
                              description="subsystem: exposed inputs, used inside as 'in.NAME'")
    outputs: dict[str, str] = Field(default_factory=dict,
                                    description="subsystem: exposed outputs NAME: block.port")
    plots: dict[str, PlotSpec] = Field(default_factory=dict,
                                       description="the graph's standard figures by name")


    def recorded(self) -> list[tuple[str, int, tuple]]:
        """(signal, every, key path in the file) of every entry of `record:`."""
        spec = self.record
        entries, base = (spec.signals, ("record", "signals")) if isinstance(spec, RecordSpec) \
            else (spec, ("record",))
        return [(e, 1, base + (i,)) if isinstance(e, str) else (e.signal, e.every, base + (i, "signal"))
                for i, e in enumerate(entries)]


def validate(model: type[BaseModel], data: Any, doc: Doc, base: tuple = (),
             context: str = "", origin=None) -> tuple[BaseModel | None, list[Problem]]:
    """Validate `data` (found at key path `base` in `doc`); problems carry file:line:col.
    `origin(loc)`, if given, says where the value at `loc` was written when that is not
    where it is used (a `${name}`'s definition, a `--set` argument)."""
    try:
        return model.model_validate(data), []
    except ValidationError as error:
        return None, pydantic_problems(error, doc, base, context, model, origin, data)


_EXTRA = ("extra_forbidden", "unexpected_keyword_argument")
"""An unknown key (a model's, a pydantic dataclass's)."""


def pydantic_problems(error: ValidationError, doc: Doc, base: tuple = (),
                      context: str = "", model: type[BaseModel] | None = None,
                      origin=None, given: Any = None) -> list[Problem]:
    """One problem per bad value; the alternatives of a union are merged into one message.
    A bad value is placed where it was written (`origin`), with where it is used."""
    data = _at(doc.data, base)
    written_data = given if origin is not None else data   # its values, wherever written
    merged: dict[tuple, tuple[Mark, list[str]]] = {}
    for item in error.errors(include_url=False):
        loc = _written(written_data, tuple(item["loc"]), item["type"])
        path = base + loc
        where = ".".join(str(part) for part in loc)
        if item["type"] in _EXTRA:
            mark = doc.key_mark(path)
            message = f"unknown key '{loc[-1]}'"
            allowed = _fields(model, loc[:-1], written_data)
            if allowed:
                message += did_you_mean(str(loc[-1]), allowed)
                message += f"; allowed: {', '.join(allowed)}"
        elif item["type"] == "missing":
            mark = doc.mark(path[:-1])
            message = f"missing required '{where}'"
        else:
            mark = doc.mark(path)
            message = item["msg"]
            if not loc and origin is not None and isinstance(written_data, dict):
                message += _set_note(origin, written_data)     # a check of the whole params
        used = via = None
        if origin is not None and item["type"] != "missing":
            written, via = origin(loc, item["type"] in _EXTRA)
            if written != mark and (item["type"] not in _EXTRA or via or
                                    written.path.startswith("--set ")):
                mark, used = written, mark
        column = getattr(item.get("ctx", {}).get("error"), "column", None)
        if column is not None:               # an error inside a formula: at its character
            mark = _inside(mark, _at(written_data, loc), column)
        key = (mark, where if item["type"] not in (*_EXTRA, "missing") else message)
        if key in merged:
            if message not in merged[key][1]:
                merged[key][1].append(message)
        else:
            merged[key] = (mark, [message], loc, (used, via))
    problems = []
    for (mark, where), (_, messages, loc, (used, via)) in merged.items():
        text = "; or ".join(messages)
        if used is not None and messages[0].startswith("unknown key"):
            text += f" (used at {used})"
        if messages and not messages[0].startswith(("unknown key", "missing required")) and where:
            text = f"{where}: {text}"
            if used is None:
                text += _reference_note(_at(data, loc))
            elif via is not None:
                text += f" (the value of ${{{via}}}, used at {used})"
            else:
                text += f" (used at {used})"
        problems.append(Problem(mark, f"{context}{text}"))
    return problems


def _set_note(origin, data: dict) -> str:
    """` (with --set A=1, --set B=2)`: the `--set`s that gave values of `data`, for a check
    of them together (it has no one place to point at)."""
    given = [origin((key,), False)[0].path for key in data]
    sets = sorted({path for path in given if str(path).startswith("--set ")})
    return f" (with {', '.join(sets)})" if sets else ""


_WHOLE_REFERENCE = re.compile(r"^\s*\$\{\s*([^}]+?)\s*\}\s*$")


def _reference_note(raw) -> str:
    """` (the value of ${name})` when the bad value was written as a parameter reference, so
    the message says which parameter to fix (it may come from `--set` or a parent file)."""
    if isinstance(raw, str):
        match = _WHOLE_REFERENCE.match(raw)
        if match:
            return f" (the value of ${{{match.group(1)}}})"
    return ""


def _inside(mark: Mark, written, column: int) -> Mark:
    """The mark of character `column` (1-based) of the one-line string `written` at `mark`,
    plain or quoted as the file has it (else `mark`: an escape, a folded or a substituted
    value)."""
    import linecache
    line = linecache.getline(mark.path, mark.line)
    start = mark.col - 1
    quoted = int(line[start:start + 1] in ("'", '"'))
    if not isinstance(written, str) or not line[start + quoted:].startswith(written[:column]):
        return mark
    return Mark(mark.path, mark.line, mark.col + quoted + column - 1)


def _at(data, path: tuple):
    for part in path:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _written(data, loc: tuple, kind: str) -> tuple:
    """The part of a pydantic error location that exists in the file (drops union tags
    such as 'float' or 'list[float]'); a missing field keeps its name."""
    kept = []
    for part in loc:
        if isinstance(data, dict) and part in data:
            data = data[part]
            kept.append(part)
        elif isinstance(data, list) and isinstance(part, int) and 0 <= part < len(data):
            data = data[part]
            kept.append(part)
        elif kind == "missing" and part == loc[-1]:
            kept.append(part)
    return tuple(kept)


def _fields(model, loc, data=None) -> list[str]:
    """Field names allowed at `loc` inside `model` (for 'unknown key' messages); `data`,
    the value validated, picks the alternative of a union (a mapping: the model itself, not
    a list of them)."""
    if model is None:
        return []
    current = model
    for part in loc:
        data = data.get(part) if isinstance(data, dict) else \
            data[part] if isinstance(data, list) and isinstance(part, int) \
            and 0 <= part < len(data) else None
        field = _model_fields(current).get(part)
        if field is None:
            # inside a dict[str, Model] or a list of them: skip the key or index
            continue
        current = _model_in(field.annotation, data)
        if current is None:
            return []
    return list(_model_fields(current))


def _model_fields(model) -> dict:
    """The fields of a pydantic model or pydantic dataclass."""
    return getattr(model, "model_fields", None) or getattr(model, "__pydantic_fields__", {})


def _model_in(annotation, data=None):
    """The model an annotation holds (the first of a union; for a mapping `data`, one the
    union holds itself before one inside a list or dict)."""
    if _is_model(annotation):
        return annotation
    args = getattr(annotation, "__args__", ()) or ()
    if isinstance(data, dict):
        for arg in args:
            inner = getattr(arg, "__origin__", arg) if hasattr(arg, "__metadata__") else arg
            if _is_model(inner):
                return inner
    for arg in args:
        found = _model_in(arg, data)
        if found is not None:
            return found
    return None


def _is_model(annotation) -> bool:
    return isinstance(annotation, type) and (issubclass(annotation, BaseModel) or
                                             hasattr(annotation, "__pydantic_fields__"))
