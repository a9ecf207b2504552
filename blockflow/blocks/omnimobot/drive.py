"""Drive control in joint space (thesis 2.5.2.3, Fig. 22/59): joint controller, motor model,
voltage to PWM, encoder.

Axis order everywhere: 0..2 drive the wheels, 3..5 steer them
(`blockflow.blocks.omnimobot.robot`).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from . import robot
from ...block import Block, BlockParams, Input, Output, action
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register
from ...units import Hertz


# ---- the stages: kernels (`blockflow.compiler.jit`) on floats and vectors ---------------
# The blocks' Python paths pass the kernels lists (`.tolist()`: a 6-vector's arithmetic in
# Python floats costs less than in numpy scalars) and copy the lists they wrote into their
# outputs; a compiled domain passes views of its memory, written in place.
@kernel
def clamp(x, lo, hi):
    """x limited to [lo, hi] (lo <= hi); nan passes, so a fault stays visible downstream."""
    return lo if x < lo else (hi if x > hi else x)


@kernel
def positive_part(x):
    """max(x, 0) with +0.0 for -0.0; nan passes (as in `clamp`)."""
    return 0.0 if x <= 0.0 else x


@kernel
def rate_scale(qd_soll, limits):
    """2.5.2.3, rate limit mode `scale`: the factor 1 / max_j |qd_soll_j| / limit_j when that
    maximum exceeds 1, else 1; so the scaled rates stay those of one (slower) twist. A nan
    rate does not count (it passes on unscaled, as a nan)."""
    ratio = 1.0
    for i in range(len(qd_soll)):
        r = abs(qd_soll[i] / limits[i])
        if r > ratio:
            ratio = r
    return 1.0 / ratio


@kernel
def counter_delta(count, previous, wrap, modulus, half):
    """A counter's change since the previous sample, wrapped into [-half, half) when it
    counts modulo `modulus` = 2 half (`wrap` false: it does not wrap)."""
    delta = count - previous
    return (delta + half) % modulus - half if wrap else delta


@kernel
def joint_control(scale_mode, limits, m_kv, kp, dt, windup, max_error, setpoint,
                  qd_soll, q, qd, tau, q_soll):
    """One tick of `joint_controller` (its doc; (2-38), (2-55)): tau and q_soll written, the
    setpoint integrator advanced in place. scale_mode: 2.5.2.3's `scale` (else `clip`);
    windup != 0: q_soll kept within ± max_error of q."""
    k = rate_scale(qd_soll, limits) if scale_mode else 1.0
    for i in range(len(q)):
        x = qd_soll[i]
        r = x * k if scale_mode else clamp(x, -limits[i], limits[i])
        qj = q[i]
        sp = setpoint[i]
        if windup != 0.0:                                             # anti-windup
            sp = clamp(sp, qj - max_error, qj + max_error)
        tau[i] = m_kv[i] * ((sp - qj) * kp + r - qd[i])               # (2-38), (2-55)
        q_soll[i] = sp
        setpoint[i] = sp + r * dt


@kernel
def motor_voltage(inv_gear, emf, r_km, limit, tau, qd, voltage):
    """(0-5) without L di/dt: u = R / km · clip(tau / i, ±limit) + km i · qd, into voltage."""
    for i in range(len(tau)):
        voltage[i] = emf[i] * qd[i] + clamp(tau[i] * inv_gear[i], -limit, limit) * r_km


@kernel
def duty_cycles(scale, limit, voltage, duty_a, duty_b):
    """(4-1): D = clamp(u / U_bridge, ±limit); A gets D > 0, B gets -D > 0."""
    lo = -limit
    for i, u in enumerate(voltage):
        d = clamp(u * scale, lo, limit)
        duty_a[i] = positive_part(d)
        duty_b[i] = positive_part(-d)


@kernel
def encoder_step(scale, wrap, modulus, half, by_stamps, lowpass, weight, dt, previous,
                 last, counts, stamp, q, qd):
    """One tick of `encoder` (its doc; (0-7)): q and qd advanced in place. `previous`: the
    last counts; `last`: [1 once a sample was taken, its stamp]."""
    n = len(counts)
    if last[0] == 0:
        for i in range(n):
            previous[i] = counts[i]
        last[0] = 1
        last[1] = stamp
        return
    if stamp == last[1] and by_stamps:
        return
    if by_stamps and stamp > last[1]:
        dt = (stamp - last[1]) * 1e-9
    last[1] = stamp
    inv = 1.0 / dt
    rest = 1.0 - weight
    for i in range(n):
        c = counts[i]
        delta = counter_delta(c, previous[i], wrap, modulus, half) * scale[i]  # gear output
        q[i] = q[i] + delta
        rate = delta * inv
        qd[i] = qd[i] * weight + rate * rest if lowpass else rate            # (0-7)
        previous[i] = c


def _axes(p) -> tuple[int]:
    return (len(p.gear_ratios),)


def _check_lengths(model, *names: str) -> None:
    lengths = {name: len(getattr(model, name)) for name in names}
    if len(set(lengths.values())) != 1:
        detail = ", ".join(f"{k}: {v}" for k, v in lengths.items())
        raise ValueError(f"per-axis lists must have the same length ({detail})")


# ---------------------------------------------------------------------------------------
@register("joint_controller")
class JointController(Block):
    """Cascaded position/velocity control with feed-forward in joint space (2-38, 2-39, 2-55).

        qd_lim   = qd_soll limited to ±rate_limits                (2.5.2.3: 41.8 / 20.5 rad/s)
        q_soll  += qd_lim · dt                                    (setpoint integrator)
        qdd_c    = kv · (kp~ · (q_soll − q) + qd_lim − qd)        (2-38)
        tau      = M_q · qdd_c                                    (M_q diagonal, (2-55))

    Gains: `kp_tilde` and `kv` directly, or from `f0` and `damping` D with
    w0 = 2π f0, kp~ = w0 / (2D), kv = 2 D w0 (2-39). Without `f0`, f0 follows from the domain
    period T by the design rule (2-37): f0 = 1 / (2 · D · T · s · 2π) with safety factor s.
    The robot's values (4.5): f0 = 11.368 Hz, D = 0.7 → kp~ = 51.02, kv = 100.

    `rate_limit_mode`: `scale` (default) divides the whole vector by the largest
    |qd_soll_j| / limit_j when that exceeds 1, so the six rates stay those of one (slower)
    twist; `clip` saturates each joint alone, as the thesis's block did, which for a turning
    robot asks for joint motions no twist can produce (the setpoints then wind up).
    `max_position_error` (optional) keeps q_soll within ± that of q (anti-windup).

    `tau` uses the setpoint integrated up to the previous tick; the output `q_soll` is that
    setpoint. `reset()` sets the setpoint to the measured `q` (bumpless homing hand-over).
    """

    class Params(BlockParams):
        kp_tilde: float | None = Field(None, gt=0, description="position gain kp~ [1/s]; with kv")
        kv: float | None = Field(None, gt=0, description="velocity gain kv [1/s]; with kp_tilde")
        f0: Hertz | None = Field(None, gt=0, description="closed-loop eigenfrequency [Hz] (2-39)")
        damping: float = Field(0.7, gt=0, description="damping ratio D (2-37, 2-39)")
        safety_factor: float = Field(2.0, gt=0, description="s in (2-37), used without f0")
        mass: list[float] = Field(list(robot.MASS_MATRIX),
                                  description="diagonal of M_q at the gear outputs [kg m^2] (2-55)")
        rate_limits: list[float] = Field(list(robot.RATE_LIMITS),
                                         description="limits of the commanded joint rates [rad/s]")
        rate_limit_mode: Literal["scale", "clip"] = Field(
            "scale", description="scale the whole rate vector, or clip each joint (thesis)")
        max_position_error: float | None = Field(
            None, gt=0, description="anti-windup: |q_soll - q| at most this [rad]; null: off")

        @model_validator(mode="after")
        def _check(self):
            if (self.kp_tilde is None) != (self.kv is None):
                raise ValueError("give both kp_tilde and kv, or neither (then f0/damping)")
            if self.kp_tilde is not None and self.f0 is not None:
                raise ValueError("give either kp_tilde/kv or f0, not both")
            _check_lengths(self, "mass", "rate_limits")
            if any(v <= 0 for v in self.rate_limits):
                raise ValueError("rate_limits must be positive")
            return self

    qd_soll = Input(lambda p: (len(p.mass),), doc="commanded joint rates", unit="rad/s")
    q = Input(lambda p: (len(p.mass),), doc="measured joint positions", unit="rad")
    qd = Input(lambda p: (len(p.mass),), doc="measured joint rates", unit="rad/s")
    tau = Output(lambda p: (len(p.mass),), doc="torques at the gear outputs", unit="Nm")
    q_soll = Output(lambda p: (len(p.mass),), doc="joint setpoints", unit="rad")

    @staticmethod
    def gains(params, dt: float) -> tuple[float, float]:
        """(kp~, kv) from the params and the domain period (2-37, 2-39)."""
        if params.kp_tilde is not None:
            return params.kp_tilde, params.kv
        d = params.damping
        f0 = params.f0 if params.f0 is not None else \
            1.0 / (2.0 * d * dt * params.safety_factor * 2.0 * math.pi)
        w0 = 2.0 * math.pi * f0
        return w0 / (2.0 * d), 2.0 * d * w0

    kernels = {"step": Kernel(joint_control, "_scale_mode, _limit, _m_kv, kp, dt, _windup, "
                              "_max_error, _setpoint, qd_soll, q, qd, tau, q_soll")}

    def setup(self):
        self._limit = [float(v) for v in self.p.rate_limits]
        self._scale_mode = self.p.rate_limit_mode == "scale"
        self._setpoint = [0.0] * len(self.p.mass)
        self._tau, self._q_soll = [0.0] * len(self.p.mass), [0.0] * len(self.p.mass)
        self.retune(None)

    def retune(self, changed):
        """New gains (f0, damping, safety_factor or kp_tilde, kv) or max_position_error;
        the setpoints are kept."""
        self.kp, self.kv_gain = self.gains(self.p, self.dt)
        self._m_kv = [float(m) * self.kv_gain for m in self.p.mass]
        error = self.p.max_position_error
        self._windup = 0.0 if error is None else 1.0     # a float: retuned, not code
        self._max_error = 0.0 if error is None else float(error)

    def step(self, t):
        tau, q_soll = self._tau, self._q_soll
        joint_control(self._scale_mode, self._limit, self._m_kv, self.kp, self.dt,
                      self._windup, self._max_error, self._setpoint,
                      self.qd_soll.value.tolist(), self.q.value.tolist(),
                      self.qd.value.tolist(), tau, q_soll)
        self.tau.value[...] = tau
        self.q_soll.value[...] = q_soll

    @action
    def reset(self):
        """Setpoint integrator := the measured joint positions (homing hand-over, 4.3.1.2)."""
        self._setpoint[:] = self.q.value.tolist()


# ---------------------------------------------------------------------------------------
@register("motor_model")
class MotorModel(Block):
    """Gear-output torque and joint rate → motor voltage (0-5), L di/dt neglected:

        tau_m = clip(tau / i, ±torque_limit),  omega_m = qd · i,  u = R · tau_m / km + km · omega_m
    """

    class Params(BlockParams):
        gear_ratios: list[float] = Field(list(robot.GEAR_RATIOS), description="gear ratios i per axis")
        resistance: float = Field(robot.MOTOR_RESISTANCE, gt=0, description="armature R [Ohm]")
        km: float = Field(robot.MOTOR_KM, gt=0, description="torque constant [Nm/A] = back-EMF [Vs/rad]")
        torque_limit: float = Field(robot.MOTOR_TORQUE_LIMIT, gt=0, description="at the motor [Nm]")

    tau = Input(_axes, doc="torques at the gear outputs", unit="Nm")
    qd = Input(_axes, doc="joint rates at the gear outputs", unit="rad/s")
    voltage = Output(_axes, doc="motor voltages", unit="V")
    kernels = {"step": Kernel(motor_voltage, "_inv_gear, _emf, _r_km, _limit, tau, qd, voltage")}

    def setup(self):
        gear = [float(g) for g in self.p.gear_ratios]
        self._inv_gear = [1.0 / g for g in gear]
        self._emf = [self.p.km * g for g in gear]     # u_emf = km · i · qd
        self._r_km = self.p.resistance / self.p.km
        self._limit = float(self.p.torque_limit)
        self._voltage = [0.0] * len(gear)

    def step(self, t):
        voltage = self._voltage
        motor_voltage(self._inv_gear, self._emf, self._r_km, self._limit,
                      self.tau.value.tolist(), self.qd.value.tolist(), voltage)
        self.voltage.value[...] = voltage


# ---------------------------------------------------------------------------------------
@register("voltage_to_pwm")
class VoltageToPwm(Block):
    """Voltage → duty cycles (4-1): D = u / U_bridge limited to ±duty_limit (4.3.1.3);
    channel A carries positive D, channel B the magnitude of negative D; never both non-zero."""

    class Params(BlockParams):
        bridge_voltage: float = Field(robot.BRIDGE_VOLTAGE, gt=0, description="U_bridge [V]")
        duty_limit: float = Field(robot.DUTY_LIMIT, gt=0, le=1, description="max |D| (4.3.1.3)")
        axes: int = Field(6, ge=1, description="number of motors")

    voltage = Input(lambda p: (p.axes,), doc="motor voltages", unit="V")
    duty_a = Output(lambda p: (p.axes,), doc="duty cycle, positive direction (0..1)")
    duty_b = Output(lambda p: (p.axes,), doc="duty cycle, negative direction (0..1)")

    kernels = {"step": Kernel(duty_cycles, "_scale, _limit, voltage, duty_a, duty_b")}

    def setup(self):
        self.retune(None)
        self._a, self._b = [0.0] * self.p.axes, [0.0] * self.p.axes

    def retune(self, changed):
        """A new duty limit or bridge voltage."""
        self._scale = 1.0 / self.p.bridge_voltage
        self._limit = float(self.p.duty_limit)

    def step(self, t):
        a, b = self._a, self._b
        duty_cycles(self._scale, self._limit, self.voltage.value.tolist(), a, b)
        self.duty_a.value[...] = a
        self.duty_b.value[...] = b


# ---------------------------------------------------------------------------------------
@register("encoder")
class Encoder(Block):
    """Encoder counters → joint position and rate at the gear output (4.3.1, Fig. 57; (0-7)).

    Input `counts` are the raw hardware counter values (like an fLink counter: cumulative and
    wrapping modulo 2^counter_bits, signed). The block forms the delta per tick itself:

        delta = counts − counts_previous   (wrapped into ±2^(bits−1))
        q    += delta · 2π / (ticks · i)   (the "encoder integrator", 0 at the first sample)
        qd    = delta · 2π / (ticks · i) / dt

    dt is the difference of the input timestamps (`dt_source: timestamps`, falling back to
    the domain period on the first sample) or the domain period (`period`, as EEROS did).
    With `lowpass: true` the rate is filtered as in (0-7): qd = (99 qd_old + qd_new) / 100
    (weight `lowpass_weight` = 0.99). A repeated timestamp (no new sample) leaves the outputs.
    """

    class Params(BlockParams):
        ticks: int = Field(robot.ENCODER_TICKS, gt=0, description="counts per motor revolution")
        gear_ratios: list[float] = Field(list(robot.GEAR_RATIOS), description="gear ratios i per axis")
        counter_bits: int | None = Field(32, ge=2, le=64,
                                         description="counter width for wrap-around; null: no wrap")
        lowpass: bool = Field(False, description="filter the rate with (0-7)")
        lowpass_weight: float = Field(0.99, ge=0, lt=1, description="weight of the old rate (0-7)")
        dt_source: Literal["timestamps", "period"] = "timestamps"

    counts = Input(_axes, doc="raw counter values", unit="counts")
    q = Output(_axes, doc="joint positions at the gear output", unit="rad")
    qd = Output(_axes, doc="joint rates at the gear output", unit="rad/s")

    kernels = {"step": Kernel(encoder_step, "_scale, _wrap, _modulus, _half, _by_stamps, "
                              "_lowpass, _weight, dt, _previous, _last, counts, @counts, q, qd")}

    def setup(self):
        self._scale = [2.0 * math.pi / (self.p.ticks * float(g)) for g in self.p.gear_ratios]
        bits = self.p.counter_bits
        self._wrap = bits is not None
        self._modulus = 0.0 if bits is None else float(2 ** bits)
        self._half = 0.0 if bits is None else float(2 ** (bits - 1))
        self._previous = [0.0] * len(self.p.gear_ratios)
        self._by_stamps = self.p.dt_source == "timestamps"
        self._lowpass, self._weight = self.p.lowpass, float(self.p.lowpass_weight)
        self._last = [0, 0]                     # [a sample was taken, its stamp]

    @action
    def reset(self):
        """Encoder integrator := 0; the next sample becomes the new reference."""
        self.q.value[...] = 0.0
        self.qd.value[...] = 0.0
        self._last[0] = 0

    def step(self, t):
        q, qd = self.q.value.tolist(), self.qd.value.tolist()
        encoder_step(self._scale, self._wrap, self._modulus, self._half, self._by_stamps,
                     self._lowpass, self._weight, self.dt, self._previous, self._last,
                     self.counts.value.tolist(), self.counts.timestamp, q, qd)
        self.q.value[...] = q
        self.qd.value[...] = qd
