"""The synchronous SCIP 2.0 client: one request, one reply, over one transport; no thread.

    client, found = connect(lambda rate: open_transport("/dev/ttyACM0", rate), 115200)
    client.version(); client.laser_on(); scan = client.get_scan(44, 725)

`ScipClient.request` sends a command and returns the reply whose echo matches it; other
replies that arrive meanwhile (leftover MD scans, stale data) are discarded and counted.
The framer resynchronises on the echo of the command awaited (and of a running MD/MS
stream), so a truncated or garbled reply never takes the next one with it. A scan is data
only if it has exactly the values asked for, each a distance DMIN..DMAX of the PP reply or
an error code (`scip.check_scan_values`). Errors raise ScipError subclasses: ScipTimeout,
Disconnected, ChecksumError, FrameError (TruncatedError), InvalidScan (WrongLengthError,
OutOfRangeError), StatusError. Timeouts run on the injected clock (`clock.WALL_CLOCK` by
default).
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from .clock import WALL_CLOCK
from .scan import Scan, make_scan
from .scip import (URG04LX_MAX_STEP, URG04LX_PARAMETERS, ChecksumError, FrameError, Framer,
                   Reply, ScipError, StatusError, check_line, check_scan_values, decode,
                   echo_pattern, format_command, parse_keyvalues, parse_scan_payload,
                   reply_from_lines, scan_message_bytes, scan_params, scan_value_count,
                   stream_echo_pattern)
from .transport import FALLBACK_BAUDRATES, Disconnected

log = logging.getLogger(__name__)


class ScipTimeout(ScipError):
    """The device did not answer in time."""


# ------------------------------------------------------------------ statistics

@dataclass
class DriverStats:
    """Counters of a driver's life. Read them via `UrgDriver.stats` (a copy)."""

    scans: int = 0
    bytes_received: int = 0
    replies: int = 0
    split_replies: int = 0
    multi_reply_reads: int = 0
    checksum_errors: int = 0
    malformed: int = 0
    truncated: int = 0
    incomplete: int = 0
    """Replies that never ended (a request's timeout dropped what had come of them)."""
    wrong_length: int = 0
    """Scans with more or fewer values than asked for (`scip.WrongLengthError`)."""
    out_of_range: int = 0
    """Scans with a value outside DMIN..DMAX that is no error code (`scip.OutOfRangeError`)."""
    resyncs: int = 0
    """Times the framer found an echo before the previous reply's end (`scip.Framer`)."""
    status_errors: int = 0
    discarded: int = 0
    """Replies that were not the one waited for (another command's, a late one)."""
    repeats: int = 0
    timeouts: int = 0
    disconnects: int = 0
    connects: int = 0
    connect_failures: int = 0
    internal_errors: int = 0

    @property
    def dropped(self) -> int:
        """Replies dropped as corrupt: bad checksum, malformed, truncated, never ended, or
        scans of the wrong length or with values out of range."""
        return (self.checksum_errors + self.malformed + self.truncated + self.incomplete
                + self.wrong_length + self.out_of_range)


# ------------------------------------------------------------------ synchronous client

class ScipClient:
    """Request/reply over one transport, with framing and checksum checks; no thread.

    clock: `now()` in s for deadlines and Scan.host_time_ns (see `clock`); the transport's
    read waits, so on a simulated clock the transport must advance it (MemoryLink does).
    """

    def __init__(self, transport, stats: DriverStats | None = None, clock=WALL_CLOCK,
                 reply_timeout: float = 1.0):
        self.transport = transport
        self.stats = stats if stats is not None else DriverStats()
        self.clock = clock
        self.reply_timeout = reply_timeout
        self.framer = Framer()
        self._pending: deque[Reply] = deque()
        self.parameters_info: dict[str, str] = dict(URG04LX_PARAMETERS)
        self.limits = self._limits()
        """(DMIN, DMAX) in mm: the distances the device measures (its PP reply)."""
        self.front = self._front()[0]
        """(AFRT, ARES): the front step and the steps per turn (its PP reply)."""
        self._stream: tuple[bytes, int, int, int, int] | None = None
        self._stream_echo: tuple[bytes, ...] = ()

    # -------------------------------------------------------------- plumbing
    def send(self, line: bytes) -> None:
        self.transport.write(line)

    def next_reply(self, deadline: float) -> Reply | None:
        """The next framed reply, or None when the clock passes `deadline` (s)."""
        while True:
            if self._pending:
                return self._pending.popleft()
            data = self.transport.read()
            if data:
                now = round(self.clock.now() * 1e9)
                st, f = self.stats, self.framer
                st.bytes_received += len(data)
                before = (f.replies, f.split_replies, f.multi_reply_reads, f.resyncs)
                for lines in f.feed(data):
                    try:
                        self._pending.append(reply_from_lines(lines, now))
                    except FrameError as exc:
                        st.malformed += 1
                        log.warning("URG: dropped a malformed reply: %s", exc)
                st.replies += f.replies - before[0]
                st.split_replies += f.split_replies - before[1]
                st.multi_reply_reads += f.multi_reply_reads - before[2]
                st.resyncs += f.resyncs - before[3]
            if not self._pending and self.clock.now() >= deadline:
                return None     # (also while bytes keep coming: noise is no reply)

    def request(self, name: str, params: str = "", *, timeout: float | None = None,
                ok: tuple[str, ...] | None = ("00",), tag: str | None = None) -> Reply:
        """Send `name+params[;tag]` and return its reply (status verified, in `ok` unless None)."""
        line = format_command(name, params, tag)
        echo = line[:-1]
        self.framer.await_echoes(echo_pattern(echo), *self._stream_echo)
        self.send(line)
        deadline = self.clock.now() + (self.reply_timeout if timeout is None else timeout)
        while True:
            reply = self.next_reply(deadline)
            if reply is None:
                if self.framer.pending:     # a reply that never ended: not the next one's
                    self.stats.incomplete += 1
                    self.framer.reset()
                raise ScipTimeout(f"no reply to {echo.decode()!r}")
            if reply.echo != echo:
                self.stats.discarded += 1
                continue
            status = reply.check_status()
            if ok is not None and status not in ok:
                self.stats.status_errors += 1
                raise StatusError(name, status)
            return reply

    # -------------------------------------------------------------- commands
    def handshake(self, baudrate: int | None = None) -> str:
        """Bring the device into SCIP 2.0 with the laser off; returns what was found:
        'scip2', 'scip1' (switched with SCIP2.0) or 'tm' (left time-adjust mode with TM2).

        As Hokuyo's library does: a bare LF (ends any partial command), then QT; a status 'E'
        means SCIP 1.1, '0E' means time-adjust mode. Then SS<baudrate> on a serial line.
        """
        self.send(b"\n")
        self._stream, self._stream_echo = None, ()
        reply = self.request("QT", ok=None, timeout=self._after_a_scan())
        status = reply.check_status()
        found = "scip2"
        if status == "E":
            self.request("SCIP2.0", ok=("0", "00", "0E"))
            found = "scip1"
        elif status == "0E":
            self.request("TM", "2", ok=("00", "03"))
            found = "tm"
        elif status != "00":
            self.stats.status_errors += 1
            raise StatusError("QT", status)
        if baudrate and getattr(self.transport, "is_serial", False):
            self.set_baudrate(baudrate)
        return found

    def set_baudrate(self, rate: int) -> str:
        """SS: change the bit rate (the host side follows after the 00 reply)."""
        status = self.request("SS", f"{int(rate):06d}", ok=("00", "03")).status
        if status == "00":
            self.transport.set_baudrate(int(rate))
        return status

    def version(self) -> dict[str, str]:
        return parse_keyvalues(self.request("VV").payload)

    def parameters(self) -> dict[str, str]:
        info = parse_keyvalues(self.request("PP").payload)
        self.parameters_info.update(info)
        self.limits = self._limits()
        self.front, given = self._front()
        if not given:
            log.warning("URG: PP says AFRT %s, ARES %s: not a front step of 0 <= AFRT < ARES; "
                        "the URG-04LX's %d of %d are used", self.parameters_info.get("AFRT"),
                        self.parameters_info.get("ARES"), *self.front)
        return info

    def _limits(self) -> tuple[int, int]:
        """(DMIN, DMAX) of the PP reply; the URG-04LX's if it gave none that are numbers."""
        try:
            dmin, dmax = int(self.parameters_info["DMIN"]), int(self.parameters_info["DMAX"])
        except (KeyError, ValueError):
            dmin, dmax = 0, 0
        if not 0 < dmin <= dmax:
            dmin, dmax = int(URG04LX_PARAMETERS["DMIN"]), int(URG04LX_PARAMETERS["DMAX"])
        return dmin, dmax

    def status_info(self) -> dict[str, str]:
        return parse_keyvalues(self.request("II").payload)

    def laser_on(self) -> str:
        """BM: '00' (switched on) or '02' (was already on)."""
        return self.request("BM", ok=("00", "02")).status

    def laser_off(self) -> str:
        """QT: laser off, MD/MS stopped."""
        self._stream, self._stream_echo = None, ()
        return self.request("QT", timeout=self._after_a_scan()).status

    def reset(self) -> str:
        """RS: laser off, motor speed, bit rate and timer back to defaults."""
        self._stream, self._stream_echo = None, ()
        return self.request("RS", timeout=self._after_a_scan()).status

    def set_motor_speed(self, level: int) -> str:
        """CR: '00' changed, '03' already at that speed."""
        return self.request("CR", f"{int(level):02d}", ok=("00", "03")).status

    def device_time(self) -> int:
        """The device timer in ms, via TM0 / TM1 / TM2 (the laser goes off)."""
        self._stream, self._stream_echo = None, ()
        self.request("TM", "0", ok=("00", "02"), timeout=self._after_a_scan())
        try:
            reply = self.request("TM", "1")
            if not reply.payload:
                raise FrameError("TM1 reply without time")
            return decode(check_line(reply.payload[0]))
        finally:
            self.request("TM", "2", ok=("00", "03"))

    def _front(self) -> tuple[tuple[int, int], bool]:
        """((AFRT, ARES), True) of the PP reply; ((the URG-04LX's), False) unless they are
        numbers with 0 <= AFRT < ARES (a resolution of 0 turned every scan into a
        ZeroDivisionError)."""
        info = self.parameters_info
        try:
            front, resolution = int(info["AFRT"]), int(info["ARES"])
        except (KeyError, ValueError):
            front, resolution = 0, 0
        if not 0 <= front < resolution:
            return (int(URG04LX_PARAMETERS["AFRT"]), int(URG04LX_PARAMETERS["ARES"])), False
        return (front, resolution), True

    def _to_scan(self, reply: Reply, nchars: int, start: int, end: int, cluster: int,
                 seq: int) -> Scan:
        ts, raw = parse_scan_payload(reply.payload, nchars)
        check_scan_values(raw, scan_value_count(start, end, cluster), *self.limits)
        front, resolution = self.front
        return make_scan(raw, start=start, end=end, cluster=cluster,
                         host_time_ns=reply.host_time_ns, device_time_ms=ts, front=front,
                         resolution=resolution, seq=seq)

    def get_scan(self, start: int = 44, end: int = 725, cluster: int = 1, encoding: int = 3,
                 *, timeout: float | None = None, seq: int = 0, tag: str | None = None) -> Scan:
        """GD (3-char) or GS (2-char): one scan. The laser must be on (else StatusError '10').
        A tag of its own for each request keeps the late reply of one that timed out from
        being taken for the next one's (the echoes are the same)."""
        name = {3: "GD", 2: "GS"}[encoding]
        reply = self.request(name, scan_params(start, end, cluster),
                             timeout=timeout if timeout is not None else self.data_timeout(
                                 start, end, cluster, encoding), tag=tag)
        return self._to_scan(reply, encoding, start, end, max(cluster, 1), seq)

    def start_continuous(self, start: int = 44, end: int = 725, cluster: int = 1,
                         encoding: int = 3, interval: int = 0, count: int = 0) -> None:
        """MD (3-char) or MS (2-char): scans until QT (count 0) or `count` scans."""
        name = {3: "MD", 2: "MS"}[encoding]
        params = scan_params(start, end, cluster) + f"{int(interval):01d}{int(count):02d}"
        self._stream_echo = ()
        self.request(name, params)
        self._stream = ((name + params[:11]).encode(), start, end, max(cluster, 1), encoding)
        self._stream_echo = (stream_echo_pattern((name + params).encode()),)
        self.framer.await_echoes(*self._stream_echo)

    def read_scan(self, deadline: float, seq: int = 0) -> Scan | None:
        """The next MD/MS scan of the running stream, or None at `deadline`.

        Replies of other commands are discarded; a corrupt scan raises ChecksumError or
        FrameError (the reply is consumed, so the next call continues with the next one).
        """
        if self._stream is None:
            raise ScipError("no MD/MS stream running")
        prefix, start, end, cluster, nchars = self._stream
        while True:
            reply = self.next_reply(deadline)
            if reply is None:
                return None
            body = reply.echo.partition(b";")[0]
            if not (body.startswith(prefix) and len(body) == len(prefix) + 2):
                if reply.status == "99":   # a scan, its echo garbled (the echo has no sum)
                    raise FrameError(f"a scan's echo {reply.echo[:40]!r} is not the stream's")
                self.stats.discarded += 1
                continue
            status = reply.check_status()
            if status == "00" and not reply.payload:
                continue  # the MD/MS acknowledgement (or a repeated one)
            if status != "99":
                self.stats.status_errors += 1
                log.warning("URG: scan status %s", status)
                continue
            return self._to_scan(reply, nchars, start, end, cluster, seq)

    def _after_a_scan(self) -> float:
        """The reply timeout of a command that may come while the unit streams scans (the
        handshake's QT: a reconnect to a unit still streaming): its reply leaves after the
        scan on the wire, ~1.1 s at 19200 baud for a full one."""
        rate = getattr(self.transport, "baudrate", 0) if getattr(
            self.transport, "is_serial", False) else 0
        full = scan_message_bytes(0, URG04LX_MAX_STEP, 1, 3, True) * 10 / rate if rate else 0
        return self.reply_timeout + full

    def data_timeout(self, start: int, end: int, cluster: int, encoding: int,
                     interval: int = 0) -> float:
        """Time to wait for a scan: twice its wire time plus (interval + 2) scan periods."""
        rate = getattr(self.transport, "baudrate", 0) if getattr(
            self.transport, "is_serial", False) else 0
        wire = scan_message_bytes(start, end, cluster, encoding, True) * 10 / rate if rate else 0
        return max(1.0, 2 * wire + (interval + 2) * 0.1 + 0.3)


def connect(open_line: Callable[[int], object], baudrate: int, *, stats: DriverStats | None = None,
            clock=WALL_CLOCK, reply_timeout: float = 1.0,
            closing: Callable[[], bool] = lambda: False) -> tuple[ScipClient, str]:
    """Open the line with `open_line(rate)` and bring the device into SCIP 2.0 with the laser
    off (`ScipClient.handshake`), then switch to `baudrate` with SS on a serial line.

    Tries `baudrate` first, then the FALLBACK_BAUDRATES (a URG-04LX powers on at 19200 and
    keeps a rate set with SS until it is reset): a serial line at the wrong rate gets no
    answer. Returns the client and what the handshake found ('scip2', 'scip1', 'tm').
    """
    rates = [baudrate] + [r for r in FALLBACK_BAUDRATES if r != baudrate]
    last: Exception | None = None
    for rate in rates:
        if closing():
            raise Disconnected("closing")
        transport = open_line(rate)
        client = ScipClient(transport, stats, clock, reply_timeout)
        try:
            return client, client.handshake(baudrate)
        except (ScipTimeout, ChecksumError, FrameError) as exc:
            last = exc
            transport.close()
            if not transport.is_serial:
                raise
        except BaseException:
            transport.close()
            raise
    raise last if last is not None else ScipTimeout("no answer")
