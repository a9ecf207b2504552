"""Trajectory generator (3.1.1, Fig. 36): velocity profiles integrated to the tip setpoint.

Three piecewise-linear profiles (the thesis's three "Signal Builder" blocks): the tip's
velocity in x and y of {G} and the robot's rotation rate. The setpoint is the profiles'
exact integral, so it ramps instead of jumping (a stiff control must not get setpoint steps).
"""

from __future__ import annotations

from bisect import bisect_right

from pydantic import Field, model_validator

from ...block import Block, BlockParams, Output
from ...registry import register
from ...units import Seconds


class Profile(BlockParams):
    """A piecewise-linear function of time: values at times, held before the first and after
    the last. Two equal times make a jump (the later value applies from that time on)."""

    times: list[Seconds] = Field([0.0], min_length=1, description="breakpoints [s], ascending")
    values: list[float] = Field([0.0], min_length=1, description="values at the breakpoints")

    @model_validator(mode="after")
    def _check(self):
        if len(self.times) != len(self.values):
            raise ValueError(f"times has {len(self.times)} entries but values has "
                             f"{len(self.values)}; give one value per time")
        if any(b < a for a, b in zip(self.times, self.times[1:])):
            raise ValueError(f"times must be ascending, got {self.times}")
        if self.times[0] < 0:
            raise ValueError(f"times must not be negative, got {self.times[0]}")
        return self


class _Piecewise:
    """Value and integral from 0 of a Profile at time s, with the integral at each knot
    precomputed (exact for piecewise-linear profiles)."""

    def __init__(self, profile: Profile):
        times, values = list(profile.times), list(profile.values)
        if times[0] > 0:
            times.insert(0, 0.0)
            values.insert(0, values[0])
        self.times, self.values = times, values
        self.area = [0.0]
        for i in range(1, len(times)):
            self.area.append(self.area[-1] + 0.5 * (values[i - 1] + values[i]) *
                             (times[i] - times[i - 1]))

    def at(self, s: float) -> tuple[float, float]:
        """(value, integral from 0 to s)."""
        i = bisect_right(self.times, s) - 1
        t0, v0 = self.times[i], self.values[i]
        if i + 1 == len(self.times):
            return v0, self.area[i] + v0 * (s - t0)
        t1, v1 = self.times[i + 1], self.values[i + 1]
        v = v0 + (v1 - v0) * (s - t0) / (t1 - t0)
        return v, self.area[i] + 0.5 * (v0 + v) * (s - t0)

    def value(self, s: float) -> float:
        """The value alone (as `at`)."""
        i = bisect_right(self.times, s) - 1
        t0, v0 = self.times[i], self.values[i]
        if i + 1 == len(self.times):
            return v0
        t1, v1 = self.times[i + 1], self.values[i + 1]
        return v0 + (v1 - v0) * (s - t0) / (t1 - t0)


@register("trajectory")
class Trajectory(Block):
    """tip_vel = (vx(t), vy(t)); tip_ref = start + integral of tip_vel; w_ref = w(t).

    Stateless: every output is a function of the clock time t, stamped with t.
    """

    class Params(BlockParams):
        vx: Profile = Field(Profile(), description="tip velocity in x of {G} [m/s]")
        vy: Profile = Field(Profile(), description="tip velocity in y of {G} [m/s]")
        w: Profile = Field(Profile(), description="robot rotation rate [rad/s]")
        start: tuple[float, float] = Field((0.0, 0.0), description="tip setpoint at t = 0 [m]")

    tip_ref = Output(2, unit="m", doc="tip setpoint (x, y) in {G}")
    tip_vel = Output(2, unit="m/s", doc="tip setpoint velocity (x, y) in {G}")
    w_ref = Output((), unit="rad/s", doc="robot rotation rate setpoint")

    def setup(self):
        self._x, self._y, self._w = (_Piecewise(self.p.vx), _Piecewise(self.p.vy),
                                     _Piecewise(self.p.w))
        self._x0, self._y0 = self.p.start

    def step(self, t):
        s = t * 1e-9
        vx, x = self._x.at(s)
        vy, y = self._y.at(s)
        ref, vel = self.tip_ref.value, self.tip_vel.value
        ref[0], ref[1] = self._x0 + x, self._y0 + y
        vel[0], vel[1] = vx, vy
        self.w_ref.value = self._w.value(s)
