"""What a block needs from the graph it is in, declared by the block and checked by
`blockflow validate` (so that a run does not find it out at its first tick).

A block class declares its needs for given params with `Block.needs(params)`, a list of:

- `Safety(why)`: the graph has a safety system (`safety:`), e.g. an operator panel whose
  script types operator commands;
- `DomainNamed(name, why)`: the graph declares the time domain `name`;
- `File(path, why)`: a file that the block reads exists.

`check(nodes, loaded, domains, problems)` adds one problem per unmet need, at the block's
line (`FILE:LINE:COL: block 'x' (type): needs ...: why`). What a block's params must
satisfy among themselves is its `Params` model's business (pydantic validators), checked at
the same stage.
"""

from __future__ import annotations

import os
from dataclasses import dataclass


@dataclass(frozen=True)
class Safety:
    """The graph must have a safety system (`safety:` naming a levels file)."""

    why: str

    def unmet(self, loaded, domains) -> str | None:
        if loaded.safety_path is None:
            return f"needs a safety system ({self.why}); the graph has no 'safety:' levels file"
        return None


@dataclass(frozen=True)
class DomainNamed:
    """The graph must declare the time domain `name`."""

    name: str
    why: str

    def unmet(self, loaded, domains) -> str | None:
        if self.name not in domains:
            return (f"needs a time domain '{self.name}' ({self.why}); declared: "
                    f"{', '.join(domains) or 'none'}")
        return None


@dataclass(frozen=True)
class File:
    """A file the block reads must exist."""

    path: str
    why: str

    def unmet(self, loaded, domains) -> str | None:
        if not os.path.isfile(self.path):
            return f"needs the file {self.path} ({self.why}): not found"
        return None


def check(nodes: dict, loaded, domains: dict, problems) -> None:
    """One problem per unmet need of a block, at the line of the block's name."""
    for name, node in nodes.items():
        for need in node.cls.needs(node.params):
            message = need.unmet(loaded, domains)
            if message is not None:
                problems.add(node.flat.key_mark(), f"block '{name}' ({node.flat.spec.type}): "
                                                   f"{message}")
