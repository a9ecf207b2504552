"""Trajectory generator (3.1.1, Fig. 36): velocity profiles integrated to the tip setpoint.

Three piecewise-linear profiles (the thesis's three "Signal Builder" blocks): the tip's
velocity in x and y of {G} and the robot's rotation rate. The setpoint is the profiles'
exact integral, so it ramps instead of jumping (a stiff control must not get setpoint steps).
"""

from __future__ import annotations

from pydantic import Field, model_validator

from ...block import Block, BlockParams, Output, action
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register
from ...units import Seconds
from .sources import elapsed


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
    """A Profile as lists: times from 0, values, the integral from 0 at each knot (exact for
    piecewise-linear profiles)."""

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


@kernel
def piecewise(times, values, area, hint, k, s):
    """(value, integral from 0 to s) of a piecewise-linear profile (knots `times`, `values`,
    integrals `area`): in the segment of the last knot at or before s (the first before
    the first). hint[k]: the segment found last, where the search starts (s moves forward
    by a tick: one comparison); any hint gives the same segment."""
    i, n = hint[k], len(times)
    while i + 1 < n and times[i + 1] <= s:
        i += 1
    while i > 0 and times[i] > s:
        i -= 1
    hint[k] = i
    t0, v0 = times[i], values[i]
    if i + 1 == n:
        return v0, area[i] + v0 * (s - t0)
    t1, v1 = times[i + 1], values[i + 1]
    v = v0 + (v1 - v0) * (s - t0) / (t1 - t0)
    return v, area[i] + 0.5 * (v0 + v) * (s - t0)


@kernel
def trajectory(xt, xv, xa, yt, yv, ya, wt, wv, wa, hint, clock, x0, y0, t, tip_ref, tip_vel):
    """tip_vel = (vx(s), vy(s)), tip_ref = start + their integrals, returns w(s); s [s]: the
    time since the first tick (`elapsed` over `clock`; on the wall clock t is monotonic)."""
    s = elapsed(clock, t) * 1e-9
    vx, x = piecewise(xt, xv, xa, hint, 0, s)
    vy, y = piecewise(yt, yv, ya, hint, 1, s)
    w = piecewise(wt, wv, wa, hint, 2, s)[0]
    tip_ref[0] = x0 + x
    tip_ref[1] = y0 + y
    tip_vel[0] = vx
    tip_vel[1] = vy
    return w


@register("trajectory")
class Trajectory(Block):
    """tip_vel = (vx(t), vy(t)); tip_ref = start + integral of tip_vel; w_ref = w(t).

    Every output is a function of the time since the block's first tick (or its reset), as
    the sources count, stamped with the clock time t (the kernel keeps only where its search
    for the time's segment starts).
    """

    class Params(BlockParams):
        vx: Profile = Field(Profile(), description="tip velocity in x of {G} [m/s]")
        vy: Profile = Field(Profile(), description="tip velocity in y of {G} [m/s]")
        w: Profile = Field(Profile(), description="robot rotation rate [rad/s]")
        start: tuple[float, float] = Field((0.0, 0.0), description="tip setpoint at t = 0 [m]")

    tip_ref = Output(2, unit="m", doc="tip setpoint (x, y) in {G}")
    tip_vel = Output(2, unit="m/s", doc="tip setpoint velocity (x, y) in {G}")
    w_ref = Output((), unit="rad/s", doc="robot rotation rate setpoint")

    kernels = {"step": Kernel(trajectory, ", ".join(
        f"_{p}.{field}" for p in "xyw" for field in ("times", "values", "area"))
        + ", _hint, _clock, _x0, _y0, t, tip_ref, tip_vel -> w_ref")}

    def setup(self):
        self._x, self._y, self._w = (_Piecewise(self.p.vx), _Piecewise(self.p.vy),
                                     _Piecewise(self.p.w))
        self._x0, self._y0 = self.p.start
        self._hint = [0, 0, 0]
        self._clock = [0, 0]

    @action
    def reset(self):
        """Restart: the next tick is time 0 of the profiles."""
        self._clock[0] = 0
