"""fLink: the FPGA's device / subdevice / channel tree, reached through `/dev/flinkN`.

The access pattern is that of the fLink kernel driver (flinklinux `flink_core.c`) and its
userspace library (flinklib `lowlevel.c`, `base.c`, `pwm.c`, `counter.c`, `dio.c`, `ain.c`):

- `open("/dev/flink0", O_RDWR)`; `ioctl(READ_NOF_SUBDEVICES = 0x20, u8 *n)` gives the number
  of subdevices; `ioctl(SELECT_SUBDEVICE = 0x10, u8 *id)` selects one for this open file; then
  `read()` / `write()` of 1, 2 or 4 bytes at the file position, which is the register offset
  inside the selected subdevice (here `pread` / `pwrite`: position and transfer in one call).
- Every subdevice starts with a 16-byte header and a 16-byte sub-header of 32-bit registers::

      0x00 type: function id (bits 31..16), sub-function id (15..8), version (7..0)
      0x04 memory size [bytes]      0x08 number of channels      0x0C unique id
      0x10 status                   0x14 config (bit 0: reset)

  and the function's own registers from 0x20 (n = number of channels, c = channel)::

      PWM (0x0C)          0x20 base clock [Hz]; 0x24 + 4c period of c [base clock ticks];
                          0x24 + 4n + 4c high time of c [base clock ticks]
      counter (0x06)      0x20 + 4c count of c (32 bit, wrapping)
      digital I/O (0x05)  0x20 base clock; 0x24 + 4w direction word w (bit 1 = output);
                          0x24 + 4W + 4w value word w; 0x24 + 8W + 4c debounce of c,
                          with w = c // 32, bit c % 32, W = (n - 1) // 32 + 1
      analog in (0x01)    0x20 resolution [steps]; 0x24 + 4c value of c

  Registers are 32-bit words in the CPU's byte order (the driver's read32 hands them on as is).

One open file has one selected subdevice, so every `Subdevice` opens the device file for
itself and selects once: no select per access, and no two threads sharing one selection (the
thesis, 4.3.3, found exactly that race: digital inputs read "true" that were not there).

**Emulation.** A regular file in place of the character device is a register image of the
FPGA's address space: the subdevices one after another, each with the headers above (see
`blockflow.sim.flink_emulator`). Enumeration then walks the headers as the driver's
`scan_for_subdevices` does, a subdevice's offsets count from its base address, and every
register goes through the same pread/pwrite encoding as on the robot. Only the two ioctls are
the driver's alone.
"""

from __future__ import annotations

import fcntl
import os
import stat
import sys
from dataclasses import dataclass
from enum import IntEnum

REGISTER_WIDTH = 4                       # bytes
HEADER_SIZE = 16                         # bytes
SUBHEADER_SIZE = 16                      # bytes
TYPE_OFFSET = 0x00
SIZE_OFFSET = 0x04
CHANNELS_OFFSET = 0x08
UNIQUE_ID_OFFSET = 0x0C
STATUS_OFFSET = 0x10
CONFIG_OFFSET = 0x14
FUNCTION_OFFSET = HEADER_SIZE + SUBHEADER_SIZE   # 0x20: the function's first register
MAX_SUBDEVICES = 256

# ioctl commands of the fLink driver (flinkinterface ioctl_definitions.sh): plain numbers
SELECT_SUBDEVICE = 0x10
SELECT_SUBDEVICE_EXCL = 0x11
READ_NOF_SUBDEVICES = 0x20
READ_SUBDEVICE_INFO = 0x21
READ_SINGLE_BIT = 0x30
WRITE_SINGLE_BIT = 0x31

_ORDER = sys.byteorder


class Function(IntEnum):
    """fLink function ids (flinkinterface func_id_definitions.sh)."""

    INFO = 0x00
    ANALOG_INPUT = 0x01
    ANALOG_OUTPUT = 0x02
    DIGITAL_IO = 0x05
    COUNTER = 0x06
    PWM = 0x0C
    PPWA = 0x0D
    UART = 0x0F
    WATCHDOG = 0x10


_LABELS = {Function.INFO: "info", Function.ANALOG_INPUT: "analog input",
           Function.ANALOG_OUTPUT: "analog output", Function.DIGITAL_IO: "digital I/O",
           Function.COUNTER: "counter", Function.PWM: "PWM", Function.PPWA: "PPWA",
           Function.UART: "UART", Function.WATCHDOG: "watchdog"}


def function_name(function_id: int) -> str:
    try:
        return _LABELS[Function(function_id)]
    except ValueError:
        return f"function 0x{function_id:02x}"


# ---- register maps (offsets inside a subdevice) -----------------------------------------
PWM_BASE_CLOCK = FUNCTION_OFFSET


def pwm_period(channel: int) -> int:
    return FUNCTION_OFFSET + 4 + REGISTER_WIDTH * channel


def pwm_hightime(channel: int, channels: int) -> int:
    return FUNCTION_OFFSET + 4 + REGISTER_WIDTH * (channels + channel)


def counter_count(channel: int) -> int:
    return FUNCTION_OFFSET + REGISTER_WIDTH * channel


DIO_BASE_CLOCK = FUNCTION_OFFSET


def dio_words(channels: int) -> int:
    """Number of 32-bit words holding one bit per channel."""
    return (channels - 1) // 32 + 1


def dio_direction(channel: int) -> int:
    return FUNCTION_OFFSET + 4 + REGISTER_WIDTH * (channel // 32)


def dio_value(channel: int, channels: int) -> int:
    return FUNCTION_OFFSET + 4 + REGISTER_WIDTH * (dio_words(channels) + channel // 32)


def dio_debounce(channel: int, channels: int) -> int:
    return FUNCTION_OFFSET + 4 + REGISTER_WIDTH * (2 * dio_words(channels) + channel)


def dio_bit(channel: int) -> int:
    return 1 << (channel % 32)


AIN_RESOLUTION = FUNCTION_OFFSET


def ain_value(channel: int) -> int:
    return FUNCTION_OFFSET + 4 + REGISTER_WIDTH * channel


def memory_size(function: int, channels: int) -> int:
    """Bytes a subdevice of this function needs for its registers (headers included)."""
    if function == Function.PWM:
        return pwm_hightime(channels, channels)
    if function == Function.COUNTER:
        return counter_count(channels)
    if function == Function.DIGITAL_IO:
        return dio_debounce(channels, channels)
    if function == Function.ANALOG_INPUT:
        return ain_value(channels)
    return FUNCTION_OFFSET + REGISTER_WIDTH


# ---- devices -----------------------------------------------------------------------------
class FlinkError(OSError):
    """A missing or unreadable device, a missing subdevice or channel, a failed access."""


@dataclass(frozen=True)
class SubdeviceInfo:
    """One subdevice's header. `base` is its address in a register image (0 on the driver,
    which adds the base itself)."""

    id: int
    function: int
    sub_function: int
    version: int
    mem_size: int
    channels: int
    unique_id: int
    base: int = 0

    def describe(self) -> str:
        return (f"#{self.id} {function_name(self.function)} ({self.channels} channels, "
                f"unique id 0x{self.unique_id:x})")


class FlinkDevice:
    """An fLink device: a character device `/dev/flinkN` (the kernel driver) or a regular
    file holding a register image (the emulator). Lists its subdevices on opening."""

    def __init__(self, path: str):
        self.path = path
        try:
            mode = os.stat(path).st_mode
        except OSError as error:
            raise FlinkError(f"fLink device {path} not found: {error.strerror}") from None
        if stat.S_ISCHR(mode):
            self.emulated = False
        elif stat.S_ISREG(mode):
            self.emulated = True
        else:
            raise FlinkError(f"fLink device {path} is neither a character device "
                             f"nor a register image file")
        fd = self.open_file()
        try:
            self.subdevices = self._scan_image(fd) if self.emulated else self._scan_driver(fd)
        finally:
            os.close(fd)

    # ---- low level --------------------------------------------------------------------
    def open_file(self) -> int:
        try:
            return os.open(self.path, os.O_RDWR | os.O_CLOEXEC)
        except FileNotFoundError as error:
            raise FlinkError(f"fLink device {self.path} not found: {error.strerror}") from None
        except OSError as error:
            raise FlinkError(f"fLink device {self.path} cannot be opened: "
                             f"{error.strerror}") from None

    def select(self, fd: int, subdevice_id: int) -> None:
        """Select a subdevice for the open file `fd` (the driver; a no-op on an image)."""
        if self.emulated:
            return
        try:
            fcntl.ioctl(fd, SELECT_SUBDEVICE, bytes([subdevice_id]))
        except OSError as error:
            raise FlinkError(f"fLink device {self.path}: selecting subdevice {subdevice_id} "
                             f"failed: {error.strerror}") from None

    def _read_word(self, fd: int, position: int) -> int:
        try:
            data = os.pread(fd, REGISTER_WIDTH, position)
        except OSError as error:
            raise FlinkError(f"fLink device {self.path}: reading at 0x{position:x} failed: "
                             f"{error.strerror}") from None
        if len(data) != REGISTER_WIDTH:
            raise FlinkError(f"fLink device {self.path}: reading at 0x{position:x} returned "
                             f"{len(data)} of {REGISTER_WIDTH} bytes")
        return int.from_bytes(data, _ORDER)

    def _header(self, fd: int, subdevice_id: int, base: int) -> SubdeviceInfo:
        kind = self._read_word(fd, base + TYPE_OFFSET)
        return SubdeviceInfo(
            id=subdevice_id, function=kind >> 16, sub_function=(kind >> 8) & 0xFF,
            version=kind & 0xFF, mem_size=self._read_word(fd, base + SIZE_OFFSET),
            channels=self._read_word(fd, base + CHANNELS_OFFSET),
            unique_id=self._read_word(fd, base + UNIQUE_ID_OFFSET), base=base)

    def _scan_driver(self, fd: int) -> list[SubdeviceInfo]:
        count = bytearray(1)
        try:
            fcntl.ioctl(fd, READ_NOF_SUBDEVICES, count, True)
        except OSError as error:
            raise FlinkError(f"fLink device {self.path}: reading the number of subdevices "
                             f"failed: {error.strerror} (is it an fLink device?)") from None
        found = []
        for subdevice_id in range(count[0]):
            self.select(fd, subdevice_id)
            found.append(self._header(fd, subdevice_id, 0))
        return found

    def _scan_image(self, fd: int) -> list[SubdeviceInfo]:
        """Walk the headers like the driver's scan_for_subdevices: a subdevice follows the
        previous one at base + memory size; a size not above the headers ends the list."""
        end = os.fstat(fd).st_size
        found, base = [], 0
        while base + FUNCTION_OFFSET <= end and len(found) < MAX_SUBDEVICES:
            mem_size = self._read_word(fd, base + SIZE_OFFSET)
            if mem_size <= FUNCTION_OFFSET:
                break
            if base + mem_size > end:
                raise FlinkError(f"fLink register image {self.path}: subdevice #{len(found)} "
                                 f"at 0x{base:x} claims {mem_size} bytes, past the end "
                                 f"of the file (0x{end:x})")
            found.append(self._header(fd, len(found), base))
            base += mem_size
        return found

    # ---- lookup -------------------------------------------------------------------------
    def find(self, function: int, unique_id: int | None = None, index: int = 0,
             channels: list[int] | tuple[int, ...] = ()) -> SubdeviceInfo:
        """The subdevice of `function` with `unique_id`, else the index-th of that function;
        checks that it has every channel in `channels`."""
        name = function_name(function)
        listing = "; ".join(s.describe() for s in self.subdevices) or "no subdevices"
        if unique_id is not None:
            matches = [s for s in self.subdevices if s.unique_id == unique_id]
            if not matches:
                raise FlinkError(f"fLink device {self.path}: no subdevice with unique id "
                                 f"0x{unique_id:x} (it has: {listing})")
            info = matches[0]
            if info.function != function:
                raise FlinkError(f"fLink device {self.path}: subdevice with unique id "
                                 f"0x{unique_id:x} is a {function_name(info.function)}, "
                                 f"not a {name} subdevice")
        else:
            matches = [s for s in self.subdevices if s.function == function]
            if index >= len(matches):
                raise FlinkError(f"fLink device {self.path}: {name} subdevice number {index} "
                                 f"asked, it has {len(matches)} (it has: {listing})")
            info = matches[index]
        missing = [c for c in channels if not 0 <= c < info.channels]
        if missing:
            raise FlinkError(f"fLink device {self.path}: {name} subdevice #{info.id} has "
                             f"{info.channels} channels (0..{info.channels - 1}); channel "
                             f"{', '.join(map(str, missing))} asked")
        return info

    def open_subdevice(self, info: SubdeviceInfo) -> "Subdevice":
        return Subdevice(self, info)


class Subdevice:
    """Register access to one subdevice through its own open file (selected once)."""

    def __init__(self, device: FlinkDevice, info: SubdeviceInfo):
        self.device_path = device.path
        self.info = info
        self._fd = device.open_file()
        try:
            device.select(self._fd, info.id)
        except FlinkError:
            os.close(self._fd)
            raise
        self._base = info.base if device.emulated else 0
        self._last = info.mem_size - REGISTER_WIDTH
        self._end = info.base + info.mem_size if device.emulated else None

    def read(self, offset: int) -> int:
        """The 32-bit register at `offset` (bytes from the subdevice's start)."""
        if not 0 <= offset <= self._last:
            raise self._outside(offset)
        try:
            data = os.pread(self._fd, REGISTER_WIDTH, self._base + offset)
        except OSError as error:
            raise self._failed("reading", offset, error.strerror) from None
        if len(data) != REGISTER_WIDTH:
            raise self._failed("reading", offset, f"{len(data)} of {REGISTER_WIDTH} bytes")
        return int.from_bytes(data, _ORDER)

    def write(self, offset: int, value: int) -> None:
        """Write the 32-bit register at `offset` (value taken modulo 2^32)."""
        if not 0 <= offset <= self._last:
            raise self._outside(offset)
        try:
            written = os.pwrite(self._fd, (value & 0xFFFFFFFF).to_bytes(4, _ORDER),
                                self._base + offset)
        except OSError as error:
            raise self._failed("writing", offset, error.strerror) from None
        if written != REGISTER_WIDTH:
            raise self._failed("writing", offset, f"{written} of {REGISTER_WIDTH} bytes")

    def check(self) -> None:
        """Raise FlinkError if the device file is gone (deleted, the driver unloaded) or, an
        emulated image, too short for this subdevice: an open file keeps reading and writing
        a deleted one, and a write past the end of a truncated one extends it, without an
        error."""
        try:
            info = os.fstat(self._fd)
        except OSError as error:
            raise FlinkError(f"fLink device {self.device_path}: {error.strerror}") from None
        if info.st_nlink == 0:
            raise FlinkError(f"fLink device {self.device_path}: the device file is gone")
        if self._end is not None and info.st_size < self._end:
            raise FlinkError(f"fLink device {self.device_path}: the image is short "
                             f"({info.st_size} bytes, {self.info.describe()} ends at {self._end})")

    def set_bits(self, offset: int, mask: int, bits: int) -> int:
        """Read-modify-write: the bits in `mask` take the values in `bits`. Returns the word."""
        word = self.read(offset)
        new = (word & ~mask) | (bits & mask)
        if new != word:
            self.write(offset, new)
        return new

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def _outside(self, offset: int) -> FlinkError:
        return FlinkError(f"fLink device {self.device_path}: offset 0x{offset:x} is outside "
                          f"{self.info.describe()} ({self.info.mem_size} bytes)")

    def _failed(self, what: str, offset: int, why: str) -> FlinkError:
        return FlinkError(f"fLink device {self.device_path}: {what} "
                          f"{self.info.describe()} at 0x{offset:x} failed: {why}")

    def __repr__(self):
        return f"<Subdevice {self.device_path} {self.info.describe()}>"


def open_subdevice(path: str, function: int, unique_id: int | None = None, index: int = 0,
                   channels: list[int] | tuple[int, ...] = ()) -> Subdevice:
    """Open `path`, find the subdevice (see `FlinkDevice.find`) and open it for access."""
    device = FlinkDevice(path)
    return device.open_subdevice(device.find(function, unique_id, index, channels))
