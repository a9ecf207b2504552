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
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..blocks.omnimobot import robot
from ..block import Block, Input, Output, action
from ..registry import register
from ..units import Seconds

TWO_PI = 2.0 * math.pi

# Tables 2 and 4: inertias at the gear output without the robot's share [kg m^2]
DRIVE_JOINT_INERTIA = 11.962e-3
STEER_JOINT_INERTIA = 29.557e-3
ROBOT_MASS = 3 * 8.9        # (2-41): a third of the robot's mass is 8.9 kg


class SlipWindow(BaseModel):
    model_config = ConfigDict(extra="forbid")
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

    feedthrough = False

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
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
    pose = Output(3, doc="true pose x, y, phi_GL in {G}", unit="m, m, rad")
    twist = Output(3, doc="true twist vx, vy, w in {G}", unit="m/s, m/s, rad/s")
    accel = Output(3, doc="true base acceleration ax, ay, wdot in {G}", unit="m/s^2, rad/s^2")
    phi_lr = Output(3, doc="true steering angles", unit="rad")
    qd = Output(6, doc="true joint rates", unit="rad/s")
    homing_sensor = Output(3, doc="1.0 while a steering axis is at its sensor")
    voltage = Output(6, doc="applied motor voltages", unit="V")
    current = Output(6, doc="motor currents", unit="A")

    # ---- set-up ----------------------------------------------------------------------
    def setup(self):
        p = self.p
        self._R, self._d = p.wheel_radius, p.eccentricity
        self._axes = [tuple(map(float, a)) for a in p.axis_positions]
        g = [float(x) for x in p.gear_ratios]
        self._torque_per_volt = [gi * p.km / p.resistance for gi in g]
        self._emf_damping = [gi * gi * p.km * p.km / p.resistance for gi in g]
        self._friction = [float(b) for b in p.joint_friction]
        self._any_friction = any(b != 0.0 for b in self._friction)
        self._J = [float(j) for j in p.joint_inertia]
        self._tick_scale = [gi * p.encoder_ticks / TWO_PI for gi in g]
        bits = p.counter_bits
        self._modulus = None if bits is None else 2 ** bits
        self._half = None if bits is None else 2 ** (bits - 1)
        self._slips = [(w.wheel, int(round(w.start * 1e9)), int(round(w.end * 1e9)), w.ratio)
                       for w in p.slip]
        self._nominal_radii = [float(p.wheel_radius)] * 3
        self._m, self._iz = float(p.mass), float(p.yaw_inertia)
        self._u = [0.0] * 6
        self._ub, self._ra = float(p.bridge_voltage), float(p.resistance)
        self._substeps = p.substeps
        self._emf_per_rate = [p.km * gi for gi in g]
        self._window, self._sensors = p.homing_window, [float(a) for a in p.homing_sensor_angles]
        self.reset()

    @action
    def reset(self):
        """Back to the initial pose, steering angles and twist; counters to zero."""
        p = self.p
        s = [0.0] * 18
        s[0:3] = [float(v) for v in p.initial_pose]
        s[3:6] = [float(v) for v in p.initial_twist]
        s[6:9] = [float(v) for v in p.initial_steering]
        # [x, y, phi_GL, vx, vy, w, phi×3, psi×3, phid×3, psid×3]; wheel joints 0..2 = psi
        self.state = s
        self._phi0 = list(s[6:9])
        self._slipping = [False, False, False]
        self._radii = list(self._nominal_radii)
        self._project_rates(self._slipping)
        self._accel = [0.0, 0.0, 0.0]
        self._voltage = [0.0] * 6
        self._current = [0.0] * 6

    # ---- kinematics ------------------------------------------------------------------
    def _rows(self, theta, phi, radii=None):
        """Per wheel: (wheel row, steer row) of S, each (vx, vy, w) coefficients."""
        d = self._d
        ct, st = math.cos(theta), math.sin(theta)
        rows = []
        for (lx, ly), ph, R in zip(self._axes, phi, radii or self._radii):
            rx, ry = ct * lx - st * ly, st * lx + ct * ly
            c, s = math.cos(theta + ph), math.sin(theta + ph)
            rows.append(((c / R, s / R, (s * rx - c * ry) / R),
                         (s / d, -c / d, -(s * ry + c * rx) / d - 1.0)))
        return rows

    def contact_joint_rates(self, twist, phi_lr, phi_gl=0.0) -> np.ndarray:
        """Joint rates (6: wheels, steering) the contact constraints give for a twist in {G}."""
        out = np.zeros(6)
        for i, (rw, rs) in enumerate(self._rows(phi_gl, phi_lr, self._nominal_radii)):
            out[i] = rw[0] * twist[0] + rw[1] * twist[1] + rw[2] * twist[2]
            out[3 + i] = rs[0] * twist[0] + rs[1] * twist[1] + rs[2] * twist[2]
        return out

    def contact_points(self) -> np.ndarray:
        """Contact points C_i = A_i + d e_i in {G} (3 × 2), from the current state."""
        s, d = self.state, self._d
        ct, st = math.cos(s[2]), math.sin(s[2])
        out = np.zeros((3, 2))
        for i, (lx, ly) in enumerate(self._axes):
            a = s[2] + s[6 + i]
            out[i] = (s[0] + ct * lx - st * ly + d * math.cos(a),
                      s[1] + st * lx + ct * ly + d * math.sin(a))
        return out

    def kinetic_energy(self) -> float:
        s, J = self.state, self._J
        e = 0.5 * self.p.mass * (s[3] ** 2 + s[4] ** 2) + 0.5 * self.p.yaw_inertia * s[5] ** 2
        for i in range(3):
            e += 0.5 * J[i] * s[15 + i] ** 2 + 0.5 * J[3 + i] * s[12 + i] ** 2
        return e

    def _project(self, slipping):
        """Constrained wheels' joint rates := S V, after an inelastic impact if a wheel
        re-engages (generalised momentum Sᵀ M qdot conserved)."""
        s, J = self.state, self._J
        rows = self._rows(s[2], s[6:9])
        m, iz = self.p.mass, self.p.yaw_inertia
        a = [[m, 0.0, 0.0], [0.0, m, 0.0], [0.0, 0.0, iz]]
        b = [m * s[3], m * s[4], iz * s[5]]
        for i, (rw, rs) in enumerate(rows):
            if slipping[i]:
                continue
            for row, jj, rate in ((rw, J[i], s[15 + i]), (rs, J[3 + i], s[12 + i])):
                for r in range(3):
                    b[r] += row[r] * jj * rate
                    for c in range(3):
                        a[r][c] += jj * row[r] * row[c]
        s[3:6] = _solve3(a, b)
        for i, (rw, rs) in enumerate(rows):
            if not slipping[i]:
                s[15 + i] = rw[0] * s[3] + rw[1] * s[4] + rw[2] * s[5]
                s[12 + i] = rs[0] * s[3] + rs[1] * s[4] + rs[2] * s[5]

    # ---- dynamics --------------------------------------------------------------------
    def _deriv(self, s, u, power, slipping):
        """d state / dt for the held voltages u (6) and bridge power."""
        Rn, d, J, radii = self._R, self._d, self._J, self._radii
        kt, kd, fr = self._torque_per_volt, self._emf_damping, self._friction
        th, vx, vy, w = s[2], s[3], s[4], s[5]
        ct, st = math.cos(th), math.sin(th)
        w2 = w * w
        m, iz = self._m, self._iz
        a00 = a11 = m
        a22 = iz
        a01 = a02 = a12 = 0.0
        b0 = b1 = b2 = 0.0
        out = [0.0] * 18
        out[0], out[1], out[2] = vx, vy, w
        joint_acc = [0.0] * 6       # free joints: their accelerations; constrained: bias
        rows = [None, None, None]
        for i in range(3):
            lx, ly = self._axes[i]
            rx, ry = ct * lx - st * ly, st * lx + ct * ly
            a = th + s[6 + i]
            c, sn = math.cos(a), math.sin(a)
            vax, vay = vx - w * ry, vy + w * rx
            e_va = c * vax + sn * vay
            ep_va = -sn * vax + c * vay
            if not slipping[i]:
                R = radii[i]
                psid = e_va / R
                phid = -ep_va / d - w
                alpha_dot = w + phid
                tw = power * (kt[i] * u[i] - kd[i] * psid) - fr[i] * psid
                ts = power * (kt[3 + i] * u[3 + i] - kd[3 + i] * phid) - fr[3 + i] * phid
                bias_w = (-w2 * (c * rx + sn * ry) + alpha_dot * ep_va) / R
                bias_s = (w2 * (-sn * rx + c * ry) + alpha_dot * e_va) / d
                rw0, rw1, rw2 = c / R, sn / R, (sn * rx - c * ry) / R
                rs0, rs1, rs2 = sn / d, -c / d, -(sn * ry + c * rx) / d - 1.0
                jw, js = J[i], J[3 + i]
                a00 += jw * rw0 * rw0 + js * rs0 * rs0
                a11 += jw * rw1 * rw1 + js * rs1 * rs1
                a22 += jw * rw2 * rw2 + js * rs2 * rs2
                a01 += jw * rw0 * rw1 + js * rs0 * rs1
                a02 += jw * rw0 * rw2 + js * rs0 * rs2
                a12 += jw * rw1 * rw2 + js * rs1 * rs2
                fw = tw - jw * bias_w
                fs = ts - js * bias_s
                b0 += rw0 * fw + rs0 * fs
                b1 += rw1 * fw + rs1 * fs
                b2 += rw2 * fw + rs2 * fs
                joint_acc[i], joint_acc[3 + i] = bias_w, bias_s
                rows[i] = (rw0, rw1, rw2, rs0, rs1, rs2)
                out[6 + i] = phid
                out[9 + i] = psid
            else:
                phid, psid = s[12 + i], s[15 + i]
                tw = power * (kt[i] * u[i] - kd[i] * psid) - fr[i] * psid
                ts = power * (kt[3 + i] * u[3 + i] - kd[3 + i] * phid) - fr[3 + i] * phid
                qw = qs = 0.0
                if self.p.slip_damping > 0.0:
                    alpha_dot = w + phid
                    fx = -self.p.slip_damping * (vax - d * alpha_dot * sn - Rn * psid * c)
                    fy = -self.p.slip_damping * (vay + d * alpha_dot * c - Rn * psid * sn)
                    b0 += fx
                    b1 += fy
                    b2 += fx * (-ry - d * sn) + fy * (rx + d * c)
                    qs = d * (-sn * fx + c * fy)
                    qw = -Rn * (c * fx + sn * fy)
                joint_acc[i] = (tw + qw) / J[i]
                joint_acc[3 + i] = (ts + qs) / J[3 + i]
                out[6 + i] = phid
                out[9 + i] = psid
        dvx, dvy, dw = _solve3([[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]], [b0, b1, b2])
        out[3], out[4], out[5] = dvx, dvy, dw
        # joint accelerations (constrained: S dV/dt + bias) keep the rate slots consistent
        for i in range(3):
            if slipping[i]:
                out[12 + i], out[15 + i] = joint_acc[3 + i], joint_acc[i]
            else:
                rw0, rw1, rw2, rs0, rs1, rs2 = rows[i]
                out[15 + i] = rw0 * dvx + rw1 * dvy + rw2 * dw + joint_acc[i]
                out[12 + i] = rs0 * dvx + rs1 * dvy + rs2 * dw + joint_acc[3 + i]
        return out

    def _rk4_rolling(self, s, h, u, power):
        """One RK4 step of `_deriv` with every wheel rolling, on the 12 slots that matter
        (pose, twist, steering and wheel angles): the same arithmetic, so the same numbers;
        the joint-rate slots are left to `_project_rates`, which sets them from the twist."""
        d, m, iz = self._d, self._m, self._iz
        kt, kd, fr, J, radii = self._torque_per_volt, self._emf_damping, self._friction, \
            self._J, self._radii
        cos, sin = math.cos, math.sin
        wheels = [(lx, ly, radii[i], kt[i] * u[i], kd[i], fr[i], kt[3 + i] * u[3 + i],
                   kd[3 + i], fr[3 + i], J[i], J[3 + i])
                  for i, (lx, ly) in enumerate(self._axes)]
        # power on, no friction: power * (k u - kd rate) - 0 * rate is k u - kd rate exactly
        # (for finite rates; the sign of a zero torque included)
        plain = power == 1.0 and not self._any_friction

        def deriv(th, vx, vy, w, p0, p1, p2):
            """(dvx, dvy, dw, [phid × 3, psid × 3]) as in `_deriv` (no slip)."""
            ct, st = cos(th), sin(th)
            w2 = w * w
            a00 = a11 = m
            a22 = iz
            a01 = a02 = a12 = 0.0
            b0 = b1 = b2 = 0.0
            phids, psids = [], []
            for (lx, ly, R, kuw, kdw, frw, kus, kds, frs, jw, js), ph in \
                    zip(wheels, (p0, p1, p2)):
                rx, ry = ct * lx - st * ly, st * lx + ct * ly
                a = th + ph
                c, sn = cos(a), sin(a)
                vax, vay = vx - w * ry, vy + w * rx
                e_va = c * vax + sn * vay
                ep_va = -sn * vax + c * vay
                psid = e_va / R
                phid = -ep_va / d - w
                alpha_dot = w + phid
                if plain:
                    tw = kuw - kdw * psid
                    ts = kus - kds * phid
                else:
                    tw = power * (kuw - kdw * psid) - frw * psid
                    ts = power * (kus - kds * phid) - frs * phid
                # shared terms e . r and (r x e)_z; exact rewrites: a + b = b + a,
                # -x + y = -(x - y)
                e_r = c * rx + sn * ry
                r_x_e = sn * rx - c * ry
                bias_w = (-w2 * e_r + alpha_dot * ep_va) / R
                bias_s = (-(w2 * r_x_e) + alpha_dot * e_va) / d
                rw0, rw1, rw2 = c / R, sn / R, r_x_e / R
                rs0, rs1, rs2 = sn / d, -c / d, -e_r / d - 1.0
                jw0, jw1, jw2 = jw * rw0, jw * rw1, jw * rw2     # (jw rw_r) rw_c as before
                js0, js1, js2 = js * rs0, js * rs1, js * rs2
                a00 += jw0 * rw0 + js0 * rs0
                a11 += jw1 * rw1 + js1 * rs1
                a22 += jw2 * rw2 + js2 * rs2
                a01 += jw0 * rw1 + js0 * rs1
                a02 += jw0 * rw2 + js0 * rs2
                a12 += jw1 * rw2 + js1 * rs2
                fw = tw - jw * bias_w
                fs = ts - js * bias_s
                b0 += rw0 * fw + rs0 * fs
                b1 += rw1 * fw + rs1 * fs
                b2 += rw2 * fw + rs2 * fs
                phids.append(phid)
                psids.append(psid)
            # _solve3, inline
            c00 = a11 * a22 - a12 * a12
            c01 = a02 * a12 - a01 * a22
            c02 = a01 * a12 - a02 * a11
            det = a00 * c00 + a01 * c01 + a02 * c02
            c11 = a00 * a22 - a02 * a02
            c12 = a01 * a02 - a00 * a12
            c22 = a00 * a11 - a01 * a01
            return ((c00 * b0 + c01 * b1 + c02 * b2) / det,
                    (c01 * b0 + c11 * b1 + c12 * b2) / det,
                    (c02 * b0 + c12 * b1 + c22 * b2) / det, phids + psids)

        x, y, th, vx, vy, w, p0, p1, p2, q0, q1, q2 = s[0:12]
        hh = 0.5 * h
        # stage k + 1 at s + (h/2 or h) k_k; k of the pose slots is the twist, of the
        # steering and wheel angles (p, q) the rates r = (phid × 3, psid × 3)
        a1, b1, c1, r1 = deriv(th, vx, vy, w, p0, p1, p2)
        vx2, vy2, w2 = vx + hh * a1, vy + hh * b1, w + hh * c1
        a2, b2, c2, r2 = deriv(th + hh * w, vx2, vy2, w2,
                               p0 + hh * r1[0], p1 + hh * r1[1], p2 + hh * r1[2])
        vx3, vy3, w3 = vx + hh * a2, vy + hh * b2, w + hh * c2
        a3, b3, c3, r3 = deriv(th + hh * w2, vx3, vy3, w3,
                               p0 + hh * r2[0], p1 + hh * r2[1], p2 + hh * r2[2])
        vx4, vy4, w4 = vx + h * a3, vy + h * b3, w + h * c3
        a4, b4, c4, r4 = deriv(th + h * w3, vx4, vy4, w4,
                               p0 + h * r3[0], p1 + h * r3[1], p2 + h * r3[2])
        h6 = h / 6.0
        out = list(s)
        out[0:12] = [
            x + h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4),
            y + h6 * (vy + 2.0 * vy2 + 2.0 * vy3 + vy4),
            th + h6 * (w + 2.0 * w2 + 2.0 * w3 + w4),
            vx + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            vy + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            w + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)] + [
            q + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            for q, k1, k2, k3, k4 in zip((p0, p1, p2, q0, q1, q2), r1, r2, r3, r4)]
        return out

    # ---- block contract --------------------------------------------------------------
    def step(self, t):
        s = self.state
        floor, modulus, half, phi0 = math.floor, self._modulus, self._half, self._phi0
        angles = (s[9], s[10], s[11], s[6] - phi0[0], s[7] - phi0[1], s[8] - phi0[2])
        if modulus is None:
            self.counts.value[...] = [float(floor(q * k)) for q, k in zip(angles, self._tick_scale)]
        else:
            self.counts.value[...] = [float((floor(q * k) + half) % modulus - half)
                                      for q, k in zip(angles, self._tick_scale)]
        v = self.pose.value
        v[0], v[1], v[2] = s[0], s[1], s[2]
        v = self.twist.value
        v[0], v[1], v[2] = s[3], s[4], s[5]
        v = self.accel.value
        v[0], v[1], v[2] = self._accel
        v = self.phi_lr.value
        v[0], v[1], v[2] = s[6], s[7], s[8]
        self.qd.value[...] = s[15:18] + s[12:15]
        window = self._window
        v = self.homing_sensor.value
        for i, angle in enumerate(self._sensors):
            v[i] = 1.0 if (s[6 + i] - angle) % TWO_PI < window else 0.0
        self.voltage.value[...] = self._voltage
        self.current.value[...] = self._current
        for sig in self.output_signals:
            sig.timestamp = t

    def _contacts_at(self, t):
        """(sliding flags, effective rolling radii) of the three contacts at time t."""
        flags, radii = [False, False, False], list(self._nominal_radii)
        for wheel, start, end, ratio in self._slips:
            if start <= t < end:
                if ratio is None:
                    flags[wheel] = True
                else:
                    radii[wheel] = self._nominal_radii[wheel] * (1.0 - ratio)
        return flags, radii

    def update(self, t):
        slipping, radii = self._contacts_at(t) if self._slips else (self._slipping, self._radii)
        if slipping != self._slipping or radii != self._radii:
            self._radii = radii
            self._project(slipping)        # constraints change: impact (momentum kept)
            self._slipping = slipping
        power = 1.0 if float(self.power.value) > 0.5 else 0.0
        ub = self._ub
        # u = U_bridge (duty_a - duty_b), each duty clamped to 0..1 (nan passes, as min/max)
        u = self._u = [ub * ((0.0 if a < 0.0 else (1.0 if a > 1.0 else a))
                             - (0.0 if b < 0.0 else (1.0 if b > 1.0 else b)))
                       for a, b in zip(self.duty_a.value.tolist(), self.duty_b.value.tolist())]
        s = self.state
        v_old = s[3:6]
        h = self.dt / self._substeps
        if True in slipping:
            for _ in range(self._substeps):
                s = _rk4(self._deriv, s, h, u, power, slipping)
        else:
            for _ in range(self._substeps):
                s = self._rk4_rolling(s, h, u, power)
        self.state = s
        self._project_rates(slipping)
        dt = self.dt
        self._accel = [(s[3] - v_old[0]) / dt, (s[4] - v_old[1]) / dt, (s[5] - v_old[2]) / dt]
        self._voltage = [power * x for x in u]
        ra = self._ra
        self._current = [power * (uj - kg * rate) / ra
                         for uj, kg, rate in zip(u, self._emf_per_rate, s[15:18] + s[12:15])]

    def _project_rates(self, slipping):
        """Constrained joint rates := S V exactly (removes RK4 drift in the rate slots);
        the rows as `_rows` forms them."""
        s, d = self.state, self._d
        th, vx, vy, w = s[2], s[3], s[4], s[5]
        ct, st = math.cos(th), math.sin(th)
        for i, ((lx, ly), R) in enumerate(zip(self._axes, self._radii)):
            if not slipping[i]:
                rx, ry = ct * lx - st * ly, st * lx + ct * ly
                c, sn = math.cos(th + s[6 + i]), math.sin(th + s[6 + i])
                s[15 + i] = c / R * vx + sn / R * vy + (sn * rx - c * ry) / R * w
                s[12 + i] = sn / d * vx + -c / d * vy + (-(sn * ry + c * rx) / d - 1.0) * w

    def summary(self):
        x, y, th = self.state[0:3]
        return {"pose": [x, y, th]}


def _rk4(f, s, h, *args):
    k1 = f(s, *args)
    s2 = [x + 0.5 * h * k for x, k in zip(s, k1)]
    k2 = f(s2, *args)
    s3 = [x + 0.5 * h * k for x, k in zip(s, k2)]
    k3 = f(s3, *args)
    s4 = [x + h * k for x, k in zip(s, k3)]
    k4 = f(s4, *args)
    h6 = h / 6.0
    return [x + h6 * (p + 2.0 * q + 2.0 * r + v) for x, p, q, r, v in zip(s, k1, k2, k3, k4)]


def _solve3(a, b):
    """Solve the symmetric 3 × 3 system a x = b (Cramer / cofactors)."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = a
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    b0, b1, b2 = b
    return [(c00 * b0 + c01 * b1 + c02 * b2) / det,
            (c01 * b0 + c11 * b1 + c12 * b2) / det,
            (c02 * b0 + c12 * b1 + c22 * b2) / det]
