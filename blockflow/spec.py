"""The YAML format as pydantic models, and pydantic errors mapped back to file:line:col."""

from __future__ import annotations

import re
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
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


class GraphSpec(Strict):
    blockflow: Literal[1] = Field(description="format version")
    name: str = ""
    description: str = ""
    params: dict[str, Any] = Field(default_factory=dict)
    domains: dict[str, DomainSpec] = Field(default_factory=dict)
    safety: str | None = None
    run: RunSpec = Field(default_factory=RunSpec)
    record: list[str] = Field(default_factory=list,
                              description="signals 'block.port' recorded every tick")
    blocks: dict[str, BlockSpec] = Field(default_factory=dict)
    inputs: list[str] = Field(default_factory=list,
                              description="subsystem: exposed inputs, used inside as 'in.NAME'")
    outputs: dict[str, str] = Field(default_factory=dict,
                                    description="subsystem: exposed outputs NAME: block.port")


def validate(model: type[BaseModel], data: Any, doc: Doc, base: tuple = (),
             context: str = "") -> tuple[BaseModel | None, list[Problem]]:
    """Validate `data` (found at key path `base` in `doc`); problems carry file:line:col."""
    try:
        return model.model_validate(data), []
    except ValidationError as error:
        return None, pydantic_problems(error, doc, base, context, model)


_EXTRA = ("extra_forbidden", "unexpected_keyword_argument")
"""An unknown key (a model's, a pydantic dataclass's)."""


def pydantic_problems(error: ValidationError, doc: Doc, base: tuple = (),
                      context: str = "", model: type[BaseModel] | None = None) -> list[Problem]:
    """One problem per bad value; the alternatives of a union are merged into one message."""
    data = _at(doc.data, base)
    merged: dict[tuple, tuple[Mark, list[str]]] = {}
    for item in error.errors(include_url=False):
        loc = _written(data, tuple(item["loc"]), item["type"])
        path = base + loc
        where = ".".join(str(part) for part in loc)
        if item["type"] in _EXTRA:
            mark = doc.key_mark(path)
            message = f"unknown key '{loc[-1]}'"
            allowed = _fields(model, loc[:-1])
            if allowed:
                message += did_you_mean(str(loc[-1]), allowed)
                message += f"; allowed: {', '.join(allowed)}"
        elif item["type"] == "missing":
            mark = doc.mark(path[:-1])
            message = f"missing required '{where}'"
        else:
            mark = doc.mark(path)
            message = item["msg"]
        key = (mark, where if item["type"] not in (*_EXTRA, "missing") else message)
        if key in merged:
            if message not in merged[key][1]:
                merged[key][1].append(message)
        else:
            merged[key] = (mark, [message], loc)
    problems = []
    for (mark, where), (_, messages, loc) in merged.items():
        text = "; or ".join(messages)
        if messages and not messages[0].startswith(("unknown key", "missing required")) and where:
            text = f"{where}: {text}"
            text += _reference_note(_at(data, loc))
        problems.append(Problem(mark, f"{context}{text}"))
    return problems


_WHOLE_REFERENCE = re.compile(r"^\s*\$\{\s*([^}]+?)\s*\}\s*$")


def _reference_note(raw) -> str:
    """` (the value of ${name})` when the bad value was written as a parameter reference, so
    the message says which parameter to fix (it may come from `--set` or a parent file)."""
    if isinstance(raw, str):
        match = _WHOLE_REFERENCE.match(raw)
        if match:
            return f" (the value of ${{{match.group(1)}}})"
    return ""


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


def _fields(model, loc) -> list[str]:
    """Field names allowed at `loc` inside `model` (for 'unknown key' messages)."""
    if model is None:
        return []
    current = model
    for part in loc:
        field = _model_fields(current).get(part)
        if field is None:
            # inside a dict[str, Model]: skip the key
            continue
        annotation = field.annotation
        current = _model_in(annotation)
        if current is None:
            return []
    return list(_model_fields(current))


def _model_fields(model) -> dict:
    """The fields of a pydantic model or pydantic dataclass."""
    return getattr(model, "model_fields", None) or getattr(model, "__pydantic_fields__", {})


def _model_in(annotation):
    if isinstance(annotation, type) and (issubclass(annotation, BaseModel) or
                                         hasattr(annotation, "__pydantic_fields__")):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _model_in(arg)
        if found is not None:
            return found
    return None
