"""Simulated time for the URG emulator and the SCIP client: waits cost nothing.

`SimClock` has the interface of `blockflow.io.urg.clock.WallClock` (`now()`, `sleep()`),
but its time moves only when someone sleeps on it or sets it forward: a client that waits
for a reply over `links.MemoryLink` sleeps until the device's next output is due, so a
timeout or a scan period passes in no wall time, and every run is the same.
"""

from __future__ import annotations

import threading


class SimClock:
    """Monotonic simulated seconds, starting at `start`."""

    def __init__(self, start: float = 0.0):
        self._t = float(start)

    def now(self) -> float:
        return self._t

    def advance_to(self, t: float) -> None:
        """Set the time forward to t (never back)."""
        if t > self._t:
            self._t = float(t)

    def sleep(self, seconds: float, until: threading.Event | None = None) -> bool:
        """Let `seconds` pass at once; returns whether `until` is set (as Event.wait would)."""
        if seconds > 0:
            self._t += seconds
        return until is not None and until.is_set()
