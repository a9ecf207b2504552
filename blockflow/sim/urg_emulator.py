"""A Hokuyo URG-04LX emulator: SCIP 2.0 over a pseudo-terminal or TCP, scanning a 2-D world.

    python -m blockflow.io.urg_emulator --pty              # prints the pty path to open
    python -m blockflow.io.urg_emulator --tcp [PORT]       # 127.0.0.1, Hokuyo's port 10940

In-process (tests, simulation)::

    emu = UrgEmulator(World.from_file("graphs/worlds/box_ahead.yaml"), pose=(0, 0, 0))
    path = emu.serve_pty()            # or: port = emu.serve_tcp(0)
    emu.set_pose(x, y, phi)           # sensor pose in the world: m, m, rad (front = +phi)
    emu.close()

The device (`UrgDevice`) answers like a real unit, as documented in Hokuyo's SCIP 2.0
specification and summarised in shared/reference/scip/SCIP2.md: the echo (with its `;tag`),
status + checksum, payload, LF LF; `SCIP2.0` → `0Ee` when already in 2.0; `QT`, `RS`, `BM`
(`02` when already on), `CR` (`03` already at that speed), `TM0/1/2`, `SS` (the bit rate
changes only after the `00` reply is sent), `VV`/`PP`/`II`, `GD/GS` (at once, the latest scan
whose requested steps are complete, "the latest measurement data" [S-13]: the real unit's GD
scan was stamped ≈95 ms before the request, 6 ms after the preceding II's TIME), `MD/MS`
(ack, then a message per scan taken after the command, with the remaining-scans count in the
echo; count 00 = until `QT`); 0C/0E/0G/0H for malformed commands.
Scans: 1024 steps per turn (2π/1024), steps 0..768, front = step 384, CCW positive, one turn
per 100 ms (600 rpm), ranges 20..5600 mm, the timestamp a 24-bit ms timer at step 0.

Choices where no source says what a real unit does (see SCIP2.md):
- no echo within 20..5600 mm → 0 (as the real unit reports over open space); steps outside
  44..725 → 19 ("non-measurable step"); in 2-character encoding, distances above 4095 → 0.
- a cluster outputs the minimum valid value of its steps, or the first step's code when all
  are errors; a partial last group is sent.
- MD/MS when the link is slower than the scanner (`wire_speed`, e.g. 3-character full scans at
  115200 baud): a scan that falls due while the previous one is still being sent is skipped and
  does not count towards the remaining scans.
- CR changes no timing; the emulated motor always turns at 600 rpm.
"""

from __future__ import annotations

import argparse
import heapq
import itertools
import logging
import math
import os
import select
import signal
import socket
import sys
import threading
import time
import tty
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.urg.scip import (ERROR_CODE_LIMIT, TAG_MAX, TAG_PATTERN, TIMESTAMP_MODULUS, URG04LX_MAX_STEP,
                   URG04LX_PARAMETERS, LineSplitter, encode, format_reply, keyvalue_line,
                   parse_command, scan_payload, with_sum)
from .world import World

log = logging.getLogger(__name__)

ARES = 1024
FRONT = 384
AMIN, AMAX = 44, 725
DMIN, DMAX = 20, 5600
STEP_ANGLE = 2 * math.pi / ARES
SCAN_PERIOD = 0.1
DEFAULT_TCP_PORT = 10940
CODE_NO_ECHO = 0
CODE_NOT_MEASURABLE = 19
NOISE_CODES = (0, 7, 10)
"""Error codes the real unit sent in the recorded scan; `error_rate` draws from them."""

BAUDRATES_SUPPORTED = (19200, 57600, 115200)
BAUDRATES_KNOWN = (19200, 38400, 57600, 115200, 250000, 500000, 750000)
"""SS accepts these 6-digit rates [S-16]; 38400 and above 115200 are not URG-04LX rates (04)."""

PARAM_LENGTHS = {"VV": 0, "PP": 0, "II": 0, "BM": 0, "QT": 0, "RS": 0, "SCIP2.0": 0,
                 "CR": 2, "TM": 1, "SS": 6, "GD": 10, "GS": 10, "MD": 13, "MS": 13}

DEFAULT_WORLD = {
    "walls": [[[-2.0, -2.0], [4.0, -2.0], [4.0, 2.0], [-2.0, 2.0], [-2.0, -2.0]]],
    "boxes": [{"center": [2.0, 0.5], "size": [0.4, 0.4]}],
}
"""A 6 m × 4 m room with one box, used when no world is given."""


def group_values(raw: np.ndarray, cluster: int) -> np.ndarray:
    """Values sent for `raw` grouped by `cluster`: the minimum valid value of each group,
    or the group's first code when all its values are error codes."""
    n = max(int(cluster), 1)
    raw = np.asarray(raw, dtype=np.int64)
    if n == 1:
        return raw.copy()
    groups = -(-len(raw) // n)
    big = np.iinfo(np.int64).max
    padded = np.full(groups * n, big, dtype=np.int64)
    padded[:len(raw)] = raw
    g = padded.reshape(groups, n)
    valid = np.where((g >= ERROR_CODE_LIMIT) & (g != big), g, big).min(axis=1)
    return np.where(valid == big, g[:, 0], valid)


@dataclass
class Faults:
    """Faults to inject. Counters are consumed one per scan reply; `*_every` are periodic."""

    corrupt_scans: int = 0
    truncate_scans: int = 0
    corrupt_every: int = 0
    truncate_every: int = 0
    silent_until: float = 0.0
    """time.monotonic() until which the device neither reads nor sends (a hung unit)."""


@dataclass
class _Stream:
    echo_body: bytes
    tag: bytes | None
    start: int
    end: int
    cluster: int
    interval: int
    count: int
    remaining: int
    nchars: int
    next_k: int


class UrgDevice:
    """The URG-04LX's SCIP behaviour without I/O: command lines in, timed reply bytes out.

    `measure(timestamp_ms, t)` returns the raw values (mm or error codes) of steps 0..768 for
    the scan with that device timestamp, its beam passing the front at monotonic time t.
    `receive(line, now)` takes one command line; `due(now, tx_busy)` returns the (bytes,
    new bit rate or None) items whose time has come, in order.
    """

    def __init__(self, measure: Callable[[int, float], np.ndarray], *, scan_period: float = SCAN_PERIOD,
                 baudrate: int = 19200, scip1: bool = False, serial: str = "H0000000",
                 clock: Callable[[], float] = time.monotonic, timer_offset_ms: int = 0):
        self.measure = measure
        self.scan_period = float(scan_period)
        self.baudrate = int(baudrate)
        self.default_baudrate = int(baudrate)
        self.scip1 = scip1
        self.serial = serial
        self.faults = Faults()
        self.laser = False
        self.tm_mode = False
        self.motor_level = 0
        self.stream: _Stream | None = None
        self._clock = clock
        now = clock()
        self._t0 = now - timer_offset_ms / 1000.0
        self._epoch = now
        self._heap: list = []
        self._seq = itertools.count()
        self._cmd_due = 0.0
        self._scan_replies = 0
        self.commands = 0
        self.scans_sent = 0
        self.scans_skipped = 0
        self._lock = threading.RLock()
        self._handlers = {
            "VV": self._vv, "PP": self._pp, "II": self._ii, "BM": self._bm, "QT": self._qt,
            "RS": self._rs, "CR": self._cr, "TM": self._tm, "SS": self._ss,
            "GD": self._gd, "GS": self._gd, "MD": self._md, "MS": self._md,
            "SCIP2.0": lambda cmd, now: self._reply(cmd.line, "0E", now=now),
        }

    # -------------------------------------------------------------- time
    def timestamp(self, t: float) -> int:
        """Device time in ms (24-bit timer) at monotonic time t."""
        return int(math.floor((t - self._t0) * 1000.0 + 1e-6)) % TIMESTAMP_MODULUS

    def _scan_start(self, k: int) -> float:
        return self._epoch + k * self.scan_period

    def _next_scan(self, t: float) -> int:
        """Index of the first scan that starts at or after t."""
        return math.ceil((t - self._epoch) / self.scan_period - 1e-9)

    def _latest_scan(self, t: float, end: int) -> int:
        """Index of the newest scan whose steps up to `end` are complete at t (at least 0)."""
        return max(math.floor((t - self._epoch) / self.scan_period - (end + 1) / ARES + 1e-9), 0)

    def _ready(self, k: int, end: int) -> float:
        """When scan k's data up to `end` is complete (the beam has passed the end step)."""
        return self._scan_start(k) + (end + 1) / ARES * self.scan_period

    # -------------------------------------------------------------- output queue
    def _push(self, due: float, producer, new_baud: int | None = None) -> None:
        heapq.heappush(self._heap, (due, next(self._seq), producer, new_baud))

    def _reply(self, echo: bytes, status: str, payload=(), *, now: float, ready: float = 0.0,
               new_baud: int | None = None, producer=None) -> None:
        """Queue a command reply; replies leave in command order."""
        due = max(now, ready, self._cmd_due)
        self._cmd_due = due
        if producer is None:
            data = format_reply(echo, status, list(payload))
            producer = data
        self._push(due, producer, new_baud)

    def next_due(self) -> float | None:
        """The time of the next queued or streamed output, if any."""
        with self._lock:
            times = []
            if self._heap:
                times.append(self._heap[0][0])
            if self.stream is not None:
                times.append(self._ready(self.stream.next_k, self.stream.end))
            return min(times) if times else None

    def due(self, now: float, tx_busy: bool = False) -> list[tuple[bytes, int | None]]:
        """Outputs whose time has come: streamed scans and queued replies, in time order."""
        with self._lock:
            busy = tx_busy
            s = self.stream
            while s is not None and self._ready(s.next_k, s.end) <= now:
                k = s.next_k
                s.next_k += s.interval + 1
                if busy:
                    self.scans_skipped += 1
                    continue
                busy = True
                if s.count:
                    s.remaining -= 1
                echo = s.echo_body[:13] + b"%02d" % max(s.remaining, 0)
                if s.tag is not None:
                    echo += b";" + s.tag
                self._push(self._ready(k, s.end), self._scan_producer(
                    echo, "99", k, s.start, s.end, s.cluster, s.nchars))
                if s.count and s.remaining <= 0:
                    self.stream = None
                    self.laser = False
                    s = None
            out = []
            while self._heap and self._heap[0][0] <= now:
                _, _, producer, new_baud = heapq.heappop(self._heap)
                out.append((producer() if callable(producer) else producer, new_baud))
            return out

    # -------------------------------------------------------------- commands
    def receive(self, line: bytes, now: float) -> None:
        """Handle one command line (without its LF/CR). A bare LF is ignored."""
        if not line:
            return
        with self._lock:
            self.commands += 1
            if self.scip1:
                if line.startswith(b"SCIP2.0"):
                    self.scip1 = False
                    self.laser = False
                    self._reply(line, "0", now=now)
                else:
                    self._reply(line, "E", now=now)  # what a SCIP 1.1 unit answers here
                return
            cmd = parse_command(line)
            if cmd.tag is not None:
                if len(cmd.tag) > TAG_MAX:
                    return self._reply(line, "0G", now=now)
                if not TAG_PATTERN.match(cmd.tag):
                    return self._reply(line, "0H", now=now)
            if self.tm_mode and cmd.name != "TM":
                return self._reply(line, "0E", now=now)
            handler = self._handlers.get(cmd.name)
            if handler is None:
                return self._reply(line, "0E", now=now)
            if len(cmd.params) != PARAM_LENGTHS[cmd.name]:
                return self._reply(line, "0C", now=now)
            handler(cmd, now)

    def _info(self, cmd, now, items) -> None:
        self._reply(cmd.line, "00", [keyvalue_line(k, v) for k, v in items], now=now)

    def _vv(self, cmd, now):
        self._info(cmd, now, [("VEND", "Hokuyo Automatic Co.,Ltd."),
                              ("PROD", "SOKUIKI Sensor URG-04LX"),
                              ("FIRM", "3.1.04(02/Aug./2007)"),
                              ("PROT", "SCIP 2.0"), ("SERI", self.serial)])

    def _pp(self, cmd, now):
        self._info(cmd, now, list(URG04LX_PARAMETERS.items()))

    def _ii(self, cmd, now):
        def produce():
            t = self._clock()
            speed = ("Initial(600[rpm])<-Default setting by user" if self.motor_level == 0
                     else f"Level {self.motor_level:02d}")
            rate = (f"{self.baudrate}[bps]<-Default setting by user"
                    if self.baudrate == self.default_baudrate else f"{self.baudrate}[bps]")
            items = [("MODL", URG04LX_PARAMETERS["MODL"]),
                     ("LASR", "ON" if self.laser else "OFF"), ("SCSP", speed),
                     ("MESM", "CLASSIC" if self.laser else "IDLE"), ("SBPS", rate),
                     ("TIME", f"{self.timestamp(t):06X}"), ("STAT", "Sensor works well.")]
            return format_reply(cmd.line, "00", [keyvalue_line(k, v) for k, v in items])
        self._reply(cmd.line, "00", now=now, producer=produce)

    def _bm(self, cmd, now):
        status = "02" if self.laser else "00"
        self.laser = True
        self._reply(cmd.line, status, now=now)

    def _qt(self, cmd, now):
        self.stream = None
        self.laser = False
        self._reply(cmd.line, "00", now=now)

    def _rs(self, cmd, now):
        self.stream = None
        self.laser = False
        self.motor_level = 0
        self._t0 = now
        new = self.default_baudrate if self.baudrate != self.default_baudrate else None
        self.baudrate = self.default_baudrate
        self._reply(cmd.line, "00", now=now, new_baud=new)

    def _cr(self, cmd, now):
        if not cmd.params.isdigit():
            return self._reply(cmd.line, "01", now=now)
        v = int(cmd.params)
        if not (0 <= v <= 10 or v == 99):
            return self._reply(cmd.line, "02", now=now)
        level = 0 if v in (0, 99) else v
        if level == self.motor_level:
            return self._reply(cmd.line, "03", now=now)
        self.motor_level = level
        self._reply(cmd.line, "00", now=now)

    def _tm(self, cmd, now):
        c = cmd.params
        if c == b"0":
            if self.tm_mode:
                return self._reply(cmd.line, "02", now=now)
            self.tm_mode = True
            self.laser = False
            self.stream = None
            return self._reply(cmd.line, "00", now=now)
        if c == b"2":
            if not self.tm_mode:
                return self._reply(cmd.line, "03", now=now)
            self.tm_mode = False
            return self._reply(cmd.line, "00", now=now)
        if c == b"1":
            if not self.tm_mode:
                return self._reply(cmd.line, "04", now=now)
            return self._reply(cmd.line, "00", [with_sum(encode(self.timestamp(now), 4))],
                               now=now)
        self._reply(cmd.line, "01", now=now)

    def _ss(self, cmd, now):
        if not cmd.params.isdigit():
            return self._reply(cmd.line, "01", now=now)
        rate = int(cmd.params)
        if rate not in BAUDRATES_KNOWN:
            return self._reply(cmd.line, "02", now=now)
        if rate not in BAUDRATES_SUPPORTED:
            return self._reply(cmd.line, "04", now=now)
        if rate == self.baudrate:
            return self._reply(cmd.line, "03", now=now)
        self.baudrate = rate
        self._reply(cmd.line, "00", now=now, new_baud=rate)

    def _range_status(self, p: bytes) -> str | None:
        """Status for a bad start/end/cluster field, else None [S-13]."""
        for i, (a, b) in enumerate(((0, 4), (4, 8), (8, 10))):
            if not p[a:b].isdigit():
                return f"0{i + 1}"
        start, end = int(p[0:4]), int(p[4:8])
        if end > URG04LX_MAX_STEP:
            return "04"
        if end < start:
            return "05"
        return None

    def _gd(self, cmd, now):
        p = cmd.params
        status = self._range_status(p)
        if status is None and not self.laser:
            status = "10"
        if status is not None:
            return self._reply(cmd.line, status, now=now)
        start, end, cluster = int(p[0:4]), int(p[4:8]), max(int(p[8:10]), 1)
        nchars = 3 if cmd.name == "GD" else 2
        k = self._latest_scan(max(now, self._cmd_due), end)
        self._reply(cmd.line, "00", now=now, ready=self._ready(k, end),
                    producer=self._scan_producer(cmd.line, "00", k, start, end, cluster, nchars))

    def _md(self, cmd, now):
        p = cmd.params
        status = self._range_status(p)
        if status is None and not p[10:11].isdigit():
            status = "06"
        if status is None and not p[11:13].isdigit():
            status = "07"
        if status is not None:
            return self._reply(cmd.line, status, now=now)
        self.laser = True
        count = int(p[11:13])
        self._reply(cmd.line, "00", now=now)
        body = cmd.line.partition(b";")[0]
        self.stream = _Stream(body, cmd.tag, int(p[0:4]), int(p[4:8]), max(int(p[8:10]), 1),
                              int(p[10:11]), count, count, 3 if cmd.name == "MD" else 2,
                              self._next_scan(self._cmd_due))

    # -------------------------------------------------------------- scans
    def _scan_producer(self, echo, status, k, start, end, cluster, nchars):
        def produce() -> bytes:
            ts = self.timestamp(self._scan_start(k))
            t_front = self._scan_start(k) + FRONT / ARES * self.scan_period
            raw = np.asarray(self.measure(ts, t_front), dtype=np.int64)
            values = group_values(raw[start:end + 1], cluster)
            if nchars == 2:
                values = np.where(values > 4095, CODE_NO_ECHO, values)
            payload = scan_payload(ts, values, nchars)
            self.scans_sent += 1
            return format_reply(echo, status, self._inject(payload))
        return produce

    def _inject(self, payload: list[bytes]) -> list[bytes]:
        """Apply pending faults to a scan reply's payload lines (timestamp + data blocks)."""
        f = self.faults
        self._scan_replies += 1
        n = self._scan_replies
        corrupt = f.corrupt_scans > 0 or (f.corrupt_every and n % f.corrupt_every == 0)
        truncate = f.truncate_scans > 0 or (f.truncate_every and n % f.truncate_every == 0)
        if f.corrupt_scans > 0 and corrupt:
            f.corrupt_scans -= 1
        if f.truncate_scans > 0 and truncate:
            f.truncate_scans -= 1
        if not (corrupt or truncate) or len(payload) < 2:
            return payload
        payload = list(payload)
        i = 1 + (len(payload) - 1) // 2  # a data block in the middle
        line = payload[i]
        if corrupt:
            bad = 0x30 + ((line[-1] - 0x30 + 1) & 0x3F)
            line = line[:-1] + bytes((bad,))
        if truncate:
            cut = min(5, max(len(line) - 2, 1))
            mid = len(line) // 2
            line = line[:mid] + line[mid + cut:]
        payload[i] = line
        return payload


# ------------------------------------------------------------------ links

class _PtyLink:
    """The master side of a pseudo-terminal; the emulator keeps the slave open too, so a
    client may close and reopen the path without the master seeing a hang-up."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.closed = False

    def fileno(self):
        return self.master

    def recv(self) -> bytes | None:
        try:
            return os.read(self.master, 4096)
        except BlockingIOError:
            return b""
        except OSError:
            return b""

    def send(self, data) -> int:
        try:
            return os.write(self.master, data)
        except (BlockingIOError, InterruptedError):
            return 0

    def close(self):
        if not self.closed:
            self.closed = True
            for fd in (self.master, self.slave):
                try:
                    os.close(fd)
                except OSError:
                    pass


class _TcpLink:
    def __init__(self, sock: socket.socket):
        self.sock = sock
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.closed = False

    def fileno(self):
        return self.sock.fileno() if not self.closed else -1

    def recv(self) -> bytes | None:
        try:
            data = self.sock.recv(4096)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            return None
        return data if data else None

    def send(self, data) -> int:
        try:
            return self.sock.send(data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError:
            self.close()
            return 0

    def close(self):
        if not self.closed:
            self.closed = True
            try:
                self.sock.close()
            except OSError:
                pass


# ------------------------------------------------------------------ the emulator

class UrgEmulator:
    """A URG-04LX in a 2-D world, served over a pty or TCP, run in background threads.

    world: a `World`, a YAML path, or None (`DEFAULT_WORLD`). pose: the sensor's (x, y, phi)
    in the world, m and rad. noise_mm: standard deviation of Gaussian range noise (seeded by
    `seed`). error_rate: fraction of valid steps replaced by a random error code (0, 7, 10).
    wire_speed: pace the output at the current bit rate (8N1: 10 bits per byte); baudrate is
    the power-on rate (the URG-04LX's RS-232 default is 19200; `SS` changes it).
    """

    CHUNK = 16

    def __init__(self, world: World | str | Path | None = None, pose=(0.0, 0.0, 0.0), *,
                 noise_mm: float = 0.0, seed: int | None = None, error_rate: float = 0.0,
                 wire_speed: bool = False, baudrate: int = 19200,
                 scan_period: float = SCAN_PERIOD, scip1: bool = False,
                 serial: str = "H0000000", history: int = 256):
        if world is None:
            world = World.from_dict(DEFAULT_WORLD)
        elif not isinstance(world, World):
            world = World.from_file(world)
        self.world = world
        self.noise_mm = float(noise_mm)
        self.error_rate = float(error_rate)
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
        self.device = UrgDevice(self._measure, scan_period=scan_period, baudrate=baudrate,
                                scip1=scip1, serial=serial)
        self._closed = threading.Event()
        self._threads: list[threading.Thread] = []
        self._link = None
        self._link_lock = threading.Lock()
        self._server: socket.socket | None = None
        self.path: str | None = None
        self.port: int | None = None
        self.bytes_sent = 0
        self.connections = 0

    # -------------------------------------------------------------- world and truth
    def set_pose(self, x: float, y: float, phi: float) -> None:
        """Move the sensor: position in m, heading (its front, step 384) in rad.

        A scan uses the pose that was set when its beam passed the front (step 384)."""
        pose = (float(x), float(y), float(phi))
        with self._pose_lock:
            self._pose = pose
            self._poses.append((time.monotonic(), pose))

    def pose_at(self, t: float) -> tuple[float, float, float]:
        """The pose in effect at monotonic time t."""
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
        return self.world.cast(x, y, phi + self._angles)

    def true_raw(self, pose=None) -> np.ndarray:
        """Noise-free raw values (mm or error code) for steps 0..768, as the device would send."""
        d_mm = self.true_distances(pose) * 1000.0
        return self._to_raw(d_mm)

    def _to_raw(self, d_mm: np.ndarray) -> np.ndarray:
        raw = np.full(d_mm.shape, CODE_NO_ECHO, dtype=np.int64)
        ok = np.isfinite(d_mm) & (d_mm >= DMIN) & (d_mm <= DMAX)
        raw[ok] = np.rint(d_mm[ok]).astype(np.int64)
        outside = (self._steps < AMIN) | (self._steps > AMAX)
        raw[outside] = CODE_NOT_MEASURABLE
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
        self.device.faults.silent_until = time.monotonic() + seconds

    def disconnect(self) -> None:
        """Drop the current TCP client (the server keeps listening)."""
        with self._link_lock:
            if isinstance(self._link, _TcpLink):
                self._link.close()

    # -------------------------------------------------------------- serving
    def serve_pty(self) -> str:
        """Serve on a new pseudo-terminal; returns the path a client opens (e.g. /dev/pts/5)."""
        link = _PtyLink()
        self.path = link.path
        with self._link_lock:
            self._link = link
        self._start(self._serve_link, link, name="urg-emulator-pty")
        return link.path

    def serve_tcp(self, port: int = DEFAULT_TCP_PORT, host: str = "127.0.0.1") -> int:
        """Listen on host:port (port 0: any free port); returns the port. One client at a time;
        a new client replaces the previous one."""
        srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        srv.bind((host, port))
        srv.listen(2)
        srv.settimeout(0.1)
        self._server = srv
        self.port = srv.getsockname()[1]
        self._start(self._accept_loop, srv, name="urg-emulator-tcp")
        return self.port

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
            link = _TcpLink(sock)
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
                now = time.monotonic()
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
                    if data and not silent:
                        now = time.monotonic()
                        for line in splitter.feed(data):
                            dev.receive(line, now)
                if silent:
                    continue
                now = time.monotonic()
                for data, new_baud in dev.due(now, tx_busy=bool(tx)):
                    tx += data
                    queued += len(data)
                    if new_baud:
                        marks.append((queued, new_baud))
                if not tx:
                    continue
                if self.wire_speed:
                    if now < line_free - 0.0005:
                        continue
                    n = link.send(bytes(tx[:self.CHUNK]))
                    # keep the average rate exact: catch up on small scheduling delays
                    start = line_free if now - line_free < 0.005 else now
                    line_free = start + n * 10.0 / line_baud
                else:
                    n = link.send(bytes(tx))
                del tx[:n]
                sent += n
                self.bytes_sent += n
                while marks and marks[0][0] <= sent:
                    line_baud = marks.pop(0)[1]
        finally:
            with dev._lock:
                dev.stream = None   # a dropped client ends a running MD/MS
            if isinstance(link, _TcpLink):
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


# ------------------------------------------------------------------ CLI

def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="blockflow emulate urg",
        description="Emulate a Hokuyo URG-04LX laser scanner (SCIP 2.0) in a 2-D world.")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true",
                       help="serve on a pseudo-terminal and print its path (the default)")
    where.add_argument("--tcp", nargs="?", type=int, const=DEFAULT_TCP_PORT, metavar="PORT",
                       help=f"listen on TCP (default port {DEFAULT_TCP_PORT})")
    p.add_argument("--host", default="127.0.0.1", help="TCP address to bind (default 127.0.0.1)")
    p.add_argument("--world", type=Path, help="world YAML file (walls, boxes, segments)")
    p.add_argument("--pose", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("X", "Y", "PHI"), help="sensor pose in m, m, rad")
    p.add_argument("--noise", type=float, default=0.0, metavar="MM",
                   help="standard deviation of range noise in mm")
    p.add_argument("--error-rate", type=float, default=0.0,
                   help="fraction of steps replaced by error codes")
    p.add_argument("--seed", type=int, help="random seed for noise and errors")
    p.add_argument("--wire-speed", action="store_true",
                   help="pace output at the current bit rate (115200 baud: ~185 ms per full scan)")
    p.add_argument("--baud", type=int, default=19200, help="power-on bit rate (default 19200)")
    p.add_argument("--scip1", action="store_true", help="start in SCIP 1.1 (as after power-up)")
    p.add_argument("--corrupt-every", type=int, default=0, metavar="N",
                   help="give every Nth scan reply a bad checksum")
    p.add_argument("--drop-every", type=int, default=0, metavar="N",
                   help="drop bytes from every Nth scan reply")
    p.add_argument("--silent-after", type=float, metavar="S",
                   help="go silent S seconds after start (for --silent-for seconds)")
    p.add_argument("--silent-for", type=float, default=3.0, metavar="S",
                   help="length of the silence (default 3 s)")
    return p


def main(argv: list[str] | None = None) -> int:
    """`blockflow emulate urg ...`: serve until interrupted."""
    args = build_parser().parse_args(argv)
    try:
        emu = UrgEmulator(args.world, tuple(args.pose), noise_mm=args.noise,
                          error_rate=args.error_rate, seed=args.seed,
                          wire_speed=args.wire_speed, baudrate=args.baud, scip1=args.scip1)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    emu.faults.corrupt_every = args.corrupt_every
    emu.faults.truncate_every = args.drop_every
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if args.tcp is not None:
        try:
            port = emu.serve_tcp(args.tcp, args.host)
        except OSError as exc:
            print(f"error: cannot listen on {args.host}:{args.tcp}: {exc}", file=sys.stderr)
            return 2
        print(f"{args.host}:{port}", flush=True)
    else:
        print(emu.serve_pty(), flush=True)
    started = time.monotonic()
    silenced = args.silent_after is None
    while not stop.wait(0.1):
        if not silenced and time.monotonic() - started >= args.silent_after:
            emu.go_silent(args.silent_for)
            silenced = True
    emu.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
