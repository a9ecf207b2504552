"""Durations and frequencies with units: `2.5ms`, `1 ms`, `400Hz`, `5s`, or plain seconds.

A bare number is read as seconds (a `Hertz` field's as hertz). Every value must be finite and at most a year
(`MAX_SECONDS`): a period or timeout of 1e300 s is a typo, and would overflow the
nanosecond clock. A `Period` may be written as a frequency (`400Hz` stands for 2.5 ms);
a `Duration` (a run length, a timeout, a time of an event) may not: `1kHz` is refused there.
The clocks tick in whole nanoseconds: a `Period` written as a time is refused where rounding
it to them would change it by more than a millionth (`1.5ns` is not 2 ns; `0.1333333333`,
as a sweep's `a:b:n` makes it, is 133333333 ns); one written as a frequency is the nearest
(`300Hz`: 3333333 ns). Other times are float seconds (a trajectory's breakpoints), rounded
to the clock where a tick counts them.
"""

from __future__ import annotations

import math
import re
from typing import Annotated

from pydantic import BeforeValidator

_UNITS_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9, "min": 60.0}
_PATTERN = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-zA-Zµ]*)\s*$")

MAX_SECONDS = 366 * 86400.0
"""The longest duration or period accepted (a year): longer ones are typos."""


def _checked(seconds: float, value) -> float:
    if not math.isfinite(seconds):
        raise ValueError(f"a duration must be finite, got {value!r}")
    if abs(seconds) > MAX_SECONDS:
        given = f"{value!r} is {seconds:g} s," if isinstance(value, str) else f"{seconds:g} s is"
        raise ValueError(f"{given} more than a year (the longest accepted)")
    return seconds


ROUNDING = 1e-6
"""The most a time may change (relative) when the clock rounds it to whole nanoseconds."""


def _whole_ns(seconds: float, value) -> float:
    """`seconds`, unless rounding it to whole nanoseconds (as the clocks count) changes it by
    more than `ROUNDING`: then a ValueError (`1.5ns` would be 2 ns)."""
    ns = seconds * 1e9
    if abs(ns - round(ns)) > abs(ns) * ROUNDING:
        raise ValueError(f"{value!r} is {ns:.12g} ns: a period is whole nanoseconds (the "
                         f"clock counts ns; the nearest: {round(ns)}ns)")
    return seconds


def parse_seconds(value, *, frequency: bool = True, whole_ns: bool = False) -> float:
    """A duration in seconds from a number (seconds) or a string with a unit.

    With `frequency`, a frequency (`400Hz`, `1kHz`) stands for its period; without, it is
    refused (a run length of `1kHz` is a mistake, not 1 ms). With `whole_ns` a time (not a
    frequency) must be whole nanoseconds within `ROUNDING`.
    """
    check = _whole_ns if whole_ns else lambda seconds, _: seconds
    example = "'2.5ms' or '400Hz'" if frequency else "'2.5ms' or '10s'"
    if isinstance(value, bool):
        raise ValueError(f"expected a duration such as {example}, got {value!r}")
    if isinstance(value, int):
        if abs(value) > MAX_SECONDS:
            raise ValueError(f"{value!r} s is more than a year (the longest accepted)")
        return float(value)
    if isinstance(value, float):
        return check(_checked(value, value), value)
    if not isinstance(value, str):
        raise ValueError(f"expected a duration such as {example}, got {value!r}")
    match = _PATTERN.match(value)
    if not match:
        raise ValueError(f"expected a duration such as {example}, got {value!r}")
    number, unit = float(match.group(1)), match.group(2)
    if unit in ("", *_UNITS_S):
        return check(_checked(number * _UNITS_S.get(unit, 1.0), value), value)
    if unit.lower() in ("hz", "khz"):
        if not frequency:
            raise ValueError(f"{value!r} is a frequency; a duration is meant here "
                             f"(write it with s, ms, us, ns or min, e.g. '1ms')")
        if number <= 0:
            raise ValueError(f"frequency must be positive, got {value!r}")
        return _checked(1.0 / (number * (1000.0 if unit.lower() == "khz" else 1.0)), value)
    units = "s, ms, us, ns, min, Hz or kHz" if frequency else "s, ms, us, ns or min"
    raise ValueError(f"unknown unit {unit!r} in {value!r} (use {units})")


def parse_period(value) -> float:
    """A period in seconds (`parse_seconds`, a time in whole nanoseconds)."""
    return parse_seconds(value, whole_ns=True)


def parse_duration(value) -> float:
    """A duration in seconds (`parse_seconds` without frequencies)."""
    return parse_seconds(value, frequency=False)


def format_seconds(seconds: float) -> str:
    """A period or duration as read, for messages: `2.5 ms`, `170 ms`, `1000 s` (so a bare
    `period: 1000`, which is seconds, shows as such)."""
    if abs(seconds) < 1.0:
        return f"{seconds * 1e3:g} ms"
    return f"{seconds:g} s"


def to_ns(seconds: float) -> int:
    return int(round(seconds * 1e9))


Period = Annotated[float, BeforeValidator(parse_period)]
"""A pydantic field type: a period in seconds, written with or without a unit (whole
nanoseconds), or as a frequency (`400Hz`)."""

Duration = Annotated[float, BeforeValidator(parse_duration)]
"""A pydantic field type: a duration in seconds, written with or without a unit; a
frequency is refused."""

Seconds = Duration
"""A duration (the older name of `Duration`)."""


def parse_hertz(value):
    """A frequency in Hz from a number (Hz) or a string `10Hz`, `1.5 kHz`. Anything else is
    handed on as it is (the field's own checks say what is wrong with it), except a duration,
    which is refused by name (`100ms` where a frequency is meant)."""
    if not isinstance(value, str):
        return value
    match = _PATTERN.match(value)
    if not match:
        return value
    number, unit = float(match.group(1)), match.group(2)
    if unit.lower() == "hz":
        return number
    if unit.lower() == "khz":
        return number * 1000.0
    if unit in _UNITS_S:
        raise ValueError(f"{value!r} is a duration; a frequency is meant here (write it with Hz "
                         f"or kHz, e.g. '10Hz')")
    if unit:
        raise ValueError(f"unknown unit {unit!r} in {value!r} (use Hz or kHz)")
    return value


Hertz = Annotated[float, BeforeValidator(parse_hertz)]
"""A pydantic field type: a frequency in Hz, written with or without a unit (`10Hz`, `1kHz`)."""
