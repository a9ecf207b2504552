"""What a sweep varies, and the runs it makes of it.

A value spec (`--vary PATH=SPEC`, or a sweep file's `vary:`):
  `a,b,c`        the values (each read as YAML, as `--set` reads its value)
  `a:b:n`        n values from a to b, evenly spaced (numpy.linspace)
  `log:a:b:n`    n values from a to b, evenly spaced in log (numpy.geomspace)
  `normal(mu,sigma)`, `uniform(a,b)`   Monte Carlo: one draw per sample (`--samples N`,
                 `--seed S`: numpy.random.default_rng(S), the paths drawn in order)
Runs: every combination of the cases (a sweep file's `cases:`, named override sets), the
listed values and the samples. A run's key is its overrides as canonical JSON: the same
values, the same key (resume).

A sweep file is YAML with one `sweep:` mapping (SweepFile); paths in it are relative to it.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..errors import ConfigError, Mark, Problem
from ..units import Seconds


@dataclass(frozen=True)
class Draw:
    """A Monte Carlo distribution: normal(a = mu, b = sigma) or uniform(a, b)."""

    kind: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator, n: int) -> list[float]:
        values = rng.normal(self.a, self.b, n) if self.kind == "normal" else \
            rng.uniform(self.a, self.b, n)
        return [float(v) for v in values]

    def __str__(self):
        return f"{self.kind}({self.a:g},{self.b:g})"


_DRAW = re.compile(r"^(normal|uniform)\(\s*([^,()]+?)\s*,\s*([^,()]+?)\s*\)$")


def parse_spec(text: str) -> list | Draw:
    """A value spec (see the module) → the list of values, or a Draw. ValueError when bad."""
    text = str(text).strip()
    match = _DRAW.match(text)
    if match:
        kind, a, b = match[1], _number(match[2], text), _number(match[3], text)
        if kind == "normal" and not b > 0:
            raise ValueError(f"{text}: sigma must be > 0")
        if kind == "uniform" and not b > a:
            raise ValueError(f"{text}: uniform(a,b) needs b > a")
        return Draw(kind, a, b)
    log = text.startswith("log:")
    parts = text[4:].split(":") if log else text.split(":")
    if log or (len(parts) == 3 and "," not in text and "{" not in text):
        if len(parts) != 3:
            raise ValueError(f"{text}: log:a:b:n has three parts after 'log:'")
        a, b = _number(parts[0], text), _number(parts[1], text)
        n = _count(parts[2], text)
        if log:
            if not (a > 0 and b > 0):
                raise ValueError(f"{text}: log:a:b:n needs a, b > 0")
            return [float(v) for v in np.geomspace(a, b, n)]
        return [float(v) for v in np.linspace(a, b, n)]
    from ..yamlfile import parse
    values = []
    for item in _split(text):
        _refuse_a_misspelt_form(item.strip(), text)
        try:
            values.append(parse(item, "--vary").data)
        except ConfigError:
            values.append(item)          # not YAML: the text itself (as --set takes it)
    if not values:
        raise ValueError("an empty value spec")
    return values


_NUMBERS_WITH_COLONS = re.compile(r"[-+]?[\d.][\d.eE+-]*(:[-+]?[\d.][\d.eE+-]*)+")


def _refuse_a_misspelt_form(item: str, spec: str) -> None:
    """A value that can only be a range or a draw written wrong (`1:2`, `normal(0.5)`) is
    refused here, not taken as text that every run then refuses."""
    where = spec if item == spec else f"{spec}: {item!r}"
    if _NUMBERS_WITH_COLONS.fullmatch(item):
        raise ValueError(f"{where}: a range is a:b:n (from, to, how many) or log:a:b:n")
    if re.match(r"(normal|uniform)\s*\(", item):
        raise ValueError(f"{where}: a draw is normal(mu,sigma) or uniform(a,b), two numbers")


def _number(text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{spec}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{spec}: {text.strip()!r} is not finite")
    return value


def _count(text: str, spec: str) -> int:
    if not text.strip().isdigit() or int(text) < 1:
        raise ValueError(f"{spec}: the count {text.strip()!r} must be a whole number >= 1")
    return int(text)


def _split(text: str) -> list[str]:
    """Split at the commas outside brackets and braces (`{f0: 1, D: 2},{f0: 3}` is two)."""
    items, depth, start = [], 0, 0
    for i, char in enumerate(text):
        depth += char in "[{("
        depth -= char in "]})"
        if char == "," and depth == 0:
            items.append(text[start:i].strip())
            start = i + 1
    items.append(text[start:].strip())
    return [item for item in items if item]


# ---- a sweep file --------------------------------------------------------------------------

class PlotSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    metric: str | None = Field(None, description="the metric to map (default: "
                               "scenario.rms_tip_error_m, else the first float metric)")
    marks: dict[str, dict[str, float]] = Field({}, description="label: {path: value}, "
                                               "points drawn on a heat map")


class SweepFile(BaseModel):
    """The `sweep:` mapping of a sweep file."""

    model_config = ConfigDict(extra="forbid")
    graph: str = Field(description="the graph file, relative to the sweep file")
    vary: dict[str, str | float | int | list] = Field({}, description="path: value spec "
                                                      "(a string), a value, or a list")
    cases: dict[str, dict[str, Any]] = Field({}, description="name: {path: value}, override "
                                             "sets crossed with `vary` ({}: as the graph is)")
    samples: int = Field(1, ge=1, le=1_000_000, description="Monte Carlo samples")
    seed: int = Field(0, ge=0, description="Monte Carlo seed")
    duration: Seconds | None = Field(None, gt=0, description="each run's length [s]")
    metrics: list[str] = Field([], description="the metric columns ([]: every one)")
    plot: PlotSpec = PlotSpec()


def read_sweep_file(path: str) -> SweepFile | None:
    """A sweep file's `sweep:` (ConfigError at FILE:LINE:COL when bad); None when `path`
    is not a sweep file (no top-level `sweep:`: a graph file)."""
    from ..spec import validate
    from ..yamlfile import read

    doc = read(path)
    if not isinstance(doc.data, dict) or "sweep" not in doc.data:
        return None
    extra = [k for k in doc.data if k != "sweep"]
    if extra:
        raise ConfigError([Problem(doc.key_mark((extra[0],)), f"unknown key '{extra[0]}': a "
                                   f"sweep file holds one 'sweep:' mapping")])
    spec, problems = validate(SweepFile, doc.data["sweep"], doc, ("sweep",))
    if problems:
        raise ConfigError(problems)
    spec.graph = os.path.normpath(os.path.join(os.path.dirname(path), spec.graph))
    return spec


# ---- the runs --------------------------------------------------------------------------------

@dataclass
class Plan:
    """The runs of a sweep: each a dict of overrides (path → value) and its case."""

    graph: str
    vary: dict[str, list | Draw]
    cases: dict[str, dict[str, Any]] = field(default_factory=dict)
    samples: int = 1
    seed: int = 0
    marks: dict = field(default_factory=dict)
    """Where a sweep file wrote a varied path (key: the path) or a case's value (key:
    (case, path)); the paths not in it are `--vary` arguments."""
    runs: list[dict] = field(init=False)
    """Each run: {"case": name or "", "sample": i, "overrides": {path: value}}."""

    def __post_init__(self):
        for outer in self.vary:
            for inner in self.vary:
                if inner.startswith(outer + "."):
                    raise ValueError(f"--vary {inner} is inside --vary {outer}: each run "
                                     f"would set {inner} twice; vary one of them")
        self._refuse_cases_setting_varied_paths()
        draws = {p: s for p, s in self.vary.items() if isinstance(s, Draw)}
        if self.samples > 1 and not draws:
            raise ValueError("--samples is for Monte Carlo: vary a path with normal(mu,sigma) "
                             "or uniform(a,b)")
        grid = {p: s for p, s in self.vary.items() if not isinstance(s, Draw)}
        rng = np.random.default_rng(self.seed)
        drawn = {p: d.sample(rng, self.samples) for p, d in draws.items()}
        cases = self.cases or {"": {}}
        self.runs = []
        for case, base in cases.items():
            for combo in itertools.product(*grid.values()):
                for i in range(self.samples):
                    values = dict(zip(grid, combo)) | {p: v[i] for p, v in drawn.items()}
                    self.runs.append({"case": case, "sample": i if draws else 0,
                                      "overrides": {**base, **values}})

    def _refuse_cases_setting_varied_paths(self) -> None:
        """A case and `vary` setting the same value (one path, or one inside the other) would
        leave each run of the case to whichever is applied last: every such pair refused, at
        the case's line in the sweep file (ConfigError), or ValueError without one."""
        placed, unplaced = [], []
        for case, values in self.cases.items():
            for path in values:
                for varied in (v for v in self.vary if _overlap(v, path)):
                    message = (f"case '{case}' sets {path} and the sweep varies {varied}: "
                               f"set it in the case or vary it, not both")
                    mark = self.marks.get((case, path))
                    (unplaced if mark is None else placed).append((mark, message))
        if placed:
            raise ConfigError([Problem(mark, message) for mark, message in placed])
        if unplaced:
            raise ValueError("; ".join(message for _, message in unplaced))

    def written(self, run: dict) -> dict[str, Mark]:
        """Where the sweep file wrote each of the run's overrides (not: a `--vary`)."""
        marks = {p: self.marks.get(p if p in self.vary else (run["case"], p))
                 for p in run["overrides"]}
        return {p: mark for p, mark in marks.items() if mark is not None}

    @property
    def monte_carlo(self) -> bool:
        return any(isinstance(s, Draw) for s in self.vary.values())

    @property
    def names(self) -> list[str]:
        """The varied paths, in order."""
        return list(self.vary)

    def scale(self, name: str) -> str:
        """'log' for a path spaced evenly in log, else 'linear' (for the plot's axes)."""
        return spacing(self.vary.get(name))


def spacing(values) -> str:
    """'log' for more than two floats > 0 spaced evenly in log (log:a:b:n), else 'linear'."""
    if isinstance(values, list) and len(values) > 2 and all(
            isinstance(v, float) and v > 0 for v in values):
        ratios = [b / a for a, b in zip(values, values[1:])]
        steps = [b - a for a, b in zip(values, values[1:])]
        if max(ratios) - min(ratios) < 1e-9 * max(ratios) and \
                max(steps) - min(steps) > 1e-9 * max(abs(s) for s in steps):
            return "log"
    return "linear"


def _overlap(a: str, b: str) -> bool:
    """Do the override paths a and b set the same value (equal, or one inside the other)?"""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def run_key(run: dict) -> str:
    """The run's identity: its case and overrides as canonical JSON (resume)."""
    return json.dumps({"case": run["case"], "sample": run["sample"],
                       "overrides": run["overrides"]}, sort_keys=True)


def parse_vary(pairs: list[str]) -> dict[str, list | Draw]:
    """`--vary PATH=SPEC` arguments → {path: values or Draw}; ValueError when bad."""
    vary, given = {}, {}
    for pair in pairs or ():
        path, sep, spec = pair.partition("=")
        if not sep or not path.strip():
            raise ValueError(f"--vary expects PATH=SPEC, got {pair!r}")
        path = path.strip()
        if path in given:
            raise ValueError(f"--vary {path} is given twice ({given[path]!r} and {pair!r}): "
                             f"give all its values in one --vary")
        given[path] = pair
        try:
            vary[path] = parse_spec(spec)
        except ValueError as error:
            raise ValueError(f"--vary {path}: {error}") from None
    return vary


def file_vary(spec: SweepFile, path: str) -> dict[str, list | Draw]:
    """A sweep file's `vary:` → {path: values or Draw} (ConfigError at the value)."""
    from ..yamlfile import read

    vary, problems = {}, []
    for name, value in spec.vary.items():
        try:
            vary[name] = ([*value] if isinstance(value, list) else
                          parse_spec(value) if isinstance(value, str) else [value])
        except ValueError as error:
            problems.append(Problem(read(path).mark(("sweep", "vary", name)), str(error)))
    if problems:
        raise ConfigError(problems)
    return vary


def file_marks(spec: SweepFile, path: str) -> dict:
    """Where the sweep file at `path` writes its varied paths and its cases' values (the keys
    of Plan.marks)."""
    from ..yamlfile import read

    doc = read(path)
    marks = {name: doc.key_mark(("sweep", "vary", name)) for name in spec.vary}
    for case, values in spec.cases.items():
        marks.update({(case, name): doc.key_mark(("sweep", "cases", case, name))
                      for name in values})
    return marks


def as_written(error: ConfigError, overrides: dict, marks: dict[str, Mark]) -> ConfigError:
    """`error` (of a graph loaded with `overrides`) with the problems that the loader placed in
    an override's `--set PATH=VALUE` placed where the sweep got the value: the sweep file's
    line (`marks[path]`), else its `--vary PATH=VALUE`."""
    from ..load import overrides_from

    by_label = {o.name_mark().path: o for o in overrides_from(overrides)}
    problems = []
    for problem in error.problems:
        override = by_label.get(problem.mark.path)
        mark = problem.mark
        if override is not None:
            mark = marks.get(override.name) or Mark(
                "--vary" + mark.path.removeprefix("--set"), mark.line, mark.col)
        problems.append(Problem(mark, problem.message))
    return ConfigError(problems)
