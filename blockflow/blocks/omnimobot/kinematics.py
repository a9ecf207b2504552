"""OmniMoBot kinematics blocks (thesis 2.2): inverse and direct Jacobi, frames, odometry.

The equations live in `caster.py` (conventions there: the contact point of caster i is at
`l_i + d (cos phi_LR_i, sin phi_LR_i)`; joint rates are 3 wheel rates, then 3 steering
rates). Block types: `inverse_jacobi`, `direct_jacobi`, `local_to_global`,
`global_to_local`, `odometry`. Each tick is a kernel (`blockflow.compiler.contract`); the
blocks' own `step` only calls it with the inputs as lists (Python floats are faster than
numpy's in the interpreted path), the compiled path calls it on the domain's arrays.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator

from . import caster as km
from . import robot
from ...block import Block, BlockParams, Input, NoParams, Output, action
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register

Axes = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]


class CasterGeometry(BlockParams):
    """The caster parameters every kinematics block shares (defaults: the OmniMoBot)."""

    wheel_radius: float = Field(robot.WHEEL_RADIUS, gt=0, description="R [m]")
    eccentricity: float = Field(robot.ECCENTRICITY, gt=0,
                                description="d [m], steering axis to contact point")
    axis_positions: Axes = Field(robot.AXIS_POSITIONS,
                                 description="steering axes 1..3 in {L} [m], (x, y) each")
    steer_form: Literal["thesis", "exact"] = Field(
        "thesis", description="steering rate: 'thesis' (2-2) -v_y/d, or 'exact' -v_y/d - w")

    @field_validator("axis_positions")
    @classmethod
    def _not_collinear(cls, axes):
        (x1, y1), (x2, y2), (x3, y3) = axes
        if abs((x2 - x1) * (y3 - y1) - (y2 - y1) * (x3 - x1)) < 1e-9:
            raise ValueError(f"the three steering axes {axes} lie on one line; the robot's "
                             "twist cannot be found from them")
        return axes

    def check_exact_geometry(self, block_name: str) -> None:
        """With the exact form the links join the contact points, which move by up to d."""
        (x1, y1), (x2, y2), (x3, y3) = self.axis_positions
        area2 = abs((x2 - x1) * (y3 - y1) - (y2 - y1) * (x3 - x1))
        sides = (math.dist((x1, y1), (x2, y2)), math.dist((x1, y1), (x3, y3)),
                 math.dist((x2, y2), (x3, y3)))
        if area2 / max(sides) <= 2 * self.eccentricity:      # smallest altitude
            raise ValueError(f"block {block_name!r}: with steer_form 'exact' the contact points "
                             f"can become collinear (smallest altitude of the axis triangle "
                             f"<= 2 * eccentricity)")


@kernel
def inverse_jacobi(frame_global: bool, exact: bool, axes, wheel_radius: float,
                   eccentricity: float, twist, phi_lr, phi_gl: float, twist_stamp: int,
                   phi_lr_stamp: int, phi_gl_stamp: int, qd) -> int:
    """The inverse Jacobi's tick: qd from the twist (rotated into {L} by (2-4) in frame
    global); returns qd's stamp, the newest of the inputs it used."""
    vx, vy, w = twist
    stamp = phi_lr_stamp if phi_lr_stamp > twist_stamp else twist_stamp
    if frame_global:
        vx, vy, w = km.global_to_local(vx, vy, w, phi_gl)
        if phi_gl_stamp > stamp:
            stamp = phi_gl_stamp
    km.inverse_jacobi(vx, vy, w, phi_lr, axes, wheel_radius, eccentricity, exact, qd)
    return stamp


@register("inverse_jacobi")
class InverseJacobi(Block):
    """Robot twist -> six joint rates, (2-16 ... 2-21).

    `frame: local`: the twist is in {L} (the Simulink S-function, Appendix A IV); `global`: in
    {G}, rotated into {L} by the input `phi_gl` (2-4), i.e. (2-21) with phi_LR + phi_GL.
    Output `qd`: wheel rates 1..3 then steering rates 1..3 [rad/s].
    """

    class Params(CasterGeometry):
        frame: Literal["local", "global"] = Field(
            "local", description="frame of the input twist: {L} or {G} (then phi_gl is used)")

    twist = Input(3, doc="robot twist (vx, vy, w) in the frame of param `frame`", unit="m/s, rad/s")
    phi_lr = Input(3, doc="steering angles of wheels 1..3 against {L}", unit="rad")
    phi_gl = Input((), default=0.0, doc="heading of {L} in {G} (frame: global)", unit="rad")
    # stamps itself: frame local ignores phi_gl and its stamp even when it is wired
    qd = Output(6, doc="wheel rates 1..3, steering rates 1..3", unit="rad/s", stamp="self")
    kernels = {"step": Kernel(inverse_jacobi, "_global, _exact, _axes, _radius, _eccentricity, "
                                              "twist, phi_lr, phi_gl, @twist, @phi_lr, @phi_gl, "
                                              "qd -> @qd")}

    def setup(self):
        p = self.p
        self._global = p.frame == "global"
        self._exact = p.steer_form == "exact"
        self._axes = tuple(tuple(a) for a in p.axis_positions)
        self._radius, self._eccentricity = p.wheel_radius, p.eccentricity

    def step(self, t):
        twist, phi_lr, phi_gl, qd = self.twist, self.phi_lr, self.phi_gl, self.qd
        qd.timestamp = inverse_jacobi(
            self._global, self._exact, self._axes, self._radius, self._eccentricity,
            twist.value.tolist(), phi_lr.value.tolist(), phi_gl.value, twist.timestamp,
            phi_lr.timestamp, phi_gl.timestamp, qd.value)


THESIS, LSTSQ, MEAN = 0, 1, 2
"""The direct Jacobi's methods, as its kernel picks them."""


@kernel
def direct_jacobi(method: int, axes, wheel_radius: float, eccentricity: float,
                  tolerance: float, relative_tolerance: float, links, axis_radius: float,
                  zero_tolerance: float, qd, phi_lr, twist, slip) -> float:
    """The direct Jacobi's tick for the thesis steering form (2-2): the body points are the
    steering axes. Writes twist and slip, returns the motion state."""
    u = km.wheel_velocities(qd, km.wheel_directions(phi_lr), wheel_radius, eccentricity)
    return direct_twist(method, u, axes, axes, tolerance, relative_tolerance, links,
                        axis_radius, zero_tolerance, twist, slip)


@kernel
def direct_jacobi_exact(method: int, axes, wheel_radius: float, eccentricity: float,
                        tolerance: float, relative_tolerance: float, links, axis_radius: float,
                        zero_tolerance: float, qd, phi_lr, twist, slip) -> float:
    """The same for the exact steering form: the body points are the contact points."""
    directions = km.wheel_directions(phi_lr)
    u = km.wheel_velocities(qd, directions, wheel_radius, eccentricity)
    q = km.contact_points(directions, axes, eccentricity)
    return direct_twist(method, u, q, axes, tolerance, relative_tolerance, links,
                        axis_radius, zero_tolerance, twist, slip)


@kernel
def direct_twist(method: int, u, q, axes, tolerance: float, relative_tolerance: float, links,
                 axis_radius: float, zero_tolerance: float, twist, slip) -> float:
    """Twist and slip from the point velocities u of the body points q by `method`, the
    motion state (2.2.1; in state 1 the twist is exactly zero)."""
    if method == MEAN:
        (vx, vy, w), flags = km.mean_twist(u, axes), km.NO_SLIP
    else:
        bound = tolerance + relative_tolerance * km.fastest(u)
        if method == THESIS:
            (vx, vy, w), flags = km.thesis_twist(u, q, bound)
        else:
            (vx, vy, w), flags = km.lstsq_twist(u, q, bound)
    state = km.motion_state(vx, vy, w, links, axis_radius, zero_tolerance)
    if state == 1:
        vx = vy = w = 0.0
    twist[0], twist[1], twist[2] = vx, vy, w
    slip[0], slip[1], slip[2] = flags
    return float(state)


@register("direct_jacobi")
class DirectJacobi(Block):
    """Six measured joint rates + steering angles -> robot twist in {L}, slip, motion state.

    `method: thesis` is the direct Jacobi algorithm of 2.2.1: rates to wheel velocities
    (2-1, 2-2, 2-5), the coupling check on the three links (2-6), wheel velocities rebuilt from
    the averaged link projections (2-7 ... 2-10), rotation from a pole at a non-slipping wheel
    (2-11), v by (2-14). `lstsq`: least squares over the six rows of (2-21), rejecting the
    wheel that explains the residual when it exceeds `residual_threshold`. `mean`: the
    Simulink S-function (Appendix A III), no slip detection. Both forms of the steering rate
    are inverted exactly (`steer_form`, which must match the inverse Jacobi / plant);
    `mean` exists only for the thesis form. Outputs: `twist` in {L}, `slip` (1.0 per flagged
    wheel; two flags when a slip cannot be attributed), `state` 1..8 of 2.2.1 (in state 1 the
    twist is exactly zero).
    """

    class Params(CasterGeometry):
        method: Literal["thesis", "lstsq", "mean"] = Field(
            "thesis", description="2.2.1 algorithm, least squares, or the Simulink mean")
        coupling_tolerance: float = Field(
            0.01, ge=0, description="thesis: allowed difference of two wheels' link "
                                    "projections (2-6) [m/s]")
        residual_threshold: float = Field(
            0.01, ge=0, description="lstsq: largest wheel residual before rejection [m/s]")
        relative_tolerance: float = Field(
            0.02, ge=0, description="added to both tolerances, times the fastest wheel "
                                    "velocity [-] (model errors grow with speed)")
        zero_tolerance: float = Field(
            1e-6, ge=0, description="a link projection below this counts as zero when the "
                                    "motion state is judged [m/s]")

    qd = Input(6, doc="wheel rates 1..3, steering rates 1..3", unit="rad/s")
    phi_lr = Input(3, doc="steering angles of wheels 1..3 against {L}", unit="rad")
    twist = Output(3, doc="robot twist (vx, vy, w) in {L}", unit="m/s, m/s, rad/s",
                   components=("vx", "vy", "w"))
    slip = Output(3, doc="1.0 for each wheel flagged as slipping")
    state = Output((), doc="motion state 1..8 of 2.2.1")

    def setup(self):
        p = self.p
        self._exact = p.steer_form == "exact"
        if p.method == "mean" and self._exact:
            raise ValueError(f"block {self.name!r}: method 'mean' is the Simulink S-function, "
                             "which knows only steer_form 'thesis' (2-2); use 'thesis' or "
                             "'lstsq' with steer_form 'exact'")
        if self._exact:
            p.check_exact_geometry(self.name)
        self._axes = tuple(tuple(a) for a in p.axis_positions)
        self._radius, self._eccentricity = p.wheel_radius, p.eccentricity
        self._method = {"thesis": THESIS, "lstsq": LSTSQ, "mean": MEAN}[p.method]
        self._tolerance = p.coupling_tolerance if p.method == "thesis" else p.residual_threshold
        self._relative_tolerance = p.relative_tolerance
        self._links, self._axis_radius = km.motion_links(self._axes)
        self._zero_tolerance = p.zero_tolerance
        self._direct = direct_jacobi_exact if self._exact else direct_jacobi
        self.kernels = {"step": Kernel(self._direct, (
            "_method, _axes, _radius, _eccentricity, _tolerance, _relative_tolerance, _links, "
            "_axis_radius, _zero_tolerance, qd, phi_lr, twist, slip -> state"))}

    def step(self, t):
        self.state.value = self._direct(
            self._method, self._axes, self._radius, self._eccentricity, self._tolerance,
            self._relative_tolerance, self._links, self._axis_radius, self._zero_tolerance,
            self.qd.value.tolist(), self.phi_lr.value.tolist(), self.twist.value,
            self.slip.value)


@kernel
def local_to_global(twist, phi_gl: float, out) -> None:
    """(2-15) into out."""
    vx, vy, w = twist
    out[0], out[1], out[2] = km.local_to_global(vx, vy, w, phi_gl)


@kernel
def global_to_local(twist, phi_gl: float, out) -> None:
    """(2-4) into out."""
    vx, vy, w = twist
    out[0], out[1], out[2] = km.global_to_local(vx, vy, w, phi_gl)


@register("local_to_global")
class LocalToGlobal(Block):
    """(2-15): twist in {L} -> twist in {G}, rotated by the heading `phi_gl`."""

    Params = NoParams
    twist = Input(3, doc="twist (vx, vy, w) in {L}", unit="m/s, rad/s")
    phi_gl = Input((), doc="heading of {L} in {G}", unit="rad")
    out = Output(3, doc="twist (vx, vy, w) in {G}", unit="m/s, m/s, rad/s",
                 components=("vx", "vy", "w"))
    kernels = {"step": Kernel(local_to_global, "twist, phi_gl, out")}

    def step(self, t):
        local_to_global(self.twist.value.tolist(), self.phi_gl.value, self.out.value)


@register("global_to_local")
class GlobalToLocal(Block):
    """(2-4): twist in {G} -> twist in {L}, rotated by minus the heading `phi_gl`."""

    Params = NoParams
    twist = Input(3, doc="twist (vx, vy, w) in {G}", unit="m/s, rad/s")
    phi_gl = Input((), doc="heading of {L} in {G}", unit="rad")
    out = Output(3, doc="twist (vx, vy, w) in {L}", unit="m/s, m/s, rad/s",
                 components=("vx", "vy", "w"))
    kernels = {"step": Kernel(global_to_local, "twist, phi_gl, out")}

    def step(self, t):
        global_to_local(self.twist.value.tolist(), self.phi_gl.value, self.out.value)


@kernel
def odometry(wrap: bool, pose_state, clock, twist, stamp: int, pose, twist_g) -> float:
    """The odometry's tick (class doc): pose_state = [x, y, phi_GL], clock = [the last
    sample's stamp, 1 once a sample came]; writes pose and twist_g, returns phi_GL."""
    vx, vy, w = twist
    if clock[1] != 0:
        last = clock[0]
        if stamp < last:
            raise ValueError("input 'twist' timestamp went backwards")
        if stamp > last:
            x, y, phi = km.pose_increment(pose_state[0], pose_state[1], pose_state[2],
                                          vx, vy, w, (stamp - last) * 1e-9)
            if wrap:
                phi = (phi + math.pi) % (2 * math.pi) - math.pi
            pose_state[0], pose_state[1], pose_state[2] = x, y, phi
    clock[0] = stamp
    clock[1] = 1
    phi = pose_state[2]
    pose[0], pose[1], pose[2] = pose_state[0], pose_state[1], phi
    twist_g[0], twist_g[1], twist_g[2] = km.local_to_global(vx, vy, w, phi)
    return phi


@register("odometry")
class Odometry(Block):
    """Twist in {L} -> pose (x, y, phi_GL) in {G}: (2-15) integrated over input timestamps.

    Each new twist sample (a newer timestamp) is taken as the constant twist over the interval
    since the previous sample, which is what an encoder delta per period measures, and is
    integrated exactly along the arc (`pose_increment`). So the pose at tick k already contains
    the twist of tick k: the block is feedthrough (a one-tick-late pose would be the
    alternative; a loop through the odometry is broken by the plant anyway). The first sample
    after a reset only starts the clock. A repeated timestamp adds nothing. Outputs: `pose`,
    its heading `phi_gl` alone (to wire into `local_to_global` or `inverse_jacobi`), and
    `twist_g`, the input twist rotated into {G} by the new heading.
    """

    class Params(BlockParams):
        initial_pose: tuple[float, float, float] = Field(
            (0.0, 0.0, 0.0), description="pose (x [m], y [m], phi_GL [rad]) at reset")
        wrap: bool = Field(False, description="wrap phi_GL into [-pi, pi) (default: continuous)")

    twist = Input(3, doc="robot twist (vx, vy, w) in {L}", unit="m/s, rad/s")
    pose = Output(3, doc="pose (x, y, phi_GL) in {G}", unit="m, m, rad",
                  components=("x", "y", "phi"))
    phi_gl = Output((), doc="heading phi_GL of the pose", unit="rad")
    twist_g = Output(3, doc="input twist rotated into {G}", unit="m/s, m/s, rad/s",
                     components=("vx", "vy", "w"))

    kernels = {"step": Kernel(odometry, "_wrap, _pose, _clock, twist, @twist, pose, twist_g "
                                        "-> phi_gl")}

    def setup(self):
        self._wrap = self.p.wrap
        self._pose = [0.0, 0.0, 0.0]
        """x, y, phi_GL (changed in place: a compiled domain shares it)."""
        self._clock = [0, 0]
        """The last sample's stamp, 1 once a sample came."""
        self.reset()

    @action
    def reset(self):
        """Back to `initial_pose`; the next sample starts the clock."""
        self._pose[:] = [float(v) for v in self.p.initial_pose]
        self._clock[:] = [0, 0]
        self._write()

    @action
    def set_pose(self, x: float = 0.0, y: float = 0.0, phi: float | None = 0.0):
        """Set the pose (e.g. from a laser fix); integration continues from there.
        phi None: keep the heading (move {G}'s origin only)."""
        self._pose[0], self._pose[1] = float(x), float(y)
        if phi is not None:
            self._pose[2] = float(phi)
        self._write()

    def step(self, t):
        twist = self.twist
        try:
            self.phi_gl.value = odometry(self._wrap, self._pose, self._clock,
                                         twist.value.tolist(), twist.timestamp, self.pose.value,
                                         self.twist_g.value)
        except ValueError as error:           # the kernel's message, with the names
            raise ValueError(f"block {self.name!r}: {error} ({twist.timestamp} ns after "
                             f"{self._clock[0]} ns)") from None

    def _write(self):
        x, y, phi = self._pose
        pose = self.pose
        pose.value[0], pose.value[1], pose.value[2] = x, y, phi
        self.phi_gl.value = phi
