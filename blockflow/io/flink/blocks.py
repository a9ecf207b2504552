"""The OmniMoBot's FPGA I/O as blocks: PWM, encoder counters, digital in/out, analog in.

Every block names its fLink device (`/dev/flink0` on the robot; a register image file from
`blockflow.sim.flink_emulator` elsewhere) and finds its subdevice by `unique_id`, or else as
the `index`-th subdevice of its function. `setup()` only checks the params; the device is
opened in `start()` (so `blockflow validate` never touches hardware) and released in
`close()`.
Sources stamp their outputs with the tick time t at which they read the hardware.

Channel assignments are the emulator's and the defaults here; the thesis does not list the
real FPGA's channels, so check them on the robot (Appendix D: two PWM channels per motor,
A positive and B negative direction).
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field, model_validator

from ...blocks.omnimobot import robot
from ...block import Block, BlockParams, Input, Output, PortSpec
from ...registry import register
from ...units import Hertz
from . import device as flink
from .device import FlinkError, Function


class FlinkParams(BlockParams):
    """Which fLink device and subdevice a block uses."""

    device: str = Field("/dev/flink0", description="fLink device file; a regular file is an "
                                                   "emulated register image")
    unique_id: int | None = Field(None, ge=0, description="select the subdevice by its unique "
                                                          "id (else by function and index)")
    index: int = Field(0, ge=0, description="use the index-th subdevice of the block's "
                                            "function (when no unique_id is given)")


class FlinkBlock(Block):
    """Base of the fLink blocks: opens the subdevice in start(), releases it in close()."""

    function: ClassVar[int]
    _sub: flink.Subdevice | None = None

    def channels_used(self) -> list[int]:
        raise NotImplementedError

    def start(self) -> None:
        self._gone = None
        try:
            self._sub = flink.open_subdevice(self.p.device, self.function, self.p.unique_id,
                                             self.p.index, self.channels_used())
            self.begin()
        except FlinkError as error:
            sub, self._sub = self._sub, None
            if sub is not None:
                sub.close()
            raise FlinkError(f"block '{self.name}': {error}") from None

    _gone: str | None = None
    _safety = None

    def attach_safety(self, safety) -> None:
        """The safety system hands itself over when it is built: a device that goes away is
        reported to it (`report("device", …)`) instead of ending the run."""
        self._safety = safety

    def step(self, t):
        """The block's register access (`io`), after checking that the device file is still
        there. A device gone or short (a failed or short access, the file deleted) is a
        fault of cause `device` once; the outputs go to 0 and the block does no more I/O.
        Without a safety system the FlinkError ends the run."""
        if self._gone is not None:
            return
        try:
            self._sub.check()
            self.io(t)
        except FlinkError as error:
            self._lose(str(error))

    def _lose(self, reason: str) -> None:
        self._gone = reason
        for signal in self.output_signals:
            if signal.shape == ():
                signal.value = 0.0
            else:
                signal.value[...] = 0.0
        if self._safety is None:
            raise FlinkError(f"block '{self.name}': {reason}")
        self._safety.report("device", f"block '{self.name}': {reason}")

    def io(self, t) -> None:
        """One tick's register access."""

    def begin(self) -> None:
        """Configure the opened subdevice (called by start)."""

    def end(self) -> None:
        """Put the hardware in its safe state before closing (called by close)."""

    def close(self) -> None:
        sub = self._sub
        if sub is None:
            return
        try:
            self.end()
        finally:
            self._sub = None
            sub.close()


def _no_duplicates(values, what: str) -> None:
    seen = set()
    for value in values:
        if value in seen:
            raise ValueError(f"{what}: channel {value} given twice")
        seen.add(value)


# ---- PWM ---------------------------------------------------------------------------------
@register("flink_pwm")
class FlinkPwm(FlinkBlock):
    """Duty cycles → fLink PWM high times: high time = round(D · period) base clock ticks,
    period = round(base clock / frequency) (4-1, 4.3.1.3).

    Motor k's positive direction goes to channel `channels_a[k]`, its negative direction to
    `channels_b[k]`. Each D is held in [0, duty_limit] (a negative or NaN D gives 0, one above
    the limit the limit, both counted in `clipped`); a motor with D_a and D_b both above 0
    gets 0 on both (one side of the bridge at a time) and is counted in `conflicts`.
    start() sets the period on every channel of the subdevice and the high time to 0 (unused
    PWM outputs must not float, Appendix D); close() writes high time 0 everywhere.
    """

    function = Function.PWM

    class Params(FlinkParams):
        frequency: Hertz = Field(20_000.0, gt=0, description="PWM frequency [Hz]; at least "
                                 "twice the control rate (Appendix D)")
        duty_limit: float = Field(robot.DUTY_LIMIT, gt=0, le=1,
                                  description="largest duty cycle (4.3.1.3: 0.95)")
        channels_a: list[int] = Field([0, 2, 4, 6, 8, 10], description="PWM channel of each "
                                      "motor's positive direction")
        channels_b: list[int] = Field([1, 3, 5, 7, 9, 11], description="PWM channel of each "
                                      "motor's negative direction")

        @model_validator(mode="after")
        def _check(self):
            if len(self.channels_a) != len(self.channels_b) or not self.channels_a:
                raise ValueError(f"channels_a and channels_b need one channel per motor each "
                                 f"({len(self.channels_a)} and {len(self.channels_b)} given)")
            if min(self.channels_a + self.channels_b) < 0:
                raise ValueError("channels must be >= 0")
            _no_duplicates(self.channels_a + self.channels_b, "channels_a + channels_b")
            return self

    duty_a = Input(lambda p: (len(p.channels_a),), doc="duty cycle, positive direction (0..1)")
    duty_b = Input(lambda p: (len(p.channels_b),), doc="duty cycle, negative direction (0..1)")

    def setup(self):
        control_rate = 1.0 / self.dt
        if self.p.frequency < 2 * control_rate:
            raise ValueError(f"PWM frequency {self.p.frequency:g} Hz is below twice the "
                             f"control rate ({2 * control_rate:g} Hz; Appendix D)")
        self.period = 0
        self.conflicts = 0
        self.clipped = 0
        self._written: list[int] = []

    def channels_used(self):
        return self.p.channels_a + self.p.channels_b

    def begin(self):
        sub = self._sub
        n = sub.info.channels
        base_clock = sub.read(flink.PWM_BASE_CLOCK)
        period = round(base_clock / self.p.frequency)
        if period < 2 or period > 0xFFFFFFFF:
            raise FlinkError(f"PWM base clock {base_clock} Hz cannot make "
                             f"{self.p.frequency:g} Hz (period {period} ticks)")
        self.period = period
        for channel in range(n):
            sub.write(flink.pwm_hightime(channel, n), 0)
            sub.write(flink.pwm_period(channel), period)
        self._a = [flink.pwm_hightime(c, n) for c in self.p.channels_a]
        self._b = [flink.pwm_hightime(c, n) for c in self.p.channels_b]
        self._written = [0] * (2 * len(self._a))

    def _duty(self, d: float) -> float:
        if not d > 0.0:                   # negative or NaN
            if d != 0.0:
                self.clipped += 1
            return 0.0
        if d > self.p.duty_limit:
            self.clipped += 1
            return self.p.duty_limit
        return d

    def io(self, t):
        sub, period, written, duty = self._sub, self.period, self._written, self._duty
        motors = len(self._a)
        for k, (a, b) in enumerate(zip(self.duty_a.value.tolist(), self.duty_b.value.tolist())):
            a, b = duty(a), duty(b)
            if a > 0.0 and b > 0.0:
                self.conflicts += 1
                a = b = 0.0
            high_a, high_b = round(a * period), round(b * period)
            if high_a != written[k]:
                sub.write(self._a[k], high_a)
                written[k] = high_a
            if high_b != written[motors + k]:
                sub.write(self._b[k], high_b)
                written[motors + k] = high_b

    def end(self):
        sub = self._sub
        n = sub.info.channels
        for channel in range(n):
            sub.write(flink.pwm_hightime(channel, n), 0)
        self._written = [0] * len(self._written)

    def summary(self):
        return {"period_ticks": self.period, "conflicts": self.conflicts,
                "clipped": self.clipped}


# ---- counter -----------------------------------------------------------------------------
@register("flink_counter")
class FlinkCounter(FlinkBlock):
    """Encoder counters → cumulative counts, unwrapped.

    The fLink counter registers count up and down and wrap modulo 2^bits. The first reading,
    taken as a signed two's-complement number, starts the output; after that each channel
    adds the wrapped difference ((raw − raw_prev + 2^(bits−1)) mod 2^bits − 2^(bits−1)), so
    a wrap from 2^32 − 1 to 0 is a step of +1, not −(2^32 − 1). Valid while a counter moves
    less than 2^(bits−1) counts per tick.
    """

    function = Function.COUNTER

    class Params(FlinkParams):
        channels: list[int] = Field([0, 1, 2, 3, 4, 5], description="counter channel of "
                                    "each axis (0..2 drive, 3..5 steering)")
        bits: int = Field(32, ge=2, le=32, description="counter width [bits]")

        @model_validator(mode="after")
        def _check(self):
            if not self.channels or min(self.channels) < 0:
                raise ValueError("channels: give one channel >= 0 per axis")
            _no_duplicates(self.channels, "channels")
            return self

    counts = Output(lambda p: (len(p.channels),), doc="cumulative counts", unit="counts")

    def setup(self):
        self._modulus = 1 << self.p.bits
        self._half = 1 << (self.p.bits - 1)
        self._previous: list[int] | None = None
        self._total: list[int] = [0] * len(self.p.channels)

    def channels_used(self):
        return self.p.channels

    def begin(self):
        self._offsets = [flink.counter_count(c) for c in self.p.channels]
        self._previous = None

    def io(self, t):
        read, mask = self._sub.read, self._modulus - 1
        raw = [read(offset) & mask for offset in self._offsets]
        total, half, modulus = self._total, self._half, self._modulus
        if self._previous is None:
            for i, value in enumerate(raw):
                total[i] = value - modulus if value >= half else value
        else:
            for i, (value, before) in enumerate(zip(raw, self._previous)):
                total[i] += (value - before + half) % modulus - half
        self._previous = raw
        self.counts.value[:] = total


# ---- digital I/O -------------------------------------------------------------------------
_RESERVED: set[str] = set()


def _check_names(channels: dict[str, int], invert: list[str]) -> None:
    if not _RESERVED:
        _RESERVED.update(dir(FlinkDigitalIn), dir(FlinkDigitalOut), dir(FlinkBlock))
    for name, channel in channels.items():
        if not name.isidentifier() or name.startswith("_") or name in _RESERVED:
            raise ValueError(f"channels: '{name}' cannot name a port (use a plain name "
                             f"such as estop_ok; not one of the block's own attributes)")
        if channel < 0:
            raise ValueError(f"channels: {name}: channel must be >= 0")
    _no_duplicates(channels.values(), "channels")
    unknown = [name for name in invert if name not in channels]
    if unknown:
        raise ValueError(f"invert: {', '.join(unknown)} not in channels "
                         f"({', '.join(channels)})")


class _DigitalParams(FlinkParams):
    invert: list[str] = Field([], description="channels that are active low")

    @model_validator(mode="after")
    def _check(self):
        _check_names(self.channels, self.invert)
        return self


def _words(sub: flink.Subdevice, channels: dict[str, int], invert: list[str]):
    """Group channels by value word: [(offset, [(name, bit, inverted), ...]), ...]."""
    n = sub.info.channels
    words: dict[int, list] = {}
    for name, channel in channels.items():
        words.setdefault(flink.dio_value(channel, n), []).append(
            (name, flink.dio_bit(channel), name in invert))
    return list(words.items())


def _set_direction(sub: flink.Subdevice, channels, output: bool) -> None:
    by_word: dict[int, int] = {}
    for channel in channels:
        offset = flink.dio_direction(channel)
        by_word[offset] = by_word.get(offset, 0) | flink.dio_bit(channel)
    for offset, mask in by_word.items():
        sub.set_bits(offset, mask, mask if output else 0)


@register("flink_din")
class FlinkDigitalIn(FlinkBlock):
    """Digital inputs → one output per named channel: 1.0 when the pin is high, else 0.0
    (inverted for the names in `invert`). start() makes the channels inputs.

    OmniMoBot (4.3.2): `estop_ok` from the safety circuit, the `approval` button and the
    `emergency_reset` button.
    """

    function = Function.DIGITAL_IO

    class Params(_DigitalParams):
        channels: dict[str, int] = Field({"estop_ok": 0, "approval": 1, "emergency_reset": 2},
                                         description="output name: digital I/O channel")

    @classmethod
    def ports(cls, params):
        return [], [PortSpec(name, (), doc=f"digital input channel {channel} (1.0 = high)")
                    for name, channel in params.channels.items()]

    def channels_used(self):
        return list(self.p.channels.values())

    def begin(self):
        _set_direction(self._sub, self.p.channels.values(), output=False)
        self._reads = [(offset, [(getattr(self, name), bit, inverted) for name, bit, inverted in items])
                       for offset, items in _words(self._sub, self.p.channels, self.p.invert)]

    def io(self, t):
        read = self._sub.read
        for offset, items in self._reads:
            word = read(offset)
            for signal, bit, inverted in items:
                signal.value = 1.0 if (not (word & bit)) == inverted else 0.0


@register("flink_dout")
class FlinkDigitalOut(FlinkBlock):
    """One input per named channel → digital outputs: the pin is high while the input is
    above `threshold` (low for the names in `invert`). start() makes the channels outputs,
    driven low; close() drives them low again (the watchdog stops, the LEDs go out). An
    unconnected input reads 0 (the safety system drives the OmniMoBot's three).

    OmniMoBot (4.3.2): the `watchdog` (toggled by the safety system), `led_emergency` and
    `led_power`.
    """

    function = Function.DIGITAL_IO

    class Params(_DigitalParams):
        channels: dict[str, int] = Field({"watchdog": 3, "led_emergency": 4, "led_power": 5},
                                         description="input name: digital I/O channel")
        threshold: float = Field(0.5, description="an input above this drives the pin active")

    @classmethod
    def ports(cls, params):
        return [PortSpec(name, (), doc=f"digital output channel {channel} (> threshold: on; "
                                       f"unconnected: off)", default=0.0)
                for name, channel in params.channels.items()], []

    def setup(self):
        self.writes = 0

    def channels_used(self):
        return list(self.p.channels.values())

    def begin(self):
        self._groups = []
        for offset, items in _words(self._sub, self.p.channels, self.p.invert):
            mask = 0
            for _, bit, _ in items:
                mask |= bit
            self._groups.append((offset, mask, [(getattr(self, name), bit, inverted)
                                                for name, bit, inverted in items]))
        self._drive_low()
        _set_direction(self._sub, self.p.channels.values(), output=True)

    def _drive_low(self):
        for offset, mask, items in self._groups:
            inverted_bits = sum(bit for _, bit, inverted in items if inverted)
            self._sub.set_bits(offset, mask, inverted_bits)

    def io(self, t):
        sub, threshold = self._sub, self.p.threshold
        for offset, mask, items in self._groups:
            bits = 0
            for signal, bit, inverted in items:
                if (signal.value > threshold) != inverted:
                    bits |= bit
            word = sub.read(offset)
            if (word & mask) != bits:
                sub.write(offset, (word & ~mask) | bits)
                self.writes += 1

    def end(self):
        self._drive_low()

    def summary(self):
        return {"writes": self.writes}


# ---- analog in ---------------------------------------------------------------------------
@register("flink_ain")
class FlinkAnalogIn(FlinkBlock):
    """Analog inputs → raw ADC counts per channel.

    start() checks the subdevice's resolution register against `resolution` (4096 steps for
    the 12-bit ADC128S102 of the Hall board). A reading outside 0..resolution−1 is clipped
    and counted in `out_of_range`.
    """

    function = Function.ANALOG_INPUT

    class Params(FlinkParams):
        channels: list[int] = Field([0, 1, 2, 3, 4, 5, 6, 7], description="ADC channels read")
        resolution: int | None = Field(4096, gt=1, description="expected resolution [steps] "
                                       "(ADC128S102: 12 bit = 4096); null: accept any")

        @model_validator(mode="after")
        def _check(self):
            if not self.channels or min(self.channels) < 0:
                raise ValueError("channels: give at least one channel >= 0")
            _no_duplicates(self.channels, "channels")
            return self

    counts = Output(lambda p: (len(p.channels),), doc="ADC readings", unit="counts")

    def setup(self):
        self.out_of_range = 0
        self._top = 0

    def channels_used(self):
        return list(self.p.channels)

    def begin(self):
        resolution = self._sub.read(flink.AIN_RESOLUTION)
        if self.p.resolution is not None and resolution != self.p.resolution:
            raise FlinkError(f"analog input subdevice #{self._sub.info.id} has resolution "
                             f"{resolution}, expected {self.p.resolution}")
        self._top = resolution - 1
        self._offsets = [flink.ain_value(c) for c in self.p.channels]

    def io(self, t):
        read, top, values = self._sub.read, self._top, self.counts.value
        for i, offset in enumerate(self._offsets):
            value = read(offset)
            if value > top:
                self.out_of_range += 1
                value = top
            values[i] = value

    def summary(self):
        return {"out_of_range": self.out_of_range}


@register("hall_adc")
class HallAdc(FlinkAnalogIn):
    """The Hall sensor board's ADC128S102 (Appendix D IV): sensors S1..S4 on IN0..IN3 →
    `counts` (4), raw 12-bit readings for `hall_calibration` (0-6)."""

    class Params(FlinkAnalogIn.Params):
        channels: list[int] = Field([0, 1, 2, 3], min_length=4, max_length=4,
                                    description="ADC channels of S1..S4")
