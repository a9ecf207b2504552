"""SCIP 2.0 wire format of the Hokuyo URG scanners: checksums, encodings, framing, replies.

Pure functions and small parsers without I/O, shared by the driver (`blockflow.io.urg`) and
the emulator (`blockflow.sim.urg`). Source: Hokuyo's SCIP 2.0 specification C-42-03320B, as
summarised with its edge cases in `shared/reference/scip/SCIP2.md` ([S-n] = page n of the
specification).

Wire format [S-9]: the host sends ``CMD params[;tag]`` + LF (or CR, or CRLF). A reply is the
echo of that line + LF, a status line (2 characters + checksum) + LF, payload lines, and an
empty line, so every reply ends in LF LF. Payload lines carry a checksum character at the end:
``chr((sum(bytes) & 0x3F) + 0x30)``.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field

import numpy as np

LF = b"\n"
BLOCK_CHARS = 64
"""A scan's data string is cut into lines of 64 characters, each followed by its sum [S-11]."""

TIMESTAMP_MODULUS = 1 << 24
"""The device timer is 24 bits of milliseconds and wraps after ≈4.66 h [S-12]."""

ERROR_CODE_LIMIT = 20
"""Distance values below 20 are error codes, not distances [S-12]."""

# The URG-04LX as its PP reply describes it (real recording, shared/reference/scip/).
URG04LX_PARAMETERS = {
    "MODL": "URG-04LX(Hokuyo Automatic Co.,Ltd.)",
    "DMIN": "20", "DMAX": "5600", "ARES": "1024",
    "AMIN": "44", "AMAX": "725", "AFRT": "384", "SCAN": "600",
}
URG04LX_MAX_STEP = 768
"""Highest step that can be requested on the URG-04LX [S-5]."""

TAG_PATTERN = re.compile(rb"^[A-Za-z0-9 ._+@]*$")
TAG_MAX = 16


class ScipError(Exception):
    """A protocol error in a SCIP exchange."""


class ChecksumError(ScipError):
    """A line's checksum character does not match its contents."""


class FrameError(ScipError):
    """A reply is malformed or truncated (wrong line lengths, missing lines, bad characters)."""


class TruncatedError(FrameError):
    """A reply lacks bytes: a short data block or fewer values than requested."""


class InvalidScan(ScipError):
    """A scan that framed and summed correctly but cannot be what the device measured; its
    `cause` names the driver's counter (`client.DriverStats`)."""

    cause = "invalid"


class WrongLengthError(InvalidScan):
    """A scan with more or fewer values than were asked for."""

    cause = "wrong_length"


class OutOfRangeError(InvalidScan):
    """A scan with a value that is neither a distance the device measures nor an error code."""

    cause = "out_of_range"


class StatusError(ScipError):
    """The device answered a command with an error status."""

    def __init__(self, command: str, status: str, meaning: str = ""):
        self.command = command
        self.status = status
        super().__init__(f"{command}: status {status!r}" + (f" ({meaning})" if meaning else ""))


# ---------------------------------------------------------------- checksums, encodings

def checksum(data: bytes) -> int:
    """The SCIP checksum character (as an int) of `data`: lower 6 bits of the byte sum + 0x30."""
    return (sum(data) & 0x3F) + 0x30


def with_sum(data: bytes) -> bytes:
    """`data` followed by its checksum character."""
    return data + bytes((checksum(data),))


def check_line(line: bytes) -> bytes:
    """The payload of a line ending in a checksum character; ChecksumError if it does not match."""
    if len(line) < 2:
        raise FrameError(f"line too short to carry a checksum: {line!r}")
    payload = line[:-1]
    if checksum(payload) != line[-1]:
        raise ChecksumError(f"bad checksum {chr(line[-1])!r} (expected "
                            f"{chr(checksum(payload))!r}) on line {_show(line)}")
    return payload


def encode(value: int, nchars: int) -> bytes:
    """Encode a non-negative int in `nchars` characters of 6 bits each, MSB first [S-6..8]."""
    value = int(value)
    if value < 0 or value >= 1 << (6 * nchars):
        raise ValueError(f"{value} does not fit in {nchars}-character encoding")
    return bytes(((value >> (6 * (nchars - 1 - k))) & 0x3F) + 0x30 for k in range(nchars))


def decode(chars: bytes) -> int:
    """Decode 2-, 3- or 4-character SCIP encoding: 'CB' → 1234, '1Dh' → 5432, 'm2@0' → 16000000."""
    value = 0
    for c in chars:
        digit = c - 0x30
        if not 0 <= digit < 64:
            raise FrameError(f"character {chr(c)!r} is outside the SCIP encoding range")
        value = (value << 6) | digit
    return value


def encode_array(values, nchars: int) -> bytes:
    """Encode a sequence of non-negative ints, each in `nchars` characters."""
    v = np.asarray(values, dtype=np.int64)
    if v.size and (v.min() < 0 or v.max() >= 1 << (6 * nchars)):
        raise ValueError(f"values outside 0..{(1 << (6 * nchars)) - 1} for {nchars}-char encoding")
    chars = np.empty((v.size, nchars), dtype=np.uint8)
    for k in range(nchars):
        chars[:, k] = ((v >> (6 * (nchars - 1 - k))) & 0x3F) + 0x30
    return chars.tobytes()


def decode_array(data: bytes, nchars: int) -> np.ndarray:
    """Decode a data string of `nchars`-character values into an int64 array."""
    if len(data) % nchars:
        raise FrameError(f"data length {len(data)} is not a multiple of {nchars}")
    values = _decoded(np.frombuffer(data, dtype=np.uint8), nchars)
    if values is None:
        raise FrameError("data contains characters outside the SCIP encoding range")
    return values


def _decoded(chars: np.ndarray, nchars: int) -> np.ndarray | None:
    """The values of `chars` (uint8, a multiple of `nchars` long); None if a character is
    outside the encoding range."""
    digits = chars - np.uint8(0x30)            # below 0x30: wraps to 208 and more
    if digits.size and digits.max() > 63:
        return None
    out = digits[0::nchars].astype(np.int64)
    for k in range(1, nchars):
        out <<= 6
        out |= digits[k::nchars]
    return out


def _block_sums(data: bytes, n: int) -> bytes:
    """The checksum characters of `data` cut into blocks of `n` bytes (the last may be short)."""
    if not data:
        return b""
    a = np.frombuffer(data, dtype=np.uint8)
    sums = np.add.reduceat(a, np.arange(0, len(a), n))
    return ((sums & 0x3F) + 0x30).astype(np.uint8).tobytes()


def data_lines(data: bytes) -> list[bytes]:
    """Cut a data string into 64-character lines, each followed by its sum [S-11]."""
    sums = _block_sums(data, BLOCK_CHARS)
    return [data[i:i + BLOCK_CHARS] + sums[k:k + 1]
            for k, i in enumerate(range(0, len(data), BLOCK_CHARS))]


def join_data_lines(lines: list[bytes]) -> bytes:
    """Verify and join data lines (a value may span two lines); FrameError on a short block."""
    last = len(lines) - 1
    for i, line in enumerate(lines):
        n = len(line) - 1
        if n > BLOCK_CHARS or (i < last and n != BLOCK_CHARS) or n < 1:
            break
    else:   # the usual case: full blocks and a last one of 1..64; their sums at once
        body = b"".join([line[:-1] for line in lines])
        given = bytes([line[-1] for line in lines])
        if _block_sums(body, BLOCK_CHARS) == given:
            return body
    parts = []   # the first bad line, named as check_line names it
    for i, line in enumerate(lines):
        n = len(line) - 1
        if n > BLOCK_CHARS or (i < len(lines) - 1 and n != BLOCK_CHARS):
            raise TruncatedError(f"data block {i} has {n} characters, expected "
                                 f"{BLOCK_CHARS} (truncated or merged line)")
        parts.append(check_line(line))
    return b"".join(parts)


@functools.lru_cache(maxsize=16)
def _block_layout(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of data lines of `n` bytes in all, full blocks and a shorter last one, joined without
    their LFs: where each line begins, where its sum is, and where the data characters are."""
    starts = np.arange(0, n, BLOCK_CHARS + 1)
    sums = np.minimum(starts + BLOCK_CHARS, n - 1)
    chars = np.ones(n, dtype=bool)
    chars[sums] = False
    return starts, sums, np.flatnonzero(chars)


def decode_data_lines(lines: list[bytes], nchars: int) -> np.ndarray:
    """`decode_array(join_data_lines(lines), nchars)` in one numpy pass over the lines when
    they are full blocks and a last one of 1..64 characters with every sum right and every
    value complete and in range; otherwise that, which raises the error it finds."""
    if (lines and 2 <= len(lines[-1]) <= BLOCK_CHARS + 1
            and set(map(len, lines[:-1])) <= {BLOCK_CHARS + 1}):
        a = np.frombuffer(b"".join(lines), dtype=np.uint8)
        starts, sums, chars = _block_layout(len(a))
        given = a[sums]            # each line's sum: of the line, less the sum character
        if (((np.add.reduceat(a, starts) - given) & 0x3F) + 0x30 == given).all() \
                and len(chars) % nchars == 0:
            values = _decoded(a.take(chars), nchars)
            if values is not None:
                return values
    return decode_array(join_data_lines(lines), nchars)


# ---------------------------------------------------------------- commands

@dataclass(frozen=True)
class Command:
    """A command line split into its parts: name (2 chars, or 'SCIP2.0'), params, tag."""

    name: str
    params: bytes
    tag: bytes | None
    line: bytes


def parse_command(line: bytes) -> Command:
    """Split a command line (without its terminator) into name, parameters and tag."""
    body, sep, tag = line.partition(b";")
    if body.startswith(b"SCIP2.0"):
        name, params = "SCIP2.0", body[7:]
    else:
        name, params = body[:2].decode("ascii", "replace"), body[2:]
    return Command(name, params, tag if sep else None, line)


@functools.lru_cache(maxsize=256)
def format_command(name: str, params: str = "", tag: str | None = None) -> bytes:
    """A command line with LF, e.g. format_command('GD', '0044072501', 'a') → b'GD0044072501;a\\n'."""
    line = (name + params).encode("ascii")
    if tag is not None:
        t = tag.encode("ascii")
        if len(t) > TAG_MAX or not TAG_PATTERN.match(t):
            raise ValueError(f"invalid SCIP tag {tag!r}: at most {TAG_MAX} characters "
                             "from A-Z a-z 0-9 space . _ + @")
        line += b";" + t
    return line + LF


@functools.lru_cache(maxsize=256)
def scan_params(start: int, end: int, cluster: int) -> str:
    """The 10-character parameter string of GD/GS (and the first 10 of MD/MS)."""
    for name, value, width in (("start", start, 4), ("end", end, 4), ("cluster", cluster, 2)):
        if not 0 <= int(value) < 10 ** width:
            raise ValueError(f"scan {name} {value} does not fit in {width} digits")
    return f"{int(start):04d}{int(end):04d}{int(cluster):02d}"


def scan_value_count(start: int, end: int, cluster: int) -> int:
    """Values in a scan of steps start..end grouped by `cluster` (a partial last group counts)."""
    n = max(int(cluster), 1)
    return -(-(end - start + 1) // n)


def scan_message_bytes(start: int, end: int, cluster: int, nchars: int,
                       continuous: bool = False, tag: bytes = b"") -> int:
    """Bytes on the wire of one GD/GS reply (or one MD/MS scan message).

    Full 44..725 scan, 3 characters: 2134 (GD) and 2137 (MD), as in real captures.
    """
    echo = 2 + 10 + (3 if continuous else 0) + (len(tag) + 1 if tag else 0) + 1
    status = 4
    timestamp = 6
    data = scan_value_count(start, end, cluster) * nchars
    blocks = -(-data // BLOCK_CHARS)
    return echo + status + timestamp + data + 2 * blocks + 1


# ---------------------------------------------------------------- replies (emulator side)

def status_line(status: str) -> bytes:
    """A status line: two characters + checksum ('00' → b'00P'); one character (SCIP 1.1) as is."""
    s = status.encode("ascii")
    return s if len(s) == 1 else with_sum(s)


def format_reply(echo: bytes, status: str, payload: list[bytes] = ()) -> bytes:
    """A complete reply: echo, status, payload lines (already with sums), terminating LF."""
    out = [echo, status_line(status), *payload]
    return LF.join(out) + LF + LF


def keyvalue_line(key: str, value: str) -> bytes:
    """An info line of VV/PP/II: b'KEY:value;S' with the sum taken over 'KEY:value'."""
    body = f"{key}:{value}".encode("ascii")
    return body + b";" + bytes((checksum(body),))


def scan_payload(timestamp_ms: int, values, nchars: int) -> list[bytes]:
    """Payload lines of a scan reply: the 4-character timestamp line, then the data blocks."""
    lines = [with_sum(encode(int(timestamp_ms) % TIMESTAMP_MODULUS, 4))]
    lines.extend(data_lines(encode_array(values, nchars)))
    return lines


# ---------------------------------------------------------------- replies (driver side)

@dataclass
class Reply:
    """One reply as framed from the wire: echo, status and payload lines (sums not yet checked)."""

    echo: bytes
    status_raw: bytes
    payload: list[bytes] = field(default_factory=list)
    host_time_ns: int = 0

    @property
    def command(self) -> Command:
        return parse_command(self.echo)

    @property
    def status(self) -> str:
        """The status characters without the checksum ('00', '99', '0E', or 'E' in SCIP 1.1)."""
        raw = self.status_raw
        return (raw if len(raw) == 1 else raw[:-1]).decode("ascii", "replace")

    def check_status(self) -> str:
        """The status, after verifying its checksum (ChecksumError, FrameError)."""
        raw = self.status_raw
        if len(raw) == 1:
            return raw.decode("ascii", "replace")  # SCIP 1.1 status: no checksum
        if len(raw) != 3:
            raise FrameError(f"status line {_show(raw)} is not 2 characters + checksum")
        return check_line(raw).decode("ascii", "replace")


def reply_from_lines(lines: list[bytes], host_time_ns: int = 0) -> Reply:
    """Build a Reply from the lines of one framed message (see `Framer`)."""
    if len(lines) < 2:
        raise FrameError(f"reply of {len(lines)} line(s), expected echo and status: "
                         + " ".join(_show(x) for x in lines))
    return Reply(lines[0], lines[1], list(lines[2:]), host_time_ns)


def parse_keyvalues(lines: list[bytes]) -> dict[str, str]:
    """Parse and verify VV/PP/II lines 'KEY:value;S' into a dict.

    The sum excludes the ';' on every real line checked; like Hokuyo's library, a sum that
    includes it is accepted too, for firmware that computes it that way.
    """
    info: dict[str, str] = {}
    for line in lines:
        if len(line) < 3 or line[-2:-1] != b";":
            raise FrameError(f"info line {_show(line)} does not end in ';' + checksum")
        body, s = line[:-2], line[-1]
        if s != checksum(body) and s != checksum(line[:-1]):
            raise ChecksumError(f"bad checksum on info line {_show(line)}")
        key, sep, value = body.decode("ascii", "replace").partition(":")
        if not sep:
            raise FrameError(f"info line {_show(line)} has no 'KEY:'")
        info[key] = value
    return info


def check_scan_values(values: np.ndarray, count: int, dmin: int, dmax: int) -> np.ndarray:
    """`values` if they are a scan as asked: exactly `count` values, each a distance
    dmin..dmax mm (the PP reply's DMIN, DMAX) or an error code 0..19 [S-12]; else
    WrongLengthError or OutOfRangeError. The 6-bit line sums miss swapped characters and
    lines; most such swaps give a value outside the device's range, which this catches."""
    if len(values) != count:
        raise WrongLengthError(f"scan has {len(values)} values, expected {count}")
    if len(values) and (values.max() > dmax or dmin > ERROR_CODE_LIMIT):
        bad = np.flatnonzero((values > dmax) | ((values >= ERROR_CODE_LIMIT) & (values < dmin)))
        if len(bad):
            raise OutOfRangeError(f"{len(bad)} value(s) outside {dmin}..{dmax} mm and not an "
                                  f"error code (0..{ERROR_CODE_LIMIT - 1}): "
                                  f"{int(values[bad[0]])} at index {int(bad[0])}")
    return values


def parse_scan_payload(payload: list[bytes], nchars: int) -> tuple[int, np.ndarray]:
    """(device timestamp in ms, decoded values) of a GD/GS/MD/MS reply's payload."""
    if not payload:
        raise FrameError("scan reply without timestamp line")
    ts = check_line(payload[0])
    if len(ts) != 4:
        raise FrameError(f"timestamp line {_show(payload[0])} is not 4 characters + checksum")
    if len(payload) < 2:
        raise FrameError("scan reply without data")
    return decode(ts), decode_data_lines(payload[1:], nchars)


# ---------------------------------------------------------------- framing

@functools.lru_cache(maxsize=256)
def echo_pattern(echo: bytes) -> bytes:
    """The regular expression of the echo of command line `echo` (without its LF)."""
    return re.escape(echo)


@functools.lru_cache(maxsize=256)
def stream_echo_pattern(echo: bytes) -> bytes:
    """The echo of every message of the MD/MS stream started by `echo`: its 2 characters
    after the 13th count the scans left [S-11], the rest (and the `;tag`) stay."""
    body, sep, tag = echo.partition(b";")
    return re.escape(body[:13]) + rb"[0-9]{2}" + (re.escape(b";" + tag) if sep else b"")


@functools.lru_cache(maxsize=64)
def _line_end_regex(patterns: tuple[bytes, ...]) -> re.Pattern:
    """Any of the echo `patterns` ending a line (before its LF; an echo has none)."""
    return re.compile(rb"(?:" + rb"|".join(patterns) + rb")(?=\n)")


def is_status_line(line: bytes) -> bool:
    """A reply's second line: 2 characters and their sum, or SCIP 1.1's single character."""
    return len(line) == 1 or (len(line) == 3 and line[2] == checksum(line[:2]))


class Framer:
    """Cut a byte stream into replies: lines up to an empty line (LF LF).

    Feed it whatever each read returned; it returns the replies, as lists of lines without
    their LF. A reply may span many reads and a read may hold many replies. A bad reply
    never swallows the next one: framing restarts at every empty line, and at the echo of
    every command the caller awaits (`await_echoes`): a line that is, or ends in, such an
    echo and is followed by a status line starts a new reply even when the previous reply
    lost its end (truncated, or garbage in place of its LF LF). What came before it is
    returned as a reply of its own, which then fails to decode (counted by the caller).
    Counters: `replies` (ended by an empty line), `resyncs` (cut at an echo),
    `split_replies` (took more than one read), `multi_reply_reads`, `overflows`.
    """

    MAX_LINE = 4096
    MAX_LINES = 256
    KEEP = 64
    """Bytes of an overlong partial line kept (an echo may begin in them)."""

    def __init__(self):
        self._buf = bytearray()
        self._lines: list[bytes] = []
        self._feeds = 0
        self._start: int | None = None
        self._echo = None                 # compiled: an awaited echo at a line's end
        self._cut: tuple[int, int] | None = None   # (line, offset) of an echo just seen
        self.replies = 0
        self.resyncs = 0
        self.split_replies = 0
        self.multi_reply_reads = 0
        self.overflows = 0

    def await_echoes(self, *patterns: bytes) -> None:
        """Resynchronise on these echoes (`echo_pattern`, `stream_echo_pattern`) from now on,
        in place of those awaited before."""
        self._echo = _line_end_regex(patterns) if patterns else None

    def reset(self) -> None:
        """Drop any partial reply (after a reconnect or a timeout)."""
        self._buf.clear()
        self._lines = []
        self._start = None
        self._cut = None

    @property
    def pending(self) -> int:
        """Bytes of an incomplete reply held."""
        return len(self._buf) + sum(len(x) + 1 for x in self._lines)

    def _echoes(self, text: bytes) -> dict[int, int]:
        """{line: where in it an awaited echo that ends it begins} for the lines of `text`
        (whole lines, each ended by LF), found in one search."""
        found = {}
        for m in self._echo.finditer(text):
            at = m.start()
            begins = text.rfind(LF, 0, at) + 1
            found[text.count(LF, 0, begins)] = at - begins
        return found

    def feed(self, data: bytes) -> list[list[bytes]]:
        self._feeds += 1
        if not data:
            return []
        if self._start is None:
            self._start = self._feeds
        self._buf += data
        out: list[list[bytes]] = []
        buf = self._buf
        pieces, echoes = (), {}
        if LF in data:      # the whole lines at once, the partial one kept
            cut = buf.rindex(LF) + 1
            text = bytes(buf[:cut])
            del buf[:cut]
            pieces = text.split(LF)[:-1]
            if self._echo is not None:
                echoes = self._echoes(text)
        lines = self._lines
        for j, line in enumerate(pieces):
            if not line:
                self._cut = None
                if lines:
                    out.append(lines)
                    self._lines = lines = []
                    self.replies += 1
                    if self._start != self._feeds:
                        self.split_replies += 1
                    self._start = self._feeds
                continue
            if self._cut is not None:
                i, at = self._cut
                self._cut = None
                if is_status_line(line):     # an echo and its status: a reply begins there
                    broken = lines[:i] + ([lines[i][:at]] if at else [])
                    out.append(broken)
                    self.resyncs += 1
                    self._lines = lines = [lines[i][at:]]
            at = echoes.get(j, -1) if echoes else -1
            if at > 0 or (at == 0 and lines):
                self._cut = (len(lines), at)
            lines.append(line)
            if len(lines) > self.MAX_LINES:
                self.overflows += 1
                self._lines = lines = []
                self._cut = None
        if not self._lines and not self._buf:
            self._start = None
        if len(self._buf) > self.MAX_LINE:
            self.overflows += 1
            del self._buf[:-self.KEEP]
        if len(out) > 1:
            self.multi_reply_reads += 1
        return out


class LineSplitter:
    """Cut the host's byte stream into command lines (the emulator side).

    A command ends in LF, CR or CRLF [S-9]; CRLF yields an empty line, which (like a bare LF)
    callers ignore.
    """

    MAX_LINE = 1024

    def __init__(self):
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[bytes]:
        self._buf += data
        out = []
        if b"\n" in data or b"\r" in data:   # each of LF and CR ends a line
            text = bytes(self._buf)
            cut = max(text.rfind(b"\n"), text.rfind(b"\r")) + 1
            out = text[:cut].replace(b"\r", b"\n").split(b"\n")[:-1]
            del self._buf[:cut]
        if len(self._buf) > self.MAX_LINE:
            self._buf.clear()
        return out


def _show(line: bytes, limit: int = 40) -> str:
    text = repr(line[:limit])
    return text + ("…" if len(line) > limit else "")
