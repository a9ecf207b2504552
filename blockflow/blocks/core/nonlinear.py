"""Nonlinear and discrete blocks: dead_zone, quantizer, backlash, relay, lookup_table,
lookup_table_2d, zero_order_hold, moving_average, min, max, abs, expression.

Elementwise blocks take a scalar or any vector (one shape for all their inputs) and apply
their kernel, a module-level function of one element and the block's constants
(`blockflow.compiler.jit`), to each element; blocks with memory keep one state per element
(a list the kernels change in place). Every tick is a declared kernel
(`blockflow.compiler.contract`) but expression's (its formula is Python made at build time).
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
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...units import Period
from .shapes import check_same_shapes
from .tables import CLIP, EXTEND, LINEAR, interp1, interp2


class _Elementwise(Block):
    """y = f(u) per element: the class's `scalar` kernel for a scalar u, its `vector` kernel
    (the same maths in a loop over the elements, into y) for an array u."""

    u = Input(None)
    y = Output(like="u")
    scalar: Kernel
    vector: Kernel

    def setup(self):
        self.kernels = {"step": self.scalar if self.u.shape == () else self.vector}
        self.reset()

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


@kernel
def dead_zone_vector(u, lower, upper, y):
    """`dead_zone_value` per element, into y."""
    flat_u, flat_y = u.reshape(-1), y.reshape(-1)
    for i in range(flat_u.size):
        flat_y[i] = dead_zone_value(flat_u[i], lower, upper)


@register("dead_zone")
class DeadZone(_Elementwise):
    """y = 0 for lower <= u <= upper, u − upper above, u − lower below (continuous at the
    edges; per element)."""

    Params = _Band
    scalar = Kernel(dead_zone_value, "u, p.lower, p.upper -> y")
    vector = Kernel(dead_zone_vector, "u, p.lower, p.upper, y")


WHOLE = 2.0 ** 52
"""From here on every float is a whole number (floor keeps it)."""


@kernel
def quantize_value(u, interval):
    """y = q · floor(u / q + 1/2): the nearest multiple of q (halves round up). A quotient of
    2^52 or more is whole already (as ±inf and nan are kept): no floor, whose int would
    overflow compiled (int64) and raise in Python."""
    x = u / interval + 0.5
    return interval * (math.floor(x) if abs(x) < WHOLE else x)


@kernel
def quantize_vector(u, interval, y):
    """`quantize_value` per element, into y (each a float: in Python a numpy float would
    divide by 0 to inf where the compiled path raises)."""
    flat_u, flat_y = u.reshape(-1), y.reshape(-1)
    for i in range(flat_u.size):
        flat_y[i] = quantize_value(float(flat_u[i]), interval)


@register("quantizer")
class Quantizer(_Elementwise):
    """y = q · floor(u / q + 1/2), the nearest multiple of the interval q (per element)."""

    class Params(BlockParams):
        interval: float = Field(gt=0.0, description="quantisation interval q")

    scalar = Kernel(quantize_value, "u, p.interval -> y")
    vector = Kernel(quantize_vector, "u, p.interval, y")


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


@kernel
def backlash_step(u, state, width):
    """`backlash_value` on a scalar; state = [y_{k−1}] (changed in place)."""
    y = backlash_value(u, state[0], width)
    state[0] = y
    return y


@kernel
def backlash_vector(u, state, width, y):
    """`backlash_value` per element, state[i] its y_{k−1}, into y."""
    flat_u, flat_y = u.reshape(-1), y.reshape(-1)
    for i in range(flat_u.size):
        state[i] = flat_y[i] = backlash_value(flat_u[i], state[i], width)


@register("backlash")
class Backlash(_Elementwise):
    """Play of width w: y_k = u_k − w/2 if u_k > y_{k−1} + w/2, u_k + w/2 if
    u_k < y_{k−1} − w/2, else y_{k−1}; y_{−1} = initial (per element). Reset: back to
    initial."""

    class Params(BlockParams):
        width: float = Field(ge=0.0, description="the gap's total width w")
        initial: float = Field(0.0, description="output before the first tick")

    scalar = Kernel(backlash_step, "u, _state, p.width -> y")
    vector = Kernel(backlash_vector, "u, _state, p.width, y")

    @action
    def reset(self):
        """Output back to `initial`."""
        self._state = [self.p.initial] * self.lanes()


@kernel
def relay_state(u, on, off, state):
    """1 from u >= on, 0 from u <= off, else the previous state (the hysteresis)."""
    if u >= on:
        return 1.0
    if u <= off:
        return 0.0
    return state


@kernel
def relay_step(u, state, on, off, on_value, off_value):
    """`relay_state` on a scalar, state = [its state] (changed in place): the output."""
    state[0] = relay_state(u, on, off, state[0])
    return on_value if state[0] != 0.0 else off_value


@kernel
def relay_vector(u, state, on, off, on_value, off_value, y):
    """`relay_state` per element, state[i] its state, into y."""
    flat_u, flat_y = u.reshape(-1), y.reshape(-1)
    for i in range(flat_u.size):
        state[i] = relay_state(flat_u[i], on, off, state[i])
        flat_y[i] = on_value if state[i] != 0.0 else off_value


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

    scalar = Kernel(relay_step, "u, _state, p.on, p.off, p.on_value, p.off_value -> y")
    vector = Kernel(relay_vector, "u, _state, p.on, p.off, p.on_value, p.off_value, y")

    @action
    def reset(self):
        """State back to `initial`."""
        self._state = [1.0 if self.p.initial == "on" else 0.0] * self.lanes()


def _increasing(name: str, values: list[float]) -> list[float]:
    if any(b <= a for a, b in zip(values, values[1:])):
        raise ValueError(f"{name} must be strictly increasing, got {values}")
    return values


Extrapolation = Literal["clip", "linear"]
_EXTRAPOLATION = {"clip": CLIP, "linear": EXTEND}


@kernel
def lookup_value(xs, table, extrapolation, u):
    """`interp1` (linear) of the table at u."""
    return interp1(xs, table, 1, 0, u, LINEAR, extrapolation)


@kernel
def lookup_vector(xs, table, extrapolation, u, y):
    """`lookup_value` per element, into y."""
    flat_u, flat_y = u.reshape(-1), y.reshape(-1)
    for i in range(flat_u.size):
        flat_y[i] = interp1(xs, table, 1, 0, flat_u[i], LINEAR, extrapolation)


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

    scalar = Kernel(lookup_value, "_xs, _ys, _mode, u -> y")
    vector = Kernel(lookup_vector, "_xs, _ys, _mode, u, y")

    def setup(self):
        self._xs, self._ys = list(self.p.breakpoints), list(self.p.values)
        self._mode = _EXTRAPOLATION[self.p.extrapolation]
        super().setup()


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

    kernels = {"step": Kernel(interp2, "_rows, _columns, _table, u, v, _mode -> y")}

    def setup(self):
        self._rows, self._columns = list(self.p.rows), list(self.p.columns)
        self._table = [value for row in self.p.table for value in row]
        self._mode = _EXTRAPOLATION[self.p.extrapolation]


@kernel
def hold_value(count, n, u, u_stamp, y, y_stamp):
    """Sample u (and its stamp) when count[0] is 0, else hold y; count[0] ← (count + 1) mod
    n. Returns (y, its stamp)."""
    if count[0] == 0:
        y = u
        y_stamp = u_stamp
    count[0] = (count[0] + 1) % n
    return y, y_stamp


@kernel
def hold_vector(count, n, u, u_stamp, y, y_stamp):
    """`hold_value` for arrays: the sample into y; returns y's stamp."""
    if count[0] == 0:
        y[...] = u
        y_stamp = u_stamp
    count[0] = (count[0] + 1) % n
    return y_stamp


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
        self._count = [0]
        self.kernels = {"step": Kernel(hold_value, "_count, _n, u, @u, y, @y -> y, @y")
                        if self.u.shape == () else
                        Kernel(hold_vector, "_count, _n, u, @u, y, @y -> @y")}

    @action
    def reset(self):
        """The next tick takes a sample."""
        self._count[0] = 0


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


@kernel
def moving_average_advance(state, window):
    """One more row filled (up to the window), the next row on."""
    filled = state[0] + 1.0
    state[0] = filled if filled < window else float(window)
    state[1] = (state[1] + 1.0) % window


@kernel
def moving_average_tick(buffer, state, window, u):
    """`moving_average_step` of a scalar, then the window advanced: the mean."""
    y = moving_average_step(buffer, state, 0, 1, u)
    moving_average_advance(state, window)
    return y


@kernel
def moving_average_vector(buffer, state, window, u, y):
    """`moving_average_step` per element (a lane each), into y, then the window advanced."""
    flat_u, flat_y = u.reshape(-1), y.reshape(-1)
    lanes = flat_u.size
    for i in range(lanes):
        flat_y[i] = moving_average_step(buffer, state, i, lanes, flat_u[i])
    moving_average_advance(state, window)


@register("moving_average")
class MovingAverage(_Elementwise):
    """y_k = (1/m) Σ_{i=0}^{m−1} u_{k−i}, m = min(k + 1, window): the mean of the last
    `window` inputs (of all so far at the start; per element). Reset: empties the window."""

    class Params(BlockParams):
        window: int = Field(ge=1, le=100_000, description="number of samples averaged")

    scalar = Kernel(moving_average_tick, "_buffer, _state, p.window, u -> y")
    vector = Kernel(moving_average_vector, "_buffer, _state, p.window, u, y")

    @action
    def reset(self):
        """Empty the window."""
        self._buffer = [0.0] * (self.p.window * self.lanes())
        self._state = [0.0, 0.0]


@kernel
def extreme_value(largest, *u):
    """The least of the floats u (largest: the greatest); nan when one is nan; of equal
    values the first."""
    y = u[0]
    for i in range(1, len(u)):
        v = u[i]
        if v != v or (v > y if largest else v < y):
            y = v
    return y


@kernel
def extreme_vector(largest, y, *u):
    """`extreme_value` per element of the arrays u, into y."""
    flat_y = y.reshape(-1)
    flat_y[:] = u[0].reshape(-1)
    for i in range(1, len(u)):
        v = u[i].reshape(-1)
        take = (v != v) | ((v > flat_y) if largest else (v < flat_y))
        flat_y[take] = v[take]


class _Extreme(Block):
    """y = the extreme of u0 … u{n−1} per element: nan when one of them is nan; of equal
    values (0.0 and −0.0) the first input's."""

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
        inputs = ", ".join(names)
        self.kernels = {"step": Kernel(extreme_value, f"largest, {inputs} -> y")
                        if self.u0.shape == () else
                        Kernel(extreme_vector, f"largest, y, {inputs}")}


@register("min")
class Min(_Extreme):
    """y = min(u0, …, u{n−1}) per element (n inputs of one shape; nan when one is nan)."""


@register("max")
class Max(_Extreme):
    """y = max(u0, …, u{n−1}) per element (n inputs of one shape; nan when one is nan)."""

    largest = True


@kernel
def abs_value(u):
    """|u|."""
    return abs(u)


@kernel
def abs_vector(u, y):
    """|u| per element, into y."""
    np.abs(u, y)


@register("abs")
class Abs(_Elementwise):
    """y = |u| per element."""

    scalar = Kernel(abs_value, "u -> y")
    vector = Kernel(abs_vector, "u, y")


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

    python_reason = ("its formula is a Python function made from the text at build time "
                     "(blockflow.expr), not a module-level kernel")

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
