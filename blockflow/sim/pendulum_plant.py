"""The rod on the platform, simulated: (2-59) per axis driven by the base's true
acceleration in {G}, the tip (2-60, 2-62), and the thesis's disturbance (3.2).

The equations are those of the rod control (`blockflow.blocks.omnimobot.pendulum`); this
module integrates them. The thesis's disturbance (3.2: "a step of 0.1 rad at t = 5 s for
0.24 s", simulating a tap) comes from a "Disruption" block beside the "Pendulum" subsystem,
whose only input is the base acceleration (3.1, Fig. 35); so by default the pulse is added to
the angle the Hall board sees (`mode: measured`): the controller reacts to a tilt that is not
there and so really tilts the rod, which is then seen when the pulse ends. `mode: state`
instead pushes the rod itself by the angle for the window.

The tick is two kernels (`blockflow.compiler`): `rod_outputs` (step) and `rod_update`
(update), over the state vector and the block's flags and figures (`flags`); the block calls
them compiled (numba) in Python too.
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
from ..compiler.contract import Kernel
from ..blocks.core.sources import elapsed
from ..compiler.jit import constants, integers, kernel, to_vector, vector

# the state vector: (phi, phi_d) of the x axis, then of the y axis; the input: (a_x, a_y)
PHI_X, RATE_X, PHI_Y, RATE_Y = range(4)
STATE_SIZE = 4
# the block's flags and figures (`flags`): present, fallen (1.0/0.0), the phase of a 'state'
# disturbance (0 before, 1 in, 2 after it), max |phi| so far, the time of the fall [s] (nan)
PRESENT, FALLEN, PHASE, MAX_PHI, FALLEN_AT = range(5)
NEVER = 1 << 62
"""[ns] a time after every run (removed_at: null)."""


class Constants(NamedTuple):
    """The rod's numbers as `rates` reads them (`kernel.constants`)."""

    k: float        # d / (r^2 + d^2) [1/m], r^2 = J / m (2-58)
    f_b: float      # friction in the point [1/s]
    g: float


K, F_B, G = range(3)      # the constants as the kernels read them (`constants`)


@kernel
def rod_acceleration(phi, phi_d, a_base, k, f_b, g):
    """(2-59) as `angular_acceleration` (blocks/omnimobot/pendulum.py) with its factor
    k = d / (r^2 + d^2) resolved at build time: the operation order the reference run was
    recorded with (tests/blocks/test_sim_kernels.py holds the two within 1e-12)."""
    return k * (-a_base * math.cos(phi) + g * math.sin(phi)) - f_b * phi_d


@kernel
def rates(x, u, c):
    """d (phi_x, phi_d_x, phi_y, phi_d_y) / dt: (2-59) per axis, base acceleration u held."""
    out = vector(STATE_SIZE)
    out[PHI_X] = x[RATE_X]
    out[RATE_X] = rod_acceleration(x[PHI_X], x[RATE_X], u[0], c[K], c[F_B], c[G])
    out[PHI_Y] = x[RATE_Y]
    out[RATE_Y] = rod_acceleration(x[PHI_Y], x[RATE_Y], u[1], c[K], c[F_B], c[G])
    return out


step_rk4 = rk4(rates)


@kernel
def advance(x, u, c, h, steps):
    """The rod's state `steps` RK4 steps of h on."""
    return step_rk4(x, u, c, h, steps)


@kernel
def rod_outputs(t, clock, s, flags, dist, dist_on, dist_off, dist_state, placed, removed, l,
                phi, phi_sensed, phi_d, tip):
    """The outputs at t (`PendulumPlant.step`), t counted from the first tick (`elapsed`
    over `clock`; on the wall clock t is the monotonic clock's): present in [placed,
    removed); the pulse (`dist` in [dist_on, dist_off)) added to the sensed angles, or with
    `dist_state` to the rod's state at its start and taken back at its end (unless the rod
    fell); the angles, rates and tip l sin phi (2-60), all 0 while the rod is not there.
    Returns (fallen, present)."""
    t = elapsed(clock, t)
    present = placed <= t < removed
    flags[PRESENT] = 1.0 if present else 0.0
    dx = dy = 0.0
    if dist_on <= t < dist_off:
        dx, dy = dist[0], dist[1]
    if dist_state:
        if flags[PHASE] == 0.0 and t >= dist_on:
            s[PHI_X] += dx
            s[PHI_Y] += dy
            flags[PHASE] = 1.0
        if flags[PHASE] == 1.0 and t >= dist_off:
            if flags[FALLEN] == 0.0:
                s[PHI_X] -= dist[0]
                s[PHI_Y] -= dist[1]
            flags[PHASE] = 2.0
        dx = dy = 0.0
    phx, phdx, phy, phdy = s[PHI_X], s[RATE_X], s[PHI_Y], s[RATE_Y]
    if not present:
        phx = phdx = phy = phdy = dx = dy = 0.0
    phi[0], phi[1] = phx, phy
    phi_sensed[0], phi_sensed[1] = phx + dx, phy + dy
    phi_d[0], phi_d[1] = phdx, phdy
    tip[0], tip[1] = l * math.sin(phx), l * math.sin(phy)
    return flags[FALLEN], flags[PRESENT]


@kernel
def rod_update(t, clock, s, flags, accel, c, dt, substeps, fall_limit, dt_ns):
    """While the rod is there and up (`PendulumPlant.update`): `substeps` RK4 steps of the
    state s (in place) with the base acceleration held; max |phi|; past `fall_limit` it has
    fallen (at t + dt, counted as `rod_outputs` counts) and lies still at the limit."""
    if flags[PRESENT] == 0.0 or flags[FALLEN] != 0.0:
        return
    u = vector(2)
    u[0], u[1] = float(accel[0]), float(accel[1])
    s[:] = advance(s, u, c, dt / substeps, substeps)
    ax, ay = abs(s[PHI_X]), abs(s[PHI_Y])
    biggest = ay if ay > ax else ax                    # max(ax, ay), nan as Python's
    if biggest > flags[MAX_PHI]:
        flags[MAX_PHI] = biggest
    if biggest > fall_limit:
        flags[FALLEN] = 1.0
        flags[FALLEN_AT] = (t - clock[1] + dt_ns) * 1e-9
        for phi in (PHI_X, PHI_Y):
            if abs(s[phi]) > fall_limit:
                s[phi] = math.copysign(fall_limit, s[phi])
            s[phi + 1] = 0.0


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

    calls_compiled_kernels = True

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
        dist = p.disturbance
        if dist is not None:
            self._dist_on, self._dist_off = to_ns(dist.start), to_ns(dist.start + dist.duration)
            self._dist = to_vector(dist.angle)
            self._dist_state = dist.mode == "state"
        else:
            self._dist_on = self._dist_off = -1
            self._dist, self._dist_state = to_vector([0.0, 0.0]), False
        self._placed_ns = to_ns(p.placed_at)
        self._removed_ns = NEVER if p.removed_at is None else to_ns(p.removed_at)
        if self._removed_ns <= self._placed_ns:
            raise ValueError(f"block {self.name!r} (pendulum_plant): removed_at "
                             f"({p.removed_at} s) must come after placed_at ({p.placed_at} s)")
        _check_planar(self, "accel")
        self._dt_ns = to_ns(self.dt)
        self.kernels = {"step": Kernel(rod_outputs, STEP), "update": Kernel(rod_update, UPDATE)}
        self.reset()

    @action
    def reset(self):
        p = self.p
        s = [0.0] * STATE_SIZE
        s[PHI_X], s[RATE_X] = float(p.phi0[0]), float(p.phi_d0[0])
        s[PHI_Y], s[RATE_Y] = float(p.phi0[1]), float(p.phi_d0[1])
        self._state = to_vector(s)
        self._flags = to_vector([0.0, 0.0, 0.0, max(abs(p.phi0[0]), abs(p.phi0[1])), math.nan])
        self._clock = integers([0, 0])         # [started, the first tick's t] (`elapsed`)

    # ---- the kernels, called compiled (the RK4 in Python costs ~10 times more) -----------
    def step(self, t):
        self.fallen.value, self.present.value = rod_outputs.compiled(
            t, self._clock, self._state, self._flags, self._dist, self._dist_on, self._dist_off,
            self._dist_state, self._placed_ns, self._removed_ns, self.p.l, self.phi.value,
            self.phi_sensed.value, self.phi_d.value, self.tip.value)

    def update(self, t):
        rod_update.compiled(t, self._clock, self._state, self._flags, self.accel.value,
                            self._c, self.dt, self.p.substeps, self.p.fall_limit, self._dt_ns)

    def summary(self):
        fallen_at = float(self._flags[FALLEN_AT])
        figures = {"max |phi| [rad]": float(self._flags[MAX_PHI]),
                   "fallen": bool(self._flags[FALLEN])}
        if not math.isnan(fallen_at):
            figures["fallen at [s]"] = fallen_at
        return figures


STEP = ("t, _clock, _state, _flags, _dist, _dist_on, _dist_off, _dist_state, _placed_ns, "
        "_removed_ns, p.l, phi, phi_sensed, phi_d, tip -> fallen, present")
UPDATE = "t, _clock, _state, _flags, accel, _c, dt, p.substeps, p.fall_limit, _dt_ns"
"""The rod's kernels' arguments: `PendulumPlant.step` and `update` call them so."""
