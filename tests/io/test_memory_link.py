"""The in-memory line to the emulated URG-04LX (blockflow.sim.urg.links.MemoryLink): a read
that skips the device while nothing can be due yet (its `_quiet`) hands over the same bytes
at the same simulated times as one that asks the device every time."""

import pytest

from blockflow.sim.urg import SimClock, UrgEmulator
from blockflow.sim.urg.links import MemoryLink
from blockflow.sim.world import World

ROOM = World.from_dict({"walls": [[[-2, -2], [4, -2], [4, 2], [-2, 2], [-2, -2]]]})


class AskingLink(MemoryLink):
    """A line whose reads always ask the device (no remembered quiet)."""

    def read(self) -> bytes:
        self._quiet = None
        return super().read()


def session(link_type, silence_at: int | None, wire_speed: bool):
    """(clock time, bytes) of every read of an MD request, a GD, a silence and a QT."""
    clock = SimClock()
    emu = UrgEmulator(ROOM, clock=clock, wire_speed=wire_speed, baudrate=19200)
    link = link_type(emu.device, clock, 19200, wire_speed=wire_speed)
    got = []
    for k, command in enumerate([b"BM\n", b"MD0044072501002\n", b"GD0044072501\n", b"QT\n"]):
        link.write(command)
        for i in range(40):
            if silence_at is not None and (k, i) == (1, silence_at):
                emu.go_silent(0.05)
            got.append((clock.now(), link.read()))
    return got


@pytest.mark.parametrize("silence_at", [None, 0, 3])
@pytest.mark.parametrize("wire_speed", [False, True])
def test_reads_that_skip_the_device_get_the_same_bytes_at_the_same_times(silence_at,
                                                                          wire_speed):
    quiet = session(MemoryLink, silence_at, wire_speed)
    asking = session(AskingLink, silence_at, wire_speed)
    assert quiet == asking
    assert sum(len(data) for _, data in quiet) > 2 * 2000      # two MD scans and a GD came
