"""Configuration errors that say what and where: `PATH:LINE:COL: message`."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from collections.abc import Iterable


@dataclass(frozen=True, order=True)
class Mark:
    """A position in a YAML file; line and column are 1-based."""

    path: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.path}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Problem:
    mark: Mark
    message: str

    def __str__(self) -> str:
        return f"{self.mark}: {self.message}"


class ConfigError(Exception):
    """One or more problems in a graph or safety file, all reported at once."""

    def __init__(self, problems: Iterable[Problem]):
        self.problems = sorted(set(problems), key=lambda p: (p.mark, p.message))
        super().__init__("\n".join(str(p) for p in self.problems))


class Problems:
    """Collects problems while a file is checked; `raise_if_any()` at the end of a stage."""

    def __init__(self):
        self.items: list[Problem] = []

    def add(self, mark: Mark, message: str) -> None:
        self.items.append(Problem(mark, message))

    def extend(self, error: ConfigError) -> None:
        self.items.extend(error.problems)

    def __bool__(self) -> bool:
        return bool(self.items)

    def raise_if_any(self) -> None:
        if self.items:
            raise ConfigError(self.items)


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """` (did you mean 'x'?)` for the closest choice, or ``."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def no_output(block: str, kind: str, port: str, outputs: list[str]) -> str:
    """`block 'b' (kind) has no output 'p' (did you mean ...); outputs: ...`."""
    return (f"block '{block}' ({kind}) has no output '{port}'{did_you_mean(port, outputs)}; "
            f"outputs: {', '.join(outputs) or 'none'}")
