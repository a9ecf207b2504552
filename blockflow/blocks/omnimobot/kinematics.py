"""OmniMoBot kinematics blocks (thesis 2.2): inverse and direct Jacobi, frames, odometry.

The equations live in `caster.py` (conventions there: the contact point of caster i is at
`l_i + d (cos phi_LR_i, sin phi_LR_i)`; joint rates are 3 wheel rates, then 3 steering
rates). Block types: `inverse_jacobi`, `direct_jacobi`, `local_to_global`,
`global_to_local`, `odometry`.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator

from . import caster as km
from . import robot
from ...block import Block, BlockParams, Input, NoParams, Output, action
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

    def setup(self):
        p = self.p
        self._global = p.frame == "global"
        self._exact = p.steer_form == "exact"
        self._axes = tuple(tuple(a) for a in p.axis_positions)
        self._radius, self._eccentricity = p.wheel_radius, p.eccentricity

    def step(self, t):
        vx, vy, w = self.twist.value.tolist()
        ts = self.twist.timestamp
        if self.phi_lr.timestamp > ts:
            ts = self.phi_lr.timestamp
        if self._global:
            vx, vy, w = km.global_to_local(vx, vy, w, float(self.phi_gl.value))
            if self.phi_gl.timestamp > ts:
                ts = self.phi_gl.timestamp
        self.qd.value[...] = km.inverse_jacobi(vx, vy, w, self.phi_lr.value.tolist(), self._axes,
                                               self._radius, self._eccentricity, self._exact)
        self.qd.timestamp = ts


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
        self._fit = {"thesis": km.thesis_twist, "lstsq": km.lstsq_twist}.get(p.method)
        self._tolerance = p.coupling_tolerance if p.method == "thesis" else p.residual_threshold
        self._relative_tolerance = p.relative_tolerance
        self._links = km.motion_links(self._axes)
        self._zero_tolerance = p.zero_tolerance

    def step(self, t):
        directions = km.wheel_directions(self.phi_lr.value.tolist())
        u = km.wheel_velocities(self.qd.value.tolist(), directions, self._radius,
                                self._eccentricity)
        if self._fit is None:                            # method mean
            twist, slip = km.mean_twist(u, self._axes), km.NO_SLIP
        else:
            speed = max([math.hypot(ux, uy) for ux, uy in u])   # the fastest wheel
            q = km.body_points(directions, self._axes, self._eccentricity, self._exact)
            twist, slip = self._fit(u, q, self._tolerance + self._relative_tolerance * speed)
        state = km.motion_state(*twist, self._links, self._zero_tolerance)
        if state == 1:
            twist = (0.0, 0.0, 0.0)
        v = self.twist.value
        v[0], v[1], v[2] = twist
        v = self.slip.value
        v[0], v[1], v[2] = slip
        self.state.value = float(state)


@register("local_to_global")
class LocalToGlobal(Block):
    """(2-15): twist in {L} -> twist in {G}, rotated by the heading `phi_gl`."""

    Params = NoParams
    twist = Input(3, doc="twist (vx, vy, w) in {L}", unit="m/s, rad/s")
    phi_gl = Input((), doc="heading of {L} in {G}", unit="rad")
    out = Output(3, doc="twist (vx, vy, w) in {G}", unit="m/s, m/s, rad/s",
                 components=("vx", "vy", "w"))

    def step(self, t):
        vx, vy, w = self.twist.value.tolist()
        self.out.value[...] = km.local_to_global(vx, vy, w, float(self.phi_gl.value))


@register("global_to_local")
class GlobalToLocal(Block):
    """(2-4): twist in {G} -> twist in {L}, rotated by minus the heading `phi_gl`."""

    Params = NoParams
    twist = Input(3, doc="twist (vx, vy, w) in {G}", unit="m/s, rad/s")
    phi_gl = Input((), doc="heading of {L} in {G}", unit="rad")
    out = Output(3, doc="twist (vx, vy, w) in {L}", unit="m/s, m/s, rad/s",
                 components=("vx", "vy", "w"))

    def step(self, t):
        vx, vy, w = self.twist.value.tolist()
        self.out.value[...] = km.global_to_local(vx, vy, w, float(self.phi_gl.value))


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

    def setup(self):
        self._wrap = self.p.wrap
        self.reset()

    @action
    def reset(self):
        """Back to `initial_pose`; the next sample starts the clock."""
        self._x, self._y, self._phi = (float(v) for v in self.p.initial_pose)
        self._last = None
        self._write()

    @action
    def set_pose(self, x: float = 0.0, y: float = 0.0, phi: float | None = 0.0):
        """Set the pose (e.g. from a laser fix); integration continues from there.
        phi None: keep the heading (move {G}'s origin only)."""
        self._x, self._y = float(x), float(y)
        if phi is not None:
            self._phi = float(phi)
        self._write()

    def step(self, t):
        ts = self.twist.timestamp
        vx, vy, w = self.twist.value.tolist()
        last = self._last
        if last is not None:
            if ts < last:
                raise ValueError(f"block {self.name!r}: input 'twist' timestamp went backwards "
                                 f"({ts} ns after {last} ns)")
            if ts > last:
                self._x, self._y, self._phi = km.pose_increment(
                    self._x, self._y, self._phi, vx, vy, w, (ts - last) * 1e-9)
                if self._wrap:
                    self._phi = (self._phi + math.pi) % (2 * math.pi) - math.pi
        self._last = ts
        self._write()
        v = self.twist_g.value
        v[0], v[1], v[2] = km.local_to_global(vx, vy, w, self._phi)

    def _write(self):
        pose = self.pose
        pose.value[0], pose.value[1], pose.value[2] = self._x, self._y, self._phi
        self.phi_gl.value = self._phi
