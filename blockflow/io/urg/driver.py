"""SCIP 2.0 client for Hokuyo URG laser scanners, over a serial port or TCP.

    drv = UrgDriver("/dev/ttyACM0")           # or a pty path, or "192.168.0.10:10940"
    drv.start()                               # background thread: connect, handshake, scan
    scan = drv.latest()                       # newest complete Scan, or None
    drv.stats                                 # counters (checksum errors, timeouts, …)
    drv.close()

`UrgDriver` never raises into the caller once started: a bad checksum, a truncated or
malformed reply, a silent device or a lost connection is logged and counted, the reply is
dropped, and on a timeout or disconnect the connection is re-established. `ScipClient` is the
synchronous layer underneath (one request, one reply), usable on its own.

Angles: step s → (s − AFRT) · 2π/ARES rad, 0 = the sensor's front, counter-clockwise positive
(AFRT = 384, ARES = 1024 on the URG-04LX, taken from the PP reply). A clustered value is given
the angle of its group's centre. Values below 20 are error codes [S-12]: `ranges_m` is NaN
there and `error_codes` holds the code (−1 where the value is a distance).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .scip import (ERROR_CODE_LIMIT, URG04LX_PARAMETERS, ChecksumError, FrameError, Framer,
                   Reply, ScipError, StatusError, TruncatedError, check_line, decode,
                   format_command, parse_keyvalues, parse_scan_payload, reply_from_lines,
                   scan_message_bytes, scan_params, scan_value_count)

log = logging.getLogger(__name__)

DEFAULT_BAUDRATE = 115200
FALLBACK_BAUDRATES = (19200, 115200, 57600)
"""Rates tried when the device does not answer at the configured one (19200: RS-232 default)."""


class ScipTimeout(ScipError):
    """The device did not answer in time."""


class Disconnected(ScipError):
    """The connection was closed or failed."""


# ------------------------------------------------------------------ scans

@dataclass(frozen=True, eq=False)
class Scan:
    """One complete scan. Arrays are read-only.

    host_time_ns: clock reading when the scan's last byte arrived. device_time_ms: the
    device's 24-bit ms timer at step 0 of the scan. steps: the (centre) step of each value;
    angles: rad, 0 = front, CCW positive; ranges_m: m, NaN for error codes; error_codes: the
    code (0..19) where the value is not a distance, else −1; raw: decoded values (mm or code).
    """

    host_time_ns: int
    device_time_ms: int
    steps: np.ndarray
    angles: np.ndarray
    ranges_m: np.ndarray
    error_codes: np.ndarray
    raw: np.ndarray
    start: int
    end: int
    cluster: int
    seq: int = 0

    @property
    def valid(self) -> np.ndarray:
        return self.error_codes < 0

    def __len__(self) -> int:
        return len(self.raw)


def make_scan(raw: np.ndarray, *, start: int, end: int, cluster: int, host_time_ns: int,
              device_time_ms: int, front: int = 384, resolution: int = 1024,
              seq: int = 0) -> Scan:
    """Build a Scan from decoded values of steps start..end grouped by `cluster`."""
    n = max(int(cluster), 1)
    raw = np.asarray(raw, dtype=np.int64)
    first = start + n * np.arange(len(raw))
    size = np.minimum(n, end - first + 1).clip(min=1)
    steps = first + (size - 1) / 2.0
    angles = (steps - front) * (2.0 * math.pi / resolution)
    err = raw < ERROR_CODE_LIMIT
    ranges = np.where(err, np.nan, raw / 1000.0)
    codes = np.where(err, raw, -1).astype(np.int16)
    for a in (steps, angles, ranges, codes, raw):
        a.setflags(write=False)
    return Scan(host_time_ns, int(device_time_ms), steps, angles, ranges, codes, raw,
                int(start), int(end), n, seq)


# ------------------------------------------------------------------ transports

def parse_port_spec(spec: str) -> tuple[str, str, int]:
    """('tcp', host, port) for 'host:port' or 'tcp://host:port', else ('serial', path, 0)."""
    s = spec.strip()
    if s.startswith("tcp://"):
        s = s[6:]
    elif s.startswith(("/", ".")) or s.upper().startswith("COM"):
        return ("serial", spec, 0)
    m = re.fullmatch(r"\[?([^\[\]/]+?)\]?:(\d{1,5})", s)
    if m:
        return ("tcp", m.group(1), int(m.group(2)))
    return ("serial", spec, 0)


class SerialTransport:
    """A serial port (or pty) via pyserial; 8N1, no flow control."""

    is_serial = True

    def __init__(self, path: str, baudrate: int = DEFAULT_BAUDRATE, poll: float = 0.02):
        import serial
        self._serial_mod = serial
        self.path = path
        self.ser = serial.Serial(path, baudrate=baudrate, timeout=poll, write_timeout=1.0)
        self.ser.reset_input_buffer()

    @property
    def baudrate(self) -> int:
        return self.ser.baudrate

    def set_baudrate(self, rate: int) -> None:
        self.ser.baudrate = rate

    def read(self) -> bytes:
        """Bytes available within the poll interval (b'' if none); Disconnected on failure."""
        try:
            data = self.ser.read(max(1, self.ser.in_waiting))
            if data and self.ser.in_waiting:
                data += self.ser.read(self.ser.in_waiting)
            return data
        except (self._serial_mod.SerialException, OSError) as exc:
            raise Disconnected(f"{self.path}: {exc}") from None

    def write(self, data: bytes) -> None:
        try:
            self.ser.write(data)
        except (self._serial_mod.SerialException, OSError) as exc:
            raise Disconnected(f"{self.path}: {exc}") from None

    def flush_input(self) -> None:
        try:
            self.ser.reset_input_buffer()
        except (self._serial_mod.SerialException, OSError):
            pass

    def close(self) -> None:
        try:
            self.ser.close()
        except Exception:  # noqa: BLE001 - closing a broken port must not raise
            pass


class TcpTransport:
    """A TCP connection (Ethernet URG models, or the emulator's --tcp)."""

    is_serial = False
    baudrate = 0

    def __init__(self, host: str, port: int, poll: float = 0.02, connect_timeout: float = 2.0):
        self.path = f"{host}:{port}"
        try:
            self.sock = socket.create_connection((host, port), timeout=connect_timeout)
        except OSError as exc:
            raise Disconnected(f"{self.path}: {exc}") from None
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.settimeout(poll)

    def set_baudrate(self, rate: int) -> None:
        pass

    def read(self) -> bytes:
        try:
            data = self.sock.recv(65536)
        except socket.timeout:
            return b""
        except OSError as exc:
            raise Disconnected(f"{self.path}: {exc}") from None
        if not data:
            raise Disconnected(f"{self.path}: closed by the device")
        return data

    def write(self, data: bytes) -> None:
        try:
            self.sock.sendall(data)
        except OSError as exc:
            raise Disconnected(f"{self.path}: {exc}") from None

    def flush_input(self) -> None:
        self.sock.setblocking(False)
        try:
            while self.sock.recv(65536):
                pass
        except OSError:
            pass
        finally:
            self.sock.settimeout(0.02)

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:
            pass


def open_transport(spec: str, baudrate: int = DEFAULT_BAUDRATE):
    kind, where, port = parse_port_spec(spec)
    if kind == "tcp":
        return TcpTransport(where, port)
    try:
        return SerialTransport(where, baudrate)
    except Exception as exc:  # serial.SerialException, OSError, ValueError
        raise Disconnected(f"{where}: {exc}") from None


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
    status_errors: int = 0
    discarded: int = 0
    repeats: int = 0
    timeouts: int = 0
    disconnects: int = 0
    connects: int = 0
    connect_failures: int = 0
    internal_errors: int = 0

    @property
    def dropped(self) -> int:
        """Replies dropped as corrupt (bad checksum, malformed or truncated)."""
        return self.checksum_errors + self.malformed + self.truncated


# ------------------------------------------------------------------ synchronous client

class ScipClient:
    """Request/reply over one transport, with framing and checksum checks; no thread.

    `request` sends a command and returns the reply whose echo matches it; other replies that
    arrive meanwhile (leftover MD scans, stale data) are discarded and counted. Errors raise
    ScipError subclasses: ScipTimeout, Disconnected, ChecksumError, FrameError, StatusError.
    """

    def __init__(self, transport, stats: DriverStats | None = None,
                 clock: Callable[[], int] = time.monotonic_ns, reply_timeout: float = 1.0):
        self.transport = transport
        self.stats = stats if stats is not None else DriverStats()
        self.clock = clock
        self.reply_timeout = reply_timeout
        self.framer = Framer()
        self._pending: deque[Reply] = deque()
        self.parameters_info: dict[str, str] = dict(URG04LX_PARAMETERS)
        self._stream: tuple[bytes, int, int, int, int] | None = None

    # -------------------------------------------------------------- plumbing
    def send(self, line: bytes) -> None:
        self.transport.write(line)

    def next_reply(self, deadline: float) -> Reply | None:
        """The next framed reply, or None when time.monotonic() passes `deadline`."""
        while True:
            if self._pending:
                return self._pending.popleft()
            data = self.transport.read()
            if data:
                now = self.clock()
                st, f = self.stats, self.framer
                st.bytes_received += len(data)
                before = (f.replies, f.split_replies, f.multi_reply_reads)
                for lines in f.feed(data):
                    try:
                        self._pending.append(reply_from_lines(lines, now))
                    except FrameError as exc:
                        st.malformed += 1
                        log.warning("URG: dropped a malformed reply: %s", exc)
                st.replies += f.replies - before[0]
                st.split_replies += f.split_replies - before[1]
                st.multi_reply_reads += f.multi_reply_reads - before[2]
                continue
            if time.monotonic() >= deadline:
                return None

    def request(self, name: str, params: str = "", *, timeout: float | None = None,
                ok: tuple[str, ...] | None = ("00",), tag: str | None = None) -> Reply:
        """Send `name+params[;tag]` and return its reply (status verified, in `ok` unless None)."""
        line = format_command(name, params, tag)
        echo = line[:-1]
        self.send(line)
        deadline = time.monotonic() + (self.reply_timeout if timeout is None else timeout)
        while True:
            reply = self.next_reply(deadline)
            if reply is None:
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
        self._stream = None
        reply = self.request("QT", ok=None)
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
        return info

    def status_info(self) -> dict[str, str]:
        return parse_keyvalues(self.request("II").payload)

    def laser_on(self) -> str:
        """BM: '00' (switched on) or '02' (was already on)."""
        return self.request("BM", ok=("00", "02")).status

    def laser_off(self) -> str:
        """QT: laser off, MD/MS stopped."""
        self._stream = None
        return self.request("QT").status

    def reset(self) -> str:
        """RS: laser off, motor speed, bit rate and timer back to defaults."""
        self._stream = None
        return self.request("RS").status

    def set_motor_speed(self, level: int) -> str:
        """CR: '00' changed, '03' already at that speed."""
        return self.request("CR", f"{int(level):02d}", ok=("00", "03")).status

    def device_time(self) -> int:
        """The device timer in ms, via TM0 / TM1 / TM2 (the laser goes off)."""
        self._stream = None
        self.request("TM", "0", ok=("00", "02"))
        try:
            reply = self.request("TM", "1")
            if not reply.payload:
                raise FrameError("TM1 reply without time")
            return decode(check_line(reply.payload[0]))
        finally:
            self.request("TM", "2", ok=("00", "03"))

    def _front(self) -> tuple[int, int]:
        try:
            return int(self.parameters_info["AFRT"]), int(self.parameters_info["ARES"])
        except (KeyError, ValueError):
            return 384, 1024

    def _to_scan(self, reply: Reply, nchars: int, start: int, end: int, cluster: int,
                 seq: int) -> Scan:
        ts, raw = parse_scan_payload(reply.payload, nchars)
        n = scan_value_count(start, end, cluster)
        if len(raw) not in (n, (end - start + 1) // max(cluster, 1)):
            raise TruncatedError(f"scan has {len(raw)} values, expected {n}")
        front, resolution = self._front()
        return make_scan(raw, start=start, end=end, cluster=cluster,
                         host_time_ns=reply.host_time_ns, device_time_ms=ts, front=front,
                         resolution=resolution, seq=seq)

    def get_scan(self, start: int = 44, end: int = 725, cluster: int = 1, encoding: int = 3,
                 *, timeout: float | None = None, seq: int = 0) -> Scan:
        """GD (3-char) or GS (2-char): one scan. The laser must be on (else StatusError '10')."""
        name = {3: "GD", 2: "GS"}[encoding]
        reply = self.request(name, scan_params(start, end, cluster),
                             timeout=timeout if timeout is not None else self.data_timeout(
                                 start, end, cluster, encoding))
        return self._to_scan(reply, encoding, start, end, max(cluster, 1), seq)

    def start_continuous(self, start: int = 44, end: int = 725, cluster: int = 1,
                         encoding: int = 3, interval: int = 0, count: int = 0) -> None:
        """MD (3-char) or MS (2-char): scans until QT (count 0) or `count` scans."""
        name = {3: "MD", 2: "MS"}[encoding]
        params = scan_params(start, end, cluster) + f"{int(interval):01d}{int(count):02d}"
        self.request(name, params)
        self._stream = ((name + params[:11]).encode(), start, end, max(cluster, 1), encoding)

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

    def data_timeout(self, start: int, end: int, cluster: int, encoding: int,
                     interval: int = 0) -> float:
        """Time to wait for a scan: twice its wire time plus (interval + 2) scan periods."""
        rate = getattr(self.transport, "baudrate", 0) if getattr(
            self.transport, "is_serial", False) else 0
        wire = scan_message_bytes(start, end, cluster, encoding, True) * 10 / rate if rate else 0
        return max(1.0, 2 * wire + (interval + 2) * 0.1 + 0.3)


# ------------------------------------------------------------------ threaded driver

class UrgDriver:
    """Background SCIP 2.0 reader: the latest complete scan, with counters; never raises.

    port_spec: serial device / pty path, or 'host:port'. start..end: step range (URG-04LX
    measurement range 44..725); cluster: steps per value; encoding: 3 (MD/GD) or 2 (MS/GS);
    mode: 'continuous' (MD/MS, count 0, `interval` scans skipped between) or 'single'
    (GD/GS requested one after another, every `period` s if given; GD returns the latest
    complete scan, so a repeat of the same scan is counted in `repeats`, not published).
    baudrate: the rate to switch to on a serial line with SS (the URG-04LX starts at 19200;
    other rates are tried when the device does not answer). timeout: how long
    without a complete scan before reconnecting (None: from wire time and scan period).
    clock: host clock for Scan.host_time_ns (default time.monotonic_ns).
    """

    def __init__(self, port_spec: str, start: int = 44, end: int = 725, cluster: int = 1,
                 encoding: int = 3, *, mode: str = "continuous", interval: int = 0,
                 period: float = 0.0, baudrate: int = DEFAULT_BAUDRATE,
                 timeout: float | None = None, reply_timeout: float = 1.0,
                 clock: Callable[[], int] = time.monotonic_ns,
                 on_scan: Callable[[Scan], None] | None = None):
        if encoding not in (2, 3):
            raise ValueError(f"encoding must be 2 or 3 characters, got {encoding}")
        if mode not in ("continuous", "single"):
            raise ValueError(f"mode must be 'continuous' or 'single', got {mode!r}")
        if not 0 <= start <= end <= 9999:
            raise ValueError(f"step range {start}..{end} is invalid (need 0 <= start <= end)")
        if not 0 <= cluster <= 99:
            raise ValueError(f"cluster {cluster} outside 0..99")
        if not 0 <= interval <= 9:
            raise ValueError(f"interval {interval} outside 0..9")
        self.port_spec = port_spec
        self.start_step, self.end_step = int(start), int(end)
        self.cluster = max(int(cluster), 1)
        self.encoding = encoding
        self.mode = mode
        self.interval = int(interval)
        self.period = float(period)
        self.baudrate = int(baudrate)
        self.timeout = timeout
        self.reply_timeout = reply_timeout
        self.clock = clock
        self.on_scan = on_scan
        self.info: dict[str, dict[str, str]] = {}
        self._stats = DriverStats()
        self._latest: Scan | None = None
        self._seq = 0
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._transport = None
        self.connected = False
        self.last_error: str = ""

    # -------------------------------------------------------------- consumer side
    def start(self) -> "UrgDriver":
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=f"urg-{self.port_spec}",
                                            daemon=True)
            self._thread.start()
        return self

    def latest(self) -> Scan | None:
        """The newest complete scan (an immutable object), or None before the first."""
        return self._latest

    def wait_for_scan(self, timeout: float = 2.0, newer_than: int = 0) -> Scan | None:
        """Block until a scan with seq > newer_than exists (or timeout); returns it or None."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._latest is None or self._latest.seq <= newer_than:
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            return self._latest

    @property
    def stats(self) -> DriverStats:
        """A copy of the counters."""
        return dataclasses.replace(self._stats)

    def close(self) -> None:
        """Stop the reader (laser off with QT, best effort) and close the port."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
            self._thread = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    # -------------------------------------------------------------- reader thread
    def _publish(self, scan: Scan) -> None:
        with self._cond:
            self._latest = scan
            self._stats.scans += 1
            self._cond.notify_all()
        if self.on_scan is not None:
            try:
                self.on_scan(scan)
            except Exception:  # noqa: BLE001 - a consumer's bug must not stop the reader
                log.exception("URG: on_scan callback failed")

    def _run(self) -> None:
        backoff = 0.05
        st = self._stats
        while not self._stop.is_set():
            client = None
            try:
                client = self._connect()
                st.connects += 1
                self.connected = True
                backoff = 0.05
                log.info("URG: connected to %s", self.port_spec)
                self._read_loop(client)
            except ScipTimeout as exc:
                st.timeouts += 1
                self._note(f"timeout: {exc}")
            except Disconnected as exc:
                st.disconnects += 1
                self._note(f"disconnected: {exc}")
            except ScipError as exc:  # handshake failed on a corrupt or refused reply
                st.connect_failures += 1
                self._note(f"handshake failed: {exc}")
            except Exception as exc:  # noqa: BLE001 - the reader must survive anything
                st.internal_errors += 1
                log.exception("URG: unexpected error")
                self.last_error = repr(exc)
            finally:
                self.connected = False
                self._close_transport(client)
            if not self._stop.is_set():
                self._stop.wait(backoff)
                backoff = min(backoff * 2, 1.0)

    def _note(self, message: str) -> None:
        self.last_error = message
        log.warning("URG %s: %s", self.port_spec, message)

    def _connect(self) -> ScipClient:
        transport = None
        rates = [self.baudrate] + [r for r in FALLBACK_BAUDRATES if r != self.baudrate]
        last: Exception | None = None
        for rate in rates:
            if self._stop.is_set():
                raise Disconnected("closing")
            transport = open_transport(self.port_spec, rate)
            self._transport = transport
            client = ScipClient(transport, self._stats, self.clock, self.reply_timeout)
            try:
                found = client.handshake(self.baudrate)
                break
            except (ScipTimeout, ChecksumError, FrameError) as exc:
                last = exc
                transport.close()
                self._transport = None
                if not transport.is_serial:
                    raise
        else:
            raise last if last is not None else ScipTimeout("no answer")
        if found != "scip2":
            log.info("URG: device was in %s mode", found)
        self.info["VV"] = client.version()
        self.info["PP"] = client.parameters()
        self.info["II"] = client.status_info()
        if self.mode == "continuous":
            client.start_continuous(self.start_step, self.end_step, self.cluster,
                                    self.encoding, self.interval, 0)
        else:
            client.laser_on()
        return client

    def _scan_timeout(self, client: ScipClient) -> float:
        if self.timeout is not None:
            return self.timeout
        t = client.data_timeout(self.start_step, self.end_step, self.cluster, self.encoding,
                                self.interval)
        return t + (self.period if self.mode == "single" else 0.0)

    def _read_loop(self, client: ScipClient) -> None:
        st = self._stats
        timeout = self._scan_timeout(client)
        last_good = time.monotonic()
        while not self._stop.is_set():
            try:
                if self.mode == "continuous":
                    scan = client.read_scan(time.monotonic() + 0.1, self._seq + 1)
                else:
                    scan = client.get_scan(self.start_step, self.end_step, self.cluster,
                                           self.encoding, timeout=timeout, seq=self._seq + 1)
            except ChecksumError as exc:
                st.checksum_errors += 1
                self._note(f"dropped scan: {exc}")
                scan = None
            except TruncatedError as exc:
                st.truncated += 1
                self._note(f"dropped scan: {exc}")
                scan = None
            except FrameError as exc:
                st.malformed += 1
                self._note(f"dropped scan: {exc}")
                scan = None
            except StatusError as exc:
                self._note(str(exc))
                if exc.status == "10":   # laser went off (e.g. reset by someone): on again
                    client.laser_on()
                scan = None
                self._stop.wait(0.05)
            now = time.monotonic()
            if scan is not None and self._latest is not None and self.mode == "single" \
                    and scan.device_time_ms == self._latest.device_time_ms:
                st.repeats += 1          # GD again before the next scan completed
                last_good = now
                self._stop.wait(0.01)
                continue
            if scan is not None:
                self._seq += 1
                self._publish(scan)
                last_good = now
                if self.mode == "single" and self.period > 0:
                    self._stop.wait(self.period)
            elif now - last_good > timeout:
                raise ScipTimeout(f"no complete scan for {now - last_good:.2f} s")

    def _close_transport(self, client: ScipClient | None) -> None:
        transport = self._transport
        self._transport = None
        if transport is None:
            return
        if self._stop.is_set() and client is not None:
            try:  # leave the device quiet: stop MD/MS and switch the laser off
                transport.write(b"QT\n")
                time.sleep(0.02)
            except Exception:  # noqa: BLE001
                pass
        transport.close()
