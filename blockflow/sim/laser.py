"""The `laser_scanner_sim` block: the URG-04LX in a simulated world, read by the robot's own
SCIP 2.0 client (`blockflow.io.urg.client`) from an emulated unit (`blockflow.sim.urg`)
over a line in memory, on simulated time.
"""

from __future__ import annotations

import logging
import math
import os

from pydantic import Field

from ..block import Input
from ..blocks.omnimobot.robot import SCANNER_MOUNT
from ..io.urg.block import ScanBlock, ScanParams
from ..io.urg.client import connect
from ..io.urg.scip import ScipError
from ..io.urg.transport import DEFAULT_BAUDRATE
from ..registry import register
from ..units import Period

log = logging.getLogger(__name__)


class LaserScannerSimParams(ScanParams):
    world: str = Field(description="the world file (walls, boxes, segments), relative to "
                       "the working directory")
    mount: tuple[float, float, float] = Field(SCANNER_MOUNT, description="scanner pose in "
                                              "{L}: x, y [m], heading [rad]")
    noise_mm: float = Field(0.0, ge=0, description="range noise, standard deviation [mm]")
    seed: int | None = Field(0, description="noise seed")
    scan_period: Period = Field(0.1, gt=0, description="time per revolution (URG-04LX: "
                                 "100 ms); simulated, so it costs no time")


@register("laser_scanner_sim")
class LaserScannerSim(ScanBlock):
    """The simulated URG-04LX (4.4.2.1): the scan the robot's client reads from an emulated
    unit at the robot's pose, one laser period old, as on the robot (4.4.1.2).

    Each tick moves the emulated sensor to the input `pose` (robot in {G}, through `mount`),
    asks it over SCIP for one scan (MD with count 1: the unit answers with the first scan it
    begins after the command, so one taken at this pose) and delivers that scan at the next
    tick, stamped with that tick's time. The unit runs on its own simulated clock, set
    forward to each tick's time: the client's wait for the scan (up to one revolution and
    the beam's way to the last step) passes on that clock, so no tick waits on the wall
    clock and every run is the same, with range noise too (one scan, one draw, per tick).
    A lost scan (e.g. a corrupt reply injected through `emulator`) is counted in `failures`;
    the next tick reconnects.
    """

    Params = LaserScannerSimParams
    pose = Input(3, default=(0.0, 0.0, 0.0), doc="robot pose in {G}: x, y, phi_GL",
                 unit="m, m, rad")

    def setup(self):
        from .world import World
        path = self.p.world
        if not os.path.isfile(path):
            raise ValueError(f"world file not found: {path!r} (relative to the working "
                             f"directory {os.getcwd()!r})")
        self._world = World.from_file(path)    # a bad world file fails here, at validation
        super().setup()
        self.emulator = None
        """The UrgEmulator, once started (e.g. for fault injection)."""
        self._clock = self._client = None
        self._held = None                      # the scan to deliver at the next tick

    def start(self):
        from .urg import SimClock, UrgEmulator
        p = self.p
        self._clock = SimClock()
        self.emulator = UrgEmulator(self._world, pose=self._sensor_pose(),
                                    noise_mm=p.noise_mm, seed=p.seed,
                                    scan_period=p.scan_period, clock=self._clock)

    def step(self, t):
        if self._held is not None:
            self.deliver(self._held, t)
        self._held = self._scan_here(t) if self.emulator is not None else None

    def _scan_here(self, t):
        """Move the sensor to this tick's pose and read one scan taken there; None on
        failure (counted; the next tick reconnects)."""
        p = self.p
        self._clock.advance_to(t * 1e-9)
        try:
            if self._client is None:
                self._client, _ = connect(self.emulator.open_link, DEFAULT_BAUDRATE,
                                          clock=self._clock)
            self.emulator.set_pose(*self._sensor_pose())
            client = self._client
            client.start_continuous(p.start, p.end, p.cluster, p.encoding, count=1)
            scan = client.read_scan(self._clock.now() + client.data_timeout(
                p.start, p.end, p.cluster, p.encoding))
            if scan is None:
                raise ScipError("no scan within its timeout")
            return scan
        except (ScipError, OSError) as error:
            self.failures += 1
            log.warning("%s: no scan: %s", self.name, error)
            if self._client is not None:
                self._client.transport.close()
                self._client = None
            return None

    def _sensor_pose(self):
        x, y, phi = (float(v) for v in self.pose.value)
        mx, my, mphi = self.p.mount
        c, s = math.cos(phi), math.sin(phi)
        return x + c * mx - s * my, y + s * mx + c * my, phi + mphi

    def close(self):
        if self._client is not None:
            self._client.transport.close()
        if self.emulator is not None:
            self.emulator.close()
        self._client = self.emulator = None
