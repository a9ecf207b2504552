"""The emulated URG-04LX in a 2-D world: a `UrgDevice` that scans a `World`, served over a
pseudo-terminal or TCP (background threads, wall clock) or in memory (on any clock).

    python -m blockflow.sim.urg --pty              # prints the pty path to open
    python -m blockflow.sim.urg --tcp [PORT]       # 127.0.0.1, Hokuyo's port 10940

In-process (tests, simulation)::

    emu = UrgEmulator(World.from_file("graphs/worlds/box_ahead.yaml"), pose=(0, 0, 0))
    path = emu.serve_pty()            # or: port = emu.serve_tcp(0)
    emu.set_pose(x, y, phi)           # sensor pose in the world: m, m, rad (front = +phi)
    emu.close()

    emu = UrgEmulator(world, clock=SimClock())
    client, _ = connect(emu.open_link, 115200, clock=emu.clock)   # a line in memory

Over a pty the emulator honours the bit rate the client set on it (termios): commands sent
at a rate other than the unit's are not understood and its answers arrive as line noise
(`links.line_noise`), until both sides agree; `SS` switches the unit's rate after its `00`
reply, as on the device. So a client must find the rate (19200 at power-on) and negotiate
with SS, as Hokuyo's library and `blockflow.io.urg.client.connect` do. TCP has no rate.

Measurements, where no source says what a real unit does (see SCIP2.md): no echo within
20..5600 mm → 0 (as the real unit reports over open space); steps outside 44..725 → 19
("non-measurable step"); in 2-character encoding, distances above 4095 → 0.
"""

from __future__ import annotations

import math
import select
import socket
import threading
from collections import OrderedDict, deque
from pathlib import Path

import numpy as np

from ...io.urg.clock import WALL_CLOCK, WallClock
from ...io.urg.scip import ERROR_CODE_LIMIT, URG04LX_MAX_STEP, LineSplitter
from ..world import World
from .device import (AMAX, AMIN, CODE_NO_ECHO, CODE_NOT_MEASURABLE, DMAX, DMIN, FRONT,
                     NOISE_CODES, SCAN_PERIOD, STEP_ANGLE, Faults, UrgDevice, group_values)
from .links import MemoryLink, PtyLink, TcpLink, line_noise
from .raycast import FanCaster

DEFAULT_TCP_PORT = 10940
DEFAULT_WORLD = {
    "walls": [[[-2.0, -2.0], [4.0, -2.0], [4.0, 2.0], [-2.0, 2.0], [-2.0, -2.0]]],
    "boxes": [{"center": [2.0, 0.5], "size": [0.4, 0.4]}],
}
"""A 6 m × 4 m room with one box, used when no world is given."""


class UrgEmulator:
    """A URG-04LX in a 2-D world, served over a pty or TCP (background threads on the wall
    clock) or over in-memory lines (`open_link`, on any clock).

    world: a `World`, a YAML path, or None (`DEFAULT_WORLD`). pose: the sensor's (x, y, phi)
    in the world, m and rad. noise_mm: standard deviation of Gaussian range noise (seeded by
    `seed`). error_rate: fraction of valid steps replaced by a random error code (0, 7, 10).
    wire_speed: pace the output at the current bit rate (8N1: 10 bits per byte); baudrate is
    the power-on rate (the URG-04LX's RS-232 default is 19200; `SS` changes it). clock: the
    device's time (`now()`, `sleep()`); a `SimClock` for in-memory lines on simulated time.
    """

    CHUNK = 16

    def __init__(self, world: World | str | Path | None = None, pose=(0.0, 0.0, 0.0), *,
                 noise_mm: float = 0.0, seed: int | None = None, error_rate: float = 0.0,
                 wire_speed: bool = False, baudrate: int = 19200,
                 scan_period: float = SCAN_PERIOD, scip1: bool = False,
                 serial: str = "H0000000", history: int = 256, clock=WALL_CLOCK):
        if world is None:
            world = World.from_dict(DEFAULT_WORLD)
        elif not isinstance(world, World):
            world = World.from_file(world)
        self.world = world
        self.clock = clock
        self.noise_mm = float(noise_mm)
        self.error_rate = float(error_rate)
        if not self.noise_mm >= 0.0:
            raise ValueError(f"noise_mm must be at least 0, got {noise_mm}")
        if not 0.0 <= self.error_rate <= 1.0:
            raise ValueError(f"error_rate is a fraction from 0 to 1, got {error_rate}")
        self.wire_speed = bool(wire_speed)
        self._rng = np.random.default_rng(seed)
        self._pose = tuple(float(v) for v in pose)
        self._pose_lock = threading.Lock()
        self._poses: deque[tuple[float, tuple[float, float, float]]] = deque(
            [(-math.inf, self._pose)], maxlen=512)
        self._history: OrderedDict[int, np.ndarray] = OrderedDict()
        self._history_len = history
        self._steps = np.arange(URG04LX_MAX_STEP + 1)
        self._angles = (self._steps - FRONT) * STEP_ANGLE
        self._outside = (self._steps < AMIN) | (self._steps > AMAX)
        self._caster = FanCaster(world, self._angles, compiled=not isinstance(clock, WallClock))
        self.device = UrgDevice(self._measure, scan_period=scan_period, baudrate=baudrate,
                                scip1=scip1, serial=serial, clock=clock)
        self._closed = threading.Event()
        self._threads: list[threading.Thread] = []
        self._link = None
        self._link_lock = threading.Lock()
        self._server: socket.socket | None = None
        self.path: str | None = None
        self.port: int | None = None
        self.bytes_sent = 0
        self.bytes_misheard = 0
        """Bytes the client sent at a bit rate other than the unit's (not understood)."""
        self.connections = 0

    # -------------------------------------------------------------- world and truth
    def set_pose(self, x: float, y: float, phi: float) -> None:
        """Move the sensor: position in m, heading (its front, step 384) in rad.

        A scan uses the pose that was set when its beam passed the front (step 384)."""
        pose = (float(x), float(y), float(phi))
        with self._pose_lock:
            self._pose = pose
            self._poses.append((self.clock.now(), pose))

    def pose_at(self, t: float) -> tuple[float, float, float]:
        """The pose in effect at clock time t."""
        with self._pose_lock:
            for when, pose in reversed(self._poses):
                if when <= t:
                    return pose
            return self._poses[0][1]   # older than the history kept

    @property
    def pose(self) -> tuple[float, float, float]:
        return self._pose

    def true_distances(self, pose=None) -> np.ndarray:
        """Noise-free ray-cast distance in m for steps 0..768 (inf where nothing is hit)."""
        x, y, phi = self._pose if pose is None else pose
        if self._caster.world is not self.world:
            self._caster = FanCaster(self.world, self._angles, self._caster.compiled)
        return self._caster.cast(x, y, phi)

    def true_raw(self, pose=None) -> np.ndarray:
        """Noise-free raw values (mm or error code) for steps 0..768, as the device would send."""
        d_mm = self.true_distances(pose) * 1000.0
        return self._to_raw(d_mm)

    def _to_raw(self, d_mm: np.ndarray) -> np.ndarray:
        ok = (d_mm >= DMIN) & (d_mm <= DMAX)            # (neither inf nor NaN is)
        raw = np.where(ok, np.rint(np.where(ok, d_mm, 0.0)), CODE_NO_ECHO).astype(np.int64)
        raw[self._outside] = CODE_NOT_MEASURABLE
        return raw

    def _measure(self, timestamp: int, t: float | None = None) -> np.ndarray:
        d_mm = self.true_distances(None if t is None else self.pose_at(t)) * 1000.0
        if self.noise_mm > 0:
            d_mm = d_mm + self._rng.normal(0.0, self.noise_mm, d_mm.shape)
            d_mm = np.where(np.isfinite(d_mm), np.maximum(d_mm, DMIN), d_mm)
        raw = self._to_raw(d_mm)
        if self.error_rate > 0:
            hit = (self._rng.random(raw.shape) < self.error_rate) & (raw >= ERROR_CODE_LIMIT)
            raw[hit] = self._rng.choice(NOISE_CODES, size=int(hit.sum()))
        self._history[timestamp] = raw
        while len(self._history) > self._history_len:
            self._history.popitem(last=False)
        return raw

    def truth(self, timestamp_ms: int) -> np.ndarray | None:
        """Raw values (steps 0..768) of the scan sent with this device timestamp."""
        return self._history.get(int(timestamp_ms))

    def expected(self, timestamp_ms: int, start: int, end: int, cluster: int = 1,
                 nchars: int = 3) -> np.ndarray | None:
        """The values the device sent for that scan and request (after grouping)."""
        raw = self.truth(timestamp_ms)
        if raw is None:
            return None
        values = group_values(raw[start:end + 1], cluster)
        return np.where(values > 4095, CODE_NO_ECHO, values) if nchars == 2 else values

    # -------------------------------------------------------------- faults
    @property
    def faults(self) -> Faults:
        return self.device.faults

    def corrupt_next(self, n: int = 1) -> None:
        """Give the next n scan replies a wrong checksum on one data block."""
        self.device.faults.corrupt_scans += n

    def truncate_next(self, n: int = 1) -> None:
        """Drop 5 bytes from one data block of each of the next n scan replies."""
        self.device.faults.truncate_scans += n

    def go_silent(self, seconds: float) -> None:
        """Neither read nor answer for `seconds` (a hung unit); then carry on."""
        self.device.faults.silent_until = self.clock.now() + seconds

    def answer_late(self, seconds: float) -> None:
        """Read commands but answer none for `seconds`; then every reply owed, in order."""
        self.device.faults.late_until = self.clock.now() + seconds

    def disconnect(self) -> None:
        """Drop the current TCP client or in-memory line (the server keeps listening)."""
        with self._link_lock:
            if isinstance(self._link, (TcpLink, MemoryLink)):
                self._link.close()

    # -------------------------------------------------------------- serving
    def open_link(self, baudrate: int = 19200) -> MemoryLink:
        """A new in-memory serial line to the device, opened by the host at `baudrate` (a
        transport; it replaces the previous line, as a new client of the TCP server does)."""
        link = MemoryLink(self.device, self.clock, baudrate, wire_speed=self.wire_speed)
        with self._link_lock:
            old, self._link = self._link, link
        if isinstance(old, MemoryLink):
            old.close()
        self.connections += 1
        return link

    def serve_pty(self) -> str:
        """Serve on a new pseudo-terminal; returns the path a client opens (e.g. /dev/pts/5)."""
        self._need_wall_clock()
        link = PtyLink()
        self.path = link.path
        with self._link_lock:
            self._link = link
        self._start(self._serve_link, link, name="urg-emulator-pty")
        return link.path

    def serve_tcp(self, port: int = DEFAULT_TCP_PORT, host: str = "127.0.0.1") -> int:
        """Listen on host:port (port 0: any free port); returns the port. One client at a time;
        a new client replaces the previous one."""
        self._need_wall_clock()
        srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        srv.bind((host, port))
        srv.listen(2)
        srv.settimeout(0.1)
        self._server = srv
        self.port = srv.getsockname()[1]
        self._start(self._accept_loop, srv, name="urg-emulator-tcp")
        return self.port

    def _need_wall_clock(self) -> None:
        if not isinstance(self.clock, WallClock):
            raise ValueError("a pty or TCP client runs on the wall clock: serve it with the "
                             "emulator's default clock (in-memory lines: open_link)")

    def _start(self, target, *args, name):
        t = threading.Thread(target=target, args=args, name=name, daemon=True)
        self._threads.append(t)
        t.start()

    def _accept_loop(self, srv: socket.socket):
        while not self._closed.is_set():
            try:
                sock, _ = srv.accept()
            except socket.timeout:
                continue
            except OSError:
                return
            link = TcpLink(sock)
            with self._link_lock:
                old, self._link = self._link, link
            if old is not None:
                old.close()
            self._start(self._serve_link, link, name="urg-emulator-client")

    def _serve_link(self, link):
        """Read commands, hand them to the device, send its output (paced at wire speed)."""
        dev = self.device
        self.connections += 1
        splitter = LineSplitter()
        tx = bytearray()
        marks: list[tuple[int, int]] = []   # (byte offset, new bit rate after that byte)
        queued = sent = 0
        line_baud = dev.baudrate
        line_free = 0.0
        try:
            while not self._closed.is_set() and not link.closed:
                now = self.clock.now()
                silent = now < dev.faults.silent_until
                waits = [0.05]
                nd = dev.next_due()
                if nd is not None and not silent:
                    waits.append(nd - now)
                if tx and not silent:
                    waits.append(line_free - now if self.wire_speed else 0.002)
                if silent:
                    waits.append(dev.faults.silent_until - now)
                try:
                    r, _, _ = select.select([link], [], [], max(0.0, min(waits)))
                except (OSError, ValueError):
                    break
                if r:
                    data = link.recv()
                    if data is None:
                        break
                    host = link.host_baudrate()
                    if data and host is not None and host != line_baud:
                        self.bytes_misheard += len(data)
                        data = b""          # sent at another rate: noise to the unit's UART
                    if data and not silent:
                        now = self.clock.now()
                        for line in splitter.feed(data):
                            dev.receive(line, now)
                if silent:
                    continue
                now = self.clock.now()
                for data, new_baud in dev.due(now, tx_busy=bool(tx)):
                    tx += data
                    queued += len(data)
                    if new_baud:
                        marks.append((queued, new_baud))
                if not tx:
                    continue
                if self.wire_speed and now < line_free - 0.0005:
                    continue
                # up to the next change of rate, in CHUNKs at wire speed
                n = min(len(tx), marks[0][0] - sent if marks else len(tx),
                        self.CHUNK if self.wire_speed else len(tx))
                host = link.host_baudrate()
                if host is not None and host != line_baud:    # the client reads noise
                    link.send(line_noise(bytes(tx[:n]), line_baud, host))
                else:
                    n = link.send(bytes(tx[:n]))
                if self.wire_speed:
                    # keep the average rate exact: catch up on small scheduling delays
                    start = line_free if now - line_free < 0.005 else now
                    line_free = start + n * 10.0 / line_baud
                del tx[:n]
                sent += n
                self.bytes_sent += n
                while marks and marks[0][0] <= sent:
                    line_baud = marks.pop(0)[1]
        finally:
            with dev._lock:
                dev.stream = None   # a dropped client ends a running MD/MS
            if isinstance(link, TcpLink):
                link.close()

    def close(self) -> None:
        """Stop serving and release the pty / socket."""
        self._closed.set()
        if self._server is not None:
            try:
                self._server.close()
            except OSError:
                pass
        for t in self._threads:
            t.join(timeout=2.0)
        with self._link_lock:
            if self._link is not None:
                self._link.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
