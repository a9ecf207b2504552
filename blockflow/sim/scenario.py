"""Scoring a balancing run on the simulated robot (thesis 3.2): the figures a person reads.

`scenario` watches the true signals of the simulation (not the controller's estimates): the
tip setpoint, the robot's true pose, the rod's tip relative to the base and its true angles.
It outputs the true tip in {G} (2-60) and the tip error, and its `summary()` gives the run's
figures: duration, max and RMS |tip error|, max |phi|, whether and when the disturbance was
recovered, the robot's largest excursion from its start, and whether the rod fell.

Under the safety levels the robot first homes and is approved; balancing starts when the rod
is put on, and the controller's {G} starts there: the levels reset the tip setpoint and move
the odometry's origin to the base (its heading, `heading`, stays). `start` is that time: the
figures count from it, and the true positions are taken in that {G}: relative to the base's
true position then, with its axes where the controller's heading puts them (without
`start`: from the first tick, positions as the plant gives them).
"""

from __future__ import annotations

import math

from pydantic import Field

from ..block import Block, BlockParams, Input, Output, action
from ..registry import register
from ..units import Seconds, to_ns
from .pendulum_plant import Disturbance


@register("scenario")
class Scenario(Block):
    """tip = R(−a) (pose_xy − origin + rod_tip) (2-60), tip_error = |tip_ref − tip|; run
    figures in summary(). With `start`, in the first tick at or after `start`: origin := the
    base's true position, a := its true heading (pose[2]; 0 for an (x, y) pose) minus the
    controller's `heading` (the controller's {G} axes, seen in the plant's); 0 before it;
    the figures count from that tick on. Without: origin 0, a 0, figures from the first tick.

    Recovery (3.2): from the disturbance's start on, the disturbance counts as recovered at
    the start of the first stretch in which |phi| (either axis) stays below `threshold` for
    `hold` seconds; the recovery time is that start minus the disturbance's start. A fallen
    rod never counts as recovered. The excursion is the largest distance of the base from
    the origin.
    """

    class Params(BlockParams):
        disturbance: Disturbance | None = Field(None, description="the rod's disturbance "
                                                "(pendulum_plant's param; its start is used); "
                                                "null: none")
        threshold: float = Field(0.01, gt=0, description="|phi| below this counts as "
                                 "balanced again [rad] (issue 4: 0.01)")
        hold: Seconds = Field(1.0, gt=0, description="how long |phi| must stay below the "
                              "threshold to count as recovered [s]")
        start: Seconds | None = Field(None, ge=0, description="the start of balancing [s]: "
                                      "figures count from here, positions relative to the "
                                      "base here; null: from the first tick, as the plant's")

    tip_ref = Input(2, unit="m", doc="tip setpoint (x, y) in {G}")
    pose = Input(None, unit="m", doc="the base's true position: (x, y) or pose (x, y, phi)")
    rod_tip = Input(2, unit="m", doc="the tip relative to the base in {G}, l sin phi")
    phi = Input(2, unit="rad", doc="the rod's true angles")
    heading = Input(None, default=0.0, unit="rad", doc="the controller's heading phi_GL, or "
                    "its pose (x, y, phi_GL); used at `start`; unconnected: 0")
    fallen = Input((), default=0.0, doc="1.0 once the rod fell")
    # stamped by the block: the newest of pose, rod_tip and tip_ref (not phi, heading, fallen)
    tip = Output(2, unit="m", doc="the true tip in {G} (2-60)", stamp="self",
                 components=("x", "y"))
    tip_error = Output((), unit="m", doc="|tip_ref − tip|", stamp="self")

    def setup(self):
        dist = self.p.disturbance
        self._dist_ns = None if dist is None else to_ns(dist.start)
        self._hold_ns = to_ns(self.p.hold)
        self._start_ns = 0 if self.p.start is None else to_ns(self.p.start)
        self._relative = self.p.start is not None
        self.reset()

    @action
    def reset(self):
        self._ticks = 0
        self._t_first = self._t_last = None
        self._max_err = self._sum_err2 = self._max_phi = self._max_excursion = 0.0
        self._origin = None
        self._ox = self._oy = 0.0
        self._cos, self._sin = 1.0, 0.0
        self._below_since = None         # start of the current calm stretch after the push
        self._recovered_at = None
        self._fallen_at = None

    def step(self, t):
        pose = self.pose.value.tolist()
        if self._origin is None and t >= self._start_ns:
            self._origin, self._t_first = (pose[0], pose[1]), t
            if self._relative:
                self._ox, self._oy = self._origin
                heading = self.heading.value
                if self.heading.shape != ():
                    heading = heading[-1]
                a = (pose[2] if len(pose) > 2 else 0.0) - float(heading)
                self._cos, self._sin = math.cos(a), math.sin(a)
        dx, dy = pose[0] - self._ox, pose[1] - self._oy
        c, s = self._cos, self._sin
        x, y = c * dx + s * dy, c * dy - s * dx                   # R(-a) (pose - origin)
        rx, ry = self.rod_tip.value.tolist()
        tx, ty = x + c * rx + s * ry, y + c * ry - s * rx
        tip = self.tip.value
        tip[0], tip[1] = tx, ty
        ref = self.tip_ref.value
        err = math.hypot(ref.item(0) - tx, ref.item(1) - ty)
        self.tip_error.value = err
        stamp = max(self.pose.timestamp, self.rod_tip.timestamp, self.tip_ref.timestamp)
        self.tip.timestamp = self.tip_error.timestamp = stamp

        if self._origin is None:
            return
        self._t_last = t
        self._ticks += 1
        if err > self._max_err:
            self._max_err = err
        self._sum_err2 += err * err
        p0, p1 = self.phi.value.tolist()
        tilt = abs(p0) if abs(p0) > abs(p1) else abs(p1)
        if tilt > self._max_phi:
            self._max_phi = tilt
        excursion = math.hypot(dx + self._ox - self._origin[0], dy + self._oy - self._origin[1])
        if excursion > self._max_excursion:
            self._max_excursion = excursion
        if self._fallen_at is None and self.fallen.value >= 0.5:
            self._fallen_at = t
        dist = self._dist_ns
        if dist is not None and t >= dist and self._recovered_at is None:
            if tilt >= self.p.threshold or self._fallen_at is not None:
                self._below_since = None
            elif self._below_since is None:
                self._below_since = t
            elif t - self._below_since >= self._hold_ns:
                self._recovered_at = self._below_since

    # ---- figures -------------------------------------------------------------------------
    @property
    def recovery_time(self) -> float | None:
        """Seconds from the disturbance to the start of the calm stretch; None: not (yet)."""
        if self._recovered_at is None:
            return None
        return (self._recovered_at - self._dist_ns) * 1e-9

    def summary(self):
        if not self._ticks:
            return {}
        n = self._ticks
        figures = {} if not self._relative else {"from [s]": self._t_first * 1e-9}
        figures.update({
            "duration [s]": (self._t_last - self._t_first) * 1e-9,
            "max |tip error| [m]": self._max_err,
            "rms tip error [m]": math.sqrt(self._sum_err2 / n),
            "max |phi| [rad]": self._max_phi,
            "max excursion [m]": self._max_excursion,
        })
        if self._dist_ns is not None:
            at = self._dist_ns * 1e-9
            if self._recovered_at is not None:
                figures["disturbance"] = (f"at {at:g} s, recovered (|phi| < "
                                          f"{self.p.threshold:g} rad for {self.p.hold:g} s) at "
                                          f"{self._recovered_at * 1e-9:.3f} s, "
                                          f"{self.recovery_time:.3f} s later")
            elif self._t_last < self._dist_ns:
                figures["disturbance"] = f"at {at:g} s, after the end of the run"
            else:
                figures["disturbance"] = f"at {at:g} s, NOT recovered"
        figures["rod"] = ("fell at %.3f s" % (self._fallen_at * 1e-9)
                          if self._fallen_at is not None else "stayed up")
        return figures
