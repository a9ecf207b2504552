"""The Xbox controller through the Linux joystick API (`/dev/input/jsN`), as a block.

The kernel's joydev delivers 8-byte events (`<linux/joystick.h>`)::

    struct js_event { __u32 time; /* ms */  __s16 value;  __u8 type;  __u8 number; };

with type 0x01 a button (value 0 or 1), 0x02 an axis (value −32767..32767), and the flag
0x80 on the synthetic events that report the whole state right after opening. A reader
thread keeps the latest state; the block reads it once per tick.

Robustness: joydev hands out whole events only, so a read whose length is no multiple of 8
ends in a fragment, and an event of unknown type or a button value other than 0/1 is
garbled: both are counted (`garbled`) and skipped. When the device goes away (a read fails
or ends) the state drops to zero (`disconnects`); the thread reopens the path every
`reconnect_interval` and, on success, the init events restore the state (`reconnects`).
"""

from __future__ import annotations

import errno
import os
import select
import struct
import threading

from pydantic import Field

from ..block import Block, BlockParams, Output
from ..registry import register
from ..units import Seconds

JS_EVENT = struct.Struct("=IhBB")        # time [ms], value, type, number: 8 bytes
JS_EVENT_BUTTON = 0x01
JS_EVENT_AXIS = 0x02
JS_EVENT_INIT = 0x80
AXIS_MAX = 32767
MAX_AXES = 64                            # ABS_CNT
MAX_BUTTONS = 512                        # KEY_MAX - BTN_MISC + 1
READ_SIZE = JS_EVENT.size * 64


class JoystickError(OSError):
    """The joystick device cannot be opened."""


class JoystickDevice:
    """A joystick read by a thread. `axes` and `buttons` hold the latest values (lists the
    thread updates element by element); `connected` and the counters are plain attributes."""

    def __init__(self, path: str, reconnect_interval: float = 0.5):
        self.path = path
        self.reconnect_interval = reconnect_interval
        self.axes = [0] * MAX_AXES
        self.buttons = [0] * MAX_BUTTONS
        self.connected = False
        self.events = 0
        self.garbled = 0
        self.disconnects = 0
        self.reconnects = 0
        self._fd: int | None = None
        self._fragment = b""                  # the start of an event a read split
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _open(self) -> int:
        try:
            return os.open(self.path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
        except FileNotFoundError as error:
            raise JoystickError(f"joystick {self.path} not found: {error.strerror}") from None
        except OSError as error:
            raise JoystickError(f"joystick {self.path} cannot be opened: "
                                f"{error.strerror}") from None

    def start(self, required: bool = True) -> None:
        """Open the device (raise JoystickError if `required` and it is missing) and start
        the reader thread."""
        self._fragment = b""
        try:
            self._fd = self._open()
            self.connected = True
        except JoystickError:
            if required:
                raise
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"joystick {self.path}",
                                        daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        self.connected = False

    # ---- the reader thread --------------------------------------------------------------
    def _run(self) -> None:
        poller = None
        while not self._stop.is_set():
            if self._fd is None:
                if self._stop.wait(self.reconnect_interval):
                    return
                try:
                    self._fd = self._open()
                except JoystickError:
                    continue
                self.reconnects += 1
                self.connected = True
                poller = None
            if poller is None:
                poller = select.poll()
                poller.register(self._fd, select.POLLIN | select.POLLPRI)
            if not poller.poll(100):
                continue
            try:
                data = os.read(self._fd, READ_SIZE)
            except BlockingIOError:
                continue
            except OSError as error:          # ENODEV when unplugged, EIO on a closed pty
                if error.errno == errno.EINTR:
                    continue
                data = b""
            if not data:
                self._lost()
                poller = None
                continue
            self.parse(data)

    def _lost(self) -> None:
        os.close(self._fd)
        self._fd = None
        self.connected = False
        self.disconnects += 1
        self._fragment = b""
        self.axes[:] = [0] * MAX_AXES
        self.buttons[:] = [0] * MAX_BUTTONS

    def parse(self, data: bytes) -> None:
        """Apply the whole events in `data`, after the fragment the last read ended with (a
        pipe or pty, unlike the kernel's joydev, may split an event); count garbled events."""
        data = self._fragment + data
        whole = len(data) - len(data) % JS_EVENT.size
        self._fragment = data[whole:]
        axes, buttons = self.axes, self.buttons
        for _time, value, kind, number in JS_EVENT.iter_unpack(data[:whole]):
            kind &= ~JS_EVENT_INIT
            if kind == JS_EVENT_AXIS and number < MAX_AXES:
                axes[number] = value
            elif kind == JS_EVENT_BUTTON and number < MAX_BUTTONS and value in (0, 1):
                buttons[number] = value
            else:
                self.garbled += 1
                continue
            self.events += 1


@register("joystick")
class Joystick(Block):
    """Xbox controller → velocity command (vx, vy, w) and buttons (4.3.1, Fig. 57).

    Per component i, from axis `axes[i]`: u = value / 32767 in [−1, 1]; inside the dead band
    |u| < b the output is 0, outside it rises from 0 at the band's edge to full scale:
    v_i = scale_i · sign(u) · (|u| − b) / (1 − b). A negative scale flips the axis (the Linux
    joystick API reads a stick pushed forward or to the left as negative). While the
    controller is unplugged, velocity and buttons are 0 and `connected` is 0.0; unplugged
    after it was connected, it is a `device` fault of the safety system (if the graph has
    one). Outputs carry the tick time t at which the state was read.
    """

    class Params(BlockParams):
        device: str = Field("/dev/input/js0", description="joystick device file")
        axes: tuple[int, int, int] = Field((1, 0, 3), description="axis numbers for vx, vy, w "
                                           "(Xbox via xpad: left stick y, x; right stick x)")
        scale: tuple[float, float, float] = Field(
            (-0.5, -0.5, -1.0), description="full-deflection value of vx, vy [m/s] and w "
                                            "[rad/s]; the sign flips the axis")
        dead_band: float = Field(0.1, ge=0, lt=1, description="dead band [fraction of full "
                                                              "deflection]")
        button_count: int = Field(11, ge=1, le=MAX_BUTTONS,
                                  description="buttons output (Xbox via xpad: 11)")
        required: bool = Field(True, description="fail at start if the device is missing "
                                                 "(false: wait for it with zero velocity)")
        reconnect_interval: Seconds = Field(0.5, gt=0, description="retry period after the "
                                                                  "device went away")

    velocity = Output(3, doc="vx, vy, w", unit="m/s, m/s, rad/s")
    buttons = Output(lambda p: (p.button_count,), doc="button states (1.0 = pressed)")
    connected = Output((), doc="1.0 while the controller is connected")

    def setup(self):
        if max(self.p.axes) >= MAX_AXES or min(self.p.axes) < 0:
            raise ValueError(f"axes: axis numbers are 0..{MAX_AXES - 1}")
        self._device: JoystickDevice | None = None
        self._gain = [s / (1.0 - self.p.dead_band) for s in self.p.scale]
        self._safety = None
        self._was_connected = False

    def attach_safety(self, safety) -> None:
        """The safety system hands itself over when it is built: the controller going away
        while it was connected is reported to it (`report("device", …)`), once per loss."""
        self._safety = safety

    def start(self):
        device = JoystickDevice(self.p.device, self.p.reconnect_interval)
        try:
            device.start(self.p.required)
        except JoystickError as error:
            raise JoystickError(f"block '{self.name}': {error}") from None
        self._device = device

    def step(self, t):
        device = self._device
        velocity = self.velocity.value
        if device.connected:
            axes, band = device.axes, self.p.dead_band
            for i, (axis, gain) in enumerate(zip(self.p.axes, self._gain)):
                u = axes[axis] * (1.0 / AXIS_MAX)
                if u > 1.0:
                    u = 1.0
                elif u < -1.0:
                    u = -1.0
                if u > band:
                    velocity[i] = gain * (u - band)
                elif u < -band:
                    velocity[i] = gain * (u + band)
                else:
                    velocity[i] = 0.0
            self.buttons.value[:] = device.buttons[:self.p.button_count]
            self.connected.value = 1.0
        else:
            velocity[:] = 0.0
            self.buttons.value[:] = 0.0
            self.connected.value = 0.0
            if self._was_connected and self._safety is not None:
                self._safety.report("device", f"block '{self.name}': joystick {self.p.device} "
                                              f"unplugged")
        self._was_connected = device.connected

    def close(self):
        if self._device is not None:
            self._device.stop()

    def summary(self):
        d = self._device
        if d is None:
            return {}
        return {"events": d.events, "garbled": d.garbled, "disconnects": d.disconnects,
                "reconnects": d.reconnects}
