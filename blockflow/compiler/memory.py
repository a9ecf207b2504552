"""A compiled domain's memory: one float64 array, cut into the regions the code reads.

    m = [ check | signals | params | memory | stamps (int64) | int memory (int64) ]

- `check` (three floats): the sum of the finite-checked signals after the domain's last
  compiled segment (`blockflow.finite` looks at it instead of at each signal: the scalars
  every tick, the arrays every `finite.ARRAY_EVERY` ticks, as it checks Python's), the
  number of the kernel item that runs (-1 between segments: a segment that raises names its
  block by it and goes on in Python after it) and the arrays' countdown;
- `signals`: the value of every output a kernel produces and of every input a kernel reads
  from elsewhere (those are copied in before each segment that reads them);
- `params`: the kernels' float constants (re-read when a block is retuned);
- `memory`: the kernels' float arrays (state, tables), shared with the blocks;
- `stamps`: one int64 timestamp per signal; `int memory`: the kernels' int64 arrays.

The outputs that kernels produce become buffered signals: the same `Signal` objects (every
block, recorder and check that holds one keeps it), their class switched to one whose
`value` and `timestamp` read and write the buffer. The generated code passes the one array
and takes its int64 views itself (a numba call costs ~130 ns per array argument).
"""

from __future__ import annotations

import functools

import numpy as np

from ..signal import Signal


class BufferedStamp(Signal):
    """A Signal whose timestamp lives in a compiled domain's memory (int64 stamps)."""

    __slots__ = ()

    @property
    def timestamp(self):
        return self._stamps.item(self._stamp_index)

    @timestamp.setter
    def timestamp(self, value):
        self._stamps[self._stamp_index] = value


class BufferedScalar(BufferedStamp):
    """A scalar Signal whose value and timestamp live in a compiled domain's memory."""

    __slots__ = ()

    @property
    def value(self):
        return self._buffer.item(self._index)

    @value.setter
    def value(self, value):
        self._buffer[self._index] = value


class BufferedArray(BufferedStamp):
    """An array Signal whose value (a view, written in place) and timestamp live in a
    compiled domain's memory. Assigning a value copies it into the view."""

    __slots__ = ()

    @property
    def value(self):
        return self._view

    @value.setter
    def value(self, value):
        self._view[...] = value



class Memory:
    """The regions of one compiled domain; `add_*` during the layout, `allocate` once."""

    def __init__(self):
        self.signals: dict[int, tuple[Signal, int, int]] = {}     # id → (signal, start, stamp)
        self._signal_size = 0
        self._order: list[Signal] = []
        self.params: list[tuple[object, str, int]] = []           # (block, attr path, index)
        self.arrays: list[tuple[object, str, str, int, tuple]] = []  # (block, attr, kind, start, shape)
        self._sizes = {"params": 0, "memory": 0, "imemory": 0}
        self._placed: dict[tuple[int, str], object] = {}
        """(block id, attribute path) → its place (`add_param`, `add_array`)."""
        self._originals: dict[int, np.ndarray] = {}
        """Signal id → the array a buffered vector signal held before (`release`)."""
        self.finite_end = 0

    # ---- layout --------------------------------------------------------------------------
    def add_signal(self, signal: Signal) -> tuple[int, int]:
        """(start in `signals`, index in `stamps`) of `signal`, added at the first call."""
        found = self.signals.get(id(signal))
        if found is None:
            size = int(np.prod(signal.shape)) if signal.shape else 1
            found = (signal, self._signal_size, len(self._order))
            self.signals[id(signal)] = found
            self._signal_size += size
            self._order.append(signal)
        return found[1], found[2]

    def mark_finite_end(self) -> None:
        """The signals added so far are the finite-checked ones (the scalars, then the
        arrays: `domain._check_lines`)."""
        self.finite_end = self._signal_size

    def add_param(self, block, path: str) -> int:
        """The index in `params` of a block's float attribute, added at the first call."""
        key = (id(block), path)
        if key not in self._placed:
            index = self._sizes["params"]
            self.params.append((block, path, index))
            self._sizes["params"] += 1
            self._placed[key] = index
        return self._placed[key]

    def add_array(self, block, path: str, value) -> tuple[str, int, tuple]:
        """(region, start, shape) of a block's array or list attribute, added at the first
        call."""
        key = (id(block), path)
        if key not in self._placed:
            array = np.asarray(value)
            kind = "imemory" if array.dtype.kind in "iub" else "memory"
            start = self._sizes[kind]
            self._sizes[kind] += array.size
            self.arrays.append((block, path, kind, start, array.shape))
            self._placed[key] = (kind, start, array.shape)
        return self._placed[key]

    # ---- the array -----------------------------------------------------------------------
    def allocate(self) -> None:
        """One float64 array for all regions; views of it; the current values copied in."""
        sizes = {"check": 3, "signals": self._signal_size, "params": self._sizes["params"],
                 "memory": self._sizes["memory"], "stamps": len(self._order),
                 "imemory": self._sizes["imemory"]}
        self.offsets, at = {}, 0
        for name, size in sizes.items():
            self.offsets[name] = (at, at + size)
            at += size
        self.array = np.zeros(at)
        view = lambda name: self.array[slice(*self.offsets[name])]   # noqa: E731
        self.check = view("check")
        self.check[1:] = -1.0, 1.0            # no kernel running; the arrays at the first tick
        self.signal_values = view("signals")
        self.param_values = view("params")
        self.memory_values = view("memory")
        self.stamp_values = view("stamps").view(np.int64)
        self.imemory_values = view("imemory").view(np.int64)

    def buffers(self, signal: Signal) -> bool:
        """Is `signal` switched to this memory?"""
        return isinstance(signal, BufferedStamp) and id(signal) in self.signals

    def _view(self, kind: str, start: int, shape: tuple) -> np.ndarray:
        size = int(np.prod(shape)) if shape else 1
        return self.region(kind)[start:start + size].reshape(shape)

    def region(self, kind: str) -> np.ndarray:
        return {"memory": self.memory_values, "imemory": self.imemory_values}[kind]

    def buffer(self, signal: Signal) -> None:
        """Switch one produced signal to the memory (its value and stamp copied in first)."""
        _, start, stamp = self.signals[id(signal)]
        value, timestamp = signal.value, signal.timestamp
        if signal.shape == ():
            self.signal_values[start] = value
            self.stamp_values[stamp] = timestamp
            signal.__class__ = BufferedScalar
            signal._buffer, signal._index = self.signal_values, start
        else:
            size = int(np.prod(signal.shape))
            view = self.signal_values[start:start + size].reshape(signal.shape)
            view[...] = value
            self.stamp_values[stamp] = timestamp
            if isinstance(value, np.ndarray) and value.dtype == np.float64:
                self._originals[id(signal)] = value     # given its values back by `release`
            signal.__class__ = BufferedArray
            signal._view = view
        signal._stamps, signal._stamp_index = self.stamp_values, stamp

    def release(self) -> None:
        """The run is over: every buffered signal plain again (its value copied out), every
        kernel attribute its own list or array again (a graph runs again as built)."""
        from .contract import attribute, set_attribute
        for signal, _, _ in self.signals.values():
            if isinstance(signal, BufferedStamp):
                value, timestamp = signal.value, signal.timestamp
                original = self._originals.get(id(signal))
                signal.__class__ = Signal
                if original is not None:          # the array blocks may hold: its values
                    original[...] = value
                    value = original
                signal.value, signal.timestamp = value, timestamp
        for (block, path, _, _, _), was_list in zip(self.arrays, self._lists):
            value = attribute(block, path)
            if isinstance(value, np.ndarray):
                set_attribute(block, path, value.tolist() if was_list else value.copy())

    def bind_attributes(self) -> None:
        """Every kernel array attribute becomes its view (current value copied in); every
        float constant is copied into `params`."""
        from .contract import attribute, set_attribute
        self._lists = []
        for block, path, kind, start, shape in self.arrays:
            view = self._view(kind, start, shape)
            value = attribute(block, path)
            self._lists.append(isinstance(value, (list, tuple)))
            if value is not view:
                view[...] = np.asarray(value)
                set_attribute(block, path, view)
        for block, path, index in self.params:
            self.param_values[index] = float(attribute(block, path))

    def sync(self, block) -> None:
        """After Python changed a block (a retune, an action): its constants and rebound
        arrays into the memory again."""
        from .contract import attribute, set_attribute
        for owner, path, kind, start, shape in self.arrays:
            if owner is block:
                view = self._view(kind, start, shape)
                value = attribute(block, path)
                if value is not view:
                    if np.shape(value) != shape:
                        raise ValueError(f"block {block.name!r}: {path} changed its shape from "
                                         f"{shape} to {np.shape(value)} (a compiled domain "
                                         "keeps shapes)")
                    view[...] = np.asarray(value)
                    set_attribute(block, path, view)
        for owner, path, index in self.params:
            if owner is block:
                self.param_values[index] = float(attribute(block, path))

    @functools.cached_property
    def check_sum(self) -> "CheckSum":
        """An object whose `value` is the check sum (`blockflow.finite` sums it with the
        plain scalars), one per memory (the finite check knows it by identity)."""
        return CheckSum(self.check)


class CheckSum:
    __slots__ = ("_check",)

    def __init__(self, check: np.ndarray):
        self._check = check

    @property
    def value(self) -> float:
        return self._check.item(0)
