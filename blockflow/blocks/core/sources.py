"""Sources: constant, step, piecewise-linear profile. Their outputs carry the clock time t.

Step and profile count time from their first tick (t = 0 on the simulated clock; the wall
clock's t is monotonic time) and restart on the `reset` action.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np
from pydantic import Field, model_validator

from ...block import Block, BlockParams, Output, action
from ...registry import register
from ...units import Seconds, to_ns
from .shapes import ScalarOrList, as_value, shape_of


@register("constant")
class Constant(Block):
    """y = value (a scalar, a vector or a matrix), stamped with the clock time t."""

    class Params(BlockParams):
        value: float | list[float] | list[list[float]] = Field(
            0.0, description="the output: a number, a list (vector) or a list of lists (matrix)")
        tunable = ("value",)      # of the same shape (blockflow.tune keeps the ports)

        @model_validator(mode="after")
        def _rectangular(self):
            if isinstance(self.value, list) and self.value and isinstance(self.value[0], list):
                if len({len(row) for row in self.value}) != 1:
                    raise ValueError("value: the rows of a matrix must have one length")
            return self

    y = Output(lambda p: shape_of(p.value), doc="the constant value")

    def setup(self):
        self.y.value = as_value(self.p.value)

    def retune(self, changed):
        """A new value of the same shape, written into the output's array (readers keep it)."""
        value = as_value(self.p.value)
        if isinstance(value, np.ndarray):
            self.y.value[...] = value
        else:
            self.y.value = value

    def step(self, t):
        """Nothing to compute: the value is set once, the framework stamps it with t."""


def _broadcast_pair(a, b, names: str):
    """Two scalar-or-list params with one shape (a scalar is repeated to the other's length)."""
    a, b = as_value(a), as_value(b)
    if isinstance(a, float) and isinstance(b, np.ndarray):
        a = np.full(b.shape, a)
    elif isinstance(b, float) and isinstance(a, np.ndarray):
        b = np.full(a.shape, b)
    elif isinstance(a, np.ndarray) and a.shape != b.shape:
        raise ValueError(f"{names}: lists of different lengths ({a.size} and {b.size})")
    return a, b


@register("step")
class Step(Block):
    """y = before for τ < time, after for τ >= time (scalars or vectors); τ = time since the
    first tick (or the last reset)."""

    class Params(BlockParams):
        time: Seconds = Field(1.0, description="step time [s] (units allowed: 500ms)")
        before: ScalarOrList = Field(0.0, description="value before the step")
        after: ScalarOrList = Field(1.0, description="value from the step time on")

        @model_validator(mode="after")
        def _same_shape(self):
            _broadcast_pair(self.before, self.after, "before/after")
            return self

    y = Output(lambda p: shape_of(_broadcast_pair(p.before, p.after, "")[0]))

    def setup(self):
        self._time_ns = to_ns(self.p.time)
        self._before, self._after = _broadcast_pair(self.p.before, self.p.after, "")
        self.y.value = self._before
        self.reset()

    @action
    def reset(self):
        """Restart: the next tick is τ = 0."""
        self._origin = None

    def step(self, t):
        if self._origin is None:
            self._origin = t
        self.y.value = self._before if t - self._origin < self._time_ns else self._after


@register("profile")
class Profile(Block):
    """A signal builder: linear interpolation between (times[i], values[i]).

    y(τ) = v_i + (v_{i+1} - v_i) (τ - t_i) / (t_{i+1} - t_i) for t_i <= τ < t_{i+1}, τ = time
    since the first tick (or the last reset);
    the first value before times[0], the last one after times[-1]. A repeated time makes a
    jump (the later value holds from that time). `repeat: true` replays the profile with
    period times[-1] - times[0]. `values` is one list (scalar output) or one list per
    channel (vector output with one element per channel).
    """

    class Params(BlockParams):
        times: list[Seconds] = Field(description="breakpoint times [s], non-decreasing "
                                     "(units allowed: 250ms)", min_length=1)
        values: list[float] | list[list[float]] = Field(
            description="values at the breakpoints: a list, or a list per channel")
        repeat: bool = Field(False, description="replay with period times[-1] - times[0]")

        @model_validator(mode="after")
        def _consistent(self):
            n = len(self.times)
            if any(b < a for a, b in zip(self.times, self.times[1:])):
                raise ValueError(f"times must be non-decreasing, got {self.times}")
            channels = self.values if self.values and isinstance(self.values[0], list) \
                else [self.values]
            if not channels:
                raise ValueError("values: give at least one channel")
            for c, row in enumerate(channels):
                if len(row) != n:
                    where = f"channel {c} of values" if channels is self.values else "values"
                    raise ValueError(f"{where} has {len(row)} entries but times has {n}")
            if self.repeat and self.times[-1] <= self.times[0]:
                raise ValueError("repeat needs times[-1] > times[0] (the period)")
            return self

    y = Output(lambda p: (len(p.values),) if isinstance(p.values[0], list) else ())

    def setup(self):
        times = [to_ns(s) for s in self.p.times]
        self._times = times
        self._t0 = times[0]
        self._period = times[-1] - times[0]
        self._last = len(times) - 1
        vector = isinstance(self.p.values[0], list)
        table = np.array(self.p.values, dtype=float)
        table = table.T if vector else table[:, None]          # (n_times, n_channels)
        spans = np.diff(np.array(times, dtype=float))
        slopes = np.zeros((len(times) - 1, table.shape[1]))
        moving = spans > 0
        slopes[moving] = np.diff(table, axis=0)[moving] / spans[moving, None]   # per ns
        if vector:
            self._rows = list(table)
            self._slopes = list(slopes)
            self._out = self.y.value
        else:
            self._rows = table[:, 0].tolist()
            self._slopes = slopes[:, 0].tolist()
        self.reset()

    @action
    def reset(self):
        """Restart the profile: the next tick is τ = 0."""
        self._origin = None

    def _segment(self, t):
        """(index of the segment's start, ns since it) — index -1: before, last: after."""
        if self._origin is None:
            self._origin = t
        t -= self._origin
        if self.p.repeat and t >= self._t0:
            t = self._t0 + (t - self._t0) % self._period
        i = bisect_right(self._times, t) - 1
        return i, (t - self._times[i] if 0 <= i else 0)

    def step(self, t):
        i, since = self._segment(t)
        if i < 0:
            self.y.value = self._rows[0]
        elif i >= self._last:
            self.y.value = self._rows[self._last]
        else:
            self.y.value = self._rows[i] + self._slopes[i] * since

    def step_array(self, t):
        i, since = self._segment(t)
        out = self._out
        if i < 0:
            out[:] = self._rows[0]
        elif i >= self._last:
            out[:] = self._rows[self._last]
        else:
            np.multiply(self._slopes[i], since, out)
            np.add(out, self._rows[i], out)
