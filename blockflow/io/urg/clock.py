"""The host's clock, injected into the URG client, driver and emulator.

A clock has `now()` (monotonic seconds) and `sleep(seconds, until=None)` (wait, or until the
event `until` is set; returns whether it was). Production uses `WALL_CLOCK`; a simulation or
a test passes `blockflow.sim.urg.clock.SimClock`, on which timeouts pass without waiting.
"""

from __future__ import annotations

import threading
import time


class WallClock:
    """time.monotonic; sleeps really wait."""

    @staticmethod
    def now() -> float:
        return time.monotonic()

    @staticmethod
    def sleep(seconds: float, until: threading.Event | None = None) -> bool:
        if until is not None:
            return until.wait(max(seconds, 0.0))
        time.sleep(max(seconds, 0.0))
        return False


WALL_CLOCK = WallClock()
