"""The `blockflow` command's process (`python -m blockflow` too): its settings, made before
numpy loads, then the command line (`blockflow.cli`). Importing blockflow as a library
changes nothing of the process."""

from __future__ import annotations

import os
import signal
import sys

PROCESS_ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1"}
"""The command's defaults (a value set by the user is kept). Blocks compute with vectors of
a few elements, which BLAS runs on the calling thread: a BLAS thread pool would only wait
beside the domains' threads on the robot's cores, and starting OpenBLAS's pool costs ~0.1 s
of CPU in every process on a 2-core machine (bench/startup.py). The command's child
processes (sweep and compile workers) inherit them."""


def prepare() -> None:
    """Set the command's defaults in this process's environment."""
    for name, value in PROCESS_ENVIRONMENT.items():
        os.environ.setdefault(name, value)


def _terminated(signum, frame):
    raise KeyboardInterrupt


def _closed_streams_to_devnull() -> None:
    """A standard stream closed when the command started (`blockflow run ... >&-`) is None in
    Python, and every command failed on it as on a bug: it writes to /dev/null instead (what
    it says there is discarded, as its closing asked)."""
    for name in ("stdout", "stderr"):
        if getattr(sys, name) is None:
            setattr(sys, name, open(os.devnull, "w", encoding="utf-8"))


def console() -> int:
    """The `blockflow` command. SIGTERM stops it as Ctrl-C does (exit 130, README), from its
    first line on (a command that stops at its own boundary, `run` at a tick's, handles both
    itself)."""
    prepare()
    _closed_streams_to_devnull()
    signal.signal(signal.SIGTERM, _terminated)
    try:
        from .cli import console as command_line
    except KeyboardInterrupt:               # Ctrl-C while the command's modules load
        print("blockflow: interrupted", file=sys.stderr)
        return 130                          # blockflow.cli.EXIT_INTERRUPTED
    return command_line()
