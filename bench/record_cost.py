"""What recording costs the tick: graphs/sim.yaml with every output of every block recorded
to an MCAP file (blockflow/record.py), against the same run recording nothing.

    python bench/record_cost.py [--seconds S] [--rounds N] [--flush F] [--signals all|file]

Runs alternate (without, with, without, ...: the shared machine's noise falls on both), each
a fresh graph on the simulated clock for S s (10 by default: long enough that the writer
thread flushes while the ticks run, not only when the run closes the file). Printed per
round and as medians over the rounds: the recording's own call in the control domain,
timed alone (its p50 against the tick's p50 without it: the figure least moved by a busy
machine); the writer thread's CPU time per control tick (gathering the rows into MCAP
message records, zstd, the CRC, the file: off the ticks' thread, and mostly without the GIL);
the control domain's tick (mean and p50 of the executor's own per-tick timing; with
recording it includes the group's append to its ring), the run's wall time (which also pays
the writer thread: it shares the GIL and, on a busy machine, the cores), the file's size.
Figures only.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from blockflow.graph import build_file  # noqa: E402
from blockflow.record import McapWriter  # noqa: E402
from blockflow.run import Executor  # noqa: E402

SIM = str(ROOT / "graphs" / "sim.yaml")


class Timed:
    """The recording's call in the control domain, timed alone (the timer's own cost, an
    empty timed call's median, taken off)."""

    def __init__(self, call, capacity: int = 1 << 16):
        self.call, self.samples, self.count = call, [0] * capacity, 0
        empty = self.__class__.__new__(self.__class__)
        empty.call, empty.samples, empty.count = (lambda t: None), [0] * 4096, 0
        for k in range(4096):
            empty(k)
        self.overhead = statistics.median(empty.samples)

    def __call__(self, t, _perf=time.perf_counter_ns):
        start = _perf()
        self.call(t)
        end = _perf()
        if self.count < len(self.samples):
            self.samples[self.count] = end - start
            self.count += 1

    def p50(self) -> float:
        return (statistics.median(self.samples[:self.count]) - self.overhead) / 1e3


class WriterCPU:
    """The CPU time of the writer thread's drains (`McapWriter.drain`: the rows gathered
    into message records, compressed, written; off the tick's thread)."""

    seconds = 0.0

    @classmethod
    def install(cls) -> None:
        drain = McapWriter.drain

        def timed(writer):
            start = time.thread_time()
            try:
                drain(writer)
            finally:
                cls.seconds += time.thread_time() - start

        McapWriter.drain = timed


def one(seconds: float, record: bool, folder: str, flush: float, which: str = "all",
        compile: bool | None = None) -> dict:
    WriterCPU.seconds = 0.0
    graph = build_file(SIM)
    executor = Executor(graph, compile=compile)
    path = os.path.join(folder, "all.mcap")
    signals = 0
    if record:
        names = [s.name for b in graph.blocks.values() for s in b.output_signals] \
            if which == "all" else [r for r, _, _ in graph.loaded.spec.recorded()]
        for name in names:
            executor.record(name)
            signals += 1
        executor.record_to(path, flush)
        group = executor.recording.groups[("control", 1)]
        calls = executor.extra_calls["control"]
        timer = Timed(group.tick)
        calls[calls.index(group.tick)] = timer
    started = time.perf_counter()
    result = executor.run(seconds, "sim")
    wall = time.perf_counter() - started
    assert result.error is None, result.error
    stats = executor.stats["control"]
    ticks = min(stats.ticks, stats.window)
    mean = float(stats.run_ns[:ticks].mean()) / 1e3
    report = result.recording.report()
    call = timer.p50() if record else 0.0
    writer = 1e6 * WriterCPU.seconds / max(stats.ticks, 1)
    return {"mean": mean, "p50": result.stats["control"]["run_p50_us"], "wall": wall,
            "call": call, "writer": writer,
            "bytes": os.path.getsize(path) if record else 0, "signals": signals,
            "dropped": report["dropped"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--flush", type=float, default=1.0)
    parser.add_argument("--signals", choices=("all", "file"), default="all",
                        help="every output of every block, or the file's record: list")
    parser.add_argument("--compile", action="store_true", help="every domain compiled")
    args = parser.parse_args()
    rows = {False: [], True: []}
    WriterCPU.install()
    with tempfile.TemporaryDirectory() as folder:
        compile = True if args.compile else None
        one(0.2, True, folder, args.flush, compile=compile)   # warm-up: imports, numba, caches
        for k in range(args.rounds):
            for record in (False, True) if k % 2 == 0 else (True, False):
                figures = one(args.seconds, record, folder, args.flush, args.signals, compile)
                rows[record].append(figures)
                print(f"round {k + 1} {'with   ' if record else 'without'}: control tick mean "
                      f"{figures['mean']:6.1f} µs, p50 {figures['p50']:6.1f} µs, wall "
                      f"{figures['wall']:5.2f} s" + (f", the recording's call p50 "
                                                     f"{figures['call']:5.2f} µs, writer "
                                                     f"{figures['writer']:5.1f} µs CPU a tick, "
                                                     f"{figures['signals']} signals, "
                                                     f"{figures['bytes'] / 1e6:.1f} MB, dropped "
                                                     f"{figures['dropped']}" if record else ""),
                      flush=True)
    first = rows[True][0]
    med = {r: {key: statistics.median(f[key] for f in rows[r])
               for key in ("mean", "p50", "wall", "call", "writer")} for r in rows}
    print(f"\nmedians over {args.rounds} rounds of {args.seconds:g} s simulated "
          f"({first['signals']} signals, every tick, {first['bytes'] / 1e6:.1f} MB):")
    for key, what in (("mean", "control tick mean"), ("p50", "control tick p50"),
                      ("wall", "run wall time")):
        without, with_ = med[False][key], med[True][key]
        unit = "s" if key == "wall" else "µs"
        print(f"  {what:18}: without {without:8.2f} {unit}, with {with_:8.2f} {unit}: "
              f"{100 * (with_ / without - 1):+5.1f} %")
    call, tick = med[True]["call"], med[False]["p50"]
    print(f"  the recording's call in the tick: p50 {call:.2f} µs = {100 * call / tick:.1f} % of "
          f"the control tick's p50 without it ({tick:.1f} µs)")
    writer = med[True]["writer"]
    print(f"  the writer thread (off the tick's thread): {writer:.1f} µs of CPU per control "
          f"tick = {100 * writer / tick:.1f} % of that p50")


if __name__ == "__main__":
    main()
