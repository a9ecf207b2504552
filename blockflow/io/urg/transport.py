"""How the host reaches a URG: a serial port (or pty) or a TCP connection.

A transport has `read()` (the bytes that arrived within its poll interval, b'' if none),
`write(data)`, `flush_input()`, `set_baudrate(rate)`, `close()`, and `is_serial`,
`baudrate`, `path`. Failures raise `Disconnected`. The emulator's in-memory line
(`blockflow.sim.urg.links.MemoryLink`) has the same interface.
"""

from __future__ import annotations

import re
import socket

from .scip import ScipError

BAUDRATES = (19200, 57600, 115200)
"""The URG-04LX's serial rates [S-16] (SS answers 04 to 38400 and to the faster ones)."""
DEFAULT_BAUDRATE = 115200
FALLBACK_BAUDRATES = (19200, 115200, 57600)
"""Rates tried when the device does not answer at the configured one (19200: RS-232 default)."""


class Disconnected(ScipError):
    """The connection was closed or failed."""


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
        self.poll = poll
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
            self.sock.settimeout(self.poll)

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:
            pass


def open_transport(spec: str, baudrate: int = DEFAULT_BAUDRATE):
    """The transport for a port spec: TcpTransport for 'host:port', else SerialTransport."""
    kind, where, port = parse_port_spec(spec)
    if kind == "tcp":
        return TcpTransport(where, port)
    try:
        return SerialTransport(where, baudrate)
    except Exception as exc:  # serial.SerialException, OSError, ValueError
        raise Disconnected(f"{where}: {exc}") from None
