"""`blockflow emulate flink IMAGE` from the command line: SIGINT and SIGTERM end it with exit
130 and a one-line goodbye, as `blockflow emulate urg` (SIGTERM killed it: 143, nothing
said), and the image it writes is whole."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from blockflow.sim.flink_emulator import is_image

REPO = Path(__file__).resolve().parents[2]
PATIENCE = 60.0             # a deadline for a machine under load, not a timing assertion


def _full_pipe() -> tuple[int, int]:
    """A pipe with no room left: a process writing to it waits until it is read."""
    read, write = os.pipe()
    os.set_blocking(write, False)
    for chunk in (4096, 1):
        try:
            while True:
                os.write(write, b"x" * chunk)
        except BlockingIOError:
            pass
    os.set_blocking(write, True)
    return read, write


def test_it_writes_the_image_and_lists_the_subdevices(tmp_path):
    image = tmp_path / "flink0.img"
    done = subprocess.run([sys.executable, "-m", "blockflow", "emulate", "flink", str(image)],
                          capture_output=True, text=True, timeout=PATIENCE, cwd=REPO)
    assert (done.returncode, done.stderr) == (0, "")
    assert done.stdout.splitlines()[1] == "#1 PWM (12 channels, unique id 0x10)"
    assert is_image(str(image))


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
def test_an_interrupt_exits_130_with_a_one_line_goodbye(tmp_path, number):
    """Stopped while it says what it wrote (its reader stalls: a full pipe), after the image
    is written."""
    image = tmp_path / "flink0.img"
    read, write = _full_pipe()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "blockflow", "emulate", "flink",
                                 str(image)], stdout=write, stderr=subprocess.PIPE, text=True,
                                cwd=REPO)
        os.close(write)
        try:
            deadline = time.monotonic() + PATIENCE
            while not is_image(str(image)):                 # written: it lists them next
                assert proc.poll() is None and time.monotonic() < deadline, proc.poll()
                time.sleep(0.01)
            proc.send_signal(number)
            drained = threading.Thread(target=lambda: [None for _ in iter(
                lambda: os.read(read, 65536), b"")], daemon=True)
            drained.start()                                 # the reader goes on
            assert proc.wait(PATIENCE) == 130
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.stderr.read() == f"blockflow emulate flink: stopped by {number.name}\n"
        assert is_image(str(image))
    finally:
        os.close(read)
