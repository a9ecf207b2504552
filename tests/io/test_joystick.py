"""The joystick block against real 8-byte `struct js_event`s written to a FIFO and to a
pseudo-terminal standing in for /dev/input/js0: init events, axes → velocities with dead
band and scale, buttons, garbled events and an event split over two reads, unplugging and
replugging."""

import os
import struct
import time
import tty

import pytest

from blockflow.block import make
from blockflow.io.joystick import JoystickError

MS = 1_000_000
DT = 0.0025
EVENT = struct.Struct("=IhBB")           # u32 time [ms], s16 value, u8 type, u8 number
BUTTON, AXIS, INIT = 0x01, 0x02, 0x80


def event(kind, number, value, time_ms=0):
    return EVENT.pack(time_ms, value, kind, number)


def init_state(axes=(), buttons=()):
    """The synthetic events joydev sends on open: every button, then every axis."""
    return b"".join([event(BUTTON | INIT, n, v) for n, v in enumerate(buttons)] +
                    [event(AXIS | INIT, n, v) for n, v in enumerate(axes)])


def wait_for(condition, timeout=3.0):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("timed out waiting for the joystick thread")
        time.sleep(0.002)


def joystick(path, **params):
    block, _ = make("joystick", {"device": str(path), "reconnect_interval": 0.02, **params},
                    dt=DT, name="joystick")
    return block


def shaped(value, scale, band=0.1):
    """Hand computation of the block's formula: u = value / 32767; 0 inside the dead band,
    else scale * sign(u) * (|u| - band) / (1 - band)."""
    u = value / 32767
    if abs(u) < band:
        return 0.0
    return scale * (abs(u) - band) / (1 - band) * (1 if u > 0 else -1)


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "js0"
    os.mkfifo(path)
    return path


@pytest.mark.wall
def test_events_to_velocity_and_buttons(fifo):
    block = joystick(fifo)
    block.start()                            # opens the FIFO's read end (non-blocking)
    writer = os.open(fifo, os.O_WRONLY)
    try:
        # init: 11 buttons released, 8 axes centred except the left stick pushed forward
        os.write(writer, init_state(axes=[0, -32767, 0, 0, 0, 0, 0, 0], buttons=[0] * 11))
        wait_for(lambda: block._device.events == 19)
        block.step(5 * MS)
        # vx from axis 1 (forward = negative), scale -0.5: full forward -> +0.5 m/s
        assert block.velocity.value.tolist() == [pytest.approx(0.5), 0.0, 0.0]
        assert block.velocity.timestamp == 5 * MS
        assert block.connected.value == 1.0
        # stick half left (axis 0 = 16384), right stick slightly (inside the dead band), A
        os.write(writer, event(AXIS, 0, 16384, 100) + event(AXIS, 3, -3000, 101) +
                 event(BUTTON, 0, 1, 102) + event(AXIS, 1, 0, 103))
        wait_for(lambda: block._device.events == 23)
        block.step(7 * MS)
        assert block.velocity.value.tolist() == pytest.approx(
            [0.0, shaped(16384, -0.5), 0.0])           # -0.5 * (0.50002 - 0.1) / 0.9
        assert block.velocity.value[1] == pytest.approx(-0.222231, abs=1e-6)
        assert block.buttons.value.tolist() == [1.0] + [0.0] * 10
        assert block.buttons.timestamp == block.connected.timestamp == 7 * MS
        # right stick full left: w = -1.0 * (-1 + 0.1) / 0.9 -> +1.0 rad/s
        os.write(writer, event(AXIS, 3, -32767, 110))
        wait_for(lambda: block._device.events == 24)
        block.step(9 * MS)
        assert block.velocity.value[2] == pytest.approx(1.0)
        assert block._device.garbled == 0
    finally:
        os.close(writer)
        block.close()


@pytest.mark.wall
def test_garbled_events_are_counted_and_skipped_and_a_split_event_is_joined(fifo):
    block = joystick(fifo)
    block.start()
    writer = os.open(fifo, os.O_WRONLY)
    try:
        os.write(writer, init_state(axes=[0, 0], buttons=[0, 0]))
        wait_for(lambda: block._device.events == 4)
        bad_type = event(0x04, 1, -32767)            # neither button nor axis
        bad_button = event(BUTTON, 1, 7)             # a button is 0 or 1
        release = event(AXIS, 0, 0)
        os.write(writer, event(AXIS, 0, 32767) + bad_type + bad_button + release[:5])
        wait_for(lambda: block._device.garbled == 2 and block._device.events == 5)
        block.step(0)
        # only the one good event took effect: axis 0 full right -> vy = -0.5
        assert block.velocity.value.tolist() == [0.0, pytest.approx(-0.5), 0.0]
        assert block.buttons.value[1] == 0.0
        # the rest of the release: joined to its first 5 bytes (they were dropped as a
        # fragment, the rest read 5 bytes off, and the stick stayed at full right)
        os.write(writer, release[5:] + event(BUTTON, 1, 1))
        wait_for(lambda: block._device.events == 7)
        block.step(MS)
        assert block.velocity.value.tolist() == [0.0, 0.0, 0.0] and block.buttons.value[1] == 1.0
        assert block.summary()["garbled"] == 2
    finally:
        os.close(writer)
        block.close()


def open_pty_at(link):
    """A pseudo-terminal in raw mode (bytes pass unchanged) whose slave appears at `link`,
    as udev makes /dev/input/js0 appear when the controller is plugged in."""
    master, slave = os.openpty()
    tty.setraw(slave)
    if os.path.lexists(link):
        os.unlink(link)
    os.symlink(os.ttyname(slave), link)
    return master, slave


@pytest.mark.wall
def test_unplug_gives_zero_velocity_and_replug_restores_it(tmp_path):
    link = tmp_path / "js0"
    master, slave = open_pty_at(link)
    block = joystick(link)
    block.start()
    try:
        os.write(master, init_state(axes=[0, -32767, 0, 0], buttons=[1]))
        wait_for(lambda: block._device.events == 5)
        block.step(0)
        assert block.velocity.value[0] == pytest.approx(0.5)
        assert block.buttons.value[0] == 1.0
        # unplugged: the device node goes away and reads fail
        os.unlink(link)
        os.close(master)
        os.close(slave)
        wait_for(lambda: block._device.disconnects == 1)
        block.step(MS)
        assert block.velocity.value.tolist() == [0.0, 0.0, 0.0]
        assert block.buttons.value[0] == 0.0 and block.connected.value == 0.0
        assert block.velocity.timestamp == MS
        time.sleep(0.1)                              # retries find no device meanwhile
        assert block._device.reconnects == 0
        # plugged in again: a new node, and joydev reports the state with init events
        master, slave = open_pty_at(link)
        wait_for(lambda: block._device.reconnects == 1)
        os.write(master, init_state(axes=[0, 0, 0, 32767], buttons=[0]))
        wait_for(lambda: block._device.events == 10)
        block.step(2 * MS)
        assert block.velocity.value.tolist() == [0.0, 0.0, pytest.approx(-1.0)]
        assert block.connected.value == 1.0
        assert block.summary() == {"events": 10, "garbled": 0, "disconnects": 1,
                                   "reconnects": 1}
    finally:
        block.close()
        for fd in (master, slave):
            try:
                os.close(fd)
            except OSError:
                pass


def test_missing_device_fails_at_start(tmp_path):
    path = tmp_path / "js0"
    block = joystick(path)                           # setup: no device touched
    with pytest.raises(JoystickError, match=f"^block 'joystick': joystick {path} not found: "
                                            f"No such file or directory$"):
        block.start()
    block.close()


@pytest.mark.wall
def test_optional_device_waits_with_zero_velocity(tmp_path, fifo):
    link = tmp_path / "late"
    block = joystick(link, required=False)
    block.start()
    try:
        block.step(0)
        assert block.velocity.value.tolist() == [0.0, 0.0, 0.0]
        assert block.connected.value == 0.0 and block.velocity.timestamp == 0
        os.symlink(fifo, link)                       # the controller appears
        wait_for(lambda: block._device.connected)
        writer = os.open(fifo, os.O_WRONLY)
        os.write(writer, init_state(axes=[0, 32767]))
        wait_for(lambda: block._device.events == 2)
        block.step(MS)
        assert block.velocity.value[0] == pytest.approx(-0.5)    # stick pulled back
        os.close(writer)
    finally:
        block.close()


@pytest.mark.wall
def test_scale_dead_band_and_axes_params(fifo):
    block = joystick(fifo, axes=(4, 3, 0), scale=(1.0, 2.0, -3.0), dead_band=0.25)
    block.start()
    writer = os.open(fifo, os.O_WRONLY)
    try:
        os.write(writer, init_state(axes=[-8000, 0, 0, 16384, 20000]))
        wait_for(lambda: block._device.events == 5)
        block.step(0)
        # axis 4: u = 0.61037 -> 1.0 * (0.61037 - 0.25) / 0.75; axis 3: 2.0 * (0.50002 -
        # 0.25) / 0.75; axis 0: u = -0.24415, inside the band of 0.25 -> 0
        assert block.velocity.value.tolist() == pytest.approx(
            [shaped(20000, 1.0, 0.25), shaped(16384, 2.0, 0.25), 0.0])
        assert block.velocity.value[0] == pytest.approx(0.48049, abs=1e-5)
    finally:
        os.close(writer)
        block.close()


def test_bad_axis_param():
    with pytest.raises(ValueError, match="axis numbers are 0..63"):
        make("joystick", {"axes": (0, 1, 64)}, dt=DT)
