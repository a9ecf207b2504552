"""The simulated OmniMoBot: six DC motors on three active caster wheels (thesis ch. 2, Table 5).

Geometry. Steering axis i sits at l_i in the body frame {L}; the wheel frame {R}_i is rotated
by the steering angle phi_i against {L}, so its absolute angle is a_i = phi_GL + phi_i, with
e = (cos a, sin a), e_perp = (−sin a, cos a). The contact point lies at the eccentricity d
along e: C_i = A_i + d·e (the geometry for which the sign of (2-1, 2-2) holds; the wheel
trails, i.e. rolls backwards in {R}, in steady motion). With the body twist V = (vx, vy, w)
in {G} and v_A = (vx, vy) + w × R(phi_GL) l_i, the contact velocity is
v_C = v_A + d (w + phid_i) e_perp, and the two no-slip constraints at the contact are

    rolling        e · v_C      = R psid_i   →  psid_i = e · v_A / R
    no side slip   e_perp · v_C = 0          →  phid_i = −e_perp · v_A / d − w

(the "exact" steering form; (2-2) drops the − w). The six constraints leave the body twist
as the 3 degrees of freedom: qdot = S(q) V with S = [I; rows above].

Dynamics. Kinetic energy T = ½ m |v|² + ½ I_z w² + Σ ½ J_j qd_j², with the joint inertias
J_j at the gear outputs (motor rotor, encoder, gears, wheel: Tables 2 and 4, "constant"
parts) and the robot's mass and yaw inertia carried by the body. Torques τ_j of the motors
act on the joints; the constraint forces do no work, so projecting with S (Kane/Maggi):

    (Sᵀ M S) dV/dt = Sᵀ (τ − M Ṡ V)

Driving straight this reproduces the load of (2-55): J_w + m R²/3 = 0.0343 kg m² per wheel.
Motors (0-5 with L neglected, L/R = 0.28 ms < 1 ms tick): u = U_bridge (duty_a − duty_b),
i = (u − km i_g qd) / R_a, τ = i_g km i − b qd. With `power` = 0 the bridges are off: i = 0.
Integrated with RK4 (`substeps` per tick), duty cycles held over the tick.

Slip: during a `slip` window either the wheel's two contact constraints are dropped (`ratio`
null: the contact slides; its joints move by their own torques, coupled to the body only by a
viscous contact force F = −slip_damping · v_slip, 0: frictionless), or the wheel keeps its
side grip but spins with longitudinal slip `ratio` s: e · v_C = (1 − s) R psid (s > 0: it
turns faster than it rolls, as on sand). A frictionless sliding wheel under the joint
controller still follows its (consistent) setpoint, so only the `ratio` form makes the
measured joint rates disagree with the body's motion. When a window starts or ends the
constraints change as an inelastic impact (generalised momentum Sᵀ M qdot conserved).

Encoders: `counts` are cumulative counter values like an fLink counter: floor of the motor
angle in ticks since start (steering relative to its initial, unknown, angle), wrapping
modulo 2^counter_bits (signed). The `encoder` block forms the deltas.

The tick is two kernels (`blockflow.compiler`): `robot_outputs` (step) and `robot_update`
(update, with the slip windows as tables), over the state vector, the constants (one float
vector, `Constants` flattened, read by index) and `last` (what the update leaves for the
next outputs). The block calls them compiled (numba) in Python too; a compiled domain runs
them in its segment.
"""

from __future__ import annotations

import math
from typing import NamedTuple, get_type_hints

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..blocks.omnimobot import robot
from ..block import Block, BlockParams, Input, Output, action
from ..blocks.core.sources import elapsed
from ..registry import register
from ..units import Seconds
from .integrate import rk4
from ..compiler.contract import Kernel
from ..compiler.jit import constants, floats, integers, kernel, offsets, to_vector, vector

TWO_PI = 2.0 * math.pi

# Tables 2 and 4: inertias at the gear output without the robot's share [kg m^2]
DRIVE_JOINT_INERTIA = 11.962e-3
STEER_JOINT_INERTIA = 29.557e-3
ROBOT_MASS = 3 * 8.9        # (2-41): a third of the robot's mass is 8.9 kg


# ---- the state vector: named views ---------------------------------------------------
POSE = slice(0, 3)              # x, y, phi_GL in {G}
TWIST = slice(3, 6)             # vx, vy, w in {G}
STEERING = slice(6, 9)          # steering angles phi_LR
WHEELS = slice(9, 12)           # wheel angles psi
STEERING_RATES = slice(12, 15)  # their rates (constrained wheels: S V, see `project_rates`)
WHEEL_RATES = slice(15, 18)
STATE_SIZE = 18
STEERING0, WHEELS0, STEERING_RATES0, WHEEL_RATES0 = 6, 9, 12, 15   # their first indices
X, Y, HEADING, VX, VY, W = range(6)     # the pose's and twist's components
# the input held over a tick: the six motor voltages (joints 0..2 drive, 3..5 steer), power
DRIVE, STEER, POWER = slice(0, 3), slice(3, 6), 6     # (`update` relies on this order)
INPUT_SIZE = 7


class Constants(NamedTuple):
    """The plant's numbers as its kernels read them (`kernel.constants`); per wheel: tuples."""

    axis_x: tuple            # steering axis l_i in {L} [m]
    axis_y: tuple
    eccentricity: float      # d [m]
    radius: tuple            # rolling radius: R, or R (1 - s) in a slip window with ratio s
    nominal_radius: float    # R, for the contact velocity of a sliding wheel
    sliding: tuple           # the wheel's contact constraints dropped
    slip_damping: float      # [N s/m] contact force of a sliding wheel
    mass: float
    yaw_inertia: float
    drive_inertia: tuple     # J at the gear outputs [kg m^2]
    steer_inertia: tuple
    drive_torque_per_volt: tuple    # i_g km / R_a
    steer_torque_per_volt: tuple
    drive_emf_damping: tuple        # i_g^2 km^2 / R_a
    steer_emf_damping: tuple
    drive_friction: tuple           # viscous b
    steer_friction: tuple


# the constants as the kernels read them (`constants`): index of each field's first item
(AXIS_X, AXIS_Y, ECCENTRICITY, RADIUS, NOMINAL_RADIUS, SLIDING, SLIP_DAMPING, MASS, YAW_INERTIA,
 DRIVE_INERTIA, STEER_INERTIA, DRIVE_TORQUE_PER_VOLT, STEER_TORQUE_PER_VOLT, DRIVE_EMF_DAMPING,
 STEER_EMF_DAMPING, DRIVE_FRICTION, STEER_FRICTION, CONSTANTS_SIZE) = offsets(
    3 if kind is tuple else 1 for kind in get_type_hints(Constants).values())
# what the last tick's update leaves for the next step to output (`last`)
ACCEL, VOLTAGE, CURRENT, LAST_SIZE = 0, 3, 9, 15
TWO_52 = 2.0 ** 52


@kernel
def caster_geometry(theta, phi, lx, ly):
    """(cos a, sin a, r_x, r_y): the wheel direction e at a = phi_GL + phi_LR and the steering
    axis r = R(phi_GL) l in {G}."""
    ct, st = math.cos(theta), math.sin(theta)
    a = theta + phi
    return math.cos(a), math.sin(a), ct * lx - st * ly, st * lx + ct * ly


@kernel
def contact_rows(c, s, rx, ry, radius, d):
    """One caster's two rows of S (coefficients of vx, vy, w in {G}): rolling
    psid = e · v_A / R, no side slip phid = -e_perp · v_A / d - w (module docstring)."""
    e_r = c * rx + s * ry               # e . r
    r_x_e = s * rx - c * ry             # (r x e)_z
    return (c / radius, s / radius, r_x_e / radius,
            s / d, -c / d, -e_r / d - 1.0)


@kernel
def solve3(a00, a01, a02, a11, a12, a22, b0, b1, b2):
    """The symmetric 3 x 3 system A x = b by cofactors (Cramer)."""
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    return ((c00 * b0 + c01 * b1 + c02 * b2) / det,
            (c01 * b0 + c11 * b1 + c12 * b2) / det,
            (c02 * b0 + c12 * b1 + c22 * b2) / det)


@kernel
def motor_torque(u, rate, power, torque_per_volt, emf_damping, friction):
    """(0-5) with L neglected at the gear output: i_g km (u - i_g km qd) / R_a - b qd;
    power 0: bridges off, no current."""
    return power * (torque_per_volt * u - emf_damping * rate) - friction * rate


@kernel
def rates(x, u, c):
    """d state / dt for the held motor voltages and power u (module docstring): Kane's
    (S^T M S) dV/dt = S^T (tau - M Sdot V) with the rolling wheels' rows of S; a sliding
    wheel's joints move by their own torques and the contact force. The rolling wheels'
    joint rates are S V, set by `project_rates` after each step, not integrated (rate 0)."""
    d = c[ECCENTRICITY]
    theta, vx, vy, w = x[HEADING], x[VX], x[VY], x[W]
    phi, steer_rate, wheel_rate = x[STEERING], x[STEERING_RATES], x[WHEEL_RATES]
    drive_u, steer_u, power = u[DRIVE], u[STEER], u[POWER]
    w2 = w * w
    a00 = a11 = c[MASS]
    a22 = c[YAW_INERTIA]
    a01 = a02 = a12 = 0.0
    b0 = b1 = b2 = 0.0
    phid, psid, steer_acc, wheel_acc = vector(3), vector(3), vector(3), vector(3)
    for i in range(3):
        cs, sn, rx, ry = caster_geometry(theta, phi[i], c[AXIS_X + i], c[AXIS_Y + i])
        vax, vay = vx - w * ry, vy + w * rx                 # v_A
        jw, js = c[DRIVE_INERTIA + i], c[STEER_INERTIA + i]
        if c[SLIDING + i] == 0.0:
            radius = c[RADIUS + i]
            e_va = cs * vax + sn * vay
            ep_va = -sn * vax + cs * vay
            psid[i] = e_va / radius                         # the rows of S applied to V
            phid[i] = -ep_va / d - w
            alpha_dot = w + phid[i]
            tw = motor_torque(drive_u[i], psid[i], power, c[DRIVE_TORQUE_PER_VOLT + i],
                              c[DRIVE_EMF_DAMPING + i], c[DRIVE_FRICTION + i])
            ts = motor_torque(steer_u[i], phid[i], power, c[STEER_TORQUE_PER_VOLT + i],
                              c[STEER_EMF_DAMPING + i], c[STEER_FRICTION + i])
            rw0, rw1, rw2, rs0, rs1, rs2 = contact_rows(cs, sn, rx, ry, radius, d)
            bias_w = (-w2 * (cs * rx + sn * ry) + alpha_dot * ep_va) / radius   # Sdot V
            bias_s = (-(w2 * (sn * rx - cs * ry)) + alpha_dot * e_va) / d
            a00 += jw * rw0 * rw0 + js * rs0 * rs0          # S^T M S
            a11 += jw * rw1 * rw1 + js * rs1 * rs1
            a22 += jw * rw2 * rw2 + js * rs2 * rs2
            a01 += jw * rw0 * rw1 + js * rs0 * rs1
            a02 += jw * rw0 * rw2 + js * rs0 * rs2
            a12 += jw * rw1 * rw2 + js * rs1 * rs2
            fw = tw - jw * bias_w                           # S^T (tau - M Sdot V)
            fs = ts - js * bias_s
            b0 += rw0 * fw + rs0 * fs
            b1 += rw1 * fw + rs1 * fs
            b2 += rw2 * fw + rs2 * fs
            wheel_acc[i] = steer_acc[i] = 0.0
        else:
            psid[i], phid[i] = wheel_rate[i], steer_rate[i]
            tw = motor_torque(drive_u[i], psid[i], power, c[DRIVE_TORQUE_PER_VOLT + i],
                              c[DRIVE_EMF_DAMPING + i], c[DRIVE_FRICTION + i])
            ts = motor_torque(steer_u[i], phid[i], power, c[STEER_TORQUE_PER_VOLT + i],
                              c[STEER_EMF_DAMPING + i], c[STEER_FRICTION + i])
            if c[SLIP_DAMPING] > 0.0:        # F = -slip_damping v_C on the body and joints
                alpha_dot = w + phid[i]
                rn = c[NOMINAL_RADIUS]
                fx = -c[SLIP_DAMPING] * (vax - d * alpha_dot * sn - rn * psid[i] * cs)
                fy = -c[SLIP_DAMPING] * (vay + d * alpha_dot * cs - rn * psid[i] * sn)
                b0 += fx
                b1 += fy
                b2 += fx * (-ry - d * sn) + fy * (rx + d * cs)
                tw += -rn * (cs * fx + sn * fy)
                ts += d * (-sn * fx + cs * fy)
            wheel_acc[i] = tw / jw
            steer_acc[i] = ts / js
    dv = vector(3)
    dv[0], dv[1], dv[2] = solve3(a00, a01, a02, a11, a12, a22, b0, b1, b2)
    out = vector(STATE_SIZE)
    out[POSE] = x[TWIST]
    out[TWIST] = dv
    out[STEERING] = phid
    out[WHEELS] = psid
    out[STEERING_RATES] = steer_acc
    out[WHEEL_RATES] = wheel_acc
    return out


step_rk4 = rk4(rates)


@kernel
def project_rates(x, c):
    """The rolling wheels' joint rates := S V (in place): the constraints hold exactly."""
    theta, vx, vy, w = x[HEADING], x[VX], x[VY], x[W]
    phi, steer_rate, wheel_rate = x[STEERING], x[STEERING_RATES], x[WHEEL_RATES]
    for i in range(3):
        if c[SLIDING + i] == 0.0:
            cs, sn, rx, ry = caster_geometry(theta, phi[i], c[AXIS_X + i], c[AXIS_Y + i])
            rw0, rw1, rw2, rs0, rs1, rs2 = contact_rows(cs, sn, rx, ry, c[RADIUS + i],
                                                        c[ECCENTRICITY])
            wheel_rate[i] = rw0 * vx + rw1 * vy + rw2 * w
            steer_rate[i] = rs0 * vx + rs1 * vy + rs2 * w
    x[STEERING_RATES] = steer_rate      # Python's slices are copies (compiled: views)
    x[WHEEL_RATES] = wheel_rate


@kernel
def advance(x, u, c, h, steps):
    """The state `steps` RK4 steps of h on, the constraints then made exact."""
    x = step_rk4(x, u, c, h, steps)
    project_rates(x, c)
    return x


@kernel
def impact(x, c):
    """The twist after the constraints change (a slip window starts or ends): inelastic, the
    generalised momentum S^T M qdot of the new constraints kept; then `project_rates`."""
    theta, vx, vy, w = x[HEADING], x[VX], x[VY], x[W]
    phi, steer_rate, wheel_rate = x[STEERING], x[STEERING_RATES], x[WHEEL_RATES]
    a00 = a11 = c[MASS]
    a22 = c[YAW_INERTIA]
    a01 = a02 = a12 = 0.0
    b0, b1, b2 = c[MASS] * vx, c[MASS] * vy, c[YAW_INERTIA] * w
    for i in range(3):
        if c[SLIDING + i] != 0.0:
            continue
        cs, sn, rx, ry = caster_geometry(theta, phi[i], c[AXIS_X + i], c[AXIS_Y + i])
        rw0, rw1, rw2, rs0, rs1, rs2 = contact_rows(cs, sn, rx, ry, c[RADIUS + i], c[ECCENTRICITY])
        jw, js = c[DRIVE_INERTIA + i], c[STEER_INERTIA + i]
        qw, qs = wheel_rate[i], steer_rate[i]
        b0 += rw0 * jw * qw + rs0 * js * qs
        b1 += rw1 * jw * qw + rs1 * js * qs
        b2 += rw2 * jw * qw + rs2 * js * qs
        a00 += jw * rw0 * rw0 + js * rs0 * rs0
        a11 += jw * rw1 * rw1 + js * rs1 * rs1
        a22 += jw * rw2 * rw2 + js * rs2 * rs2
        a01 += jw * rw0 * rw1 + js * rs0 * rs1
        a02 += jw * rw0 * rw2 + js * rs0 * rs2
        a12 += jw * rw1 * rw2 + js * rs1 * rs2
    x[VX], x[VY], x[W] = solve3(a00, a01, a02, a11, a12, a22, b0, b1, b2)
    project_rates(x, c)


@kernel
def counter(angle, scale, half, modulus):
    """An fLink counter: floor(angle · scale) ticks, wrapped into [-half, half) (modulus:
    2 half; 0: no wrap). In floats, exact up to 2^52 ticks; beyond (and nan, ±inf) the
    value as it is."""
    v = angle * scale
    if not abs(v) < TWO_52:
        return v
    f = math.floor(v) + 0.0
    if modulus != 0.0 and (f < -half or f >= half):
        f = (f + half) % modulus - half
    return f


@kernel
def robot_outputs(x, last, phi0, tick_scale, half, modulus, sensors, window,
                  counts, pose, twist, accel, phi_lr, qd, homing_sensor, voltage, current):
    """The outputs at the tick's time from the state (`RobotPlant.step`): the counters of
    the motor angles (steering relative to phi0), the true pose, twist and joint rates (6:
    wheels, then steering), the homing sensors and what the last update left (`last`)."""
    for i in range(3):
        steering = x[STEERING0 + i]
        counts[i] = counter(x[WHEELS0 + i], tick_scale[i], half, modulus)
        counts[3 + i] = counter(steering - phi0[i], tick_scale[3 + i], half, modulus)
        pose[i] = x[i]
        twist[i] = x[VX + i]
        accel[i] = last[ACCEL + i]
        phi_lr[i] = steering
        qd[i] = x[WHEEL_RATES0 + i]
        qd[3 + i] = x[STEERING_RATES0 + i]
        homing_sensor[i] = 1.0 if (steering - sensors[i]) % TWO_PI < window else 0.0
    for j in range(6):
        voltage[j] = last[VOLTAGE + j]
        current[j] = last[CURRENT + j]


@kernel
def contacts_at(c, nominal, wheel, start, end, ratio, windows, t):
    """c's contacts (sliding flags, rolling radii) at time t (ns): the nominal ones but in a
    slip window (wheel, [start, end), ratio; nan: sliding), the later window winning.
    True when they changed."""
    changed = False
    for i in range(3):
        sliding, radius = nominal[SLIDING + i], nominal[RADIUS + i]
        for k in range(windows):
            if wheel[k] == i and start[k] <= t < end[k]:
                if ratio[k] != ratio[k]:
                    sliding = 1.0
                else:
                    radius = nominal[NOMINAL_RADIUS] * (1.0 - ratio[k])
        if sliding != c[SLIDING + i] or radius != c[RADIUS + i]:
            changed = True
            c[SLIDING + i], c[RADIUS + i] = sliding, radius
    return changed


@kernel
def robot_update(x, c, last, nominal, wheel, start, end, ratio, windows, t, clock, duty_a,
                 duty_b, power_in, bridge_voltage, resistance, emf_per_rate, dt, substeps):
    """One tick of the plant (`RobotPlant.update`): the contacts at t (a change: `impact`),
    t counted from the first tick (`elapsed` over `clock`; on the wall clock t is the
    monotonic clock's), the motor voltages u = U_bridge (duty_a - duty_b) (each duty clamped
    to 0..1, nan passes) held over the tick, `substeps` RK4 steps of x (in place), and for the next
    outputs (`last`) the tick's mean acceleration, the voltages and the currents
    i = (u - km i_g qd) / R_a (0 with the power off)."""
    t = elapsed(clock, t)
    if windows:
        if contacts_at(c, nominal, wheel, start, end, ratio, windows, t):
            impact(x, c)
    power = 1.0 if power_in > 0.5 else 0.0
    u = vector(INPUT_SIZE)
    for j in range(6):
        a, b = float(duty_a[j]), float(duty_b[j])
        u[j] = bridge_voltage * ((0.0 if a < 0.0 else (1.0 if a > 1.0 else a))
                                 - (0.0 if b < 0.0 else (1.0 if b > 1.0 else b)))
    u[POWER] = power
    vx, vy, w = x[VX], x[VY], x[W]
    x[:] = advance(x, u, c, dt / substeps, substeps)
    last[ACCEL] = (x[VX] - vx) / dt
    last[ACCEL + 1] = (x[VY] - vy) / dt
    last[ACCEL + 2] = (x[W] - w) / dt
    for j in range(6):
        rate = x[WHEEL_RATES0 + j] if j < 3 else x[STEERING_RATES0 + j - 3]
        last[VOLTAGE + j] = power * u[j]
        last[CURRENT + j] = power * (u[j] - emf_per_rate[j] * rate) / resistance


class SlipWindow(BlockParams):
    wheel: int = Field(ge=0, le=2, description="wheel 0..2 whose contact slides")
    start: Seconds = Field(description="start of the window [s]")
    end: Seconds = Field(description="end of the window [s]")
    ratio: float | None = Field(None, gt=-1, lt=1, description="longitudinal slip s: the "
                                "wheel turns 1/(1-s) times as fast as it rolls; null: the "
                                "contact slides freely (constraints dropped)")

    @model_validator(mode="after")
    def _order(self):
        if self.end <= self.start:
            raise ValueError(f"slip window end ({self.end} s) must be after start ({self.start} s)")
        return self


STEP = ("state, _last, _phi0, _tick_scale, _half, _modulus, _sensors, _window, counts, pose, "
        "twist, accel, phi_lr, qd, homing_sensor, voltage, current")
UPDATE = ("state, _c, _last, _nominal_c, _slip_wheel, _slip_start, _slip_end, _slip_ratio, "
          "_windows, t, _clock, duty_a, duty_b, power, _ub, _ra, _emf_per_rate, dt, "
          "p.substeps")
"""The plant's kernels' arguments: `RobotPlant.step` and `update` call them so."""


def _pairs(value, name):
    if len(value) != 3 or any(len(p) != 2 for p in value):
        raise ValueError(f"{name} must be three (x, y) pairs")
    return value


@register("robot_plant")
class RobotPlant(Block):
    """Simulated OmniMoBot with exact no-slip caster constraints (see the module docstring).

    Inputs: `duty_a`, `duty_b` (6, 0..1), `power` (1.0 on, 0.0 = safety relay cut).
    Outputs (state at the tick's time t): `counts` (6, encoder counters), `pose` (x, y,
    phi_GL) and `twist` (vx, vy, w) in {G}, `accel` (ax, ay, wdot) in {G} averaged over the
    last tick, `phi_lr` (3, true steering angles, continuous), `qd` (6, true joint rates),
    `homing_sensor` (3: 1.0 while steering angle mod 2π is in [sensor, sensor + window)),
    `voltage` (6, applied during the last tick), `current` (6, last tick's end).
    """

    calls_compiled_kernels = True

    feedthrough = False
    stamp = "clock"       # measurements of the state at the tick's time t

    class Params(BlockParams):
        wheel_radius: float = Field(robot.WHEEL_RADIUS, gt=0, description="R [m]")
        eccentricity: float = Field(robot.ECCENTRICITY, gt=0, description="d [m]")
        axis_positions: list[list[float]] = Field([list(p) for p in robot.AXIS_POSITIONS],
                                                  description="steering axes in {L} [m]")
        gear_ratios: list[float] = Field(list(robot.GEAR_RATIOS), description="per axis")
        km: float = Field(robot.MOTOR_KM, gt=0, description="torque / back-EMF constant [Nm/A]")
        resistance: float = Field(robot.MOTOR_RESISTANCE, gt=0, description="armature R_a [Ohm]")
        bridge_voltage: float = Field(robot.BRIDGE_VOLTAGE, gt=0, description="[V]")
        mass: float = Field(ROBOT_MASS, gt=0, description="robot mass [kg] (2-41)")
        yaw_inertia: float = Field(2.4, gt=0, description="robot yaw inertia about P [kg m^2] "
                                   "(not in the thesis; ~ m · (0.3 m)^2)")
        joint_inertia: list[float] = Field([DRIVE_JOINT_INERTIA] * 3 + [STEER_JOINT_INERTIA] * 3,
                                           description="per joint at the gear output [kg m^2] "
                                           "(Tables 2, 4 without the robot's share)")
        joint_friction: list[float] = Field([0.0] * 6, description="viscous [Nm s/rad] per joint")
        encoder_ticks: int = Field(robot.ENCODER_TICKS, gt=0, description="per motor revolution")
        counter_bits: int | None = Field(32, ge=2, le=64, description="counter width; null: no wrap")
        initial_pose: list[float] = Field([0.0, 0.0, 0.0], description="x, y [m], phi_GL [rad]")
        initial_steering: list[float] = Field([0.0, 0.0, 0.0], description="phi_LR [rad]")
        initial_twist: list[float] = Field([0.0, 0.0, 0.0], description="vx, vy [m/s], w [rad/s] in {G}")
        homing_sensor_angles: list[float] = Field(list(robot.HOMING_SENSOR_ANGLES),
                                                  description="steering angles of the sensors [rad]")
        homing_window: float = Field(0.02, gt=0, description="sensor active width [rad]")
        slip: list[SlipWindow] = Field([], description="windows in which a wheel's contact slides")
        slip_damping: float = Field(0.0, ge=0, description="contact force while sliding [N s/m]")
        substeps: int = Field(1, ge=1, le=1000, description="RK4 steps per tick")

        @field_validator("axis_positions")
        @classmethod
        def _axes3(cls, v):
            return _pairs(v, "axis_positions")

        @model_validator(mode="after")
        def _lengths(self):
            for name, n in (("gear_ratios", 6), ("joint_inertia", 6), ("joint_friction", 6),
                            ("initial_pose", 3), ("initial_steering", 3), ("initial_twist", 3),
                            ("homing_sensor_angles", 3)):
                if len(getattr(self, name)) != n:
                    raise ValueError(f"{name} needs {n} values, got {len(getattr(self, name))}")
            if any(j <= 0 for j in self.joint_inertia):
                raise ValueError("joint_inertia must be positive")
            return self

    duty_a = Input(6, doc="duty cycle, positive direction (0..1)")
    duty_b = Input(6, doc="duty cycle, negative direction (0..1)")
    power = Input((), default=1.0, doc="motor power: 1 on, 0 off (safety relay)")

    counts = Output(6, doc="encoder counters", unit="counts")
    pose = Output(3, doc="true pose x, y, phi_GL in {G}", unit="m, m, rad",
                  components=("x", "y", "phi"))
    twist = Output(3, doc="true twist vx, vy, w in {G}", unit="m/s, m/s, rad/s",
                   components=("vx", "vy", "w"))
    accel = Output(3, doc="true base acceleration ax, ay, wdot in {G}",
                   unit="m/s^2, m/s^2, rad/s^2", components=("ax", "ay", "wdot"))
    phi_lr = Output(3, doc="true steering angles", unit="rad")
    qd = Output(6, doc="true joint rates", unit="rad/s")
    homing_sensor = Output(3, doc="1.0 while a steering axis is at its sensor")
    voltage = Output(6, doc="applied motor voltages", unit="V")
    current = Output(6, doc="motor currents", unit="A")

    # ---- set-up ----------------------------------------------------------------------
    def setup(self):
        p = self.p
        g = [float(x) for x in p.gear_ratios]
        ra, km = float(p.resistance), float(p.km)
        per_volt = tuple(gi * km / ra for gi in g)
        damping = tuple(gi * gi * km * km / ra for gi in g)
        friction = tuple(float(b) for b in p.joint_friction)
        inertia = tuple(float(j) for j in p.joint_inertia)
        self._nominal = Constants(
            axis_x=tuple(float(a[0]) for a in p.axis_positions),
            axis_y=tuple(float(a[1]) for a in p.axis_positions),
            eccentricity=float(p.eccentricity), radius=(float(p.wheel_radius),) * 3,
            nominal_radius=float(p.wheel_radius), sliding=(False, False, False),
            slip_damping=float(p.slip_damping), mass=float(p.mass),
            yaw_inertia=float(p.yaw_inertia),
            drive_inertia=inertia[DRIVE], steer_inertia=inertia[STEER],
            drive_torque_per_volt=per_volt[DRIVE], steer_torque_per_volt=per_volt[STEER],
            drive_emf_damping=damping[DRIVE], steer_emf_damping=damping[STEER],
            drive_friction=friction[DRIVE], steer_friction=friction[STEER])
        self._tick_scale = to_vector([gi * p.encoder_ticks / TWO_PI for gi in g])
        bits = p.counter_bits
        self._modulus = 0.0 if bits is None else float(2 ** bits)
        self._half = 0.0 if bits is None else float(2 ** (bits - 1))
        self._nominal_c = constants(self._nominal)
        # the slip windows as tables (one unused row when there are none: no empty arrays)
        windows = [(w.wheel, int(round(w.start * 1e9)), int(round(w.end * 1e9)),
                    math.nan if w.ratio is None else float(w.ratio)) for w in p.slip]
        self._windows = len(windows)
        wheel, start, end, ratio = zip(*windows) if windows else ((0,), (0,), (0,), (0.0,))
        self._slip_wheel, self._slip_start, self._slip_end = (integers(wheel), integers(start),
                                                              integers(end))
        self._slip_ratio = to_vector(ratio)
        self._ub, self._ra = float(p.bridge_voltage), ra
        self._emf_per_rate = to_vector([km * gi for gi in g])
        self._window = float(p.homing_window)
        self._sensors = to_vector([float(a) for a in p.homing_sensor_angles])
        self.kernels = {"step": Kernel(robot_outputs, STEP), "update": Kernel(robot_update, UPDATE)}
        self.reset()

    @action
    def reset(self):
        """Back to the initial pose, steering angles and twist; counters to zero."""
        p = self.p
        s = [0.0] * STATE_SIZE
        s[POSE] = [float(v) for v in p.initial_pose]
        s[TWIST] = [float(v) for v in p.initial_twist]
        s[STEERING] = [float(v) for v in p.initial_steering]
        self._phi0 = to_vector(s[STEERING])
        self._c = constants(self._nominal)      # the contacts now (slip windows change them)
        self.state = to_vector(s)
        project_rates(self.state, self._c)     # once: no need to load numba at build
        self._last = to_vector([0.0] * LAST_SIZE)
        self._clock = integers([0, 0])         # [started, the first tick's t] (`elapsed`)

    # ---- kinematics ------------------------------------------------------------------
    def contact_joint_rates(self, twist, phi_lr, phi_gl=0.0) -> np.ndarray:
        """Joint rates (6: wheels, steering) the contact constraints give for a twist in {G}."""
        vx, vy, w = (float(v) for v in twist)
        q = self._nominal
        out = np.zeros(6)
        for i in range(3):
            rw0, rw1, rw2, rs0, rs1, rs2 = contact_rows(
                *caster_geometry(float(phi_gl), float(phi_lr[i]), q.axis_x[i], q.axis_y[i]),
                q.nominal_radius, q.eccentricity)
            out[i] = rw0 * vx + rw1 * vy + rw2 * w
            out[3 + i] = rs0 * vx + rs1 * vy + rs2 * w
        return out

    def contact_points(self) -> np.ndarray:
        """Contact points C_i = A_i + d e_i in {G} (3 × 2), from the current state."""
        s, q = floats(self.state), self._nominal
        x, y, theta = s[POSE]
        out = np.zeros((3, 2))
        for i, phi in enumerate(s[STEERING]):
            c, sn, rx, ry = caster_geometry(theta, phi, q.axis_x[i], q.axis_y[i])
            out[i] = x + rx + q.eccentricity * c, y + ry + q.eccentricity * sn
        return out

    def kinetic_energy(self) -> float:
        s, q = floats(self.state), self._nominal
        vx, vy, w = s[TWIST]
        e = 0.5 * q.mass * (vx ** 2 + vy ** 2) + 0.5 * q.yaw_inertia * w ** 2
        for i in range(3):
            e += (0.5 * q.drive_inertia[i] * s[WHEEL_RATES][i] ** 2
                  + 0.5 * q.steer_inertia[i] * s[STEERING_RATES][i] ** 2)
        return e

    # ---- block contract: the kernels, called compiled (the RK4 in Python: ~1 ms a tick) --
    def step(self, t):
        robot_outputs.compiled(
            self.state, self._last, self._phi0, self._tick_scale, self._half, self._modulus,
            self._sensors, self._window, self.counts.value, self.pose.value, self.twist.value,
            self.accel.value, self.phi_lr.value, self.qd.value, self.homing_sensor.value,
            self.voltage.value, self.current.value)

    def update(self, t):
        robot_update.compiled(
            self.state, self._c, self._last, self._nominal_c, self._slip_wheel,
            self._slip_start, self._slip_end, self._slip_ratio, self._windows, t, self._clock,
            self.duty_a.value, self.duty_b.value, self.power.value, self._ub, self._ra,
            self._emf_per_rate, self.dt, self.p.substeps)

    def summary(self):
        x, y, th = floats(self.state)[POSE]
        return {"pose": [x, y, th]}
