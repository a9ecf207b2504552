"""The threaded URG reader: connect, handshake, stream scans, reconnect; never raises.

    drv = UrgDriver("/dev/ttyACM0")           # or a pty path, or "192.168.0.10:10940"
    drv.start()                               # background thread: connect, handshake, scan
    scan = drv.latest()                       # newest complete Scan, or None
    drv.age()                                 # its age in s (None before the first)
    drv.latest(max_age=0.5)                   # None when the newest is older than 0.5 s
    drv.stats                                 # counters (checksum errors, timeouts, …)
    drv.close()

`UrgDriver` never raises into the caller once started: a bad checksum, a truncated or
malformed reply, a scan of the wrong length or with values the device cannot measure, a
silent device or a lost connection is logged and counted (per cause, `client.DriverStats`),
the reply is dropped, and on a timeout or disconnect the connection is re-established.
Meanwhile the last scan stays, and `age()` says how old it is. Underneath it is
the synchronous `client.ScipClient`; its timeouts and the reconnect back-off run on the
injected clock (a simulated one in tests: `blockflow.sim.urg.clock.SimClock`).
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable

from .clock import WALL_CLOCK
from .client import DriverStats, ScipClient, ScipTimeout, connect
from .scan import Scan
from .scip import ChecksumError, FrameError, InvalidScan, ScipError, StatusError, TruncatedError
from .transport import BAUDRATES, DEFAULT_BAUDRATE, Disconnected, open_transport

log = logging.getLogger(__name__)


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
    clock: `now()` in s and `sleep(s, until)` (default WALL_CLOCK): Scan.host_time_ns, the
    timeouts and the back-off. open_line(baudrate): how the line is opened (default:
    `transport.open_transport(port_spec, baudrate)`; the emulator's `open_link` for a line
    in memory). max_age: the default of `latest(max_age=...)` (None: any age).
    """

    def __init__(self, port_spec: str, start: int = 44, end: int = 725, cluster: int = 1,
                 encoding: int = 3, *, mode: str = "continuous", interval: int = 0,
                 period: float = 0.0, baudrate: int = DEFAULT_BAUDRATE,
                 timeout: float | None = None, reply_timeout: float = 1.0,
                 clock=WALL_CLOCK, open_line: Callable[[int], object] | None = None,
                 on_scan: Callable[[Scan], None] | None = None, max_age: float | None = None):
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
        if int(baudrate) not in BAUDRATES:
            raise ValueError(f"baudrate {baudrate}: the URG-04LX's are "
                             f"{', '.join(map(str, BAUDRATES))}")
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
        self.open_line = open_line or (lambda rate: open_transport(port_spec, rate))
        self.on_scan = on_scan
        self.max_age = max_age
        self.started_at: float | None = None
        """Clock time of `start()` (s)."""
        self.info: dict[str, dict[str, str]] = {}
        self._stats = DriverStats()
        self._latest: Scan | None = None
        self._seq = 0
        self._asked = 0                    # GD/GS requests (single mode): their tags
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._transport = None
        self.connected = False
        self.last_error: str = ""

    # -------------------------------------------------------------- consumer side
    def start(self) -> "UrgDriver":
        if self._thread is None:
            self.started_at = self.clock.now()
            self._thread = threading.Thread(target=self._run, name=f"urg-{self.port_spec}",
                                            daemon=True)
            self._thread.start()
        return self

    def latest(self, max_age: float | None = ...) -> Scan | None:
        """The newest complete scan (an immutable object), or None before the first or when
        it is older than max_age s (default: the driver's `max_age`; None: any age)."""
        scan = self._latest
        limit = self.max_age if max_age is ... else max_age
        if scan is not None and limit is not None and self._age(scan) > limit:
            return None
        return scan

    def age(self) -> float | None:
        """Seconds on the driver's clock since the newest scan's last byte arrived (None
        before the first): it grows while the device is silent or the line is down."""
        scan = self._latest
        return None if scan is None else self._age(scan)

    def _age(self, scan: Scan) -> float:
        return max(self.clock.now() - scan.host_time_ns * 1e-9, 0.0)

    def wait_for_scan(self, timeout: float = 2.0, newer_than: int = 0) -> Scan | None:
        """Block until a scan with seq > newer_than exists (or `timeout` s on the wall clock:
        the caller waits for the reader thread); returns it or None."""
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
                self.clock.sleep(backoff, self._stop)
                backoff = min(backoff * 2, 1.0)

    def _note(self, message: str) -> None:
        self.last_error = message
        log.warning("URG %s: %s", self.port_spec, message)

    def _connect(self) -> ScipClient:
        def open_line(rate):
            transport = self.open_line(rate)
            self._transport = transport
            return transport
        try:
            client, found = connect(open_line, self.baudrate, stats=self._stats,
                                    clock=self.clock, reply_timeout=self.reply_timeout,
                                    closing=self._stop.is_set)
        except BaseException:
            self._transport = None
            raise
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
        # single: a GD waits up to t for its reply; one lost reply is no reason to reconnect
        return 2 * t + self.period if self.mode == "single" else t

    def _read_loop(self, client: ScipClient) -> None:
        st = self._stats
        timeout = self._scan_timeout(client)
        last_good = self.clock.now()
        while not self._stop.is_set():
            try:
                if self.mode == "continuous":
                    scan = client.read_scan(self.clock.now() + 0.1, self._seq + 1)
                else:
                    self._asked += 1         # a tag per GD: a late reply is not the next's
                    scan = client.get_scan(self.start_step, self.end_step, self.cluster,
                                           self.encoding, seq=self._seq + 1,
                                           tag=str(self._asked % 1_000_000))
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
            except InvalidScan as exc:   # counted by cause: wrong_length, out_of_range
                setattr(st, exc.cause, getattr(st, exc.cause) + 1)
                self._note(f"dropped scan: {exc}")
                scan = None
            except ScipTimeout as exc:
                if self.mode != "single":
                    raise
                self._note(f"no reply to GD: {exc}")   # reconnect only after `timeout`
                scan = None
            except StatusError as exc:
                self._note(str(exc))
                if exc.status == "10":   # laser went off (e.g. reset by someone): on again
                    client.laser_on()
                scan = None
                self.clock.sleep(0.05, self._stop)
            now = self.clock.now()
            if scan is not None and self._latest is not None and self.mode == "single" \
                    and scan.device_time_ms == self._latest.device_time_ms:
                st.repeats += 1          # GD again before the next scan completed
                last_good = now
                self.clock.sleep(0.01, self._stop)
                continue
            if scan is not None:
                self._seq += 1
                self._publish(scan)
                last_good = now
                if self.mode == "single" and self.period > 0:
                    self.clock.sleep(self.period, self._stop)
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
                self.clock.sleep(0.02)
            except Exception:  # noqa: BLE001
                pass
        transport.close()
