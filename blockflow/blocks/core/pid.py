"""PID controller: parallel and ideal forms, setpoint weighting, a filtered derivative on the
error or the measurement, output limits with anti-windup, tracking and bumpless transfer.

The discretisation of Åström & Hägglund (Advanced PID Control, 2006, ch. 13.6): with
e = r − y, the proportional part on the weighted setpoint, P_k = kp (b r_k − y_k); the
derivative kd s / (1 + T_f s) of w = c r − y (c = 1: on the error, c = 0: on the
measurement, no kick on a setpoint step) by the backward difference, stable for every
T_f >= 0,

    D_k = (T_f D_{k−1} + kd (w_k − w_{k−1})) / (T_f + dt),      D_0 = 0;

the integral by forward Euler, I_{k+1} = I_k + ki dt e_k; v_k = P_k + I_k + D_k and
u_k = clamp(v_k, lower, upper). Anti-windup: `clamping` integrates only while the output is
not saturated or the error drives it back (conditional integration); `back_calculation` adds
dt / T_t · (u_k − v_k) to the integral. While `enable` is 0 the output follows `track`
(clamped) and the integral is set to u_k − P_k − D_k, so the first enabled tick continues
from there: the transfer back is bumpless.

Forms: parallel kp + ki / s + kd s / (1 + T_f s); ideal kp (1 + 1 / (ti s) + td s /
(1 + T_f s)), i.e. ki = kp / ti, kd = kp td. The filter: T_f = `tf` [s], or T_f = T_d / N
with T_d = kd / kp (`n`, typically 2 … 20); neither: no filter.

Kernel: `pid_step(k, s, r, y, track, enable)` over the constants `k` (see `K_FIELDS`) and the
state `s` (`S_FIELDS`); it returns u_k; the block's tick is that call (declared in `kernels`).
Output stamp: the newest input's (the default).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from ...block import Block, BlockParams, Input, Output, action
from ...registry import register
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...units import Duration
from .shapes import Limit

K_FIELDS = ("kp", "ki", "kd", "tf", "b", "c", "lower", "upper", "mode", "kb", "dt")
"""The kernel's constants, in order (mode: 0 none, 1 clamping, 2 back-calculation; kb = 1/T_t)."""
S_FIELDS = ("integral", "derivative", "w", "started")
"""The kernel's state, in order: I_k, D_{k−1}, w_{k−1}, 1 after the first tick."""
MODES = {"none": 0.0, "clamping": 1.0, "back_calculation": 2.0}


@kernel
def pid_step(k, s, r, y, track, enable):
    """One tick of the PID (module doc): returns u_k, advances the state s."""
    kp, ki, kd, tf, b, c, lower, upper, mode, kb, dt = \
        k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], k[9], k[10]
    e = r - y
    p = kp * (b * r - y)
    w = c * r - y
    d = (tf * s[1] + kd * (w - s[2])) / (tf + dt) if s[3] != 0.0 else 0.0
    v = p + s[0] + d
    if enable != 0.0:
        u = lower if v < lower else (upper if v > upper else v)
        if mode == 2.0:
            s[0] += ki * dt * e + kb * dt * (u - v)
        elif mode == 1.0:
            rising = ki * e
            if not ((v > upper and rising > 0.0) or (v < lower and rising < 0.0)):
                s[0] += ki * dt * e
        else:
            s[0] += ki * dt * e
    else:
        u = lower if track < lower else (upper if track > upper else track)
        s[0] = u - p - d
    s[1] = d
    s[2] = w
    s[3] = 1.0
    return u


@register("pid")
class PID(Block):
    """u = clamp(kp (b r − y) + ki ∫e + kd s/(1 + T_f s) (c r − y)), e = r − y, in the
    parallel form kp + ki/s + kd s/(1 + T_f s) or the ideal kp (1 + 1/(ti s) + td s/(1 + T_f s)).

    Per tick (Åström & Hägglund, Advanced PID Control, 13.6), with w = c r − y (c = 1:
    derivative on the error, 0: on the measurement):

        P_k = kp (b r_k − y_k)
        D_k = (T_f D_{k−1} + kd (w_k − w_{k−1})) / (T_f + dt),   D_0 = 0
        v_k = P_k + I_k + D_k,   u_k = clamp(v_k, lower, upper)
        I_{k+1} = I_k + ki dt e_k   (+ dt/T_t (u_k − v_k) for back_calculation)

    `clamping` skips the integration while v is beyond a limit and ki e drives it further.
    The filter: T_f = `tf`, or T_d / N (`n`, T_d = kd / kp), else 0. While `enable` is 0,
    u_k = clamp(track_k) and I_{k+1} = u_k − P_k − D_k: enabling again continues from the
    tracked output without a jump (bumpless). The action `reset` (a safety entry action)
    sets the integral back to `initial` and forgets the derivative's last sample.
    """

    class Params(BlockParams):
        form: Literal["parallel", "ideal"] = Field("parallel", description="parallel: kp, ki, "
                                                   "kd; ideal: kp, ti, td")
        kp: float = Field(description="proportional gain")
        ki: float | None = Field(None, description="parallel: integral gain [1/s]")
        kd: float | None = Field(None, description="parallel: derivative gain [s]")
        ti: Duration | None = Field(None, gt=0.0, description="ideal: integral time [s] "
                                    "(omitted: no integral)")
        td: Duration | None = Field(None, ge=0.0, description="ideal: derivative time [s]")
        n: float | None = Field(None, gt=0.0, description="derivative filter T_f = T_d / N "
                                "(T_d = kd / kp in the parallel form)")
        tf: Duration | None = Field(None, ge=0.0, description="derivative filter time "
                                    "constant [s] (instead of n)")
        b: float = Field(1.0, description="setpoint weight of the proportional part")
        derivative: Literal["error", "measurement"] = Field(
            "measurement", description="differentiate the error (c = 1) or the negated "
                                       "measurement (c = 0: no kick on a setpoint step)")
        lower: Limit = Field(-math.inf, description="output lower limit (-.inf: none)")
        upper: Limit = Field(math.inf, description="output upper limit (.inf: none)")
        anti_windup: Literal["none", "clamping", "back_calculation"] = Field(
            "clamping", description="none, clamping (conditional integration) or "
                                    "back_calculation")
        tt: Duration | None = Field(None, gt=0.0, description="back_calculation: tracking "
                                    "time constant T_t [s] (omitted: √(T_i T_d), or T_i "
                                    "without a derivative)")
        initial: float = Field(0.0, description="the integral's initial value (the output "
                               "for zero error)")

        @model_validator(mode="after")
        def _form(self):
            parallel, ideal = ("ki", "kd"), ("ti", "td")
            wrong = ideal if self.form == "parallel" else parallel
            given = [name for name in wrong if getattr(self, name) is not None]
            if given:
                use = ", ".join(parallel if self.form == "parallel" else ideal)
                raise ValueError(f"{', '.join(given)}: not of the {self.form} form (it takes "
                                 f"kp, {use})")
            if self.n is not None and self.tf is not None:
                raise ValueError("give n or tf for the derivative filter, not both")
            if self.lower > self.upper:
                raise ValueError(f"lower {self.lower} exceeds upper {self.upper}")
            ki, kd = self.gains()[1:]
            if self.n is not None and kd != 0.0 and self.kp == 0.0:
                raise ValueError("n sets T_f = kd / (kp N): with kp = 0 give tf instead")
            if self.anti_windup == "back_calculation" and ki != 0.0 and self.tt is None \
                    and self.kp == 0.0:
                raise ValueError("back_calculation needs tt when kp = 0 (T_i = kp / ki)")
            if self.tt is not None and self.anti_windup != "back_calculation":
                raise ValueError("tt applies to anti_windup: back_calculation only")
            return self

        def gains(self) -> tuple[float, float, float]:
            """(kp, ki, kd) of the parallel form."""
            if self.form == "parallel":
                return self.kp, self.ki or 0.0, self.kd or 0.0
            ki = 0.0 if self.ti is None else self.kp / self.ti
            return self.kp, ki, self.kp * (self.td or 0.0)

        def constants(self, dt: float) -> list[float]:
            """The kernel's constants `K_FIELDS` for period dt."""
            kp, ki, kd = self.gains()
            td = kd / kp if kp != 0.0 else 0.0
            tf = self.tf if self.tf is not None else (td / self.n if self.n else 0.0)
            kb = 0.0
            if self.anti_windup == "back_calculation" and ki != 0.0:
                ti = kp / ki if kp != 0.0 else 0.0
                tt = self.tt if self.tt is not None else (math.sqrt(ti * td) if td > 0.0
                                                          else ti)
                kb = 1.0 / tt
            c = 1.0 if self.derivative == "error" else 0.0
            return [kp, ki, kd, tf, self.b, c, self.lower, self.upper,
                    MODES[self.anti_windup], kb, dt]

    ref = Input((), doc="setpoint r")
    actual = Input((), doc="measurement y")
    track = Input((), default=0.0, doc="the output while enable is 0 (a manual value, or "
                  "the actuator's actual value)")
    enable = Input((), default=1.0, doc="0: follow track; non-zero: control")
    y = Output((), doc="the control output u")
    kernels = {"step": Kernel(pid_step, "_k, _s, ref, actual, track, enable -> y")}

    def setup(self):
        self._k = self.p.constants(self.dt)
        self.reset()

    @action
    def reset(self):
        """Integral back to `initial`, the derivative's memory cleared."""
        self._s = [self.p.initial, 0.0, 0.0, 0.0]

    @property
    def integral(self) -> float:
        """The integral I_k (for tests and summaries)."""
        return self._s[0]
