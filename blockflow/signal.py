"""Signal: a value with the time its data was taken.

A block owns one `Signal` per output port; the builder binds every input port to the
producer's `Signal` object itself, so a tick copies nothing and looks nothing up.
"""

from __future__ import annotations

import numpy as np

Shape = tuple[int, ...]


class Signal:
    """Value (float or numpy array of fixed shape) + timestamp in ns + name."""

    __slots__ = ("value", "timestamp", "name", "shape", "shape_known",
                 "_buffer", "_index", "_view", "_stamps", "_stamp_index")
    # the last five: where a compiled domain keeps it (blockflow.compiler.memory)

    def __init__(self, name: str, shape: Shape = (), value=None, timestamp: int = 0,
                 shape_known: bool = True):
        self.name = name
        self.shape = tuple(shape)
        self.shape_known = shape_known
        """False for an output whose shape no port declares (`Output(None)`, or `like=` an
        input fed by one): `shape` is then (), and no shape is checked."""
        if value is None:
            value = 0.0 if self.shape == () else np.zeros(self.shape)
        self.value = value
        self.timestamp = timestamp

    def __repr__(self) -> str:
        return f"Signal({self.name!r}, value={self.value!r}, timestamp={self.timestamp})"


class ValueMisfit(ValueError):
    """A value read from `signal` that does not fit its shape (a recording's row): the call
    that read it says which, so that the value's writer can be told from the reader."""

    def __init__(self, message: str, signal: "Signal | None" = None):
        super().__init__(message)
        self.signal = signal


class OutputShapeError(ValueError):
    """A block gave an output a value of another shape than the output declares (a list or
    an array in a scalar, an array of another shape or a non-array in a vector). `block`:
    the block that wrote it (the run blames it, not the block that failed reading it)."""

    def __init__(self, block: str, port: str, expected: Shape, got: str, note: str = ""):
        super().__init__(f"output '{block}.{port}' is declared {describe(expected)}, "
                         f"got {got}{note}")
        self.block, self.port, self.expected, self.got = block, port, tuple(expected), got


def describe(shape: Shape) -> str:
    """"a scalar", "shape (3,)"."""
    return "a scalar" if tuple(shape) == () else f"shape {tuple(shape)}"


_SCALARS = (float, int, np.number, np.bool_)


def misshapen(value, shape: Shape) -> str | None:
    """What `value` is, if it does not fit `shape` (None: it fits). A scalar output takes a
    Python or numpy number (or a 0-d array), a vector output an ndarray of its shape."""
    if isinstance(value, np.ndarray):
        if value.shape == shape:
            return None
        return f"a numpy array of shape {value.shape}"
    if shape == () and isinstance(value, _SCALARS):
        return None
    if isinstance(value, (list, tuple)):
        return f"a {type(value).__name__} of {len(value)} items"
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def newest(*signals: Signal) -> int:
    """Timestamp of the newest of `signals` (what a computed output carries)."""
    return max(s.timestamp for s in signals)
