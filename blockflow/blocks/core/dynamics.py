"""Blocks with memory: integrator, unit delay, differentiator, low-pass, PD, rate limiter.

Integrator and unit delay break cycles (`feedthrough = False`): `step` publishes the state,
`update` (after every step of the tick) advances it from the inputs. Their output carries
the timestamp of the newest input the state was computed from, or the clock time t before
the first update and after a reset (they stamp themselves). The others are feedthrough; the
framework stamps their output with the newest input's timestamp.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from ...block import Block, BlockParams, Input, Output, action
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register
from ...units import Hertz, Seconds
from .math import saturate_each
from .shapes import LimitOrList, ScalarOrList, as_value, broadcast_param, check_same_shapes, \
    check_shape, full, shape_of


# ---- shared pieces ---------------------------------------------------------------------

class _StateParams(BlockParams):
    """An initial state and the shape of the state (the output shape, known without inputs)."""

    initial: ScalarOrList = Field(0.0, description="initial output (scalar or per element)")
    shape: int | list[int] | None = Field(
        None, description="output shape, e.g. 3 for a 3-vector; omitted: initial's shape")

    @model_validator(mode="after")
    def _fits(self):
        shape = _state_shape(self)
        if isinstance(self.initial, list) and shape_of(self.initial) != shape:
            raise ValueError(f"initial has {len(self.initial)} elements but shape is {shape}")
        if any(n < 1 for n in shape):
            raise ValueError(f"shape must have positive sizes, got {self.shape}")
        return self


_SHAPE_HINT = " (the state's shape comes from params 'shape' or 'initial')"


def _state_shape(p: _StateParams) -> tuple[int, ...]:
    if p.shape is None:
        return shape_of(p.initial)
    return (p.shape,) if isinstance(p.shape, int) else tuple(p.shape)


def _initial_value(p: _StateParams):
    """The initial state as a float or a fresh array of the state shape."""
    shape = _state_shape(p)
    return float(p.initial) if shape == () else np.broadcast_to(as_value(p.initial),
                                                                shape).astype(float)


@kernel
def rate(memory, stamp, x, x_stamp):
    """(x_k − x_{k−1}) · 1e9 / (t_k − t_{k−1}) per second, t from the timestamps (ns): 0 on
    the first sample and while the timestamp does not advance; a timestamp that moves back
    restarts the difference from that sample. memory[0] = x_{k−1}, stamp = [t_{k−1}, 1 once
    there was a sample]."""
    last, started = stamp[0], stamp[1]
    if started and x_stamp > last:
        r = (x - memory[0]) * 1e9 / (x_stamp - last)
    else:
        r = 0.0
    if not started or x_stamp != last:
        memory[0] = x
        stamp[0] = x_stamp
        stamp[1] = 1
    return r


@kernel
def rate_array(memory, stamp, x, x_stamp, out):
    """`rate` for vectors, into out (memory the last sample's vector)."""
    last, started = stamp[0], stamp[1]
    if started and x_stamp > last:
        np.subtract(x, memory, out)
        np.multiply(out, 1e9 / (x_stamp - last), out)
    else:
        out[...] = 0.0
    if not started or x_stamp != last:
        memory[...] = x
        stamp[0] = x_stamp
        stamp[1] = 1


def _rate_memory(shape) -> list | np.ndarray:
    """The last sample of a `rate`: [0.0] for a scalar, an array of the shape."""
    return [0.0] if shape == () else np.zeros(shape)


# ---- integrator and unit delay ---------------------------------------------------------

@kernel
def held(x, stamp, t):
    """y_k = x_k, stamped with the inputs x_k came from (stamp[1] = 0: none yet, t)."""
    return x[0], (stamp[0] if stamp[1] else t)


@kernel
def held_array(x, stamp, t, y):
    """y_k = x_k (a vector, into y); the stamp as `held`."""
    y[...] = x
    return stamp[0] if stamp[1] else t


@kernel
def integrate(x, stamp, initial, lower, upper, dt, u, u_stamp, hold, hold_stamp):
    """x_{k+1} = clamp(x_k + u_k · dt, lower, upper), or initial while hold ≠ 0."""
    if hold != 0.0:
        x[0] = initial
    else:
        v = x[0] + u * dt
        x[0] = lower if v < lower else (upper if v > upper else v)
    stamp[0] = u_stamp if u_stamp > hold_stamp else hold_stamp
    stamp[1] = 1


@kernel
def integrate_array(x, stamp, initial, lower, upper, dt, limited, increment, u, u_stamp, hold,
                    hold_stamp):
    """`integrate` for a vector or matrix x (dt an array of dt: see `shapes.full`; the clamp
    only when `limited`)."""
    if hold != 0.0:
        x[...] = initial
    else:
        np.multiply(u, dt, increment)
        np.add(x, increment, x)
        if limited:
            saturate_each(lower, upper, x, x)
    stamp[0] = u_stamp if u_stamp > hold_stamp else hold_stamp
    stamp[1] = 1


@kernel
def delay(x, stamp, u, u_stamp):
    """x_{k+1} = u_k, with u_k's stamp."""
    x[0] = u
    stamp[0] = u_stamp
    stamp[1] = 1


@kernel
def delay_array(x, stamp, u, u_stamp):
    """`delay` for a vector."""
    x[...] = u
    stamp[0] = u_stamp
    stamp[1] = 1


class _HeldState(Block):
    """A state that is the output: y_k = x_k, stamped with the inputs x_k came from (t
    before the first update or after a reset). The state `_state` is a list of one float
    or an array, `_stamp` = [stamp, 1 once an update set it]; subclasses set `_initial`
    and the update kernel (`_held_kernels`)."""

    feedthrough = False
    stamp = "self"        # held state: the stamp of the inputs the state came from

    def _held_kernels(self, update: Kernel) -> None:
        """State and stamp made (then `reset`), the step kernel for the state's shape."""
        if isinstance(self._initial, float):
            self._state = [self._initial]
            step = Kernel(held, "_state, _stamp, t -> y, @y")
        else:
            self._state = self._initial.copy()
            step = Kernel(held_array, "_state, _stamp, t, y -> @y")
        self._stamp = [0, 0]
        self.kernels = {"step": step, "update": update}
        self.reset()

    @action
    def reset(self):
        """State back to `initial`; the next output is `initial`, stamped with t."""
        self._state[:] = [self._initial] if isinstance(self._initial, float) else self._initial
        self._stamp[:] = [0, 0]


@register("integrator")
class Integrator(_HeldState):
    """Forward Euler: y_k = x_k, x_{k+1} = clamp(x_k + u_k · dt, lower, upper).

    Not feedthrough: y is the state before this tick's input is added (so it breaks a
    cycle). The clamp is anti-windup (the state never leaves the limits). While the input
    `reset_in` is non-zero the state is held at `initial` (from the next tick's output on);
    the action `reset` does the same at once. (The input is not called `reset`: that name
    is the action.)
    """

    class Params(_StateParams):
        lower: ScalarOrList | None = Field(None, description="lower state limit (anti-windup)")
        upper: ScalarOrList | None = Field(None, description="upper state limit (anti-windup)")

        @model_validator(mode="after")
        def _limits(self):
            shape = _state_shape(self)
            for name in ("lower", "upper"):
                value = getattr(self, name)
                if isinstance(value, list) and shape_of(value) != shape:
                    raise ValueError(f"{name} has {len(value)} elements but the state has "
                                     f"shape {shape}")
            lower = -math.inf if self.lower is None else as_value(self.lower)
            upper = math.inf if self.upper is None else as_value(self.upper)
            if np.any(np.asarray(lower) > np.asarray(upper)):
                raise ValueError(f"lower {self.lower} exceeds upper {self.upper}")
            initial = _initial_value(self)
            if np.any(initial < lower) or np.any(initial > upper):
                raise ValueError(f"initial {self.initial} lies outside the limits "
                                 f"[{self.lower}, {self.upper}]")
            return self

    u = Input(_state_shape, doc="the rate", unit="per s")
    reset_in = Input((), default=0.0, doc="non-zero: hold the state at initial")
    y = Output(_state_shape, doc="the integral")

    def setup(self):
        shape = _state_shape(self.p)
        check_shape(self, "u", self.u.shape, shape, _SHAPE_HINT)
        self._initial = _initial_value(self.p)
        lower = -math.inf if self.p.lower is None else as_value(self.p.lower)
        upper = math.inf if self.p.upper is None else as_value(self.p.upper)
        self._lower = broadcast_param(self, "lower", lower, shape)
        self._upper = broadcast_param(self, "upper", upper, shape)
        self._limited = self.p.lower is not None or self.p.upper is not None
        inputs = "u, @u, reset_in, @reset_in"
        if shape == ():
            update = Kernel(integrate, f"_state, _stamp, _initial, _lower, _upper, dt, {inputs}")
        else:
            self._increment = np.zeros(shape)
            self._dt = full(self.dt, shape)
            self._lower, self._upper = full(self._lower, shape), full(self._upper, shape)
            update = Kernel(integrate_array, "_state, _stamp, _initial, _lower, _upper, _dt, "
                            f"_limited, _increment, {inputs}")
        self._held_kernels(update)


@register("unit_delay")
class UnitDelay(_HeldState):
    """y_k = u_{k−1}, y_0 = initial; the output keeps the delayed sample's timestamp."""

    Params = _StateParams

    u = Input(_state_shape)
    y = Output(_state_shape, doc="the input one tick ago")

    def setup(self):
        check_shape(self, "u", self.u.shape, _state_shape(self.p), _SHAPE_HINT)
        self._initial = _initial_value(self.p)
        vector = not isinstance(self._initial, float)
        self._held_kernels(Kernel(delay_array if vector else delay, "_state, _stamp, u, @u"))


# ---- differentiator, low-pass, PD, rate limiter ----------------------------------------

@register("differentiator")
class Differentiator(Block):
    """y_k = (u_k − u_{k−1}) / (t_k − t_{k−1}) [per s], t_k = u's timestamp (`rate`).

    y = 0 on the first tick and whenever the timestamp did not advance (a held sample).
    """

    u = Input(None)
    y = Output(like="u", doc="du/dt", unit="per s")

    def setup(self):
        self._memory = _rate_memory(self.u.shape)
        self._stamp = [0, 0]
        self.kernels = {"step": Kernel(rate, "_memory, _stamp, u, @u -> y")
                        if self.u.shape == () else
                        Kernel(rate_array, "_memory, _stamp, u, @u, y")}

    @action
    def reset(self):
        """Forget the last sample (the next output is 0)."""
        self._stamp[:] = [0, 0]


@kernel
def lowpass(alpha, u, y):
    """y_k = y_{k−1} + α (u_k − y_{k−1}) (y: the output's last value)."""
    return y + alpha * (u - y)


@kernel
def lowpass_array(alpha, difference, u, y):
    """`lowpass` for vectors, y written in place (difference: scratch)."""
    np.subtract(u, y, difference)
    np.multiply(difference, alpha, difference)
    np.add(y, difference, y)


@register("lowpass")
class Lowpass(Block):
    """First order: y_k = y_{k−1} + α (u_k − y_{k−1}), y_{−1} = initial.

    Give `alpha`, or `tau` (α = 1 − exp(−dt/τ), exact for a sampled RC filter), or `cutoff`
    (τ = 1 / (2π f_c)). The thesis's encoder filter (0-7), w = (99 w_old + w_new) / 100, is
    alpha = 0.01. `order: 2` is ω²/(s² + 2ζωs + ω²), ω = 2π cutoff (or 1/τ), ζ = `damping`,
    discretised by tustin prewarped at the corner (see highpass), starting settled at
    `initial`.
    """

    class Params(BlockParams):
        alpha: float | None = Field(None, gt=0.0, le=1.0, description="weight of the new input")
        tau: Seconds | None = Field(None, gt=0.0, description="time constant [s]")
        cutoff: Hertz | None = Field(None, gt=0.0, description="cut-off frequency [Hz]")
        initial: ScalarOrList = Field(0.0, description="state before the first input")
        order: Literal[1, 2] = Field(1, description="1, or 2 (by cutoff or tau and damping)")
        damping: float | None = Field(None, gt=0.0, description="order 2: damping ratio ζ "
                                      "(> 0; default 0.707, Butterworth)")

        @model_validator(mode="after")
        def _one_of(self):
            given = [name for name in ("alpha", "tau", "cutoff") if getattr(self, name) is not None]
            if len(given) != 1:
                raise ValueError("give exactly one of alpha, tau or cutoff"
                                 + (f" (got {', '.join(given)})" if given else ""))
            if self.order == 2 and self.alpha is not None:
                raise ValueError("order 2 is given by cutoff or tau (and damping), not alpha")
            if self.order == 1 and self.damping is not None:
                raise ValueError("damping applies to order 2 only")
            return self

    u = Input(None)
    y = Output(like="u", doc="the filtered input")

    def setup(self):
        p = self.p
        self._initial = broadcast_param(self, "initial", as_value(p.initial), self.u.shape)
        if p.order == 2:
            self._setup_second_order()
            return
        if p.alpha is not None:
            self.alpha = p.alpha
        else:
            tau = p.tau if p.tau is not None else 1.0 / (2.0 * math.pi * p.cutoff)
            self.alpha = 1.0 - math.exp(-self.dt / tau)
        if self.u.shape == ():
            self.kernels = {"step": Kernel(lowpass, "alpha, u, y -> y")}
        else:
            self._difference = np.zeros(self.u.shape)
            self._alpha = full(self.alpha, self.u.shape)
            self.kernels = {"step": Kernel(lowpass_array, "_alpha, _difference, u, y")}
        self.reset()

    def _setup_second_order(self):
        from .linear import Lti, filter_matrices
        p = self.p
        cutoff = p.cutoff if p.cutoff is not None else 1.0 / (2.0 * math.pi * p.tau)
        damping = math.sqrt(0.5) if p.damping is None else p.damping
        lanes = int(np.prod(self.u.shape)) if self.u.shape != () else 0
        self.lti = Lti(filter_matrices("lowpass", 2, cutoff, damping, self.dt), lanes=lanes)
        self.kernels = {}                    # the Lti's own code (blocks/core/linear.py)
        if self.u.shape == ():
            self.step = self._step_lti
        else:
            self._out = self.y.value
            self.step = self._step_lti_array
        self.reset = self._reset_lti
        self.reset()

    @action
    def reset(self):
        """State back to `initial`."""
        if self.u.shape == ():
            self.y.value = self._initial
        else:
            self.y.value[...] = self._initial

    def _reset_lti(self):
        """Order 2: settled at `initial` (the state a constant input `initial` holds)."""
        lti = self.lti
        values = np.broadcast_to(self._initial, self.u.shape).ravel().tolist() or [self._initial]
        lti.x = [lti.steady_state(v) for v in values]
        if self.u.shape == ():
            self.y.value = self._initial
        else:
            self.y.value[...] = self._initial

    def _step_lti(self, t):
        self.y.value = self.lti.scalar(self.u.value)

    def _step_lti_array(self, t):
        self.lti.vector(self.u.value, self._out)



@kernel
def pd(kp, kd, on_measurement, memory, stamp, ref, ref_stamp, actual, actual_stamp):
    """kp e + kd de/dt, e = ref − actual; de/dt by `rate` of e (stamped with the newer
    input) or, on_measurement, of −actual."""
    e = ref - actual
    if on_measurement:
        de = rate(memory, stamp, -actual, actual_stamp)
    else:
        de = rate(memory, stamp, e, ref_stamp if ref_stamp > actual_stamp else actual_stamp)
    return kp * e + kd * de


@kernel
def pd_array(kp, kd, on_measurement, memory, stamp, e, signal, de, ref, ref_stamp, actual,
             actual_stamp, y):
    """`pd` for vectors (kp, kd arrays), into y; e, signal, de: scratch."""
    np.subtract(ref, actual, e)
    if on_measurement:
        np.negative(actual, signal)
        rate_array(memory, stamp, signal, actual_stamp, de)
    else:
        rate_array(memory, stamp, e, ref_stamp if ref_stamp > actual_stamp else actual_stamp,
                   de)
    np.multiply(e, kp, y)
    np.multiply(de, kd, de)
    np.add(y, de, y)


@register("pd")
class PD(Block):
    """y = kp · e + kd · de/dt with e = ref − actual, de/dt from the timestamps (see
    differentiator). `derivative: measurement` uses −d(actual)/dt instead (no kick on a
    setpoint step). Gains directly (kp, kd) or from a natural frequency and damping
    (2-27 … 2-35): kp = ω0², kd = 2 D ω0, ω0 = 2π f0.
    """

    class Params(BlockParams):
        kp: float | None = Field(None, description="proportional gain [1/s^2 for a position]")
        kd: float | None = Field(None, description="derivative gain [1/s for a position]")
        f0: Hertz | None = Field(None, gt=0.0, description="natural frequency [Hz] (2-35)")
        D: float | None = Field(None, ge=0.0, description="damping ratio (2-30)")
        derivative: Literal["error", "measurement"] = Field(
            "error", description="differentiate the error or the (negated) measurement")
        switchable: ClassVar[tuple[str, ...]] = ("kp", "kd", "f0", "D")
        """Two forms of the same gains: a running pd switches between them (blockflow.tune:
        `set c.kp=4 c.kd=1 c.f0=null c.D=null`), its retune recomputes them."""

        @model_validator(mode="after")
        def _gains(self):
            direct = self.kp is not None or self.kd is not None
            modal = self.f0 is not None or self.D is not None
            if direct and modal:
                raise ValueError("give either kp and kd, or f0 and D, not both")
            if modal and (self.f0 is None or self.D is None):
                raise ValueError("f0 and D go together: give both")
            if not modal and (self.kp is None or self.kd is None):
                raise ValueError("give kp and kd (kd: 0 for a P controller), or f0 and D")
            return self

        def gains(self) -> tuple[float, float]:
            """(kp, kd), from f0 and D by (2-35) when given so."""
            if self.f0 is None:
                return self.kp, self.kd
            w0 = 2.0 * math.pi * self.f0
            return w0 * w0, 2.0 * self.D * w0

    ref = Input(None, doc="setpoint")
    actual = Input(None, doc="measurement")
    y = Output(like="ref", doc="kp e + kd de/dt")

    def setup(self):
        shape = check_same_shapes(self, ["ref", "actual"])
        self.kp, self.kd = self.p.gains()
        self._on_measurement = self.p.derivative == "measurement"
        self._memory = _rate_memory(shape)
        self._stamp = [0, 0]
        inputs = "ref, @ref, actual, @actual"
        if shape == ():
            self.kernels = {"step": Kernel(
                pd, f"kp, kd, _on_measurement, _memory, _stamp, {inputs} -> y")}
        else:
            self._error = np.zeros(shape)
            self._signal = np.zeros(shape)
            self._de = np.zeros(shape)
            self._kp, self._kd = full(self.kp, shape), full(self.kd, shape)
            self.kernels = {"step": Kernel(
                pd_array, "_kp, _kd, _on_measurement, _memory, _stamp, _error, _signal, _de, "
                f"{inputs}, y")}

    def retune(self, changed):
        """New gains (kp, kd or f0, D); the derivative's state is kept."""
        self.kp, self.kd = self.p.gains()
        if self.y.shape != ():
            self._kp, self._kd = full(self.kp, self.y.shape), full(self.kd, self.y.shape)

    @action
    def reset(self):
        """Forget the derivative's last sample."""
        self._stamp[:] = [0, 0]


@kernel
def rate_limit(most, least, started, u, y):
    """y_k = y_{k−1} + clamp(u_k − y_{k−1}, least, most); u_k itself until started[0]."""
    if started[0]:
        change = u - y
        if change > most:
            return y + most
        if change < least:
            return y + least
        return u
    started[0] = 1
    return u


@kernel
def rate_limit_array(most, least, started, change, u, y):
    """`rate_limit` for vectors and matrices, y written in place (change: scratch; the clamp
    by comparisons, as `saturate_array`)."""
    if started[0]:
        np.subtract(u, y, change)
        saturate_each(least, most, change, change)
        np.add(y, change, y)
    else:
        y[...] = u
        started[0] = 1


@register("rate_limiter")
class RateLimiter(Block):
    """y_k = y_{k−1} + clamp(u_k − y_{k−1}, −falling · dt, rising · dt), dt the domain period.

    y_{−1} = `initial`; without it the first input passes unchanged.
    """

    class Params(BlockParams):
        rising: LimitOrList = Field(description="largest increase per second (> 0; .inf: none)")
        falling: LimitOrList | None = Field(
            None, description="largest decrease per second (> 0; .inf: none); omitted: = rising")
        initial: ScalarOrList | None = Field(None, description="output before the first tick")

        @model_validator(mode="after")
        def _positive(self):
            for name in ("rising", "falling"):
                value = getattr(self, name)
                if value is not None and np.any(np.asarray(value) <= 0):
                    raise ValueError(f"{name} must be > 0, got {value}")
            return self

    u = Input(None)
    y = Output(like="u", doc="u with its rate limited")

    def setup(self):
        p, shape = self.p, self.u.shape
        rising = broadcast_param(self, "rising", as_value(p.rising), shape)
        falling = rising if p.falling is None else \
            broadcast_param(self, "falling", as_value(p.falling), shape)
        self._most = rising * self.dt            # largest change per tick
        self._least = -falling * self.dt         # most negative change per tick
        self._initial = None if p.initial is None else \
            broadcast_param(self, "initial", as_value(p.initial), shape)
        self._started = [0]
        if shape == ():
            self.kernels = {"step": Kernel(rate_limit, "_most, _least, _started, u, y -> y")}
        else:
            self._change = np.zeros(shape)
            self._most, self._least = full(self._most, shape), full(self._least, shape)
            self.kernels = {"step": Kernel(rate_limit_array,
                                           "_most, _least, _started, _change, u, y")}
        self.reset()

    @action
    def reset(self):
        """Back to `initial` (or to passing the next input unchanged)."""
        self._started[0] = int(self._initial is not None)
        if self._initial is not None:
            if self.u.shape == ():
                self.y.value = self._initial
            else:
                self.y.value[...] = self._initial     # (the compiled domain's, when buffered)
