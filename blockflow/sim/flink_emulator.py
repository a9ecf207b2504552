"""An emulated fLink FPGA: a register image in a regular file, plus the hardware's side.

`FlinkDevice` takes a regular file for a register image of the FPGA's address space (see
`blockflow.io.flink.device`), so a graph runs against the emulator by pointing its fLink
blocks' `device:` at the image file. `FlinkEmulator` writes the image with the subdevice
headers and plays the hardware: it sets counter values, input pins and ADC readings, and
reads back what the software wrote (PWM periods and high times, output pins, directions). Both
sides go through pread/pwrite on the same file.

The image is passive: the FPGA's own behaviour (an output latch separate from the input pins,
write-only-where-output) is not modelled, so the emulator's pin changes and a block's writes
must not interleave inside one tick — tests drive them in turn.

`blockflow emulate flink IMAGE` (or `python -m blockflow.sim.flink_emulator IMAGE`) writes the
OmniMoBot's image to IMAGE; a file already there is replaced only if it is such an image.
"""

from __future__ import annotations

import os
import signal
import stat
import sys
import threading
from dataclasses import dataclass

from ..io.flink import device as flink
from ..io.flink.device import Function

PWM_BASE_CLOCK_HZ = 33_000_000           # assumed FPGA clock of the emulated PWM (33 MHz)


@dataclass(frozen=True)
class SubdeviceSpec:
    """One emulated subdevice: function, channel count, unique id."""

    function: int
    channels: int
    unique_id: int
    sub_function: int = 0
    version: int = 1
    base_clock: int = PWM_BASE_CLOCK_HZ  # PWM / digital I/O base clock [Hz]
    resolution: int = 4096               # analog input steps (ADC128S102: 12 bit)


OMNIMOBOT = (
    SubdeviceSpec(Function.INFO, 0, 0x00),
    SubdeviceSpec(Function.PWM, 12, 0x10),           # 6 motors x (A, B)
    SubdeviceSpec(Function.COUNTER, 6, 0x20),        # 6 encoders
    SubdeviceSpec(Function.DIGITAL_IO, 16, 0x30),    # buttons, watchdog, LEDs, homing sensors
    SubdeviceSpec(Function.ANALOG_INPUT, 8, 0x40),   # ADC128S102 IN0..IN7 (Hall IN0..IN3)
)
"""The emulated OmniMoBot mainboard. The unique ids are the emulator's own: the thesis does
not give the real FPGA's, so the blocks select by function and index by default."""


def _size(spec: SubdeviceSpec) -> int:
    """Memory size: the registers rounded up to a power of two, as an address decoder has."""
    needed = flink.memory_size(spec.function, max(spec.channels, 1))
    size = 64
    while size < needed:
        size *= 2
    return size


class FlinkEmulator:
    """Writes a register image at `path` with `layout` and gives the hardware's view of it."""

    def __init__(self, path: str, layout=OMNIMOBOT):
        self.path = path
        self.layout = tuple(layout)
        image, self.bases = _image(self.layout)
        with open(path, "wb") as handle:
            handle.write(image)
        self._fd = os.open(path, os.O_RDWR | os.O_CLOEXEC)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- raw access ---------------------------------------------------------------------
    def _index(self, function: int, index: int = 0) -> int:
        matches = [i for i, s in enumerate(self.layout) if s.function == function]
        return matches[index]

    def read(self, function: int, offset: int, index: int = 0) -> int:
        base = self.bases[self._index(function, index)]
        return int.from_bytes(os.pread(self._fd, 4, base + offset), sys.byteorder)

    def write(self, function: int, offset: int, value: int, index: int = 0) -> None:
        base = self.bases[self._index(function, index)]
        os.pwrite(self._fd, (value & 0xFFFFFFFF).to_bytes(4, sys.byteorder), base + offset)

    def _channels(self, function: int, index: int = 0) -> int:
        return self.layout[self._index(function, index)].channels

    # ---- the hardware's side ------------------------------------------------------------
    def pwm_period(self, channel: int, index: int = 0) -> int:
        return self.read(Function.PWM, flink.pwm_period(channel), index)

    def pwm_hightime(self, channel: int, index: int = 0) -> int:
        n = self._channels(Function.PWM, index)
        return self.read(Function.PWM, flink.pwm_hightime(channel, n), index)

    def set_hightime(self, channel: int, value: int, index: int = 0) -> None:
        n = self._channels(Function.PWM, index)
        self.write(Function.PWM, flink.pwm_hightime(channel, n), value, index)

    def set_count(self, channel: int, value: int, index: int = 0) -> None:
        """The encoder counter's value (taken modulo 2^32, as the 32-bit register wraps)."""
        self.write(Function.COUNTER, flink.counter_count(channel), value, index)

    def set_input(self, channel: int, high: bool, index: int = 0) -> None:
        """Drive an input pin of the digital I/O subdevice."""
        n = self._channels(Function.DIGITAL_IO, index)
        offset = flink.dio_value(channel, n)
        word = self.read(Function.DIGITAL_IO, offset, index)
        bit = flink.dio_bit(channel)
        self.write(Function.DIGITAL_IO, offset, (word | bit) if high else (word & ~bit), index)

    def pin(self, channel: int, index: int = 0) -> bool:
        n = self._channels(Function.DIGITAL_IO, index)
        word = self.read(Function.DIGITAL_IO, flink.dio_value(channel, n), index)
        return bool(word & flink.dio_bit(channel))

    def is_output(self, channel: int, index: int = 0) -> bool:
        word = self.read(Function.DIGITAL_IO, flink.dio_direction(channel), index)
        return bool(word & flink.dio_bit(channel))

    def set_analog(self, channel: int, value: int, index: int = 0) -> None:
        self.write(Function.ANALOG_INPUT, flink.ain_value(channel), value, index)


def _image(layout) -> tuple[bytearray, list[int]]:
    """The register image of `layout` as the emulator starts it, and the subdevices' bases."""
    image, bases = bytearray(), []
    for spec in layout:
        base, size = len(image), _size(spec)
        bases.append(base)
        image += bytes(size)
        _put(image, base + flink.TYPE_OFFSET,
             (spec.function << 16) | (spec.sub_function << 8) | spec.version)
        _put(image, base + flink.SIZE_OFFSET, size)
        _put(image, base + flink.CHANNELS_OFFSET, spec.channels)
        _put(image, base + flink.UNIQUE_ID_OFFSET, spec.unique_id)
        if spec.function in (Function.PWM, Function.DIGITAL_IO):
            _put(image, base + flink.FUNCTION_OFFSET, spec.base_clock)
        elif spec.function == Function.ANALOG_INPUT:
            _put(image, base + flink.AIN_RESOLUTION, spec.resolution)
    image += bytes(flink.HEADER_SIZE)          # an empty header ends the scan
    return image, bases


def _put(image: bytearray, offset: int, value: int) -> None:
    image[offset:offset + 4] = (value & 0xFFFFFFFF).to_bytes(4, sys.byteorder)


def is_image(path: str, layout=OMNIMOBOT) -> bool:
    """Is `path` a register image the emulator wrote with `layout`: a regular file of its
    size with its subdevice headers (the registers may hold anything)?"""
    image, bases = _image(tuple(layout))
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode) or os.path.getsize(path) != len(image):
            return False
        with open(path, "rb") as handle:
            data = handle.read(len(image))
    except OSError:
        return False
    return all(data[base:base + flink.HEADER_SIZE] == image[base:base + flink.HEADER_SIZE]
               for base in bases)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _Stopped(Exception):
    """SIGINT or SIGTERM came (its name)."""


def main(argv: list[str] | None = None) -> int:
    """`blockflow emulate flink IMAGE`: write the image and list its subdevices. SIGINT or
    SIGTERM stops it at any point, exit 130 with a one-line goodbye (as `emulate urg`); the
    image is written whole or not at all (the signals wait while it is written)."""
    from ..cli import EXIT_INTERRUPTED

    caught = []

    def on_signal(number, frame) -> None:
        if not caught:                       # (the first: a second one changes nothing)
            caught.append(signal.Signals(number).name)
            raise _Stopped(caught[0])

    handlers = {}
    if threading.current_thread() is threading.main_thread():
        for number in STOP_SIGNALS:
            handlers[number] = signal.signal(number, on_signal)
    try:
        try:
            return _main(argv)
        finally:              # (one that comes after: the handler it had before)
            blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
            for number, handler in handlers.items():
                signal.signal(number, handler)
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    except _Stopped as stopped:
        print(f"blockflow emulate flink: stopped by {stopped}", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: list[str] | None) -> int:
    from ..cli import EXIT_INVALID, EXIT_OK, _Parser

    parser = _Parser(
        prog="blockflow emulate flink",
        description="Write the OmniMoBot's emulated fLink register image; point the fLink "
                    "blocks' 'device:' at it. An existing file is overwritten only if it is "
                    "such an image. SIGINT or SIGTERM: exit 130.")
    parser.add_argument("image", help="the file to write")
    args = parser.parse_args(argv)
    if os.path.lexists(args.image) and not is_image(args.image):
        print(f"blockflow emulate flink: {args.image} exists and is not a register image of "
              f"the emulator: not overwritten (remove it, or name another file)", file=sys.stderr)
        return EXIT_INVALID
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)   # no half an image
    try:
        FlinkEmulator(args.image).close()
    except OSError as error:
        print(f"blockflow emulate flink: cannot write {args.image}: {error.strerror or error}",
              file=sys.stderr)
        return EXIT_INVALID
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)     # one that came: raised here
    for info in flink.FlinkDevice(args.image).subdevices:
        print(info.describe(), flush=True)        # (a reader that stalls: stopped here)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
