"""The rod on the platform, simulated: (2-59) per axis driven by the base's true
acceleration in {G}, the tip (2-60, 2-62), and the thesis's disturbance (3.2).

The equations are those of the rod control (`blockflow.blocks.omnimobot.pendulum`); this
module integrates them. The thesis's disturbance (3.2: "a step of 0.1 rad at t = 5 s for
0.24 s", simulating a tap) comes from a "Disruption" block beside the "Pendulum" subsystem,
whose only input is the base acceleration (3.1, Fig. 35); so by default the pulse is added to
the angle the Hall board sees (`mode: measured`): the controller reacts to a tilt that is not
there and so really tilts the rod, which is then seen when the pulse ends. `mode: state`
instead pushes the rod itself by the angle for the window.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

from pydantic import Field

from ..block import Block, BlockParams, Input, Output, action
from ..blocks.omnimobot.pendulum import RodParams, _check_planar
from ..registry import register
from ..units import Seconds, to_ns
from .integrate import rk4
from ..compiler.jit import constants, floats, kernel, to_vector, vector

# the state vector: (phi, phi_d) of the x axis, then of the y axis; the input: (a_x, a_y)
PHI_X, RATE_X, PHI_Y, RATE_Y = range(4)
STATE_SIZE = 4


class Constants(NamedTuple):
    """The rod's numbers as `rates` reads them (`kernel.constants`)."""

    k: float        # d / (r^2 + d^2) [1/m], r^2 = J / m (2-58)
    f_b: float      # friction in the point [1/s]
    g: float


@kernel
def rod_acceleration(phi, phi_d, a_base, k, f_b, g):
    """(2-59) as `angular_acceleration` (blocks/omnimobot/pendulum.py) with its factor
    k = d / (r^2 + d^2) resolved at build time: the operation order the reference run was
    recorded with (tests/blocks/test_sim_kernels.py holds the two within 1e-12)."""
    return k * (-a_base * math.cos(phi) + g * math.sin(phi)) - f_b * phi_d


@kernel
def rates(x, u, c):
    """d (phi_x, phi_d_x, phi_y, phi_d_y) / dt: (2-59) per axis, base acceleration u held."""
    p = c[0]
    out = vector(STATE_SIZE)
    out[PHI_X] = x[RATE_X]
    out[RATE_X] = rod_acceleration(x[PHI_X], x[RATE_X], u[0], p.k, p.f_b, p.g)
    out[PHI_Y] = x[RATE_Y]
    out[RATE_Y] = rod_acceleration(x[PHI_Y], x[RATE_Y], u[1], p.k, p.f_b, p.g)
    return out


step_rk4 = rk4(rates)


@kernel
def advance(x, u, c, h, steps):
    """The rod's state `steps` RK4 steps of h on."""
    return step_rk4(x, u, c, h, steps)


class Disturbance(BlockParams):
    """An angle pulse, as in the thesis's simulation (3.2): 0.1 rad at t = 5 s for 0.24 s."""

    start: Seconds = Field(5.0, ge=0, description="start time [s]")
    duration: Seconds = Field(0.24, gt=0, description="length of the pulse [s]")
    angle: tuple[float, float] = Field((0.1, 0.0), description="added angle (x, y) [rad]")
    mode: Literal["measured", "state"] = Field(
        "measured", description="'measured': added to the angle the sensors see (phi_sensed), "
        "the rod itself is undisturbed (the thesis's 'Disruption' block sits outside its "
        "'Pendulum' subsystem, Fig. 35); 'state': added to the rod's angle itself, so the "
        "dynamics (2-59) and every output see it")


@register("pendulum_plant")
class PendulumPlant(Block):
    """The rod in x and y (2-59) driven by the base's true acceleration in {G}; tip (2-60).

    RK4 over each tick with the acceleration held. Outputs come from the state (no
    feedthrough), stamped with the clock time. When |phi| exceeds `fall_limit` the rod has
    fallen: `fallen` latches to 1 and the rod lies still at the limit. The rod stands on the
    robot from `placed_at` (at phi0, phi_d0) until `removed_at`; outside that window
    `present` is 0, the angles read 0 and nothing moves.
    """

    class Params(RodParams):
        phi0: tuple[float, float] = Field((0.0, 0.0), description="initial angles [rad]")
        phi_d0: tuple[float, float] = Field((0.0, 0.0), description="initial rates [rad/s]")
        fall_limit: float = Field(0.5, gt=0, lt=math.pi / 2, description="|phi| beyond which "
                                  "the rod has fallen [rad]")
        disturbance: Disturbance | None = Field(None, description="angle pulse; {} gives the "
                                                "thesis's (0.1 rad at 5 s for 0.24 s)")
        placed_at: Seconds = Field(0.0, ge=0, description="time the rod is put on [s]")
        removed_at: Seconds | None = Field(None, ge=0, description="time the rod is taken "
                                           "away [s]; None: never")
        substeps: int = Field(1, ge=1, le=1000, description="RK4 steps per tick")

    accel = Input(None, unit="m/s^2", doc="the base's true acceleration in {G}: (x, y) or "
                  "(x, y, w_dot) as the robot plant gives it; x and y are used")
    phi = Output(2, unit="rad", doc="the rod's true angles (x, y)", components=("x", "y"))
    phi_sensed = Output(2, unit="rad", doc="the angles the Hall board sees (phi + a "
                        "'measured' disturbance)")
    phi_d = Output(2, unit="rad/s", doc="angular rates")
    tip = Output(2, unit="m", doc="tip relative to the base in {G}: l sin phi (2-60)",
                 components=("x", "y"))
    fallen = Output((), doc="1.0 once |phi| passed fall_limit (latched)")
    present = Output((), doc="1.0 while the rod stands on the robot")

    feedthrough = False
    stamp = "clock"       # measurements of the state at the tick's time t

    def setup(self):
        p = self.p
        self._c = constants(Constants(k=p.d / (p.J / p.m + p.d * p.d), f_b=float(p.f_b),
                                      g=float(p.g)))
        self._u = to_vector([0.0, 0.0])
        dist = p.disturbance
        if dist is not None:
            self._dist_on, self._dist_off = to_ns(dist.start), to_ns(dist.start + dist.duration)
            self._dist = (float(dist.angle[0]), float(dist.angle[1]))
            self._dist_state = dist.mode == "state"
        else:
            self._dist_on = self._dist_off = -1
            self._dist, self._dist_state = (0.0, 0.0), False
        self._placed_ns = to_ns(p.placed_at)
        self._removed_ns = None if p.removed_at is None else to_ns(p.removed_at)
        if self._removed_ns is not None and self._removed_ns <= self._placed_ns:
            raise ValueError(f"block {self.name!r} (pendulum_plant): removed_at "
                             f"({p.removed_at} s) must come after placed_at ({p.placed_at} s)")
        _check_planar(self, "accel")
        self._substeps = p.substeps
        self.reset()

    @action
    def reset(self):
        p = self.p
        s = self._state = [0.0] * STATE_SIZE       # the block's copy (floats); see `update`
        s[PHI_X], s[RATE_X] = float(p.phi0[0]), float(p.phi_d0[0])
        s[PHI_Y], s[RATE_Y] = float(p.phi0[1]), float(p.phi_d0[1])
        self._fallen = False
        self._fallen_at = None
        self._dist_phase = 0
        self._max_phi = max(abs(p.phi0[0]), abs(p.phi0[1]))
        self._present = False

    def step(self, t):
        self._present = t >= self._placed_ns and (self._removed_ns is None or
                                                  t < self._removed_ns)
        s = self._state
        dx = dy = 0.0
        if self._dist_on <= t < self._dist_off:
            dx, dy = self._dist
        if self._dist_state:
            # the pulse moves the rod itself: added at its start, taken back at its end
            # (unless the rod fell meanwhile)
            if self._dist_phase == 0 and t >= self._dist_on:
                s[PHI_X] += dx
                s[PHI_Y] += dy
                self._dist_phase = 1
            if self._dist_phase == 1 and t >= self._dist_off:
                if not self._fallen:
                    s[PHI_X] -= self._dist[0]
                    s[PHI_Y] -= self._dist[1]
                self._dist_phase = 2
            dx = dy = 0.0
        phx, phdx, phy, phdy = s
        if not self._present:
            phx = phdx = phy = phdy = dx = dy = 0.0
        l = self.p.l
        phi, phi_s = self.phi.value, self.phi_sensed.value
        phi_d, tip = self.phi_d.value, self.tip.value
        phi[0], phi[1] = phx, phy
        phi_s[0], phi_s[1] = phx + dx, phy + dy
        phi_d[0], phi_d[1] = phdx, phdy
        tip[0], tip[1] = l * math.sin(phx), l * math.sin(phy)
        self.fallen.value = 1.0 if self._fallen else 0.0
        self.present.value = 1.0 if self._present else 0.0

    def update(self, t):
        if not self._present or self._fallen:
            return
        a, u = self.accel.value, self._u
        u[0], u[1] = a.item(0), a.item(1)
        s = self._state
        s[:] = floats(advance.compiled(to_vector(s), u, self._c, self.dt / self._substeps,
                              self._substeps))
        biggest = max(abs(s[PHI_X]), abs(s[PHI_Y]))
        if biggest > self._max_phi:
            self._max_phi = biggest
        limit = self.p.fall_limit
        if biggest > limit:
            self._fallen = True
            self._fallen_at = (t + to_ns(self.dt)) * 1e-9
            for phi, rate in ((PHI_X, RATE_X), (PHI_Y, RATE_Y)):
                if abs(s[phi]) > limit:
                    s[phi] = math.copysign(limit, s[phi])
                s[rate] = 0.0

    def summary(self):
        return {"max |phi| [rad]": self._max_phi, "fallen": self._fallen,
                "fallen at [s]": self._fallen_at}
