"""The balanced rod: its equations (2-59 .. 2-62) and its cascaded tip/angle control (2.7.3).

The rod stands with its point on the platform and tilts by phi_x, phi_y (rad, positive
towards +x, +y of {G}); both axes obey (2-59) independently, driven by the base's
acceleration in {G}:

    phi_dd = d (-a_base cos phi + g sin phi) / (r^2 + d^2) - f_b phi_d        (2-59)
    x_tip  = x_base + l sin phi                                                (2-60, 2-62)
    phi    = atan(x_tip_dd / g)                                                (2-61)

with r = sqrt(J / m) the rod's radius of gyration (2-58). Rod numbers from the m-file
(Appendix A II): d = 0.08 m, J = 0.00038 kg m^2, m = 0.037 kg, l = 0.324 m.

The stage functions below are plain float functions so that each stage can be checked by
hand; `pendulum_control` applies them per axis. The simulated rod that integrates (2-59),
`pendulum_plant`, and the thesis's disturbance (3.2) are in `blockflow.sim.pendulum_plant`.
"""

from __future__ import annotations

import math

from pydantic import Field

from ...block import Block, BlockParams, Input, Output, action
from ...registry import register
from ...units import Seconds
from .drive import clamp
from .robot import G, ROD_D, ROD_J, ROD_L, ROD_M

# m-file (Appendix A II): f0 = f / (4 pi D S) with S = 2, D = 1; fTip = 23, fAngle = 80
TIP_F0 = 23 / (4 * math.pi * 1.0 * 2)      # 0.9151 Hz -> kp = 33.06, kd = 11.5
ANGLE_F0 = 80 / (4 * math.pi * 1.0 * 2)    # 3.1831 Hz -> kp = 400, kd = 40 / 20 = 2


# ---- the stages, one equation each ----------------------------------------------------
def angular_acceleration(phi: float, phi_d: float, a_base: float, d: float, r2: float,
                         f_b: float = 0.0, g: float = G) -> float:
    """(2-59): the rod's angular acceleration from its angle, rate and the base acceleration."""
    return d * (-a_base * math.cos(phi) + g * math.sin(phi)) / (r2 + d * d) - f_b * phi_d


def base_acceleration(phi: float, phi_dd: float, phi_d: float, d: float, r2: float,
                      f_b: float = 0.0, g: float = G) -> float:
    """(2-59) solved for x_base_dd: the base acceleration that gives the rod `phi_dd`."""
    return (g * math.sin(phi) - (phi_dd + f_b * phi_d) * (r2 + d * d) / d) / math.cos(phi)


def desired_angle(tip_acceleration: float, g: float = G) -> float:
    """(2-61): the rod angle that carries the tip with `tip_acceleration`."""
    return math.atan(tip_acceleration / g)


def tip_position(base: float, phi: float, l: float) -> float:
    """(2-60, 2-62): the tip's position from the base position and the rod angle."""
    return base + l * math.sin(phi)


def low_passed_difference(derivative: float, error: float, previous: float | None,
                          alpha: float, dt: float) -> float:
    """A PD's derivative: the error's backward difference through a first-order low-pass
    (alpha = dt / (tau + dt); 1: no filter). Unchanged while there is no previous error."""
    if previous is None:
        return derivative
    return derivative + alpha * ((error - previous) / dt - derivative)


def pd(kp: float, kd: float, error: float, derivative: float) -> float:
    """(2-35): a PD's output from the error and its derivative."""
    return kp * error + kd * derivative


def pd_gains(f0: float, D: float, kd_divisor: float = 1.0) -> tuple[float, float]:
    """(2-35) with w0 = 2 pi f0: kp = w0^2, kd = 2 D w0 / kd_divisor (the m-file's kdPhi / 20)."""
    w0 = 2 * math.pi * f0
    return w0 * w0, 2 * D * w0 / kd_divisor


def _check_planar(block: Block, port: str) -> None:
    """A planar input is (x, y) or (x, y, third); anything else is a wiring mistake."""
    shape = getattr(block, port).shape
    if shape not in ((2,), (3,)):
        raise ValueError(f"block {block.name!r} ({block.type_name}): input {port!r} must have "
                         f"shape (2,) or (3,), got {'scalar' if shape == () else shape}")


# ---- parameter models ------------------------------------------------------------------
class RodParams(BlockParams):
    """The rod (m-file Appendix A II) and gravity."""

    d: float = Field(ROD_D, gt=0, description="point to centre of mass [m]")
    J: float = Field(ROD_J, gt=0, description="inertia about the centre of mass [kg m^2]")
    m: float = Field(ROD_M, gt=0, description="mass [kg]")
    l: float = Field(ROD_L, gt=0, description="point to tip [m]")
    g: float = Field(G, gt=0, description="gravity [m/s^2]")
    f_b: float = Field(0.0, ge=0, description="friction factor in the point (2-56) [1/s]")


class Gains(BlockParams):
    """PD gains from f0, D (2-35, 2-37) or given directly (kp, kd override the computed ones)."""

    f0: float = Field(..., gt=0, description="natural frequency [Hz]; w0 = 2 pi f0")
    D: float = Field(1.0, ge=0, description="damping ratio")
    kd_divisor: float = Field(1.0, gt=0, description="kd is divided by this (m-file kdPhi/20)")
    kp: float | None = Field(None, ge=0, description="proportional gain; overrides w0^2")
    kd: float | None = Field(None, ge=0, description="derivative gain; overrides 2 D w0")

    def resolve(self) -> tuple[float, float]:
        kp, kd = pd_gains(self.f0, self.D, self.kd_divisor)
        return (kp if self.kp is None else self.kp), (kd if self.kd is None else self.kd)


# ---- the control -----------------------------------------------------------------------
@register("pendulum_control")
class PendulumControl(Block):
    """Cascaded rod control per axis in {G} (2.7.3, Fig. 27, 28).

    tip = base_pos + l sin phi (2-60) → tip PD → desired tip acceleration → desired angle
    (2-61) → angle PD → desired angular acceleration → base acceleration from (2-59) solved
    for x_base_dd (the rod's rate for f_b from the angle's backward difference) → integrated
    (forward Euler, this tick included) to the velocity command. The PDs act on the error
    and its backward difference (optionally low-passed with `derivative_tau`). With
    `enable` < 0.5 (no rod) the command is 0 and the integrator and differences restart.
    Anti-windup (`velocity_window`): the command is kept within ± that of the base's
    measured velocity `base_vel`, so it cannot run away from a drive at its torque limit.
    Default gains: the thesis's best simulation (3.2.2, m-file fTip = 23, fAngle = 80):
    tip kp = 33.06, kd = 11.5; angle kp = 400, kd = 2.
    """

    class Params(RodParams):
        tip: Gains = Field(Gains(f0=TIP_F0, D=1.0), description="tip position PD")
        angle: Gains = Field(Gains(f0=ANGLE_F0, D=1.0, kd_divisor=20.0),
                             description="rod angle PD")
        derivative_tau: Seconds = Field(0.0, ge=0, description="time constant of a first-order "
                                        "low-pass on both PDs' derivatives [s]; 0: none")
        velocity_limit: float | None = Field(None, gt=0, description="|command| per axis "
                                             "[m/s]; the integrator stops at it; None: none")
        velocity_window: float | None = Field(None, gt=0, description="anti-windup: the "
                                              "command stays within ± this of base_vel per "
                                              "axis [m/s]; None: off")

    stamp = "self"        # base_vel's stamp counts only with velocity_window (its value too)
    base_pos = Input(None, unit="m", doc="base position in {G} from odometry: (x, y) or the "
                     "pose (x, y, phi_GL); x and y are used")
    phi = Input(2, unit="rad", doc="measured rod angles (x, y)")
    tip_ref = Input(2, unit="m", doc="tip setpoint (x, y) in {G}")
    w = Input((), default=0.0, unit="rad/s", doc="rotation rate passed on in `twist`")
    base_vel = Input(None, default=(0.0, 0.0), unit="m/s", doc="the base's measured "
                     "velocity in {G}: (vx, vy) or (vx, vy, w); used with velocity_window")
    enable = Input((), default=1.0, doc="0: no rod — command 0, integrator reset")
    velocity = Output(2, unit="m/s", doc="velocity command (x, y) in {G}")
    twist = Output(3, unit="m/s, m/s, rad/s", doc="(velocity x, velocity y, w) in {G} for the "
                   "robot control; all 0 when disabled", components=("vx", "vy", "w"))
    tip = Output(2, unit="m", doc="tip position from odometry and angle (2-60)",
                 components=("x", "y"))
    phi_ref = Output(2, unit="rad", doc="desired rod angles (2-61)")
    accel = Output(2, unit="m/s^2", doc="commanded base acceleration (2-59 solved)")

    def setup(self):
        p = self.p
        _check_planar(self, "base_pos")
        if p.velocity_window is not None:
            _check_planar(self, "base_vel")
        tau = p.derivative_tau
        self._axes = [AxisCascade(p, self.dt, 1.0 if tau == 0 else self.dt / (tau + self.dt))
                      for _ in (0, 1)]
        self._window = p.velocity_window

    def retune(self, changed):
        """New gains (tip, angle: f0, D, kd_divisor, kp, kd), rod numbers, derivative_tau or
        limits: each axis's derived numbers again; its state (errors, command) is kept."""
        p, dt = self.p, self.dt
        alpha = 1.0 if p.derivative_tau == 0 else dt / (p.derivative_tau + dt)
        for axis in self._axes:
            axis.derive(p, alpha)

    @action
    def reset(self):
        for axis in self._axes:
            axis.reset()

    def step(self, t):
        pos = self.base_pos.value
        base = (pos.item(0), pos.item(1))
        phi = self.phi.value.tolist()
        out_v, out_tip, out_ref, out_acc = (self.velocity.value, self.tip.value,
                                            self.phi_ref.value, self.accel.value)
        if self.enable.value < 0.5:
            for i, axis in enumerate(self._axes):
                axis.reset()
                out_v[i] = out_ref[i] = out_acc[i] = 0.0
                out_tip[i] = tip_position(base[i], phi[i], axis.l)
            self.twist.value[:] = 0.0
        else:
            ref = self.tip_ref.value.tolist()
            measured = self.base_vel.value.tolist() if self._window is not None else (0.0, 0.0)
            for i, axis in enumerate(self._axes):
                out_v[i], out_tip[i], out_ref[i], out_acc[i] = axis.step(base[i], phi[i], ref[i],
                                                                         measured[i])
            twist = self.twist.value
            twist[0], twist[1], twist[2] = out_v[0], out_v[1], self.w.value
        stamp = max(self.base_pos.timestamp, self.phi.timestamp, self.tip_ref.timestamp,
                    self.w.timestamp, self.enable.timestamp)
        if self._window is not None and self.base_vel.timestamp > stamp:
            stamp = self.base_vel.timestamp
        for signal in self.output_signals:
            signal.timestamp = stamp


class AxisCascade:
    """One axis of `pendulum_control`: its gains and state, and one tick of the cascade."""

    __slots__ = ("kp_tip", "kd_tip", "kp_phi", "kd_phi", "alpha", "dt", "l", "d", "r2", "f_b",
                 "g", "vmax", "window", "e_tip", "de_tip", "e_phi", "de_phi", "phi_prev", "v")

    def __init__(self, p: PendulumControl.Params, dt: float, alpha: float):
        self.dt = dt
        self.derive(p, alpha)
        self.reset()

    def derive(self, p: PendulumControl.Params, alpha: float) -> None:
        """The numbers the cascade takes from the params: gains (2-35), r^2 = J / m (2-58)."""
        self.kp_tip, self.kd_tip = p.tip.resolve()
        self.kp_phi, self.kd_phi = p.angle.resolve()
        self.alpha = alpha
        self.l, self.d, self.r2, self.f_b, self.g = p.l, p.d, p.J / p.m, p.f_b, p.g
        self.vmax = math.inf if p.velocity_limit is None else p.velocity_limit
        self.window = p.velocity_window

    def reset(self):
        """Previous errors and angle forgotten (None: the first tick), derivatives and
        velocity command 0."""
        self.e_tip = self.e_phi = self.phi_prev = None
        self.de_tip = self.de_phi = self.v = 0.0

    def step(self, base: float, phi: float, tip_ref: float, measured_v: float):
        """(velocity command, tip, desired angle, base acceleration) of this tick."""
        dt = self.dt
        tip = tip_position(base, phi, self.l)                                    # (2-60)
        e = tip_ref - tip
        self.de_tip = low_passed_difference(self.de_tip, e, self.e_tip, self.alpha, dt)
        self.e_tip = e
        phi_ref = desired_angle(pd(self.kp_tip, self.kd_tip, e, self.de_tip), self.g)  # (2-61)
        e = phi_ref - phi
        self.de_phi = low_passed_difference(self.de_phi, e, self.e_phi, self.alpha, dt)
        self.e_phi = e
        phi_dd = pd(self.kp_phi, self.kd_phi, e, self.de_phi)
        rate = 0.0 if self.phi_prev is None else (phi - self.phi_prev) / dt
        self.phi_prev = phi
        accel = base_acceleration(phi, phi_dd, rate, self.d, self.r2, self.f_b, self.g)  # (2-59)
        v = clamp(self.v + accel * dt, -self.vmax, self.vmax)      # forward Euler, limited
        if self.window is not None:                                # anti-windup
            v = clamp(v, measured_v - self.window, measured_v + self.window)
        self.v = v
        return v, tip, phi_ref, accel
