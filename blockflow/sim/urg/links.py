"""How the emulated URG-04LX is reached: a pseudo-terminal, TCP, or a line in memory.

`PtyLink` and `TcpLink` are the device's ends of real interfaces, served on the wall clock by
`emulator.UrgEmulator` (a client opens the pty's path or connects). A pty carries the bit
rate its client set (termios, e.g. pyserial's `baudrate`): `PtyLink.host_baudrate` reads it,
and the emulator garbles what crosses at a rate other than the device's (`line_noise`). `MemoryLink` is the
host's end of a serial line to a device in the same process: a transport for
`blockflow.io.urg.client.ScipClient`, which then reads as soon as bytes are due and waits
only on the (simulated) clock.
"""

from __future__ import annotations

import math
import os
import socket
import termios
import tty
from collections import deque

from ...io.urg.scip import LineSplitter
from ...io.urg.transport import Disconnected


TERMIOS_RATES = {getattr(termios, f"B{rate}"): rate for rate in (
    1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600)
    if hasattr(termios, f"B{rate}")}
"""termios speed constants → bits per second (others, e.g. BOTHER: 0, matching no rate)."""


def line_noise(data: bytes, sent_at: int, read_at: int) -> bytes:
    """What a UART reading at `read_at` bit/s makes of `data` sent at `sent_at`: about as
    many bytes as fit in the same time, all with the top bit set (framing errors), so never
    a line end and nothing a SCIP parser can take for text."""
    if not data:
        return b""
    n = max(1, round(len(data) * read_at / sent_at)) if sent_at else len(data)
    return bytes(0x80 | (data[i * len(data) // n] ^ 0x55) for i in range(n))


class PtyLink:
    """The master side of a pseudo-terminal; the emulator keeps the slave open too, so a
    client may close and reopen the path without the master seeing a hang-up. A new pty
    runs at 38400 (termios' default), which no URG-04LX rate matches: a client must set
    19200 (the power-on rate) or whatever the device was switched to with SS."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.closed = False

    def fileno(self):
        return self.master

    def host_baudrate(self) -> int:
        """The bit rate the client set on the pty (its output speed; 0: none known)."""
        try:
            return TERMIOS_RATES.get(termios.tcgetattr(self.slave)[5], 0)
        except termios.error:
            return 0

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


class TcpLink:
    """One accepted TCP client (non-blocking, no Nagle delay)."""

    def __init__(self, sock: socket.socket):
        self.sock = sock
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.closed = False

    def fileno(self):
        return self.sock.fileno() if not self.closed else -1

    @staticmethod
    def host_baudrate() -> None:
        """TCP has no bit rate."""
        return None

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


class MemoryLink:
    """A serial line to an in-process `UrgDevice`, seen from the host: a transport.

    write() hands each complete command line to the device at once; read() returns the
    device's output that is due now, and when none is, first lets the clock run to the next
    output (at most `poll` s), as a blocking serial read waits, so on a SimClock the client's
    waits and timeouts pass in no wall time. As on a real line, bytes sent at a bit rate other
    than the device's are lost both ways (garbage to the receiver), and a silent device
    (`Faults.silent_until`) neither reads nor sends. wire_speed: the output arrives at 10 bits
    per byte (8N1) at the line's rate, in the pieces a read finds every `poll` s.
    """

    is_serial = True

    def __init__(self, device, clock, baudrate: int = 19200, *, poll: float = 0.02,
                 wire_speed: bool = False, path: str = "memory"):
        self.device = device
        self.clock = clock
        self.baudrate = int(baudrate)          # the host's side of the line
        self.line_baud = device.baudrate       # the device's side
        self.poll = poll
        self.wire_speed = wire_speed
        self.path = path
        self.closed = False
        self.bytes_sent = 0
        self._splitter = LineSplitter()
        self._tx = bytearray()                 # device output not yet read by the host
        self._marks: deque[tuple[int, int]] = deque()   # (byte count, new rate after it)
        self._sent_until = clock.now()         # wire speed: when the line has sent _tx[:0]
        self._quiet: tuple[float, float] | None = None
        """(t, the device's silent_until then): no byte arrives before clock time t, found
        by a read whose poll ran out first; a write or a new silence ends it."""

    # -------------------------------------------------------------- transport interface
    def set_baudrate(self, rate: int) -> None:
        self.baudrate = int(rate)

    def write(self, data: bytes) -> None:
        self._check()
        now = self.clock.now()
        if now < self.device.faults.silent_until or self.baudrate != self.line_baud:
            return
        self._quiet = None
        for line in self._splitter.feed(data):
            self.device.receive(line, now)

    def read(self) -> bytes:
        self._check()
        quiet = self._quiet
        if (quiet is not None and self.clock.now() < quiet[0]
                and quiet[1] == self.device.faults.silent_until):
            event = quiet[0]            # nothing due yet: as the last read found
        else:
            data = self._take()
            if data:
                return data
            event = self._next_event()
        wait = self.poll
        if event is not None:
            wait = min(wait, max(event - self.clock.now(), 0.0))
        self.clock.sleep(wait)
        if not self._tx and (event is None or self.clock.now() < event):
            # the poll ran out before the next byte was due
            self._quiet = (math.inf if event is None else event,
                           self.device.faults.silent_until)
            return b""
        self._quiet = None
        return self._take()

    def flush_input(self) -> None:
        self._take()

    def close(self) -> None:
        self.closed = True

    # -------------------------------------------------------------- the line
    def _check(self) -> None:
        if self.closed:
            raise Disconnected(f"{self.path}: closed")

    def _next_event(self) -> float | None:
        """When the next byte can arrive: the device's next output, the end of what is on
        the wire, or the end of a silence."""
        now = self.clock.now()
        silent_until = self.device.faults.silent_until
        if now < silent_until:
            return silent_until
        due = self.device.next_due()
        if self._tx and self.wire_speed:
            sent = self._sent_until + len(self._tx) * 10.0 / self.line_baud
            due = sent if due is None else min(due, sent)
        return due

    def _take(self) -> bytes:
        """The bytes the host receives by now (b'' if none)."""
        now = self.clock.now()
        if now < self.device.faults.silent_until:
            return b""
        for data, new_baud in self.device.due(now, tx_busy=bool(self._tx)):
            if not self._tx:
                self._sent_until = max(self._sent_until, now)   # the line was idle
            self._tx += data
            if new_baud:
                self._marks.append((len(self._tx), new_baud))
        return self._receive(now)

    def _receive(self, now: float) -> bytes:
        """Move the bytes that have crossed the line by now out of _tx, following the rate
        changes; those sent at a rate other than the host's are lost."""
        out = bytearray()
        n, left = 0, len(self._tx)
        while n < left:
            end = self._marks[0][0] if self._marks else left
            if self.wire_speed:
                byte_time = 10.0 / self.line_baud
                k = min(end - n, int((now - self._sent_until) / byte_time + 1e-9))
                self._sent_until += k * byte_time
            else:
                k = end - n
            if self.baudrate == self.line_baud:
                out += self._tx[n:n + k]
            n += k
            if self._marks and n == self._marks[0][0]:
                self.line_baud = self._marks.popleft()[1]
            elif n < end:
                break
        if n:
            del self._tx[:n]
            self._marks = deque((k - n, rate) for k, rate in self._marks)
            self.bytes_sent += n
        return bytes(out)
