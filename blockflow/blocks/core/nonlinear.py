"""Nonlinear and discrete blocks: dead_zone, quantizer, backlash, relay, lookup_table,
lookup_table_2d, zero_order_hold, moving_average, min, max, abs, expression.

Elementwise blocks take a scalar or any vector (one shape for all their inputs) and apply
their kernel, a module-level function of one element and the block's constants
(`blockflow.compiler.jit`), to each element; blocks with memory keep one state per element.
Outputs carry the newest input's timestamp (the framework's default), except
zero_order_hold's, which keeps the held sample's.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ...block import Block, BlockParams, Input, Output, PortSpec, action
from ...expr import CONSTANTS, ExpressionError, parse
from ...registry import register
from ...compiler.jit import kernel
from ...units import Period
from .shapes import check_same_shapes
from .tables import CLIP, EXTEND, interp1, interp2


class _Elementwise(Block):
    """y = f(u) per element: `scalar(u)` is the block's maths on one element (a float)."""

    u = Input(None)
    y = Output(like="u")

    def setup(self):
        if self.u.shape != ():
            self._out = self.y.value.reshape(-1)
        self.reset()

    def scalar(self, u: float, i: int) -> float:
        raise NotImplementedError

    def step(self, t):
        self.y.value = self.scalar(self.u.value, 0)

    def step_array(self, t):
        out = self._out
        for i, u in enumerate(self.u.value.ravel().tolist()):
            out[i] = self.scalar(u, i)

    def lanes(self) -> int:
        return max(1, int(np.prod(self.u.shape)))


@kernel
def dead_zone_value(u, lower, upper):
    """0 inside [lower, upper], u − upper above it, u − lower below it."""
    if u > upper:
        return u - upper
    if u < lower:
        return u - lower
    return 0.0


class _Band(BlockParams):
    lower: float = Field(description="lower edge of the zone")
    upper: float = Field(description="upper edge of the zone")

    @model_validator(mode="after")
    def _ordered(self):
        if self.lower > self.upper:
            raise ValueError(f"lower {self.lower} exceeds upper {self.upper}")
        return self


@register("dead_zone")
class DeadZone(_Elementwise):
    """y = 0 for lower <= u <= upper, u − upper above, u − lower below (continuous at the
    edges; per element)."""

    Params = _Band

    def scalar(self, u, i):
        return dead_zone_value(u, self.p.lower, self.p.upper)


@kernel
def quantize_value(u, interval):
    """y = q · floor(u / q + 1/2): the nearest multiple of q (halves round up)."""
    return interval * math.floor(u / interval + 0.5)


@register("quantizer")
class Quantizer(_Elementwise):
    """y = q · floor(u / q + 1/2), the nearest multiple of the interval q (per element)."""

    class Params(BlockParams):
        interval: float = Field(gt=0.0, description="quantisation interval q")

    def scalar(self, u, i):
        return quantize_value(u, self.p.interval)


@kernel
def backlash_value(u, y, width):
    """The output moves only when the input pushes it at one end of the gap:
    y_k = u_k − w/2 if u_k > y_{k−1} + w/2, u_k + w/2 if u_k < y_{k−1} − w/2, else y_{k−1}."""
    half = 0.5 * width
    if u > y + half:
        return u - half
    if u < y - half:
        return u + half
    return y


@register("backlash")
class Backlash(_Elementwise):
    """Play of width w: y_k = u_k − w/2 if u_k > y_{k−1} + w/2, u_k + w/2 if
    u_k < y_{k−1} − w/2, else y_{k−1}; y_{−1} = initial (per element). Reset: back to
    initial."""

    class Params(BlockParams):
        width: float = Field(ge=0.0, description="the gap's total width w")
        initial: float = Field(0.0, description="output before the first tick")

    @action
    def reset(self):
        """Output back to `initial`."""
        self._state = [self.p.initial] * self.lanes()

    def scalar(self, u, i):
        y = self._state[i] = backlash_value(u, self._state[i], self.p.width)
        return y


@kernel
def relay_state(u, on, off, state):
    """1 from u >= on, 0 from u <= off, else the previous state (the hysteresis)."""
    if u >= on:
        return 1.0
    if u <= off:
        return 0.0
    return state


@register("relay")
class Relay(_Elementwise):
    """Relay with hysteresis: switches on when u >= on, off when u <= off (off <= on), else
    keeps its state; y = on_value when on, off_value when off (per element). Reset: back to
    the initial state."""

    class Params(BlockParams):
        on: float = Field(description="switch-on threshold")
        off: float = Field(description="switch-off threshold (<= on)")
        on_value: float = Field(1.0, description="output when on")
        off_value: float = Field(0.0, description="output when off")
        initial: Literal["on", "off"] = Field("off", description="state before the first tick")

        @model_validator(mode="after")
        def _hysteresis(self):
            if self.off > self.on:
                raise ValueError(f"off {self.off} exceeds on {self.on} (the switch-off "
                                 f"threshold must not lie above the switch-on one)")
            return self

    @action
    def reset(self):
        """State back to `initial`."""
        self._state = [1.0 if self.p.initial == "on" else 0.0] * self.lanes()

    def scalar(self, u, i):
        p = self.p
        state = self._state[i] = relay_state(u, p.on, p.off, self._state[i])
        return p.on_value if state else p.off_value


def _increasing(name: str, values: list[float]) -> list[float]:
    if any(b <= a for a, b in zip(values, values[1:])):
        raise ValueError(f"{name} must be strictly increasing, got {values}")
    return values


Extrapolation = Literal["clip", "linear"]
_EXTRAPOLATION = {"clip": CLIP, "linear": EXTEND}


@register("lookup_table")
class LookupTable(_Elementwise):
    """y = linear interpolation of (breakpoints[i], values[i]) at u (per element); beyond the
    ends the end value (`extrapolation: clip`) or the end segment's line (`linear`)."""

    class Params(BlockParams):
        breakpoints: list[float] = Field(min_length=2, description="u values, strictly "
                                         "increasing")
        values: list[float] = Field(description="y at each breakpoint")
        extrapolation: Extrapolation = Field("clip", description="beyond the ends: clip (end "
                                             "value) or linear (end segment extended)")

        @field_validator("breakpoints")
        @classmethod
        def _increasing(cls, value):
            return _increasing("breakpoints", value)

        @model_validator(mode="after")
        def _lengths(self):
            if len(self.values) != len(self.breakpoints):
                raise ValueError(f"values has {len(self.values)} entries but breakpoints has "
                                 f"{len(self.breakpoints)}")
            return self

    def setup(self):
        self._mode = _EXTRAPOLATION[self.p.extrapolation]
        super().setup()

    def scalar(self, u, i):
        return interp1(self.p.breakpoints, self.p.values, 1, 0, u, 0, self._mode)


@register("lookup_table_2d")
class LookupTable2D(Block):
    """y = bilinear interpolation of table[i][j] at (rows[i], columns[j]) for the point (u, v);
    beyond the edges the edge values (`extrapolation: clip`) or the edge cells' planes
    extended (`linear`). Scalars u, v."""

    class Params(BlockParams):
        rows: list[float] = Field(min_length=2, description="u breakpoints, strictly increasing")
        columns: list[float] = Field(min_length=2, description="v breakpoints, strictly "
                                     "increasing")
        table: list[list[float]] = Field(description="a row per u breakpoint, a value per v "
                                         "breakpoint")
        extrapolation: Extrapolation = Field("clip", description="clip or linear")

        @field_validator("rows", "columns")
        @classmethod
        def _increasing(cls, value, info):
            return _increasing(info.field_name, value)

        @model_validator(mode="after")
        def _shape(self):
            if len(self.table) != len(self.rows) or \
                    any(len(row) != len(self.columns) for row in self.table):
                raise ValueError(f"table must be {len(self.rows)} rows (one per u breakpoint) "
                                 f"of {len(self.columns)} values (one per v breakpoint)")
            return self

    u = Input((), doc="the point's coordinate along rows")
    v = Input((), doc="the point's coordinate along columns")
    y = Output((), doc="the interpolated value")

    def setup(self):
        self._table = [value for row in self.p.table for value in row]
        self._mode = _EXTRAPOLATION[self.p.extrapolation]

    def step(self, t):
        self.y.value = interp2(self.p.rows, self.p.columns, self._table, self.u.value,
                               self.v.value, self._mode)


@register("zero_order_hold")
class ZeroOrderHold(Block):
    """Samples u every `period` (a whole multiple of the domain's period, counted from the
    first tick) and holds it in between: y_k = u_{n·⌊k/n⌋}, n = period / dt. The output
    keeps the held sample's timestamp. Reset: the next tick samples."""

    stamp = "self"                  # held: the stamp of the sample it holds

    class Params(BlockParams):
        period: Period = Field(gt=0.0, description="sample period [s] (or a frequency)")

    u = Input(None)
    y = Output(like="u", doc="the held sample")

    def setup(self):
        ratio = self.p.period / self.dt
        self._n = round(ratio)
        if self._n < 1 or abs(ratio - self._n) > 1e-9 * ratio:
            raise ValueError(f"period {self.p.period:g} s is not a whole multiple of the "
                             f"domain's period {self.dt:g} s")
        if self.u.shape != ():
            self._out = self.y.value
        self.reset()

    @action
    def reset(self):
        """The next tick takes a sample."""
        self._count = 0

    def step(self, t):
        if self._count == 0:
            u = self.u
            self.y.value = u.value
            self.y.timestamp = u.timestamp
        self._count = (self._count + 1) % self._n

    def step_array(self, t):
        if self._count == 0:
            u = self.u
            self._out[...] = u.value
            self.y.timestamp = u.timestamp
        self._count = (self._count + 1) % self._n


@kernel
def moving_average_step(buffer, state, lane, lanes, u):
    """Put u into lane `lane` of the ring buffer (n rows of `lanes` values, row state[1]
    next, state[0] rows filled) and return the mean of the filled rows of that lane."""
    n = len(buffer) // lanes
    row = int(state[1])
    buffer[row * lanes + lane] = u
    count = int(state[0]) + (1 if int(state[0]) < n else 0)
    total = 0.0
    for r in range(count):
        total += buffer[r * lanes + lane]
    return total / count


@register("moving_average")
class MovingAverage(_Elementwise):
    """y_k = (1/m) Σ_{i=0}^{m−1} u_{k−i}, m = min(k + 1, window): the mean of the last
    `window` inputs (of all so far at the start; per element). Reset: empties the window."""

    class Params(BlockParams):
        window: int = Field(ge=1, le=100_000, description="number of samples averaged")

    @action
    def reset(self):
        """Empty the window."""
        self._buffer = [0.0] * (self.p.window * self.lanes())
        self._state = [0.0, 0.0]

    def _advance(self):
        state, n = self._state, self.p.window
        state[0] = min(state[0] + 1.0, n)
        state[1] = (state[1] + 1.0) % n

    def step(self, t):
        self.y.value = moving_average_step(self._buffer, self._state, 0, 1, self.u.value)
        self._advance()

    def step_array(self, t):
        out, lanes = self._out, self.lanes()
        for i, u in enumerate(self.u.value.ravel().tolist()):
            out[i] = moving_average_step(self._buffer, self._state, i, lanes, u)
        self._advance()


class _Extreme(Block):
    """y = the extreme of u0 … u{n−1} per element."""

    class Params(BlockParams):
        n: int = Field(2, ge=2, le=64, description="number of inputs")

    largest = False

    @classmethod
    def ports(cls, params):
        names = [f"u{i}" for i in range(params.n)]
        return [PortSpec(name, None) for name in names], [PortSpec("y", None, like="u0")]

    def setup(self):
        names = [f"u{i}" for i in range(self.p.n)]
        check_same_shapes(self, names)
        self._inputs = [getattr(self, name) for name in names]
        self._pick = max if self.largest else min
        self._ufunc = np.maximum if self.largest else np.minimum
        if self.u0.shape != ():
            self._out = self.y.value

    def step(self, t):
        self.y.value = self._pick([s.value for s in self._inputs])

    def step_array(self, t):
        out = self._out
        out[...] = self._inputs[0].value
        for s in self._inputs[1:]:
            self._ufunc(out, s.value, out=out)


@register("min")
class Min(_Extreme):
    """y = min(u0, …, u{n−1}) per element (n inputs of one shape; a nan input: see numpy's
    minimum for vectors, Python's min for scalars)."""


@register("max")
class Max(_Extreme):
    """y = max(u0, …, u{n−1}) per element (n inputs of one shape)."""

    largest = True


@register("abs")
class Abs(_Elementwise):
    """y = |u| per element."""

    def scalar(self, u, i):
        return abs(u)

    def step_array(self, t):
        np.abs(self.u.value, self._out.reshape(self.u.shape))


# ---- expression -----------------------------------------------------------------------

@register("expression")
class Expression(Block):
    """y = f(inputs): a safe arithmetic formula (blockflow.expr: numbers, + − * / // % **,
    comparisons, and/or/not, `a if c else b`, abs min max sqrt exp log sin cos tan atan2 …)
    of named scalar inputs. Every name of the formula that is not in `constants` (or pi, e)
    is an input port. The formula is checked when the graph is read; a mistake is reported
    at the file position of the character in the formula. A division by zero while running
    stops the run naming this block."""

    class Params(BlockParams):
        formula: str = Field(description="the formula, e.g. 'k * sin(u) + max(v, 0)'")
        constants: dict[str, float] = Field(default_factory=dict, description="named numbers "
                                            "the formula uses (not ports)")

        @field_validator("formula")
        @classmethod
        def _parses(cls, text):
            expression = parse(text)
            for name in expression.names:
                if "." in name:
                    raise ExpressionError(f"an input name may not contain '.': '{name}'",
                                          text.find(name) + 1)
            return text

        def inputs(self) -> list[str]:
            names = parse(self.formula).names
            return [n for n in names if n not in self.constants and n not in CONSTANTS]

    @classmethod
    def ports(cls, params):
        return ([PortSpec(name, (), doc="a named input of the formula")
                 for name in params.inputs()],
                [PortSpec("y", (), doc="the formula's value")])

    def setup(self):
        expression = parse(self.p.formula)
        self.expression = expression
        values = {**CONSTANTS, **self.p.constants}
        self._function = expression.function
        self._arguments = [values[name] if name in values else getattr(self, name)
                           for name in expression.names]
        self._signals = [(i, a) for i, a in enumerate(self._arguments)
                         if not isinstance(a, float)]

    def step(self, t):
        arguments = self._arguments
        args = list(arguments)
        for i, signal in self._signals:
            args[i] = signal.value
        self.y.value = float(self._function(*args))
