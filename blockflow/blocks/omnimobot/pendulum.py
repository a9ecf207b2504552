"""The balanced rod: its equations (2-59 .. 2-62) and its cascaded tip/angle control (2.7.3).

The rod stands with its point on the platform and tilts by phi_x, phi_y (rad, positive
towards +x, +y of {G}); both axes obey (2-59) independently, driven by the base's
acceleration in {G}:

    phi_dd = d (-a_base cos phi + g sin phi) / (r^2 + d^2) - f_b phi_d        (2-59)
    x_tip  = x_base + l sin phi                                                (2-60, 2-62)
    phi    = atan(x_tip_dd / g)                                                (2-61)

with r = sqrt(J / m) the rod's radius of gyration (2-58). Rod numbers from the m-file
(Appendix A II): d = 0.08 m, J = 0.00038 kg m^2, m = 0.037 kg, l = 0.324 m.

The stage functions below are kernels on floats (`blockflow.compiler.jit`) so that each
stage can be checked by hand; `pendulum_control`'s kernel applies them per axis. The simulated rod that integrates (2-59),
`pendulum_plant`, and the thesis's disturbance (3.2) are in `blockflow.sim.pendulum_plant`.
"""

from __future__ import annotations

import math

from pydantic import Field

from ...block import Block, BlockParams, Input, Output, action
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register
from ...units import Hertz, Seconds
from .drive import clamp
from .robot import G, ROD_D, ROD_J, ROD_L, ROD_M

# m-file (Appendix A II): f0 = f / (4 pi D S) with S = 2, D = 1; fTip = 23, fAngle = 80
TIP_F0 = 23 / (4 * math.pi * 1.0 * 2)      # 0.9151 Hz -> kp = 33.06, kd = 11.5
ANGLE_F0 = 80 / (4 * math.pi * 1.0 * 2)    # 3.1831 Hz -> kp = 400, kd = 40 / 20 = 2


# ---- the stages, one equation each (kernels: `blockflow.compiler.jit`) -------------------
# sin and cos of an infinite angle: nan on both paths (Python's math raises there, numba
# gives nan), so a fault reaches the finite check as on the compiled path.
@kernel
def angular_acceleration(phi, phi_d, a_base, d, r2, f_b=0.0, g=G):
    """(2-59): the rod's angular acceleration from its angle, rate and the base acceleration."""
    if phi - phi != 0.0:
        phi = math.nan
    return d * (-a_base * math.cos(phi) + g * math.sin(phi)) / (r2 + d * d) - f_b * phi_d


@kernel
def base_acceleration(phi, phi_dd, phi_d, d, r2, f_b=0.0, g=G):
    """(2-59) solved for x_base_dd: the base acceleration that gives the rod `phi_dd`."""
    if phi - phi != 0.0:
        phi = math.nan
    return (g * math.sin(phi) - (phi_dd + f_b * phi_d) * (r2 + d * d) / d) / math.cos(phi)


@kernel
def desired_angle(tip_acceleration, g=G):
    """(2-61): the rod angle that carries the tip with `tip_acceleration`."""
    return math.atan(tip_acceleration / g)


@kernel
def tip_position(base, phi, l):
    """(2-60, 2-62): the tip's position from the base position and the rod angle."""
    return base + l * (math.sin(phi) if phi - phi == 0.0 else math.nan)


@kernel
def low_passed_difference(derivative, error, previous, started, alpha, dt):
    """A PD's derivative: the error's backward difference through a first-order low-pass
    (alpha = dt / (tau + dt); 1: no filter). Unchanged while there is no previous error
    (`started` false)."""
    if not started:
        return derivative
    return derivative + alpha * ((error - previous) / dt - derivative)


@kernel
def pd(kp, kd, error, derivative):
    """(2-35): a PD's output from the error and its derivative."""
    return kp * error + kd * derivative


K_FIELDS = ("kp_tip", "kd_tip", "kp_phi", "kd_phi", "alpha", "dt", "l", "d", "r2", "f_b", "g",
            "vmax", "windowed", "window")
"""`pendulum_control`'s constants, in order (vmax: inf for none; windowed: 1.0 with a
velocity window, else 0.0)."""
S_FIELDS = ("started", "e_tip", "de_tip", "e_phi", "de_phi", "phi_prev", "v")
"""Its state per axis, in order (started: 1.0 once the errors and the angle have a previous
value); the state is one row per axis (x, y)."""
S_SIZE = len(S_FIELDS)


@kernel
def axis_cascade(k, s, base, phi, tip_ref, measured_v):
    """One tick of one axis with its state row s (`pendulum_control`'s doc): (velocity
    command, tip, desired angle, base acceleration)."""
    kp_tip, kd_tip, kp_phi, kd_phi, alpha, dt, l, d, r2, f_b, g, vmax, windowed, window = k
    flag, e_tip, de_tip, e_phi, de_phi, phi_prev, v = s
    started = flag != 0.0
    tip = tip_position(base, phi, l)                                              # (2-60)
    e = tip_ref - tip
    de_tip = low_passed_difference(de_tip, e, e_tip, started, alpha, dt)
    e_tip = e
    phi_ref = desired_angle(pd(kp_tip, kd_tip, e, de_tip), g)                      # (2-61)
    e = phi_ref - phi
    de_phi = low_passed_difference(de_phi, e, e_phi, started, alpha, dt)
    phi_dd = pd(kp_phi, kd_phi, e, de_phi)
    rate = (phi - phi_prev) / dt if started else 0.0
    accel = base_acceleration(phi, phi_dd, rate, d, r2, f_b, g)                    # (2-59)
    v = clamp(v + accel * dt, -vmax, vmax)                        # forward Euler, limited
    if windowed != 0.0:                                           # anti-windup
        v = clamp(v, measured_v - window, measured_v + window)
    s[0], s[1], s[2], s[3], s[4], s[5], s[6] = 1.0, e_tip, de_tip, e, de_phi, phi, v
    return v, tip, phi_ref, accel


@kernel
def pendulum_step(k, s, base_pos, phi, tip_ref, w, base_vel, enable, t_pos, t_phi, t_ref, t_w,
                  t_vel, t_enable, velocity, twist, tip, phi_ref, accel):
    """One tick of `pendulum_control` (its doc) into its outputs; returns their stamp (the
    newest of the inputs', base_vel's only with a velocity window) five times, one per
    output."""
    windowed = k[12] != 0.0
    if enable < 0.5:
        for i in range(2):
            row = s[i]
            for j in range(S_SIZE):
                row[j] = 0.0                                      # reset: forgotten
            velocity[i] = phi_ref[i] = accel[i] = 0.0
            tip[i] = tip_position(base_pos[i], phi[i], k[6])
        twist[0] = twist[1] = twist[2] = 0.0
    else:
        for i in range(2):
            velocity[i], tip[i], phi_ref[i], accel[i] = axis_cascade(
                k, s[i], base_pos[i], phi[i], tip_ref[i], base_vel[i] if windowed else 0.0)
        twist[0], twist[1], twist[2] = velocity[0], velocity[1], w
    stamp = max(t_pos, t_phi, t_ref, t_w, t_enable)
    if windowed and t_vel > stamp:
        stamp = t_vel
    return stamp, stamp, stamp, stamp, stamp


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

    f0: Hertz = Field(..., gt=0, description="natural frequency [Hz]; w0 = 2 pi f0")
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
        _check_planar(self, "base_pos")
        if self.p.velocity_window is not None:       # (a window stays one when retuned)
            _check_planar(self, "base_vel")
        self._k = self.constants_of(self.p, self.dt)
        self._s = [[0.0] * S_SIZE, [0.0] * S_SIZE]
        # without a window base_vel is not read and may have any shape: zeros stand in
        self._planar_vel = self.base_vel.shape in ((2,), (3,))
        self._no_vel = [0.0, 0.0]
        measured = "base_vel" if self._planar_vel else "_no_vel"
        self.kernels = {"step": Kernel(pendulum_step, (
            f"_k, _s, base_pos, phi, tip_ref, w, {measured}, enable, @base_pos, @phi, "
            "@tip_ref, @w, @base_vel, @enable, velocity, twist, tip, phi_ref, accel "
            "-> @velocity, @twist, @tip, @phi_ref, @accel"))}

    @staticmethod
    def constants_of(p: Params, dt: float) -> list[float]:
        """The kernel's constants `K_FIELDS`: gains (2-35), r^2 = J / m (2-58), the
        derivatives' low-pass alpha = dt / (tau + dt) (1: none), the limits."""
        kp_tip, kd_tip = p.tip.resolve()
        kp_phi, kd_phi = p.angle.resolve()
        alpha = 1.0 if p.derivative_tau == 0 else dt / (p.derivative_tau + dt)
        vmax = math.inf if p.velocity_limit is None else p.velocity_limit
        window = p.velocity_window
        return [float(v) for v in (kp_tip, kd_tip, kp_phi, kd_phi, alpha, dt, p.l, p.d,
                                   p.J / p.m, p.f_b, p.g, vmax, window is not None,
                                   0.0 if window is None else window)]

    @property
    def constants(self) -> dict[str, float]:
        """The kernel's constants by name (`K_FIELDS`: the gains in use, for tests)."""
        return dict(zip(K_FIELDS, self._k))

    def retune(self, changed):
        """New gains (tip, angle: f0, D, kd_divisor, kp, kd), rod numbers, derivative_tau or
        limits: the derived numbers again; the state (errors, commands) is kept."""
        self._k = self.constants_of(self.p, self.dt)

    @action
    def reset(self):
        """Both axes: previous errors and angle forgotten, derivatives and commands 0."""
        for row in self._s:
            row[:] = [0.0] * S_SIZE

    def step(self, t):
        stamp = pendulum_step(self._k, self._s, self.base_pos.value.tolist(),
                              self.phi.value.tolist(), self.tip_ref.value.tolist(),
                              self.w.value, self.base_vel.value.tolist() if self._planar_vel
                              else self._no_vel, self.enable.value,
                              self.base_pos.timestamp, self.phi.timestamp,
                              self.tip_ref.timestamp, self.w.timestamp,
                              self.base_vel.timestamp, self.enable.timestamp, self.velocity.value,
                              self.twist.value, self.tip.value, self.phi_ref.value,
                              self.accel.value)[0]
        for signal in self.output_signals:
            signal.timestamp = stamp
