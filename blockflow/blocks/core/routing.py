"""Signal routing: mux, demux, switch. Timestamps pass through (the EEROS mux lost them)."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from ...block import Block, BlockParams, PortSpec, action
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register
from .shapes import check_same_shapes

Sizes = list[int]


def _size_shape(size: int) -> tuple[int, ...]:
    """Size 1 is a scalar port, size n > 1 an n-vector."""
    return () if size == 1 else (size,)


def _slots(sizes: list[int]) -> list[int | slice]:
    """Where each part sits in the stacked vector: an index (scalar) or a slice."""
    slots, start = [], 0
    for size in sizes:
        slots.append(start if size == 1 else slice(start, start + size))
        start += size
    return slots


class _SizesParams(BlockParams):
    sizes: Sizes = Field([1, 1], min_length=1,
                         description="size of each part; 1 = a scalar, n > 1 = an n-vector")

    @model_validator(mode="after")
    def _positive(self):
        if any(size < 1 for size in self.sizes):
            raise ValueError(f"sizes must be >= 1, got {self.sizes}")
        return self


@kernel
def mux_parts(y, starts, u0=None, u1=None, u2=None, u3=None):
    """The vector inputs given: y[starts_j : starts_j + len(u_j)] = u_j."""
    if u0 is not None:
        y[starts[0]:starts[0] + len(u0)] = u0
    if u1 is not None:
        y[starts[1]:starts[1] + len(u1)] = u1
    if u2 is not None:
        y[starts[2]:starts[2] + len(u2)] = u2
    if u3 is not None:
        y[starts[3]:starts[3] + len(u3)] = u3


@kernel
def mux_1(y, at, starts, s0, u0=None, u1=None, u2=None, u3=None):
    """One scalar input s0 into y[at_0]; the vector ones from `starts`."""
    y[at[0]] = s0
    if u0 is not None:
        mux_parts(y, starts, u0, u1, u2, u3)


@kernel
def mux_2(y, at, starts, s0, s1, u0=None, u1=None, u2=None, u3=None):
    """Two scalar inputs into y[at_0], y[at_1]; the vector ones from `starts`."""
    y[at[0]] = s0
    y[at[1]] = s1
    if u0 is not None:
        mux_parts(y, starts, u0, u1, u2, u3)


@kernel
def mux_3(y, at, starts, s0, s1, s2, u0=None, u1=None, u2=None, u3=None):
    """Three scalar inputs; the vector ones from `starts`."""
    y[at[0]] = s0
    y[at[1]] = s1
    y[at[2]] = s2
    if u0 is not None:
        mux_parts(y, starts, u0, u1, u2, u3)


MUX = {0: mux_parts, 1: mux_1, 2: mux_2, 3: mux_3}
"""The kernel for a number of scalar inputs (and at most 4 vector ones)."""


@register("mux")
class Mux(Block):
    """y = [u0, u1, …] stacked into one vector of sum(sizes); timestamp = newest input's.

    Kernel: `mux_<k>` for k scalar inputs (`at` their places) and the vector ones (`starts`
    theirs); `mux_parts` for vectors only; more parts: a call per part."""

    Params = _SizesParams

    @classmethod
    def ports(cls, params):
        inputs = [PortSpec(f"u{i}", _size_shape(size)) for i, size in enumerate(params.sizes)]
        return inputs, [PortSpec("y", (sum(params.sizes),), doc="the stacked vector")]

    def setup(self):
        slots = _slots(self.p.sizes)
        scalars = [i for i, slot in enumerate(slots) if isinstance(slot, int)]
        vectors = [i for i, slot in enumerate(slots) if isinstance(slot, slice)]
        self._at = [slots[i] for i in scalars] or [0]          # (no empty tables)
        self._starts = [slots[i].start for i in vectors] or [0]
        given = ", ".join(f"u{i}" for i in scalars + vectors)
        if len(scalars) in MUX and len(vectors) <= 4:
            self.kernels = {"step": Kernel(MUX[len(scalars)], f"y, _at, _starts, {given}"
                                           if scalars else f"y, _starts, {given}")}
        else:
            self.kernels = {}
            self._scalars = [getattr(self, f"u{i}") for i in scalars]
            self._vectors = [getattr(self, f"u{i}") for i in vectors]
            self.step = self._step_one_by_one

    def _step_one_by_one(self, t):
        """More inputs than one kernel call takes: a call per input."""
        out, at, starts = self.y.value, self._at, self._starts
        for i, s in enumerate(self._scalars):
            mux_1(out, at[i:i + 1], starts, s.value)
        for j, s in enumerate(self._vectors):
            mux_parts(out, starts[j:j + 1], s.value)


DEMUX_VECTORS = 4
"""Demux: vector outputs one kernel call writes (and at most 3 scalars it returns)."""


@kernel
def demux_parts(u, at, y0=None, y1=None, y2=None, y3=None):
    """The vector outputs given: y_j = u[at_j : at_j + len(y_j)]."""
    if y0 is not None:
        y0[...] = u[at[0]:at[0] + len(y0)]
    if y1 is not None:
        y1[...] = u[at[1]:at[1] + len(y1)]
    if y2 is not None:
        y2[...] = u[at[2]:at[2] + len(y2)]
    if y3 is not None:
        y3[...] = u[at[3]:at[3] + len(y3)]


@kernel
def demux_1(u, at, starts, y0=None, y1=None, y2=None, y3=None):
    """One scalar output, u[at_0] (returned); the vector ones from `starts`."""
    if y0 is not None:
        demux_parts(u, starts, y0, y1, y2, y3)
    return float(u[at[0]])


@kernel
def demux_2(u, at, starts, y0=None, y1=None, y2=None, y3=None):
    """Two scalar outputs, u[at_0] and u[at_1]; the vector ones from `starts`."""
    if y0 is not None:
        demux_parts(u, starts, y0, y1, y2, y3)
    return float(u[at[0]]), float(u[at[1]])


@kernel
def demux_3(u, at, starts, y0=None, y1=None, y2=None, y3=None):
    """Three scalar outputs; the vector ones from `starts`."""
    if y0 is not None:
        demux_parts(u, starts, y0, y1, y2, y3)
    return float(u[at[0]]), float(u[at[1]]), float(u[at[2]])


DEMUX = {0: demux_parts, 1: demux_1, 2: demux_2, 3: demux_3}
"""The kernel for a number of scalar outputs."""


@register("demux")
class Demux(Block):
    """[y0, y1, …] = u split by `sizes` (size 1 → a float); every output keeps u's timestamp.

    Kernel: `demux_<k>` for k scalar outputs (returned, `at` their indices) and the vector
    ones (written, `starts` theirs); `demux_parts` for vectors only."""

    Params = _SizesParams

    @classmethod
    def ports(cls, params):
        outputs = [PortSpec(f"y{i}", _size_shape(size)) for i, size in enumerate(params.sizes)]
        return [PortSpec("u", (sum(params.sizes),), doc="the stacked vector")], outputs

    def setup(self):
        slots = _slots(self.p.sizes)
        scalars = [i for i, slot in enumerate(slots) if isinstance(slot, int)]
        vectors = [i for i, slot in enumerate(slots) if isinstance(slot, slice)]
        self._at = [slots[i] for i in scalars] or [0]          # (no empty tables)
        self._starts = [slots[i].start for i in vectors] or [0]
        self._scalars = [getattr(self, f"y{i}") for i in scalars]
        vector_values = [getattr(self, f"y{i}").value for i in vectors]
        written = "".join(f", y{i}" for i in vectors)
        if len(scalars) in DEMUX and len(vectors) <= DEMUX_VECTORS:
            self._kernel = DEMUX[len(scalars)]
            if scalars:
                returned = ", ".join(f"y{i}" for i in scalars)
                signature = f"u, _at, _starts{written} -> {returned}"
                self._rest = (self._at, self._starts, *vector_values)
            else:
                signature = f"u, _starts{written}"
                self._rest = (self._starts, *vector_values)
            self.kernels = {"step": Kernel(self._kernel, signature)}
            if len(scalars) < 2:
                self.step = (self._step_vectors, self._step_one)[len(scalars)]
        else:
            self.kernels = {}
            self._vectors = vector_values
            self.step = self._step_one_by_one

    # the Python path (reads `self.u` each tick: a test may rewire it)
    def _step_vectors(self, t):
        self._kernel(self.u.value, *self._rest)

    def _step_one(self, t):
        self._scalars[0].value = self._kernel(self.u.value, *self._rest)

    def step(self, t):
        for y, value in zip(self._scalars, self._kernel(self.u.value, *self._rest)):
            y.value = value

    def _step_one_by_one(self, t):
        """More outputs than one kernel call serves: a call per output."""
        u, at, starts = self.u.value, self._at, self._starts
        for i, y in enumerate(self._scalars):
            y.value = demux_1(u, at[i:i + 1], starts)
        for j, out in enumerate(self._vectors):
            demux_parts(u, starts[j:j + 1], out)


SWITCH_INPUTS = 6
"""Switch: inputs its kernels take (more: the input picked in Python, then the kernel)."""


@kernel
def switch(current, u0, s0, u1=None, s1=0, u2=None, s2=0, u3=None, s3=0, u4=None, s4=0,
           u5=None, s5=0):
    """(u_i, its stamp s_i), i = current[0] (u0 for an i beyond the inputs given); a
    vector u_i is returned as it is (the caller copies it into the output)."""
    i = current[0]
    if u1 is not None:
        if i == 1:
            return u1, s1
    if u2 is not None:
        if i == 2:
            return u2, s2
    if u3 is not None:
        if i == 3:
            return u3, s3
    if u4 is not None:
        if i == 4:
            return u4, s4
    if u5 is not None:
        if i == 5:
            return u5, s5
    return u0, s0


@kernel
def choose(current, last, index):
    """current[0] = round(clamp(index, 0, last)); a nan index keeps it."""
    if index == index:
        v = 0.0 if index < 0.0 else (last if index > last else index)
        current[0] = int(v + 0.5)


@kernel
def switch_by_input(current, last, index, index_stamp, u0, s0, u1=None, s1=0, u2=None, s2=0,
                    u3=None, s3=0, u4=None, s4=0, u5=None, s5=0):
    """`switch` on the input chosen by `index`; stamped with the newer of it and index."""
    choose(current, last, index)
    u, s = switch(current, u0, s0, u1, s1, u2, s2, u3, s3, u4, s4, u5, s5)
    return u, (s if s > index_stamp else index_stamp)


@register("switch")
class Switch(Block):
    """y = u_i with i = `selected`, set by the `select(i)` action, or — with `by_input: true` —
    i = round(input `index`), clamped to 0..n-1 (nan keeps the last choice). (The input is not
    called `select`: that name is the action.)

    Timestamp: the selected input's (and the `index` input's, if newer), set by the block.
    """

    stamp = "self"        # the selected input's, not the newest of all inputs

    class Params(BlockParams):
        n: int = Field(2, ge=1, description="number of inputs u0..u{n-1}")
        selected: int = Field(0, ge=0, description="the input passed on at start")
        by_input: bool = Field(False, description="choose by the scalar input 'index'")

        @model_validator(mode="after")
        def _in_range(self):
            if self.selected >= self.n:
                raise ValueError(f"selected {self.selected} is not one of the inputs "
                                 f"u0..u{self.n - 1}")
            return self

    @classmethod
    def ports(cls, params):
        inputs = [PortSpec(f"u{i}", None) for i in range(params.n)]
        if params.by_input:
            inputs.append(PortSpec("index", (), doc="number of the input to pass on"))
        return inputs, [PortSpec("y", None, like="u0", doc="the selected input")]

    def setup(self):
        names = [f"u{i}" for i in range(self.p.n)]
        check_same_shapes(self, names)
        self._current = [self.p.selected]
        self._last_index = float(self.p.n - 1)
        if self.p.n > SWITCH_INPUTS:
            self.kernels = {}
            self._inputs = [getattr(self, name) for name in names]
            self._first = [0]
            self.step = self._step_picked
            return
        inputs = ", ".join(f"{name}, @{name}" for name in names)
        if self.p.by_input:
            self.kernels = {"step": Kernel(
                switch_by_input, f"_current, _last_index, index, @index, {inputs} -> y, @y")}
        else:
            self.kernels = {"step": Kernel(switch, f"_current, {inputs} -> y, @y")}

    @property
    def current(self) -> int:
        """The input passed on."""
        return int(self._current[0])

    @action
    def reset(self):
        """Back to the `selected` param."""
        self._current[0] = self.p.selected

    @action
    def select(self, index: int):
        """Pass input u<index> on from now (with by_input, until the next tick)."""
        whole = isinstance(index, (int, float)) and not isinstance(index, bool) and \
            math.isfinite(index) and index == int(index)
        if not whole or not 0 <= index < self.p.n:
            raise ValueError(f"block {self.name!r}: select({index!r}): the index must be an "
                             f"integer 0..{self.p.n - 1}")
        self._current[0] = int(index)

    def _step_picked(self, t):
        """More inputs than the kernels take: the input picked here, passed on by them."""
        y = self.y
        if self.p.by_input:
            choose(self._current, self._last_index, self.index.value)
        s = self._inputs[self._current[0]]
        value, stamp = switch(self._first, s.value, s.timestamp)
        if y.shape == ():
            y.value = value
        else:
            y.value[...] = value
        if self.p.by_input and self.index.timestamp > stamp:
            stamp = self.index.timestamp
        y.timestamp = stamp
