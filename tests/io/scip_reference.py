"""Where the recorded URG-04LX session lives: tests/data/scip/ (source and licence: its README)."""

from pathlib import Path


def reference_dir() -> Path:
    return Path(__file__).resolve().parents[1] / "data" / "scip"
