"""Executor: time domains on a simulated or a wall clock, with timing statistics.

- Simulated clock: deterministic, as fast as it can; domains interleave at their exact
  simulated times (integer ns); at equal times domains run in the order the file declares.
- Wall clock: one thread per domain, monotonic clock, sleep then spin to each deadline,
  optional SCHED_FIFO priority and CPU pinning.
- On both clocks the garbage collector is kept out of the ticks (frozen, then off).

A tick of a domain is one pass over its pre-built call list (graph.Domain.calls), run as
straight-line code generated when the run starts (`tickcode.straight_line`: a Python loop
over the list costs ~15 ns a call more; a one-expression kernel's interpreted call runs in
place, one call less per block); the executor adds nothing per block. An overrun (a tick
longer than its period, wall clock only) is counted and reported to every `on_overrun`
listener (the safety system).
"""

from __future__ import annotations

import contextlib
import gc
import heapq
import json
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import finite
from .atomic import replacing
from .block import Block
from .graph import Domain, Graph, build_file
from .record import Recording, SignalView
from .tickcode import straight_line

SPIN_NS = 200_000          # wall clock: busy-wait the last 0.2 ms before a deadline
JOIN_S = 5.0               # wall clock: a tick still running this long after the stop is said
WAKE_NS = 50_000_000       # wall clock: a domain waiting for its deadline looks at the stop
STATS_WINDOW = 1 << 16     # percentiles over the last 65,536 ticks of a domain
START_NS = 20_000_000
"""Wall clock: the first tick, this long after the run's start is fixed (the domains'
threads started and waiting for it, not late: a late first tick counts as missed ticks)."""


class TickStats:
    """Per-domain timing: ticks, period, jitter (lateness), run time, overruns."""

    def __init__(self, period_ns: int, window: int = STATS_WINDOW):
        self.period_ns = period_ns
        self.ticks = 0
        self.overruns = 0
        self.missed = 0
        self.window = window
        self.run_ns = np.zeros(window, dtype=np.int64)
        self.late_ns = np.zeros(window, dtype=np.int64)
        self.first_start = None
        self.last_start = None
        self.max_run_ns = 0
        self.max_late_ns = 0

    def add(self, start_ns: int, run_ns: int, late_ns: int) -> None:
        i = self.ticks % self.window
        self.run_ns[i] = run_ns
        self.late_ns[i] = late_ns
        if run_ns > self.max_run_ns:
            self.max_run_ns = run_ns
        if late_ns > self.max_late_ns:
            self.max_late_ns = late_ns
        if self.first_start is None:
            self.first_start = start_ns
        self.last_start = start_ns
        self.ticks += 1

    def summary(self) -> dict:
        n = min(self.ticks, self.window)
        run = self.run_ns[:n] / 1e3
        late = self.late_ns[:n] / 1e3
        if self.ticks > 1:
            period_mean = (self.last_start - self.first_start) / (self.ticks - 1) / 1e3
        else:
            period_mean = self.period_ns / 1e3
        pct = (lambda a, q: float(np.percentile(a, q)) if n else 0.0)
        return {
            "ticks": self.ticks,
            "period_us": self.period_ns / 1e3,
            "period_mean_us": period_mean,
            "jitter_p50_us": pct(late, 50), "jitter_p99_us": pct(late, 99),
            "jitter_max_us": self.max_late_ns / 1e3,
            "run_p50_us": pct(run, 50), "run_p99_us": pct(run, 99),
            "run_max_us": self.max_run_ns / 1e3,
            "overruns": self.overruns, "missed": self.missed,
        }


@dataclass
class Result:
    """What a run leaves: the blocks, the recordings, the statistics, why it stopped."""

    graph: Graph
    duration: float
    stats: dict[str, dict]
    recorders: dict[str, SignalView]
    error: BaseException | None = None
    failed_block: str | None = None
    wall_time: float = 0.0
    """The run's wall time in s, its set-up included."""
    recording: Recording | None = None
    stopped_by: str | None = None
    """Why the run ended early: 'SIGINT', 'SIGTERM', 'stop' (None: it ran its duration)."""
    simulated: float = 0.0
    """The time the clock reached, in s (less than `duration` when stopped early)."""
    clock: str = "sim"
    origin_ns: int = 0
    """The run's start on its clock (wall: monotonic ns; sim: 0)."""
    tuning: list[tuple] = field(default_factory=list)
    """The params changed while it ran: (t_ns, block, param, old, new) (blockflow.tune)."""
    nonfinite: list = field(default_factory=list)
    """The outputs that became NaN or infinite (`blockflow.finite.Found`), in order."""
    start_failures: list = field(default_factory=list)
    """(block, error) of every block that could not start: then no tick ran."""
    setup_time: float = 0.0
    """The part of `wall_time` before the first tick, in s: the compiled domains compiled or
    loaded, the blocks started (devices opened, their kernels' machine code loaded)."""

    @property
    def ticking_time(self) -> float:
        """The wall time of the ticks alone, in s (the real-time factor's when the set-up
        is said apart: `summary.SETUP_SAID`)."""
        return self.wall_time - self.setup_time

    @property
    def started(self) -> bool:
        return not self.start_failures

    @property
    def blocks(self) -> dict[str, Block]:
        return self.graph.blocks

    def signal(self, reference: str) -> tuple[np.ndarray, np.ndarray]:
        """(times in s, values (N, *shape)) of a recorded signal."""
        rec = self.recorders[reference]
        return rec.times[:rec.count] * 1e-9, rec.values[:rec.count]

    def stamps(self, reference: str) -> np.ndarray:
        rec = self.recorders[reference]
        return rec.stamps[:rec.count]

    def save(self, path: str) -> None:
        """Write the recordings to an .npz file (atomically: a temp file, then rename)."""
        arrays = {}
        for name, rec in self.recorders.items():
            arrays[f"{name}:t"] = rec.times[:rec.count]
            arrays[name] = rec.values[:rec.count]
        with replacing(path) as temporary, open(temporary, "wb") as handle:
            np.savez(handle, **arrays)


class Executor:
    """Runs a built graph. Listeners: `on_overrun(domain, t_ns, run_ns)`,
    `on_error(domain, block_name, exception) -> bool` (True: handled, keep running)."""

    def __init__(self, graph: Graph, compile: bool | None = None):
        self.graph = graph
        self.compile = compile
        """True: compile every domain but those that say `compile: false`; False: none; None:
        the domains that say `compile: true`."""
        self.compiled: dict[str, object] = {}
        """Domain name → its `blockflow.compiler.domain.CompiledDomain` (once run)."""
        self.extra_calls: dict[str, list] = {d.name: [] for d in graph.domains.values()}
        """Calls the run adds after each domain's own (the recorders'), per domain."""
        self.domains = list(graph.domains.values())
        self.stats = {d.name: TickStats(d.period_ns) for d in self.domains}
        self.recording = Recording(graph)
        self.stopped_by: str | None = None
        self.on_overrun: list[Callable[[Domain, int, int], None]] = []
        self.on_error: list[Callable[[Domain, str | None, BaseException], bool]] = []
        self.on_tick: list[Callable[[Domain, int], None]] = []
        self.on_missed: list[Callable[[Domain, int, int], None]] = []
        """`(domain, t_ns, missed)`: deadlines that passed without a tick (wall clock)."""
        self.on_start: list[Callable[[str, int], None]] = []
        """`(clock, origin_ns)` before the first tick: the run's start on its clock."""
        self.origin_ns = 0
        self._stop = threading.Event()
        self._ended = False
        """The run's last tick is over: a stop asked now (a signal while the recording closes)
        does not make it a stopped run."""
        self._stops = 0
        """Stop requests so far (`stop`); one while the run waits for a tick gives it up."""
        self.error: BaseException | None = None
        self.failed_block: str | None = None
        self.failed_ns: int | None = None
        """The clock's time of the tick in which the error that ended the run was raised."""
        self.start_failures: list[tuple[str, BaseException]] = []
        """(block, error) of every block whose `start()` failed (the run did not start)."""
        if graph.safety is not None:
            graph.safety.bind(self)      # overruns and block errors become safety faults
        from .tune import Tuner
        self.tuner = Tuner.of(graph)     # a call at the head of each domain's tick

    def tune(self, changes: dict, *, wait: float | None = None, at: float | None = None):
        """Retune params while it runs: {'block.param': value}; see blockflow.tune."""
        return self.tuner.tune(changes, wait=wait, at=at)

    # ---- set-up ------------------------------------------------------------------------
    @property
    def recorders(self) -> dict[str, SignalView]:
        return self.recording.views

    def record(self, reference: str, every: int = 1) -> SignalView:
        """Record output 'block.port' after every `every`-th tick of its block's domain (in
        memory, or to the file `record_to` names)."""
        view, group = self.recording.add(reference, every)
        if group is not None:
            self.extra_calls[group.domain].append(group.tick)
        return view

    def record_to(self, path: str, flush: float = 1.0, meta: dict | None = None,
                  stamps: bool = False) -> None:
        """Stream the recorded signals to this MCAP file (`blockflow.record`)."""
        self.recording.to_file(path, flush, meta, stamps)

    def stop(self, reason: str = "stop") -> None:
        """Ask the run to end at the next tick boundary (thread-safe; a signal handler may
        call it): every domain stops, the gated outputs go to their safe values."""
        if self._ended:                        # after the last tick: the run ended as it did
            return
        if self.stopped_by is None:
            self.stopped_by = reason
        self._stops += 1                        # (one during `_join`: give the wait up)
        self._stop.set()

    # ---- running -----------------------------------------------------------------------
    def run(self, duration: float, clock: str = "sim") -> Result:
        """Run for `duration` s; when it ends (its time, a block's error, `stop`): the domains
        stop first, then the gated outputs go to their safe values (after a `stop`), the
        recording is closed, the blocks are closed."""
        started = ticking = time.perf_counter()
        if clock not in ("sim", "wall"):
            raise ValueError(f"unknown clock {clock!r} (sim or wall)")
        self._ended = False
        self.calls = self._assemble()
        self._origin = self.origin_ns = self.tuner.origin_ns = 0
        nonfinite = finite.install(self)        # one check per domain tick
        self.recording.open(clock, self.compiled)
        opened = self.stopped_by is None      # (a stop while the domains compiled: none)
        try:
            if not opened:
                self.recording.begin(0)        # the file is this run's: no tick in it
            elif self._start_blocks():
                with _collector_out_of_the_ticks():
                    ticking = time.perf_counter()
                    if clock == "sim":
                        self.recording.begin(0)
                        self._run_sim(int(round(duration * 1e9)))
                    else:
                        self._origin = self.origin_ns = time.monotonic_ns() + START_NS
                        self.tuner.origin_ns = self._origin
                        self._end_ns = self._origin + int(round(duration * 1e9))
                        self.recording.begin(self._origin)
                        self._run_wall(duration)
        finally:
            self._ended = True
            wall = time.perf_counter() - started
            setup = ticking - started if ticking > started else wall     # (no tick ran: all)
            if self.stopped_by is not None and opened:
                self._safe_outputs()
            self.recording.close({"stopped_by": self.stopped_by or "", "wall_time_s": wall,
                                  "setup_time_s": setup,
                                  "ticks": json.dumps({n: s.ticks for n, s in self.stats.items()}),
                                  "error": "" if self.error is None else repr(self.error)})
            self._release_compiled()
            for block in self.graph.blocks.values():
                try:
                    block.close()
                except Exception as error:  # closing must not lose the result
                    print(f"warning: closing block '{block.name}' failed: {error}", file=sys.stderr)
        reached = max([(s.last_start or 0) - self._origin for s in self.stats.values()
                       if s.ticks] + ([self.failed_ns - self._origin]       # the failing tick
                                      if self.failed_ns is not None else []), default=0) * 1e-9
        return Result(self.graph, duration, {n: s.summary() for n, s in self.stats.items()},
                      self.recorders, self.error, self.failed_block, wall, self.recording,
                      self.stopped_by, reached, clock, self._origin, self.tuner.log,
                      nonfinite, self.start_failures, setup)

    def compiles(self) -> list:
        """The domains this run compiles (`compile`; a domain that says `compile: false` is
        never compiled)."""
        return [domain for domain in self.domains if domain.spec.compile is not False
                and (self.compile if self.compile is not None else bool(domain.spec.compile))]

    def _stop_asked(self) -> bool:
        return self.stopped_by is not None

    def _assemble(self) -> dict[str, list]:
        """Each domain's call list for this run: its own calls (compiled where asked), then
        the recorders'. (The graph's lists stay as built: a graph runs again the same.)"""
        from .compiler import compile_domains
        wanted = [(domain, list(domain.calls)) for domain in self.compiles()]
        stopped = self._stop_asked            # (a Ctrl-C while the domains compile)
        self.compiled.update(compile_domains(self.graph, wanted, stopped) if wanted else {})
        calls = {}
        for domain in self.domains:
            compiled = self.compiled.get(domain.name)
            own = compiled.calls if compiled is not None else list(domain.calls)
            calls[domain.name] = own + self.extra_calls[domain.name]
        if self.compiled:
            self._sync_compiled()
        return calls

    def _sync_compiled(self) -> None:
        """A retune or a safety entry action changes a compiled block in Python: copy its
        constants and memory into its domain's memory before the next compiled call. A
        retune that would change what the code holds as a literal is refused."""
        by_block = {name: compiled for compiled in self.compiled.values()
                    for name in compiled.blocks}

        def sync(block) -> None:
            compiled = by_block.get(getattr(block, "name", None))
            if compiled is not None:
                compiled.sync(block)

        def changes_code(block, candidate) -> str | None:
            compiled = by_block.get(block.name)
            return None if compiled is None else compiled.changes_code(block, candidate)

        self._tuned = lambda changes: [sync(self.graph.blocks[c[1]]) for c in changes]
        self._fixed = changes_code
        self.tuner.on_change.append(self._tuned)
        self.tuner.fixed.append(self._fixed)
        if self.graph.safety is not None:
            self.graph.safety.after_action = sync

    def _release_compiled(self) -> None:
        """The run is over: the graph as built again (plain signals, the blocks' own state)
        and no hook left that would sync into this run's memory."""
        for compiled in self.compiled.values():
            compiled.release()
        if self.compiled:
            self.tuner.on_change.remove(self._tuned)
            self.tuner.fixed.remove(self._fixed)
            if self.graph.safety is not None:
                self.graph.safety.after_action = None

    def _safe_outputs(self) -> None:
        """After the last tick of every domain: each gated output takes its value in the
        start level (the safe one: motors off, watchdog still) and the blocks it drives step
        once more, in their domain's order, with those that a stateless one among them drives
        (a saturation or a gain between a gate and its device), never the safety system: the
        value reaches the devices. No domain runs after this."""
        safety = self.graph.safety
        if safety is None:
            return
        from .safety.runtime import write_value

        start = safety.levels.levels[safety.levels.start]
        driven = set()
        for name, gate in safety.plan.outputs.items():
            rule = start.outputs[name]
            write_value(gate.signal, rule.value if rule.kind == "value" else 0.0)
            if gate.target is not None:
                driven.add(gate.target[0])
        targets = []
        for domain in self.graph.domains.values():
            reached: set[int] = set()          # ids of the outputs of stateless blocks stepped
            for block in domain.order:
                if block is safety or not (block.name in driven or
                                           any(id(s) in reached for s in block.input_signals)):
                    continue
                targets.append(block.name)
                if block.update is None:
                    reached.update(id(s) for s in block.output_signals)
        for name in targets:
            block = self.graph.blocks[name]
            stats = self.stats[self.graph.domain_of[name]]
            t = (stats.last_start or 0) + stats.period_ns
            try:
                block.step(t)
                if block.update is not None:      # a block with state takes its input here
                    block.update(t)
            except Exception as error:
                print(f"warning: block '{name}' did not take its safe value: "
                      f"{type(error).__name__}: {error}", file=sys.stderr)

    def _start_blocks(self) -> bool:
        """Open devices and threads, every block's, all before the first tick: the blocks
        that cannot start are all listed (`start_failures`) and the run ends before a tick.
        A block that calls its kernels compiled from Python has their machine code loaded
        first (not by its first tick: a wall clock's must not wait ~1 s for numba and
        ~40 ms for each kernel); one that runs in a compiled segment needs none of it."""
        from .compiler import contract, jit
        in_segments = {name for compiled in self.compiled.values() for name in compiled.compiled}
        calling = {block.name for block in self.graph.blocks.values()
                   if block.calls_compiled_kernels and block.name not in in_segments}
        if calling:
            jit.load_numba()
        for block in self.graph.blocks.values():
            try:
                if block.name in calling:
                    for decl in contract.kernels_of(block).values():
                        jit.load_for(decl.fn, *contract.example_arguments(block, decl))
                block.start()
            except Exception as error:
                self.start_failures.append((block.name, error))
        if self.start_failures:
            self.failed_block, self.error = self.start_failures[0]
            return False
        return True

    def _tick(self, domain: Domain, calls, t: int, run: Callable[[int], None]) -> bool:
        """Run one tick: `run` = straight_line(calls). When a call raises, the `on_error`
        listeners decide: handled (the safety system has moved to its emergency level) → the
        rest of the tick still runs, so gates, plants and recorders go on; not handled → the
        run ends. False ends it."""
        try:
            run(t)
            return True
        except Exception as error:
            return self._after_error(domain, calls, t, error, run)

    def _after_error(self, domain: Domain, calls, t: int, error: Exception, run) -> bool:
        """The error said to the `on_error` listeners; handled: the tick's calls after the
        failing one run. A compiled segment that raised first has the rest of its own
        tick done in Python (`in_python`: its blocks after the failing kernel, as an
        interpreted tick); one whose copy-in raised (nothing of it ran) runs all of its
        blocks in Python, and what they raise, if anything, is the error said."""
        index = _failing_call(run, error)
        while True:
            call = None if index is None else calls[index]
            in_python = getattr(call, "in_python", None)          # a compiled segment
            rest, name = in_python() if in_python is not None else ([], _failing_block(error))
            if name is None and call is not None:
                name = getattr(getattr(call, "block", None), "name", None)   # run in place
            if (in_python is None or name is not None) and \
                    not any(listener(domain, name, error) for listener in self.on_error):
                self.error, self.failed_block, self.failed_ns = error, name, t
                return False
            if index is None:
                return True
            calls, i = rest + calls[index + 1:], 0
            try:
                while i < len(calls):
                    calls[i](t)
                    i += 1
                return True
            except Exception as again:
                error, index = again, i

    def _run_sim(self, duration_ns: int) -> None:
        perf = time.perf_counter_ns
        entries = [(0, i) for i in range(len(self.domains))]
        heapq.heapify(entries)
        listeners = self.on_tick
        stop = self._stop
        runs = [straight_line(self.calls[domain.name]) for domain in self.domains]
        for listener in self.on_start:
            listener("sim", 0)
        while entries:
            t, i = heapq.heappop(entries)
            if t > duration_ns or stop.is_set():
                break
            domain = self.domains[i]
            stats = self.stats[domain.name]
            calls, period, run = self.calls[domain.name], domain.period_ns, runs[i]
            # run this domain until another one is due (no heap work per tick)
            next_other = entries[0][0] if entries else duration_ns + 1
            while t <= duration_ns and (t < next_other or (t == next_other and i < entries[0][1])):
                start = perf()
                try:                                    # self._tick, inlined
                    run(t)
                except Exception as error:
                    if not self._after_error(domain, calls, t, error, run):
                        return
                stats.add(t, perf() - start, 0)
                for listener in listeners:
                    listener(domain, t)
                t += period
                if stop.is_set():
                    return
            heapq.heappush(entries, (t, i))

    def _run_wall(self, duration: float) -> None:
        threads = [threading.Thread(target=self._domain_thread, args=(d,), name=d.name, daemon=True)
                   for d in self.domains]
        for listener in self.on_start:
            listener("wall", self._origin)
        ended = False                 # by its time: each domain ends after its tick there
        try:
            for thread in threads:
                thread.start()
            while not self._stop.wait(0.05):
                if not any(thread.is_alive() for thread in threads) or \
                        time.monotonic_ns() > self._end_ns:
                    ended = True
                    break
        finally:
            if not ended:             # a stop, a block's error, the main thread interrupted
                self._stop.set()
            self._join(threads)       # (ended: the late ticks still run, a stuck one is said)
            self._stop.set()

    def _join(self, threads: list[threading.Thread]) -> None:
        """Wait for every domain thread to end its tick: the safe values are written after
        the last tick, and no thread may write after them. A tick still running after
        `JOIN_S` (after the stop, or after the run's end) is said, and waited for; a stop
        request while waiting (Ctrl-C again) gives it up (the safe values are then written
        with that domain possibly still in its tick)."""
        asked, since, said = self._stops, time.monotonic(), False
        stopping = self._stop.is_set()        # (not: the run reached its end)
        stuck = [thread for thread in threads if thread.is_alive()]
        while stuck:
            if self._stops != asked:          # a stop came while the run waits
                if stopping:
                    break                     # a further one: give the wait up
                stopping, asked = True, self._stops     # the first: the domains end at
            stuck[0].join(timeout=0.05)                 # their next boundary, as ever
            stuck = [thread for thread in stuck if thread.is_alive()]
            if stuck and not said and time.monotonic() - since >= JOIN_S:
                said = True
                print(f"blockflow: domain {_names(stuck)} still in its tick after {JOIN_S:g} "
                      f"s: waiting for it before the outputs go to their safe values (a "
                      f"further stop, Ctrl-C, gives it up)", file=sys.stderr, flush=True)
        if stuck:
            print(f"blockflow: gave up waiting for domain {_names(stuck)}: the safe values are "
                  f"written while it may still be in its tick", file=sys.stderr, flush=True)

    def _domain_thread(self, domain: Domain) -> None:
        self._realtime_setup(domain)
        stats = self.stats[domain.name]
        calls, period = self.calls[domain.name], domain.period_ns
        run = straight_line(calls)
        now = time.monotonic_ns
        deadline, last = self._origin, self._end_ns        # the last tick at `duration`
        stop = self._stop
        while deadline <= last and not stop.is_set() and _wait_until(deadline, stop):
            start = now()
            if not self._tick(domain, calls, start, run):
                self._stop.set()
                return
            end = now()
            run_ns = end - start
            stats.add(start, run_ns, start - deadline)
            for listener in self.on_tick:
                listener(domain, start)
            if run_ns > period:
                stats.overruns += 1
                for listener in self.on_overrun:
                    listener(domain, start, run_ns)
            deadline += period
            if end > deadline and deadline <= last:     # fell behind: skip the ticks missed
                missed = min((end - deadline) // period + 1,   # (none after the last tick)
                             (last - deadline) // period + 1)
                stats.missed += missed
                deadline += missed * period
                for listener in self.on_missed:
                    listener(domain, start, missed)

    @staticmethod
    def _realtime_setup(domain: Domain) -> None:
        spec = domain.spec
        if spec.cpu is not None and hasattr(os, "sched_setaffinity"):
            try:
                os.sched_setaffinity(0, {spec.cpu})
            except OSError as error:
                print(f"warning: domain '{domain.name}': cannot pin to CPU {spec.cpu}: {error}",
                      file=sys.stderr)
        if spec.priority is not None and hasattr(os, "sched_setscheduler"):
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(spec.priority))
            except OSError as error:
                print(f"warning: domain '{domain.name}': no SCHED_FIFO priority {spec.priority} "
                      f"({error}); running with normal priority", file=sys.stderr)


@contextlib.contextmanager
def _collector_out_of_the_ticks():
    """No garbage collection inside a tick: what was built is frozen (never scanned again),
    automatic collection is off while the graph runs (blocks allocate no reference cycles
    per tick) and comes back when the run ends. Only the young generations are collected
    before: a full collection walks every object numba and the graph made (~65 ms here,
    8 % of a compiled 20 s run of graphs/sim.yaml), and the old garbage it would find waits,
    frozen, for the run's end."""
    was_enabled = gc.isenabled()
    gc.collect(1)
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if was_enabled:
            gc.enable()


def _names(threads: list[threading.Thread]) -> str:
    return ", ".join(f"'{thread.name}'" for thread in threads)


def _wait_until(deadline_ns: int, stop: threading.Event) -> bool:
    """Sleep until shortly before the deadline (in sleeps of at most `WAKE_NS`), then spin
    to it; False when the run is stopped during a sleep (a domain of a long period does
    not tick after the stop, nor keep it waiting). Nothing but the spin between its end
    and the deadline."""
    while True:
        remaining = deadline_ns - time.monotonic_ns()
        if remaining <= SPIN_NS:
            break
        if stop.is_set():
            return False
        time.sleep(min(remaining - SPIN_NS, WAKE_NS) * 1e-9)
    while time.monotonic_ns() < deadline_ns:
        pass
    return True


def _failing_call(run, error: BaseException) -> int | None:
    """Index of the call of `run` (a `straight_line`) that raised `error`: the line of
    `run`'s frame in the traceback."""
    tb = error.__traceback__
    while tb is not None and tb.tb_frame.f_code is not run.__code__:
        tb = tb.tb_next
    return None if tb is None else run.line_calls[tb.tb_lineno]


def _failing_block(error: BaseException) -> str | None:
    """The innermost Block whose method raised `error` (or the block it names itself)."""
    tb, name = error.__traceback__, getattr(error, "block", None)
    while tb is not None:
        candidate = tb.tb_frame.f_locals.get("self")
        if isinstance(candidate, Block):
            name = candidate.name
        tb = tb.tb_next
    return name


def simulate(path: str, duration: float | None = None, overrides: dict | None = None,
             record: list[str] | tuple = (), clock: str = "sim",
             compile: bool | None = None) -> Result:
    """Load, build and run a graph file; record the given 'block.port' signals (and the
    file's own `record:` list). For tests and scripts."""
    graph = build_file(path, overrides)
    if duration is None:
        duration = graph.loaded.spec.run.duration
    if duration is None:
        raise ValueError(f"{path}: no duration given and none in 'run: duration:'")
    executor = Executor(graph, compile)
    for reference, every, _ in graph.loaded.spec.recorded():
        executor.record(reference, every)
    for reference in record:
        executor.record(reference)
    return executor.run(duration, clock)
