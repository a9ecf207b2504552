"""One run of a sweep, on a worker: one simulation with the run's overrides → one row.

A run never raises: whatever happens is its row's `status` and `message`:
  ok            the scenario ran to the end and says nothing against it
  invalid       the graph with these values is invalid (ConfigError: FILE:LINE:COL ...)
  error         a block raised (or building the graph did)
  non-finite    a figure that sums every tick (scenario.FINITE) is nan or inf
  fallen        the rod fell
  no excursion  the disturbance never tilted the rod to `excursion`: nothing was tested
  no figures    the run ended before a scenario block counted its first tick
The metrics are those of `blockflow.sim.scenario.metrics` (what the run reached; nan or
None where it got no figures).
"""

from __future__ import annotations

import math
import os
import time
import traceback

from .files import GraphFiles, materialize

OK, INVALID, ERROR, NON_FINITE, FALLEN, NO_EXCURSION, NO_FIGURES = (
    "ok", "invalid", "error", "non-finite", "fallen", "no excursion", "no figures")
LOST = "lost"
"""Not a run's status: its worker was lost more often than Dask retries (resume redoes it)."""


def run_one(files: GraphFiles, overrides: dict, duration: float | None,
            names: list[str], marks: dict | None = None) -> dict:
    """Run the graph (its files as text) with `overrides` for `duration` s; the row:
    status, message, wall_s, worker and the metrics `names` (see the module). A problem
    in an override is placed in the sweep file (`marks`: Plan.written) or its `--vary`."""
    from ..errors import ConfigError
    from ..run import simulate
    from ..sim import scenario
    from .plan import as_written

    started = time.perf_counter()
    row = {"status": OK, "message": ""}
    figures = {}
    folder = ""
    try:
        folder = materialize(files)
        result = simulate(os.path.join(folder, files.top), duration, overrides)
        figures = scenario.metrics(result.blocks)
        row["status"], row["message"] = judge(result, figures)
    except ConfigError as error:
        row["status"] = INVALID
        row["message"] = str(as_written(error, overrides, marks or {}))
    except Exception as error:                   # a run's failure is its row, not the sweep's
        row["status"] = ERROR
        row["message"] = f"{type(error).__name__}: {error}\n{traceback.format_exc(limit=-3)}"
    if folder:
        row["message"] = row["message"].replace(folder + os.sep, "")
    row["wall_s"] = time.perf_counter() - started
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    for name in names:
        row[name] = figures.get(name)
    return row


def judge(result, figures: dict) -> tuple[str, str]:
    """(status, message) of a finished simulation (see the module)."""
    from ..sim.scenario import FINITE, NO_EXCURSION as SAID_NO_EXCURSION, Scenario

    if result.error is not None:
        where = f"block '{result.failed_block}'" if result.failed_block else "a block"
        return ERROR, f"{where} raised {type(result.error).__name__}: {result.error}"
    silent = [name for name, block in result.blocks.items()
              if isinstance(block, Scenario) and not block.metrics()]
    if silent:
        return NO_FIGURES, (f"{', '.join(silent)}: the run ended at {result.simulated:g} s, "
                            f"before its first counted tick (a longer duration)")
    bad = [name for name, value in figures.items()
           if name.rpartition(".")[2] in FINITE and not math.isfinite(value)]
    if bad:
        return NON_FINITE, ", ".join(f"{name} = {figures[name]}" for name in bad)
    for name, value in figures.items():
        block, _, key = name.rpartition(".")
        if key == "rod" and value != "stayed up":
            return FALLEN, (f"{block}: the rod fell {figures[f'{block}.time_to_fall_s']:.3f} s "
                            f"after the start")
    for name, value in figures.items():
        block, _, key = name.rpartition(".")
        if key == "recovery" and value == SAID_NO_EXCURSION:
            return NO_EXCURSION, f"{block}: the disturbance never tilted the rod enough"
    return OK, ""
