"""What a person sees while a run goes on: a progress bar on the simulated clock, a one-line
live status on the wall clock (level, tick rate, jitter p99, overruns, missed ticks, the
recording's size), both on stderr from a thread that reads the executor's counters (the
ticks are not touched). Only when stderr is a terminal and not in CI; the bar only when the
run lasts more than ~2 s (it appears after 2 s)."""

from __future__ import annotations

import os
import sys
import threading
import time

import numpy as np

BAR_AFTER_S = 2.0
BAR_HZ = 4.0
STATUS_HZ = 2.0
JITTER_TICKS = 1000          # the status's jitter p99: over the last 1000 ticks


def wanted(stream=None) -> bool:
    stream = stream or sys.stderr
    return bool(getattr(stream, "isatty", lambda: False)()) and not os.environ.get("CI")


class Monitor:
    """`start()` before the run, `stop()` after it."""

    def __init__(self, executor, duration: float, clock: str, stream=None):
        self.executor, self.duration, self.clock = executor, duration, clock
        self.stream = stream or sys.stderr
        self._done = threading.Event()
        self._thread = None

    def start(self) -> "Monitor":
        if wanted(self.stream):
            self._thread = threading.Thread(target=self._run, name="progress", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join()

    def _run(self) -> None:
        if self.clock == "sim":
            self._bar()
        else:
            self._status()

    # simulated clock: a rich progress bar over the simulated time
    def _bar(self) -> None:
        if self._done.wait(BAR_AFTER_S):
            return
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        progress = Progress(TextColumn("simulating"), BarColumn(),
                            TextColumn("{task.completed:.1f} / {task.total:g} s"),
                            TimeRemainingColumn(), console=Console(file=self.stream),
                            transient=True, auto_refresh=False)
        with progress:
            task = progress.add_task("run", total=self.duration)
            while not self._done.wait(1 / BAR_HZ):
                progress.update(task, completed=min(self.reached(), self.duration))
                progress.refresh()

    def reached(self) -> float:
        """The simulated time reached, in s."""
        return max((s.last_start or 0) for s in self.executor.stats.values()) * 1e-9

    # wall clock: one line, rewritten
    def _status(self) -> None:
        last = {name: (s.ticks, time.monotonic()) for name, s in self.executor.stats.items()}
        while not self._done.wait(1 / STATUS_HZ):
            parts = []
            safety = self.executor.graph.safety
            if safety is not None:
                parts.append(f"level {safety.level.label}")
            now = time.monotonic()
            for name, stats in self.executor.stats.items():
                ticks, then = last[name]
                rate = (stats.ticks - ticks) / max(now - then, 1e-9)
                last[name] = (stats.ticks, now)
                parts.append(f"{name} {rate:.0f}/s p99 {self._jitter_p99(stats):.0f} µs "
                             f"overruns {stats.overruns} missed {stats.missed}")
            writer = self.executor.recording.writer
            if writer is not None:
                parts.append(f"rec {writer.bytes / 1e6:.1f} MB")
            self.stream.write("\r\x1b[K" + " | ".join(parts))
            self.stream.flush()
        self.stream.write("\r\x1b[K")
        self.stream.flush()

    @staticmethod
    def _jitter_p99(stats) -> float:
        n = min(stats.ticks, stats.window, JITTER_TICKS)
        if n == 0:
            return 0.0
        end = stats.ticks % stats.window
        index = np.arange(end - n, end) % stats.window
        return float(np.percentile(stats.late_ns[index], 99)) / 1e3
