"""The `laser_scanner` block (thesis 4.4.2.1): the robot's URG-04LX through the SCIP 2.0
driver. Its simulated counterpart is `blockflow.sim.laser` (`laser_scanner_sim`); both
share `ScanBlock`: the outputs of a scan and how one is delivered.
"""

from __future__ import annotations

import logging
import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ...block import Block, BlockParams, Output
from ...registry import register
from ...units import Duration

log = logging.getLogger(__name__)


class ScanParams(BlockParams):
    start: int = Field(44, ge=0, le=768, description="first step (URG-04LX: 44)")
    end: int = Field(725, ge=0, le=768, description="last step (URG-04LX: 725)")
    cluster: int = Field(1, ge=1, le=99, description="steps per value")
    encoding: Literal[2, 3] = Field(3, description="characters per value: 3 (MD/GD) or 2 (MS/GS)")

    @model_validator(mode="after")
    def _steps(self):
        if self.end < self.start:
            raise ValueError(f"step range {self.start}..{self.end} is empty")
        return self


def value_count(p: ScanParams) -> int:
    """Values per scan: (end - start + 1) / cluster, a partial last group counted."""
    return -(-(p.end - p.start + 1) // p.cluster)


class ScanBlock(Block):
    """A scan as outputs, in {S}: fixed-size arrays `ranges` (NaN where the device sent an
    error code) and `angles` of the (end - start + 1) / cluster values. `scans` counts the
    delivered scans, `failures` the lost ones."""

    Params = ScanParams
    stamp = "self"      # the scan's own time (device: host receive time; sim: its tick)
    ranges = Output(lambda p: (value_count(p),), finite=False, doc="distance per ray, NaN: none", unit="m")
    angles = Output(lambda p: (value_count(p),), doc="ray angle in {S}, CCW", unit="rad")

    def setup(self):
        p = self.p
        first = p.start + p.cluster * np.arange(value_count(p))
        centre = (first + np.minimum(first + p.cluster - 1, p.end)) / 2.0   # as the driver
        self.angles.value[:] = (centre - 384) * (2 * math.pi / 1024)
        self.ranges.value[:] = np.nan
        self.scans = 0
        self.failures = 0

    def deliver(self, scan, timestamp: int) -> None:
        """Put a Scan on the outputs, stamped `timestamp` (ns)."""
        if len(scan.ranges_m) != self.ranges.shape[0]:
            self.failures += 1
            log.warning("%s: scan with %d values, expected %d: skipped", self.name,
                        len(scan.ranges_m), self.ranges.shape[0])
            return
        self.ranges.value[:] = scan.ranges_m
        self.angles.value[:] = scan.angles
        self.ranges.timestamp = self.angles.timestamp = int(timestamp)
        self.scans += 1

    def summary(self):
        return {"scans": self.scans, "failures": self.failures}


class LaserScannerParams(ScanParams):
    port: str = Field("/dev/ttyPSC1", description="the scanner: a serial device or pty, or "
                      "'host:port' (TCP)")
    baudrate: Literal[19200, 57600, 115200] = Field(
        115200, description="serial bit rate to switch to with SS (the URG-04LX's rates)")
    max_age: Duration = Field(0.5, gt=0, description="the oldest scan that is still fresh "
                              "(output `fresh`; 115200 baud: a full MD scan every 200 ms)")


@register("laser_scanner")
class LaserScanner(ScanBlock):
    """The latest scan of a Hokuyo URG-04LX over SCIP 2.0 (4.4.2.1), in {S}.

    A `UrgDriver` reads continuous scans (MD/MS) in its own thread; each tick takes the
    newest complete one. Its timestamp is the scan's host receive time in the domain's
    clock; the scan was measured earlier (transmission takes ~150-185 ms), which
    `transition_laser_data` accounts for with its `scan_latency`. Nothing raises into the
    tick: a lost or corrupt scan is counted by the driver (summary) and the last one stays.

    `age` says how old the newest scan is (s since its last byte came; since `start` before
    the first) and `fresh` is 1 while that is at most `max_age`, else 0: a safety levels
    file checks it as an input, so that a scanner silent for longer raises its event. The
    safety system runs in the control domain, so the graph passes it through a transition
    (`blockflow validate` says so otherwise)::

        laser_fresh: {type: transition, domain: control, inputs: {u: laser.fresh}}  # graph
        inputs: {laser_fresh: {source: laser_fresh.y}}      # levels file; true: value > 0.5
        levels: {Drive_joystick: {inputs: {laser_fresh: {check: true, event: Laser_silent}}}}

    (fresh is computed in the laser domain's ticks: it goes 0 within max_age + one laser
    period of the last scan.)
    """

    Params = LaserScannerParams
    age = Output(doc="time since the newest scan arrived (since start before the first)",
                 unit="s", stamp="clock")
    fresh = Output(doc="1 while age <= max_age, else 0 (a safety input: scanner silent)",
                   stamp="clock")

    def setup(self):
        if self.p.port.strip().startswith("emulator:"):
            raise ValueError(f"port {self.p.port!r}: the emulated scanner is its own block: "
                             "type: laser_scanner_sim, params: {world: <world file>}")
        super().setup()
        self.age.value = 0.0
        self.fresh.value = 0.0
        self._driver = None
        self._last_seq = -1

    def start(self):
        from ...devices import check_path
        from .driver import UrgDriver
        from .transport import parse_port_spec
        p = self.p
        kind, where, _ = parse_port_spec(p.port)
        if kind == "serial" and not where.upper().startswith("COM"):
            check_path("laser port", where, self.name)  # listed with the other missing devices
        self._driver = UrgDriver(p.port, p.start, p.end, p.cluster, p.encoding,
                                 mode="continuous", baudrate=p.baudrate).start()

    def step(self, t):
        driver = self._driver
        if driver is None:
            return
        scan = driver.latest(None)
        now_ns = round(driver.clock.now() * 1e9)
        since = round(driver.started_at * 1e9) if scan is None else scan.host_time_ns
        age = max(now_ns - since, 0)
        if scan is not None and scan.seq != self._last_seq:
            self._last_seq = scan.seq
            self.deliver(scan, t - age)
        self.age.value = age * 1e-9
        self.fresh.value = 1.0 if age * 1e-9 <= self.p.max_age else 0.0

    def close(self):
        if self._driver is not None:
            self._driver.close()
            self._driver = None

    def summary(self):
        out = super().summary()
        if self._driver is not None:
            stats = self._driver.stats
            out.update(checksum_errors=stats.checksum_errors, dropped=stats.dropped,
                       wrong_length=stats.wrong_length, out_of_range=stats.out_of_range,
                       timeouts=stats.timeouts, disconnects=stats.disconnects,
                       discarded=stats.discarded)
        return out
