"""Signal: a value with the time its data was taken.

A block owns one `Signal` per output port; the builder binds every input port to the
producer's `Signal` object itself, so a tick copies nothing and looks nothing up.
"""

from __future__ import annotations

import numpy as np

Shape = tuple[int, ...]


class Signal:
    """Value (float or numpy array of fixed shape) + timestamp in ns + name."""

    __slots__ = ("value", "timestamp", "name", "shape",
                 "_buffer", "_index", "_view", "_stamps", "_stamp_index")
    # the last five: where a compiled domain keeps it (blockflow.compiler.memory)

    def __init__(self, name: str, shape: Shape = (), value=None, timestamp: int = 0):
        self.name = name
        self.shape = tuple(shape)
        if value is None:
            value = 0.0 if self.shape == () else np.zeros(self.shape)
        self.value = value
        self.timestamp = timestamp

    def __repr__(self) -> str:
        return f"Signal({self.name!r}, value={self.value!r}, timestamp={self.timestamp})"


def newest(*signals: Signal) -> int:
    """Timestamp of the newest of `signals` (what a computed output carries)."""
    return max(s.timestamp for s in signals)
