"""Sources: constant, step, profile, sine, ramp, chirp, pulse, noise, clock, from_file.
Their outputs carry the clock time t.

All but constant count time τ from their first tick (t = 0 on the simulated clock; the wall
clock's t is monotonic time; `elapsed` over the clock state [started, t_0]) and restart on the
`reset` action (noise: its seed's sequence from the start). Each tick is a kernel
(`blockflow.compiler.contract`), a module-level function of the clock state, t and the
block's constants; the waveforms' maths are kernels of τ (seconds, or ns for pulse). noise
stays Python: its values are numpy's generator's stream, which numba's is not.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ...block import Block, BlockParams, Output, action
from ...registry import register
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...units import Duration, Hertz, Period, Seconds, to_ns
from .shapes import ScalarOrList, as_value, shape_of
from .tables import CLIP, LINEAR, PREVIOUS, at_or_before, interp1


@kernel
def nothing():
    """A tick that computes nothing (the output holds its value)."""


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
    kernels = {"step": Kernel(nothing, "")}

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


@kernel
def elapsed(clock, t):
    """τ = t − t_0 [ns], t_0 the first tick's t since the start or the last reset
    (clock = [started, t_0], ints, changed in place)."""
    if clock[0] == 0:
        clock[0] = 1
        clock[1] = t
    return t - clock[1]


class _Timed(Block):
    """A source of τ = time since its first tick (or the last reset): the kernels take its
    clock state `_clock` and t (`elapsed`)."""

    def setup(self):
        self._clock = [0, 0]

    @action
    def reset(self):
        """Restart: the next tick is τ = 0."""
        self._clock[0] = 0


@kernel
def step_value(clock, t, time, before, after):
    """before for τ < time, after from then on (scalars; τ and time in ns)."""
    return before if elapsed(clock, t) < time else after


@kernel
def step_vector(clock, t, time, before, after, y):
    """`step_value` for vectors, into y."""
    y[:] = before if elapsed(clock, t) < time else after


@register("step")
class Step(_Timed):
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
        if self.y.shape == ():
            self.y.value = self._before
            self.kernels = {"step": Kernel(step_value, "_clock, t, _time_ns, _before, _after "
                                                       "-> y")}
        else:
            self.y.value[...] = self._before
            self.kernels = {"step": Kernel(step_vector, "_clock, t, _time_ns, _before, _after, "
                                                        "y")}
        super().setup()


@kernel
def profile_time(clock, t, times, repeat, period):
    """τ [ns], replayed with `period` from times[0] on when `repeat`."""
    tau = elapsed(clock, t)
    if repeat and tau >= times[0]:
        tau = times[0] + (tau - times[0]) % period
    return tau


@kernel
def profile_value(clock, t, times, repeat, period, rows, slopes):
    """The profile at τ: rows[i] + slopes[i] (τ − times[i]) in segment i, the end values
    outside (scalars: rows and slopes a value per time; slopes per ns)."""
    tau = profile_time(clock, t, times, repeat, period)
    i = at_or_before(times, tau)
    last = len(times) - 1
    if i < 0:
        return rows[0]
    if i >= last:
        return rows[last]
    return rows[i] + slopes[i] * (tau - times[i])


@kernel
def profile_vector(clock, t, times, repeat, period, rows, slopes, y):
    """`profile_value` for channels, into y (rows and slopes a row of channels per time)."""
    tau = profile_time(clock, t, times, repeat, period)
    i = at_or_before(times, tau)
    last = len(times) - 1
    if i < 0:
        y[:] = rows[0]
    elif i >= last:
        y[:] = rows[last]
    else:
        np.multiply(slopes[i], tau - times[i], y)
        np.add(y, rows[i], y)


@register("profile")
class Profile(_Timed):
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
        self._period = times[-1] - times[0]
        self._repeat = self.p.repeat
        vector = isinstance(self.p.values[0], list)
        table = np.array(self.p.values, dtype=float)
        table = table.T if vector else table[:, None]          # (n_times, n_channels)
        spans = np.diff(np.array(times, dtype=float))
        slopes = np.zeros((len(times) - 1, table.shape[1]))
        moving = spans > 0
        slopes[moving] = np.diff(table, axis=0)[moving] / spans[moving, None]   # per ns
        if len(times) == 1:
            slopes = np.zeros((1, table.shape[1]))            # unread: an array of one row
        args = "_clock, t, _times, _repeat, _period, _rows, _slopes"
        if vector:
            self._rows, self._slopes = table, slopes
            self.kernels = {"step": Kernel(profile_vector, f"{args}, y")}
        else:
            self._rows, self._slopes = table[:, 0].tolist(), slopes[:, 0].tolist()
            self.kernels = {"step": Kernel(profile_value, f"{args} -> y")}
        super().setup()


# ---- waveforms ------------------------------------------------------------------------

@kernel
def sine_value(amplitude, omega, phase, offset, tau):
    """y = offset + amplitude · sin(ω τ + phase)."""
    return offset + amplitude * math.sin(omega * tau + phase)


@kernel
def sine_tick(clock, t, amplitude, omega, phase, offset):
    """`sine_value` at τ = `elapsed` [s]."""
    return sine_value(amplitude, omega, phase, offset, elapsed(clock, t) * 1e-9)


@register("sine")
class Sine(_Timed):
    """y = offset + amplitude · sin(2π f τ + phase), τ = time since the first tick [s]."""

    class Params(BlockParams):
        amplitude: float = Field(1.0, description="amplitude")
        frequency: Hertz = Field(gt=0.0, description="frequency [Hz]")
        phase: float = Field(0.0, description="phase at τ = 0 [rad]")
        offset: float = Field(0.0, description="added constant")

    y = Output((), doc="the sine")
    kernels = {"step": Kernel(sine_tick, "_clock, t, p.amplitude, _omega, p.phase, p.offset "
                                         "-> y")}

    def setup(self):
        self._omega = 2.0 * math.pi * self.p.frequency
        super().setup()


@kernel
def ramp_value(slope, start, initial, tau):
    """y = initial for τ < start, initial + slope (τ − start) from then on."""
    return initial if tau < start else initial + slope * (tau - start)


@kernel
def ramp_tick(clock, t, slope, start, initial):
    """`ramp_value` at τ = `elapsed` [s]."""
    return ramp_value(slope, start, initial, elapsed(clock, t) * 1e-9)


@register("ramp")
class Ramp(_Timed):
    """y = initial + slope · max(0, τ − start), τ = time since the first tick [s]."""

    class Params(BlockParams):
        slope: float = Field(1.0, description="rate of rise [per s]")
        start: Duration = Field(0.0, ge=0.0, description="time the ramp starts [s]")
        initial: float = Field(0.0, description="value before the start")

    y = Output((), doc="the ramp")
    kernels = {"step": Kernel(ramp_tick, "_clock, t, p.slope, p.start, p.initial -> y")}


@kernel
def chirp_value(f0, f1, t1, logarithmic, amplitude, offset, phase, tau):
    """y = offset + amplitude · cos(φ(τ) + phase), the instantaneous frequency going from f0
    at τ = 0 to f1 at τ = t1 (and on): linear φ = 2π (f0 τ + (f1 − f0) τ² / (2 t1));
    logarithmic φ = 2π f0 t1 ((f1/f0)^(τ/t1) − 1) / ln(f1/f0) (scipy.signal.chirp's).
    Far past the sweep both paths give what the compiled maths does: a power too large is
    inf, the cosine of ±inf nan (Python's math raises for both)."""
    if logarithmic and f0 != f1:
        beta = t1 / math.log(f1 / f0)
        try:
            growth = math.pow(f1 / f0, tau / t1)
        except Exception:
            growth = math.inf
        angle = 2.0 * math.pi * beta * f0 * (growth - 1.0)
    else:
        angle = 2.0 * math.pi * (f0 * tau + 0.5 * (f1 - f0) / t1 * tau * tau)
    try:
        wave = math.cos(angle + phase)
    except Exception:
        wave = math.nan
    return offset + amplitude * wave


@kernel
def chirp_tick(clock, t, f0, f1, t1, logarithmic, amplitude, offset, phase):
    """`chirp_value` at τ = `elapsed` [s]."""
    return chirp_value(f0, f1, t1, logarithmic, amplitude, offset, phase,
                       elapsed(clock, t) * 1e-9)


@register("chirp")
class Chirp(_Timed):
    """A swept sine, y = offset + amplitude · cos(φ(τ) + phase), from f0 at τ = 0 to f1 at
    τ = duration, linear or logarithmic in frequency (scipy.signal.chirp's φ; it sweeps on
    after the duration)."""

    class Params(BlockParams):
        f0: Hertz = Field(gt=0.0, description="frequency at τ = 0 [Hz]")
        f1: Hertz = Field(gt=0.0, description="frequency at τ = duration [Hz]")
        duration: Duration = Field(gt=0.0, description="the sweep's duration [s]")
        sweep: Literal["linear", "logarithmic"] = Field("linear", description="linear or "
                                                        "logarithmic in frequency")
        amplitude: float = Field(1.0, description="amplitude")
        offset: float = Field(0.0, description="added constant")
        phase: float = Field(0.0, description="phase [rad] (0: a cosine)")

    y = Output((), doc="the swept sine")
    kernels = {"step": Kernel(chirp_tick, "_clock, t, p.f0, p.f1, p.duration, _logarithmic, "
                                          "p.amplitude, p.offset, p.phase -> y")}

    def setup(self):
        self._logarithmic = self.p.sweep == "logarithmic"
        super().setup()


@kernel
def pulse_value(period, width, delay, low, high, tau):
    """high while (τ − delay) mod period < width (τ >= delay), else low; times in ns."""
    if tau < delay:
        return low
    return high if (tau - delay) % period < width else low


@kernel
def pulse_tick(clock, t, period, width, delay, low, high):
    """`pulse_value` at τ = `elapsed` [ns]."""
    return pulse_value(period, width, delay, low, high, elapsed(clock, t))


@register("pulse")
class Pulse(_Timed):
    """A pulse train (a square wave at duty 0.5): y = high for the first duty · period of
    every period from `delay` on, else low; τ in integer ns (no drift over long runs)."""

    class Params(BlockParams):
        period: Period = Field(gt=0.0, description="period [s] (or a frequency, 2Hz)")
        duty: float = Field(0.5, gt=0.0, lt=1.0, description="fraction of the period at high")
        delay: Duration = Field(0.0, ge=0.0, description="time of the first rising edge [s]")
        low: float = Field(0.0, description="value between pulses")
        high: float = Field(1.0, description="value during a pulse")

    y = Output((), doc="the pulse train")
    kernels = {"step": Kernel(pulse_tick, "_clock, t, _period, _width, _delay, p.low, p.high "
                                          "-> y")}

    def setup(self):
        p = self.p
        self._period = to_ns(p.period)
        self._width = int(round(self._period * p.duty))
        self._delay = to_ns(p.delay)
        super().setup()


@kernel
def clock_value(clock, t):
    """τ = `elapsed` [s]."""
    return elapsed(clock, t) * 1e-9


@register("clock")
class Clock(_Timed):
    """y = τ, the time since the first tick (or the last reset) [s]."""

    y = Output((), doc="time since the first tick", unit="s")
    kernels = {"step": Kernel(clock_value, "_clock, t -> y")}


# ---- noise ------------------------------------------------------------------------------

BATCH = 1024
"""Noise draws taken from the generator at once (a whole batch costs what ~3 single draws do)."""


@register("noise")
class Noise(Block):
    """Gaussian noise, seeded: y_k = mean + σ z_k, z_k the standard normal draws of
    numpy.random.default_rng(seed) in order. White: σ = `std`. Band-limited white noise of
    power spectral density P (`power`, as Simulink's): σ = √(P / dt), flat up to the Nyquist
    frequency of the domain. `shape` gives vector noise (independent elements). Reset
    restarts the seed's sequence."""

    class Params(BlockParams):
        seed: int = Field(0, ge=0, description="the generator's seed (a run repeats with it)")
        mean: float = Field(0.0, description="mean")
        std: float | None = Field(None, ge=0.0, description="white: standard deviation")
        power: float | None = Field(None, ge=0.0, description="band-limited: power spectral "
                                    "density [unit²/Hz]; σ = √(power / dt)")
        shape: int | None = Field(None, ge=1, description="vector noise of this many elements")

        @model_validator(mode="after")
        def _one_of(self):
            if (self.std is None) == (self.power is None):
                raise ValueError("give std (white) or power (band-limited), one of them")
            return self

    y = Output(lambda p: () if p.shape is None else (p.shape,), doc="the noise")
    kernels = {}
    python_reason = ("its draws are numpy's default_rng(seed) stream (PCG64), which numba's "
                     "generator does not give: compiled, a seed would give other noise")

    def setup(self):
        p = self.p
        self.sigma = p.std if p.std is not None else math.sqrt(p.power / self.dt)
        self._shape = () if p.shape is None else (p.shape,)
        if self._shape:
            self._out = self.y.value
        self.reset()

    @action
    def reset(self):
        """The seed's sequence from its start."""
        self._rng = np.random.default_rng(self.p.seed)
        self._next = BATCH

    def _draw(self):
        if self._next == BATCH:
            z = self._rng.standard_normal((BATCH, *self._shape))
            self._batch = self.p.mean + self.sigma * z
            self._values = self._batch.tolist() if not self._shape else self._batch
            self._next = 0
        value = self._values[self._next]
        self._next += 1
        return value

    def step(self, t):
        self.y.value = self._draw()

    def step_array(self, t):
        self._out[:] = self._draw()


# ---- from_file --------------------------------------------------------------------------

def read_csv(path: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """A CSV with a header `t,<name>,...` (t in seconds, non-decreasing): (names, times,
    values: one row per time)."""
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    if not rows or not rows[0] or rows[0][0].strip() != "t":
        raise ValueError(f"{path}: the first line must be a header 't,<name>,...'")
    names = [name.strip() for name in rows[0][1:]]
    if not names:
        raise ValueError(f"{path}: the header names no signal after 't'")
    body = [row for row in rows[1:] if row]
    for number, row in enumerate(body, start=2):
        if len(row) != len(names) + 1:
            raise ValueError(f"{path}: line {number}: every row must have {len(names) + 1} "
                             f"numbers, got {len(row)}")
    try:
        data = np.array([[float(v) for v in row] for row in body], dtype=float)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    if data.ndim != 2 or data.shape[0] == 0 or data.shape[1] != len(names) + 1:
        raise ValueError(f"{path}: every row must have {len(names) + 1} numbers")
    return names, data[:, 0], data[:, 1:]


READERS: dict[str, Callable[[str], tuple[list[str], np.ndarray, np.ndarray]]] = {
    ".csv": read_csv}
"""File suffix → reader (path → names, times [s], values a row per time). The extension
point for recordings: a reader of the recording format registers its suffix here."""

_read_cache: dict = {}


def read_signals(path: str):
    """The file's (names, times, values) by its reader, read once per path and mtime."""
    suffix = os.path.splitext(path)[1].lower()
    reader = READERS.get(suffix)
    if reader is None:
        raise ValueError(f"{path}: no reader for '{suffix}' files (known: "
                         f"{', '.join(sorted(READERS))})")
    if not os.path.isfile(path):
        raise ValueError(f"file not found: {path}")
    key = (path, os.path.getmtime(path))
    if key not in _read_cache:
        names, times, values = reader(path)
        if np.any(np.diff(times) < 0) or not np.all(np.isfinite(times)):
            raise ValueError(f"{path}: the times must be finite and non-decreasing")
        _read_cache[key] = names, times, values
    return _read_cache[key]


def _columns(p) -> list[int]:
    names = read_signals(p.file)[0]
    if p.columns is None:
        return list(range(len(names)))
    missing = [c for c in p.columns if c not in names]
    if missing:
        raise ValueError(f"{p.file} has no column {', '.join(map(repr, missing))} "
                         f"(it has {', '.join(names)})")
    return [names.index(c) for c in p.columns]


@kernel
def replay_time(clock, t, times, repeat, span):
    """τ [ns, a float], replayed with the period `span` [ns] from times[0] on when `repeat`
    (the rows' times in whole ns: the phase is exact, a tick on a row's time reads that row)."""
    tau = float(elapsed(clock, t))
    if repeat and tau > times[0]:
        tau = times[0] + (tau - times[0]) % span
    return tau


@kernel
def replay_value(clock, t, times, table, n, repeat, span, mode):
    """One column (n = 1) of the file's rows at τ (`interp1`, the end values outside)."""
    return interp1(times, table, 1, 0, replay_time(clock, t, times, repeat, span), mode, CLIP)


@kernel
def replay_vector(clock, t, times, table, n, repeat, span, mode, y):
    """The n columns of the file's rows at τ, into y."""
    tau = replay_time(clock, t, times, repeat, span)
    for i in range(n):
        y[i] = interp1(times, table, n, i, tau, mode, CLIP)


@register("from_file")
class FromFile(_Timed):
    """A recorded signal replayed: y(τ) interpolated in the file's (t, values) rows, τ = time
    since the first tick (the rows' times taken to the ns); linear between rows or the
    previous row's value; before the first and after the last row the end values. One
    column: a scalar, several: a vector.

    Formats by suffix (`READERS`): CSV with a header `t,<name>,...` now; a relative path is
    relative to the working directory (write `${file_dir}/data.csv` for the graph's folder).
    """

    class Params(BlockParams):
        file: str = Field(description="the file (CSV with a header 't,<name>,...')")
        columns: list[str] | None = Field(None, min_length=1, description="the columns to "
                                          "play, in this order (omitted: all)")
        interpolation: Literal["linear", "previous"] = Field("linear", description="between "
                                                             "rows: linear or hold")
        repeat: bool = Field(False, description="replay with the period of the file's span")

    @classmethod
    def ports(cls, params):
        from ...block import PortSpec
        n = len(_columns(params))
        return [], [PortSpec("y", () if n == 1 else (n,), doc="the file's signals")]

    def setup(self):
        p = self.p
        _, times, values = read_signals(p.file)
        columns = _columns(p)
        self._times = [float(to_ns(s)) for s in times.tolist()]      # ns
        self._table = values[:, columns].ravel().tolist()
        self._n = len(columns)
        self._span = self._times[-1] - self._times[0]
        if p.repeat and self._span <= 0:
            raise ValueError(f"{p.file}: repeat needs rows spanning a time")
        self._repeat = p.repeat
        self._mode = LINEAR if p.interpolation == "linear" else PREVIOUS
        args = "_clock, t, _times, _table, _n, _repeat, _span, _mode"
        self.kernels = {"step": Kernel(replay_value, f"{args} -> y") if self._n == 1 else
                        Kernel(replay_vector, f"{args}, y")}
        super().setup()
