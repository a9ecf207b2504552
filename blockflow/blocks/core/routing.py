"""Signal routing: mux, demux, switch. Timestamps pass through (the EEROS mux lost them)."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from ...block import Block, BlockParams, PortSpec, action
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


@register("mux")
class Mux(Block):
    """y = [u0, u1, …] stacked into one vector of sum(sizes); timestamp = newest input's."""

    Params = _SizesParams

    @classmethod
    def ports(cls, params):
        inputs = [PortSpec(f"u{i}", _size_shape(size)) for i, size in enumerate(params.sizes)]
        return inputs, [PortSpec("y", (sum(params.sizes),), doc="the stacked vector")]

    def setup(self):
        self._inputs = [getattr(self, f"u{i}") for i in range(len(self.p.sizes))]
        self._parts = list(zip(_slots(self.p.sizes), self._inputs))
        self._out = self.y.value

    def step(self, t):
        out = self._out
        for slot, s in self._parts:
            out[slot] = s.value


@register("demux")
class Demux(Block):
    """[y0, y1, …] = u split by `sizes` (size 1 → a float); every output keeps u's timestamp."""

    Params = _SizesParams

    @classmethod
    def ports(cls, params):
        outputs = [PortSpec(f"y{i}", _size_shape(size)) for i, size in enumerate(params.sizes)]
        return [PortSpec("u", (sum(params.sizes),), doc="the stacked vector")], outputs

    def setup(self):
        outputs = [getattr(self, f"y{i}") for i in range(len(self.p.sizes))]
        slots = _slots(self.p.sizes)
        self._scalars = [(slot, y) for slot, y in zip(slots, outputs) if isinstance(slot, int)]
        self._vectors = [(slot, y.value) for slot, y in zip(slots, outputs)
                         if isinstance(slot, slice)]

    def step(self, t):
        v = self.u.value
        for index, y in self._scalars:
            y.value = v.item(index)
        for part, out in self._vectors:
            out[...] = v[part]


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
        self._vector = check_same_shapes(self, names) != ()
        self._inputs = [getattr(self, name) for name in names]
        self._out = self.y.value
        self.reset()
        if self.p.by_input:
            self._last_index = float(self.p.n - 1)
            self.step = self._step_by_input

    @action
    def reset(self):
        """Back to the `selected` param."""
        self.current = self.p.selected

    @action
    def select(self, index: int):
        """Pass input u<index> on from now (with by_input, until the next tick)."""
        whole = isinstance(index, (int, float)) and not isinstance(index, bool) and \
            math.isfinite(index) and index == int(index)
        if not whole or not 0 <= index < self.p.n:
            raise ValueError(f"block {self.name!r}: select({index!r}): the index must be an "
                             f"integer 0..{self.p.n - 1}")
        self.current = int(index)

    def _publish(self, s):
        if self._vector:
            self._out[...] = s.value
        else:
            self.y.value = s.value

    def step(self, t):
        s = self._inputs[self.current]
        self._publish(s)
        self.y.timestamp = s.timestamp

    def _step_by_input(self, t):
        select = self.index
        v = select.value
        if v == v:                                   # not nan
            v = 0.0 if v < 0.0 else (self._last_index if v > self._last_index else v)
            self.current = int(v + 0.5)
        s = self._inputs[self.current]
        self._publish(s)
        self.y.timestamp = s.timestamp if s.timestamp > select.timestamp else select.timestamp
