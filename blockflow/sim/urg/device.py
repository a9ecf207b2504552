"""The URG-04LX's SCIP 2.0 behaviour as a state machine: command lines in, timed replies out.

No I/O and no threads of its own: a link (`links`) hands it the host's command lines with
`receive(line, now)` and sends what `due(now)` returns; `next_due()` says when the next
output falls due. Times are seconds on the injected clock (`clock.SimClock` or the wall).

The device answers like a real unit, as documented in Hokuyo's SCIP 2.0 specification and
summarised in shared/reference/scip/SCIP2.md: the echo (with its `;tag`), status +
checksum, payload, LF LF; `SCIP2.0` → `0Ee` when already in 2.0; `QT`, `RS`, `BM` (`02`
when already on), `CR` (`03` already at that speed), `TM0/1/2`, `SS` (the bit rate changes
only after the `00` reply is sent), `VV`/`PP`/`II`, `GD/GS` (at once, the latest scan whose
requested steps are complete, "the latest measurement data" [S-13]: the real unit's GD scan
was stamped ≈95 ms before the request, 6 ms after the preceding II's TIME), `MD/MS` (ack,
then a message per scan taken after the command, with the remaining-scans count in the
echo; count 00 = until `QT`); 0C/0E/0G/0H for malformed commands.
Scans: 1024 steps per turn (2π/1024), steps 0..768, front = step 384, CCW positive, one turn
per 100 ms (600 rpm), ranges 20..5600 mm, the timestamp a 24-bit ms timer at step 0.

Choices where no source says what a real unit does (see SCIP2.md):
- a cluster outputs the minimum valid value of its steps, or the first step's code when all
  are errors; a partial last group is sent.
- MD/MS when the link is slower than the scanner (`tx_busy`, e.g. 3-character full scans at
  115200 baud): a scan that falls due while the previous one is still being sent is skipped
  and does not count towards the remaining scans.
- CR changes no timing; the emulated motor always turns at 600 rpm.
- A scan is measured once: every request for it (GD again before the next scan is complete,
  or GD during MD) gets the same values, as a real unit returns the same data for the same
  timestamp; the last `SCANS_KEPT` scans are kept.
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...io.urg.clock import WALL_CLOCK
from ...io.urg.scip import (ERROR_CODE_LIMIT, TAG_MAX, TAG_PATTERN, TIMESTAMP_MODULUS,
                            URG04LX_MAX_STEP, URG04LX_PARAMETERS, encode, format_reply,
                            keyvalue_line, parse_command, scan_payload, with_sum)

ARES = 1024
FRONT = 384
AMIN, AMAX = 44, 725
DMIN, DMAX = 20, 5600
STEP_ANGLE = 2 * math.pi / ARES
SCAN_PERIOD = 0.1
CODE_NO_ECHO = 0
CODE_NOT_MEASURABLE = 19
NOISE_CODES = (0, 7, 10)
"""Error codes the real unit sent in the recorded scan; `error_rate` draws from them."""

BAUDRATES_SUPPORTED = (19200, 57600, 115200)
BAUDRATES_KNOWN = (19200, 38400, 57600, 115200, 250000, 500000, 750000)
"""SS accepts these 6-digit rates [S-16]; 38400 and above 115200 are not URG-04LX rates (04)."""

SCANS_KEPT = 8
"""Measured scans kept for repeated requests (a GD is answered from the latest complete one)."""

PARAM_LENGTHS = {"VV": 0, "PP": 0, "II": 0, "BM": 0, "QT": 0, "RS": 0, "SCIP2.0": 0,
                 "CR": 2, "TM": 1, "SS": 6, "GD": 10, "GS": 10, "MD": 13, "MS": 13}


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
    """Clock time (s) until which the device neither reads nor sends (a hung unit)."""
    late_until: float = 0.0
    """Clock time (s) until which the device reads commands but answers none: their replies
    leave then, in order (a unit that answers late)."""
    mutate: Callable[[bytes], bytes] | None = None
    """Applied to every scan reply's bytes as sent (tests: garbled bytes on the wire)."""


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
    the scan with that device timestamp, its beam passing the front at clock time t.
    `receive(line, now)` takes one command line; `due(now, tx_busy)` returns the (bytes,
    new bit rate or None) items whose time has come, in order.
    """

    def __init__(self, measure: Callable[[int, float], np.ndarray], *, scan_period: float = SCAN_PERIOD,
                 baudrate: int = 19200, scip1: bool = False, serial: str = "H0000000",
                 clock=WALL_CLOCK, timer_offset_ms: int = 0):
        self.measure = measure
        self.scan_period = float(scan_period)
        self.baudrate = int(baudrate)
        self.default_baudrate = int(baudrate)
        self.scip1 = scip1
        self.serial = serial
        self.faults = Faults()
        self.parameters = dict(URG04LX_PARAMETERS)
        """What PP answers (a faulty unit's, or another model's, for a test)."""
        self.laser = False
        self.tm_mode = False
        self.motor_level = 0
        self.stream: _Stream | None = None
        self._clock = clock
        now = clock.now()
        self._t0 = now - timer_offset_ms / 1000.0
        self._epoch = now
        self._heap: list = []
        self._seq = itertools.count()
        self._cmd_due = 0.0
        self._scan_replies = 0
        self._scans: OrderedDict[int, np.ndarray] = OrderedDict()   # scan index -> raw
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
        """Device time in ms (24-bit timer) at clock time t."""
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
        due = max(now, ready, self._cmd_due, self.faults.late_until)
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
        self._info(cmd, now, list(self.parameters.items()))

    def _ii(self, cmd, now):
        def produce():
            t = self._clock.now()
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
    def _scan_raw(self, k: int, ts: int) -> np.ndarray:
        """The raw values of scan k (steps 0..768), measured at its first request."""
        raw = self._scans.get(k)
        if raw is None:
            t_front = self._scan_start(k) + FRONT / ARES * self.scan_period
            raw = self._scans[k] = np.asarray(self.measure(ts, t_front), dtype=np.int64)
            if len(self._scans) > SCANS_KEPT:
                self._scans.popitem(last=False)
        return raw

    def _scan_producer(self, echo, status, k, start, end, cluster, nchars):
        def produce() -> bytes:
            ts = self.timestamp(self._scan_start(k))
            raw = self._scan_raw(k, ts)
            values = group_values(raw[start:end + 1], cluster)
            if nchars == 2:
                values = np.where(values > 4095, CODE_NO_ECHO, values)
            payload = scan_payload(ts, values, nchars)
            self.scans_sent += 1
            data = format_reply(echo, status, self._inject(payload))
            return data if self.faults.mutate is None else self.faults.mutate(data)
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


