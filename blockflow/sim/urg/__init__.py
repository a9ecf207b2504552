"""The emulated Hokuyo URG-04LX: `device` (the SCIP 2.0 state machine), `links` (pty, TCP,
in memory), `emulator` (the device scanning a 2-D world), `clock` (simulated time), `cli`."""

from .clock import SimClock
from .device import UrgDevice, group_values
from .emulator import UrgEmulator

__all__ = ["SimClock", "UrgDevice", "UrgEmulator", "group_values"]
