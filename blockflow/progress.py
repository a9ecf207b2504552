"""What a person sees while a run goes on: a progress bar on the simulated clock, a one-line
live status on the wall clock (level, tick rate, jitter p99, overruns, missed ticks, the
recording's size), both on stderr from a thread that reads the executor's counters (the
ticks are not touched). Only when stderr is a terminal and not in CI; the bar only when the
run lasts more than ~2 s (it appears after 2 s).

While the status line shows, what else is printed to the same terminal (a level change, a
reply to the keyboard, a warning: any `print` to sys.stdout or sys.stderr) starts on a clean
line and the status is drawn again under it: `Monitor.start` puts a `_Through` in front of
those streams (as rich's Live does for its bar), `stop` takes it away. The status is cut to
the terminal's width."""

from __future__ import annotations

import io
import os
import shutil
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
        self._lock = threading.RLock()   # (a signal handler may print inside a print)
        self._line = ""                  # the status, as last made
        self._shown = False              # it is on the terminal, the cursor at its end
        self._partial = False            # another line is half written (print's text, no end)
        self._through: dict[str, _Through] = {}

    def start(self) -> "Monitor":
        if wanted(self.stream):
            if self.clock != "sim":       # (rich's bar redirects the streams itself)
                for name in ("stdout", "stderr"):
                    stream = getattr(sys, name)
                    if _same_terminal(stream, self.stream):
                        self._through[name] = _Through(self, stream)
                        setattr(sys, name, self._through[name])
            self._thread = threading.Thread(target=self._run, name="progress", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join()
        for name, through in self._through.items():
            if getattr(sys, name) is through:   # (not if someone replaced it since)
                setattr(sys, name, through.stream)
        self._through = {}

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
            with self._lock:
                self._line = " | ".join(parts)
                self._draw()
        with self._lock:
            self._clear()

    def _draw(self) -> None:
        """The status, cut to the terminal's width (unless another line is half written)."""
        if self._line and not self._partial and not self._done.is_set():
            width = _columns(self.stream) - 1      # (the last column would wrap on some)
            self.stream.write("\r\x1b[K" + self._line[:max(width, 1)])
            self.stream.flush()
            self._shown = True

    def _clear(self) -> None:
        if self._shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._shown = False

    def write_through(self, stream, text: str) -> int:
        """Write `text` to `stream` (on the status's terminal) on a clean line; the status
        again under it once the line is complete."""
        with self._lock:
            self._clear()
            written = stream.write(text)
            if text:
                self._partial = not text.endswith("\n")
            if not self._partial:
                stream.flush()
                self._draw()
            return written

    @staticmethod
    def _jitter_p99(stats) -> float:
        n = min(stats.ticks, stats.window, JITTER_TICKS)
        if n == 0:
            return 0.0
        end = stats.ticks % stats.window
        index = np.arange(end - n, end) % stats.window
        return float(np.percentile(stats.late_ns[index], 99)) / 1e3


class _Through:
    """sys.stdout or sys.stderr while the status shows: writes go through
    `Monitor.write_through`; everything else is the stream's."""

    def __init__(self, monitor: Monitor, stream):
        self.monitor, self.stream = monitor, stream

    def write(self, text: str) -> int:
        return self.monitor.write_through(self.stream, text)

    def writelines(self, lines) -> None:
        for line in lines:
            self.write(line)

    def __getattr__(self, name):
        return getattr(self.stream, name)


def _same_terminal(stream, terminal) -> bool:
    """Does `stream` write to the terminal `terminal` writes to?"""
    if stream is terminal:
        return True
    try:
        if not stream.isatty():
            return False
        mine, theirs = os.fstat(stream.fileno()), os.fstat(terminal.fileno())
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return False
    return (mine.st_dev, mine.st_ino, mine.st_rdev) == (theirs.st_dev, theirs.st_ino,
                                                        theirs.st_rdev)


def _columns(stream) -> int:
    """The width of `stream`'s terminal (COLUMNS if set, as shutil.get_terminal_size)."""
    try:
        return int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        pass
    try:
        return os.get_terminal_size(stream.fileno()).columns or 80
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return shutil.get_terminal_size().columns
