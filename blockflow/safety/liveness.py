"""Liveness on the wall clock: a domain without a tick for N of its periods is a fault.

A domain's own thread cannot tell that it is stuck; `StallMonitor` is a thread of its own
that looks at every domain's last tick start (`TickStats.last_start`, the run's origin before
the first tick) a few times per stall limit and reports `stall` to the safety system once
per stall (again only after the domain has ticked since). Missed deadlines, which a domain
counts itself when it comes back, are the executor's `on_missed` listeners.
"""

from __future__ import annotations

import threading
import time


class StallMonitor:
    def __init__(self, executor, periods: float, report):
        self.executor = executor
        self.periods = periods
        self.report = report
        self._limits = {d.name: int(periods * d.period_ns) for d in executor.domains}
        shortest = min(self._limits.values(), default=50_000_000)
        self.interval = min(max(shortest / 4e9, 0.001), 0.05)     # [s]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="stall monitor", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)

    def _run(self) -> None:
        executor = self.executor
        reported: dict[str, int | None] = {}
        stopping = getattr(executor, "_stop", None)
        while not self._stop.wait(self.interval):
            if stopping is not None and stopping.is_set():
                return                           # the run is ending: the domains stop
            origin = getattr(executor, "origin_ns", 0)
            now = time.monotonic_ns()
            for domain in executor.domains:
                stats = executor.stats[domain.name]
                last = stats.last_start if stats.last_start is not None else origin
                if reported.get(domain.name) == last:
                    continue                     # this stall is reported already
                since = now - last
                if since > self._limits[domain.name]:
                    reported[domain.name] = last
                    self.report("stall", f"domain '{domain.name}' had no tick for "
                                         f"{since / 1e6:.1f} ms ({since / domain.period_ns:.0f} "
                                         f"periods; limit {self.periods:g})")
