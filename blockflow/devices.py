"""Devices a run opens before its first tick: the check of a device path, and the message
that lists every device a run could not open (`blockflow run` prints it instead of a
summary: no tick ran)."""

from __future__ import annotations

import os
import re

HINT = ("without the hardware: start the emulators (blockflow emulate flink IMAGE, blockflow "
        "emulate urg) and point the device blocks at them with --set (the OmniMoBot's "
        "graphs/omnimobot.yaml says how in its description; graphs/sim.yaml runs its control "
        "system on a simulated robot)")
"""Said when a block that failed is one of blockflow's device blocks (blockflow.io)."""

_BLOCK_PREFIX = re.compile(r"^block '([^']*)': ")


def check_path(kind: str, path: str, block: str) -> None:
    """A device file (`/dev/ttyPSC1`) must exist now, so that it is listed with the run's
    other missing devices rather than found later."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"block '{block}': {kind} {path} not found")


def not_started(failures: list[tuple[str, BaseException]], by_name: dict) -> list[str]:
    """The lines for blocks that could not start: one per distinct problem (several blocks on
    one device share a line), then the hint when one of them is a device block (`by_name`:
    the graph's blocks)."""
    problems: dict[str, list[str]] = {}
    for block, error in failures:
        text = _BLOCK_PREFIX.sub("", str(error))
        if " " not in text:                   # a bare path or nothing: say what it was
            text = f"{type(error).__name__}: {text}".rstrip(": ")
        problems.setdefault(text, []).append(block)
    lines = [f"not started: {len(problems)} device(s) or block(s) could not be opened:"]
    for text, blocks in problems.items():
        names = ", ".join(f"'{b}'" for b in blocks)
        lines.append(f"  {text} (block{'s' if len(blocks) > 1 else ''} {names})")
    if any(type(by_name.get(name)).__module__.startswith("blockflow.io.")
           for name, _ in failures):
        lines.append(f"hint: {HINT}")
    return lines
