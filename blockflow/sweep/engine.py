"""A sweep's runs on Dask: a `distributed.LocalCluster` of worker processes on this machine
(`workers`, default the core count), or an existing cluster at `scheduler`
(`dask scheduler` on one machine, `dask worker tcp://HOST:8786` on each of the others).

Each run is one task (`task.run_one`) that carries the graph's files as text; a task whose
worker is lost is run again elsewhere (Dask's `retries`), and one that cannot be run at all
becomes a `lost` row (a resume runs it again). Rows stream into the results folder as the
runs finish, in the order they finish; runs already there are skipped (resume).
"""

from __future__ import annotations

import contextlib
import fnmatch
import logging
import os
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

from ..errors import ConfigError, did_you_mean
from . import results
from .files import GraphFiles, graph_files
from .plan import Plan, as_written, run_key
from .task import LOST, run_one

RETRIES = 2
"""How often Dask runs a task again when its worker is lost."""


@dataclass
class Sweep:
    """A plan made ready to run: its graph's files, duration, metrics and schema."""

    plan: Plan
    graph: str
    duration: float
    metrics: dict[str, type]
    files: GraphFiles
    schema: object = field(repr=False)

    @property
    def graph_name(self) -> str:
        return self.files.top


def prepare(plan: Plan, graph: str, duration: float | None = None,
            metrics: list[str] | tuple = ()) -> Sweep:
    """Check the plan against the graph here, before any worker: the graph builds, every
    varied path is one of its parameters (ConfigError at --set otherwise; a value that does
    not fit is only its run's row), the metric names (fnmatch patterns: `scenario.rms_*`)
    exist. Default duration: the graph's run: duration."""
    from ..graph import build_file
    from ..load import load
    from ..sim.scenario import metric_kinds

    built = build_file(graph)
    first, marks = {}, {}
    for run in plan.runs:                        # every path once, with a value it takes
        first.update({p: v for p, v in run["overrides"].items() if p not in first})
        marks.update({p: m for p, m in plan.written(run).items() if p not in marks})
    unknown = [p for p in load(graph, first).problems if p.mark.path.startswith("--set")]
    if unknown:                                  # a path the graph does not have
        raise as_written(ConfigError(unknown), first, marks)
    if duration is None:
        duration = built.loaded.spec.run.duration
    if duration is None:
        raise ValueError(f"{graph}: no --duration and no 'run: duration:'")
    kinds = metric_kinds(built.blocks)
    if not kinds:
        raise ValueError(f"{graph} has no scenario block: a sweep has nothing to measure")
    chosen = dict(kinds) if not metrics else {}
    for pattern in metrics:
        found = {n: k for n, k in kinds.items() if fnmatch.fnmatchcase(n, pattern)}
        if not found:
            raise ValueError(f"--metric {pattern}: no such metric"
                             f"{did_you_mean(pattern, list(kinds))}; the metrics: "
                             f"{', '.join(kinds)}")
        chosen.update(found)
    varied: dict[str, list] = {}
    for run in plan.runs:
        for path, value in run["overrides"].items():
            varied.setdefault(path, []).append(value)
    files = graph_files(graph)
    return Sweep(plan, graph, float(duration), chosen, files, results.schema(varied, chosen))


@dataclass
class Outcome:
    total: int
    skipped: int
    statuses: Counter = field(default_factory=Counter)

    @property
    def ran(self) -> int:
        return sum(self.statuses.values())


@contextlib.contextmanager
def client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client: of the cluster at `scheduler`, else of a LocalCluster of `workers`
    single-threaded worker processes (a simulation holds the GIL: one per process)."""
    from distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler, timeout="30s") as dask:
            yield dask
        return
    with _sigint_blocked():                      # the threads that start worker processes
        cluster = LocalCluster(n_workers=workers or len(os.sched_getaffinity(0)),
                               threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    with cluster, Client(cluster) as dask:
        dask.register_worker_callbacks(setup=_quiet_heartbeats)
        yield dask


def _quiet_heartbeats() -> None:
    """A local worker says nothing of a heartbeat that found the scheduler gone: this
    process closes the scheduler (the sweep's end, a Ctrl-C) as the workers are stopped,
    and a heartbeat may come between (distributed's ERROR and a traceback of 40 lines, on the
    terminal of an interrupted sweep)."""
    logging.getLogger("distributed.worker").addFilter(
        lambda record: not record.getMessage().startswith(HEARTBEAT_LOST))


HEARTBEAT_LOST = "Failed to communicate with scheduler during heartbeat"
"""distributed's worker log when a heartbeat found no scheduler (`_quiet_heartbeats`); its
other heartbeat error (an unexpected exception: the worker closes) is still said."""


@contextlib.contextmanager
def _sigint_blocked():
    """SIGINT blocked in this thread for the while: the threads started meanwhile keep it
    blocked, and so do the processes they start (a signal mask is inherited), here the local
    cluster's worker processes, at its start and whenever one is started again. A Ctrl-C (the
    terminal's SIGINT to the whole process group) is then this process's alone: the workers
    do not die of it, printing a traceback each. One that comes meanwhile waits to the end.
    (multiprocessing's resource tracker, started at the first worker's start, would unblock
    SIGINT in the thread that starts it: it is started before.)"""
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


def run(sweep: Sweep, output: str, workers: int | None = None, scheduler: str | None = None,
        progress: Callable[[dict, int, int], None] | None = None,
        flush_s: float = 2.0) -> Outcome:
    """Run the sweep's runs not yet in `output` (a results folder) and write their rows."""
    from distributed import as_completed

    done = results.done(output, sweep.schema, sweep.graph_name, sweep.files.digest,
                        sweep.duration)
    todo = [run for run in sweep.plan.runs if run_key(run) not in done]
    outcome = Outcome(len(sweep.plan.runs), len(sweep.plan.runs) - len(todo))
    if not todo:
        return outcome
    parts = results.Parts(output, sweep.schema, flush_s)
    names = list(sweep.metrics)
    futures = {}
    with _interrupt() as interrupted, client(workers, scheduler) as dask:
        try:
            for i, run in enumerate(todo):
                future = dask.submit(run_one, sweep.files, run["overrides"], sweep.duration,
                                     names, sweep.plan.written(run),
                                     key=f"blockflow-run-{sweep.files.digest[:8]}-{i}-"
                                         f"{os.urandom(4).hex()}",
                                     pure=False, retries=RETRIES)
                futures[future] = run
            finished = as_completed(futures)
            while not finished.is_empty():
                if interrupted.is_set():
                    raise KeyboardInterrupt
                if not finished.has_ready():
                    time.sleep(POLL_S)
                    continue
                for future in finished.next_batch(block=False):
                    row = _row(future, futures.pop(future), sweep)
                    parts.add(row)
                    outcome.statuses[row["status"]] += 1
                    if progress is not None:
                        progress(row, outcome.skipped + outcome.ran, outcome.total)
        finally:
            parts.flush()
            dask.cancel(list(futures))
    return outcome


POLL_S = 0.02
"""How often the client looks for finished runs (and a Ctrl-C)."""


def _row(future, run: dict, sweep: Sweep) -> dict:
    try:
        row = future.result()
    except Exception as error:                   # its workers died every time
        row = {"status": LOST, "message": f"{type(error).__name__}: {error}"}
    row.update(run=run_key(run), case=run["case"], sample=run["sample"],
               graph=sweep.graph_name, graph_sha256=sweep.files.digest,
               duration_s=sweep.duration)
    row.update(run["overrides"])
    return row


@contextlib.contextmanager
def _interrupt():
    """The first Ctrl-C sets an event (the loop above stops at its next look) instead of
    raising wherever the main thread happens to be (Dask's callbacks swallow it there); a
    second one raises at once."""
    event = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield event
        return

    def interrupted(*_):
        if event.is_set():
            raise KeyboardInterrupt
        event.set()

    previous = signal.signal(signal.SIGINT, interrupted)
    try:
        yield event
    finally:
        signal.signal(signal.SIGINT, previous)
