"""Linear time-invariant systems: transfer_function, discrete_transfer_function, state_space,
highpass (and the second-order lowpass, see dynamics.lowpass).

Every one runs the discrete state-space recursion

    y_k = C x_k + D u_k,    x_{k+1} = A x_k + B u_k

with (A, B, C, D) fixed at build time: a continuous model is discretised once for its domain's
period dt by `scipy.signal.cont2discrete` (zoh, foh, tustin = bilinear with optional prewarp,
euler, backward_euler); a transfer function is first realised by `scipy.signal.tf2ss`
(controller canonical form, as `scipy.signal.dlsim` realises one). scipy rather than python-control: the
runtime needs only the discretisation and the realisation, which python-control itself takes
from scipy (`control.c2d` calls `cont2discrete`); scipy is the smaller, numpy-stack
dependency. python-control is used by the tests only, as an independent closed-loop reference.

The blocks are feedthrough (y_k may depend on u_k: D ≠ 0, always so for tustin), so a loop
through one needs a unit_delay, as a sampled loop has anyway (one tick of computation delay).
Output stamp: the newest input's (the framework's default).

Kernels: `lti_step` is the per-tick maths over flat row-major matrices and state, input and
output vectors (lists of floats in Python, float64 arrays compiled: `blockflow.compiler.jit`);
`lti_siso` the same for one input and one output; the block's tick is one of `lti_scalar`,
`lti_lanes`, `lti_vector`, `lti_to_scalar`, `lti_from_scalar`, chosen by its port shapes.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ...block import Block, BlockParams, Input, Output, PortSpec, action
from ...registry import register
from ...units import Hertz
from ...compiler.contract import Kernel
from ...compiler.jit import kernel, vector

Method = Literal["zoh", "foh", "tustin", "bilinear", "euler", "backward_euler"]
"""Discretisation methods: tustin is bilinear; euler the forward, backward_euler the
backward difference."""

_SCIPY_METHOD = {"zoh": "zoh", "foh": "foh", "tustin": "bilinear", "bilinear": "bilinear",
                 "euler": "euler", "backward_euler": "backward_diff"}

Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


# ---- the kernels ------------------------------------------------------------------------

@kernel
def lti_step(a, b, c, d, x, u, y):
    """y = C x + D u, then x ← A x + B u (A n×n, B n×m, C p×n, D p×m flat, row-major)."""
    n, m, p = len(x), len(u), len(y)
    for i in range(p):
        s = 0.0
        for j in range(n):
            s += c[i * n + j] * x[j]
        for j in range(m):
            s += d[i * m + j] * u[j]
        y[i] = s
    x_next = vector(n)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += a[i * n + j] * x[j]
        for j in range(m):
            s += b[i * m + j] * u[j]
        x_next[i] = s
    for i in range(n):
        x[i] = x_next[i]


@kernel
def lti_siso(a, b, c, d, x, u):
    """`lti_step` of a single-input single-output system on a float u: returns y."""
    n = len(x)
    y = 0.0
    for j in range(n):
        y += c[j] * x[j]
    y += d[0] * u
    x_next = vector(n)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += a[i * n + j] * x[j]
        s += b[i] * u
        x_next[i] = s
    for i in range(n):
        x[i] = x_next[i]
    return y


@kernel
def lti_scalar(a, b, c, d, x, u):
    """A SISO system on a scalar: x the states, one row (lane)."""
    return lti_siso(a, b, c, d, x[0], u)


@kernel
def lti_lanes(a, b, c, d, x, u, y):
    """A SISO system on each element of u (any shape) with its own row of x, into y."""
    flat_u, flat_y = u.reshape(-1), y.reshape(-1)
    for i in range(flat_u.size):
        flat_y[i] = lti_siso(a, b, c, d, x[i], flat_u[i])


@kernel
def lti_vector(a, b, c, d, x, u, y):
    """A MIMO system, u an m-vector, y a p-vector."""
    lti_step(a, b, c, d, x[0], u, y)


@kernel
def lti_to_scalar(a, b, c, d, x, u, y1):
    """A MIMO system with one output (y1: its one-element buffer): returns y."""
    lti_step(a, b, c, d, x[0], u, y1)
    return y1[0]


@kernel
def lti_from_scalar(a, b, c, d, x, u, u1, y):
    """A MIMO system with one input, a float u (u1: its one-element buffer), into y."""
    u1[0] = u
    lti_step(a, b, c, d, x[0], u1, y)


# ---- build time: discretisation and realisation ---------------------------------------

def warped_period(dt: float, prewarp: float | None) -> float:
    """The period to hand the bilinear map so that it is exact at `prewarp` Hz:
    s = ω / tan(ω dt / 2) · (z − 1)/(z + 1) is the bilinear map for dt' = 2 tan(ω dt / 2) / ω."""
    if prewarp is None:
        return dt
    w = 2.0 * math.pi * prewarp
    if w * dt / 2.0 >= math.pi / 2.0:
        raise ValueError(f"prewarp {prewarp:g} Hz is not below the Nyquist frequency "
                         f"{0.5 / dt:g} Hz of the period {dt:g} s")
    return 2.0 * math.tan(w * dt / 2.0) / w


def discrete_tf(num, den, dt: float, method: str = "zoh", prewarp: float | None = None
                ) -> Matrices:
    """A continuous num/den (descending powers of s) as discrete (A, B, C, D): realised by
    tf2ss, then discretised as a state space (zoh of a strictly proper G keeps D = 0 exactly;
    the transfer-function route of cont2discrete leaves a 1e-17 leading numerator)."""
    return discrete_ss(*realise_tf(num, den), dt, method, prewarp)


def realise_tf(num, den) -> Matrices:
    """A discrete (num, den) in z as (A, B, C, D): scipy's tf2ss, as dlsim realises it."""
    from scipy import signal
    a, b, c, d = (np.atleast_2d(np.asarray(m, dtype=float)) for m in signal.tf2ss(num, den))
    if a.size == 0:                                  # a constant: no state
        a, b, c = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
    return a, b, c, d


def discrete_ss(a, b, c, d, dt: float, method: str = "zoh",
                prewarp: float | None = None) -> Matrices:
    """Continuous (A, B, C, D) → discrete, for period dt."""
    from scipy import signal
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), warped_period(dt, prewarp),
                                             method=_SCIPY_METHOD[method])
    return ad, bd, cd, dd


def flat(m: np.ndarray) -> list[float]:
    """A matrix as the kernel's flat row-major vector."""
    return [float(v) for v in np.asarray(m, dtype=float).ravel()]


# ---- params -----------------------------------------------------------------------------

def polynomial(name: str, coefficients: list[float]) -> list[float]:
    """Coefficients in descending powers; leading zeros dropped; not all zero."""
    trimmed = list(coefficients)
    while trimmed and trimmed[0] == 0.0:
        trimmed.pop(0)
    if not trimmed:
        raise ValueError(f"{name}: give at least one non-zero coefficient")
    return trimmed


class TransferFunctionParams(BlockParams):
    num: list[float] = Field(min_length=1, description="numerator coefficients, descending "
                             "powers")
    den: list[float] = Field(min_length=1, description="denominator coefficients, descending "
                             "powers")

    @field_validator("num", "den")
    @classmethod
    def _nonzero(cls, value, info):
        return polynomial(info.field_name, value)

    @model_validator(mode="after")
    def _proper(self):
        if len(self.num) > len(self.den):
            raise ValueError(f"not proper: num has degree {len(self.num) - 1}, den degree "
                             f"{len(self.den) - 1} (a realisable system needs deg num <= "
                             f"deg den)")
        return self


class MethodParams(BlockParams):
    method: Method = Field("zoh", description="discretisation: zoh, foh, tustin (= bilinear), "
                                              "euler (forward), backward_euler")
    prewarp: Hertz | None = Field(None, gt=0.0, description="tustin only: the frequency [Hz] "
                                                             "at which the map is exact")

    @model_validator(mode="after")
    def _prewarp_with_tustin(self):
        if self.prewarp is not None and _SCIPY_METHOD[self.method] != "bilinear":
            raise ValueError(f"prewarp applies to tustin/bilinear only, not to {self.method}")
        return self


# ---- the blocks -------------------------------------------------------------------------

class Lti:
    """The recursion's matrices and state for one block: x one row of states per lane
    (`lanes`: a SISO system applied to each of that many elements; 0: one system); `kernel`
    the block's tick for its port shapes (`scalar`, `vector`: the same kernels called)."""

    def __init__(self, matrices: Matrices, x0=None, lanes: int = 0):
        a, b, c, d = (np.atleast_2d(np.asarray(m, dtype=float)) for m in matrices)
        n = a.shape[0] if a.size else 0
        self.matrices = (a.reshape(n, n), b.reshape(n, d.shape[1]), c.reshape(d.shape[0], n), d)
        self.a, self.b, self.c, self.d = (flat(m) for m in self.matrices)
        self.x0 = [0.0] * n if x0 is None else [float(v) for v in x0]
        self.lanes = lanes
        self.u, self.y = [0.0] * d.shape[1], [0.0] * d.shape[0]
        self.x = [list(self.x0) for _ in range(max(self.lanes, 1))]

    def reset(self):
        """Every lane's state back to x0 (in place)."""
        for row in self.x:
            row[:] = self.x0

    def steady_state(self, u0: float) -> list[float]:
        """The state that holds y constant under a constant scalar input u0: (I − A)⁻¹ B u0."""
        a, b = self.matrices[0], self.matrices[1]
        return np.linalg.solve(np.eye(len(a)) - a, b[:, 0] * u0).tolist()

    def kernel(self, scalar_in: bool, scalar_out: bool) -> Kernel:
        """The tick for these port shapes, its arguments the attributes of `lti`."""
        abcdx = "lti.a, lti.b, lti.c, lti.d, lti.x"
        if scalar_in and scalar_out:
            return Kernel(lti_scalar, f"{abcdx}, u -> y")
        if self.lanes:
            return Kernel(lti_lanes, f"{abcdx}, u, y")
        if scalar_out:
            return Kernel(lti_to_scalar, f"{abcdx}, u, lti.y -> y")
        if scalar_in:
            return Kernel(lti_from_scalar, f"{abcdx}, u, lti.u, y")
        return Kernel(lti_vector, f"{abcdx}, u, y")

    def scalar(self, value: float) -> float:
        return lti_scalar(self.a, self.b, self.c, self.d, self.x, value)

    def vector(self, value, out: np.ndarray) -> None:
        (lti_lanes if self.lanes else lti_vector)(self.a, self.b, self.c, self.d, self.x,
                                                   value, out)


class LinearSystem(Block):
    """The recursion y_k = C x_k + D u_k, x_{k+1} = A x_k + B u_k on the matrices
    `matrices()` gives. A SISO system on a vector input filters each element (one state
    per element). The tick is the kernel `Lti.kernel` picks for the port shapes."""

    def matrices(self) -> Matrices:
        raise NotImplementedError

    def initial_state(self, n: int):
        return None

    def setup(self):
        matrices = self.matrices()
        m = np.atleast_2d(matrices[3]).shape[1]
        lanes = int(np.prod(self.u.shape)) if m == 1 and self.u.shape != () else 0
        self.lti = Lti(matrices, self.initial_state(np.atleast_2d(matrices[0]).shape[0]), lanes)
        self.kernels = {"step": self.lti.kernel(self.u.shape == (), self.y.shape == ())}

    @action
    def reset(self):
        """State back to the initial state x0."""
        self.lti.reset()

    @property
    def state(self) -> np.ndarray:
        """The current state x_k (one row per element for a SISO system on a vector)."""
        return np.array(self.lti.x if self.lti.lanes else self.lti.x[0])


@register("transfer_function")
class TransferFunction(LinearSystem):
    """G(s) = num(s) / den(s), discretised for the domain's period dt by `method`:
    y_k = C x_k + D u_k, x_{k+1} = A x_k + B u_k, (A, B, C, D) = cont2discrete(tf2ss(num,
    den), dt). Zero initial state. On a vector input each element passes through G.

    Example: a DC motor's angle from its voltage, K / (s ((J s + b)(L s + R) + K²)):
    num [K], den [J L, J R + b L, b R + K², 0].
    """

    class Params(TransferFunctionParams, MethodParams):
        pass

    u = Input(None, doc="input (any shape: each element through G)")
    y = Output(like="u", doc="G applied to u")

    def matrices(self):
        p = self.p
        return discrete_tf(p.num, p.den, self.dt, p.method, p.prewarp)


@register("discrete_transfer_function")
class DiscreteTransferFunction(LinearSystem):
    """H(z) = num(z) / den(z), coefficients in descending powers of z (scipy's convention:
    num [1], den [1, -0.5] is 1 / (z − 0.5): y_k = 0.5 y_{k−1} + u_{k−1}); one z step is one
    tick of the domain. Zero initial state; on a vector input each element passes through H."""

    Params = TransferFunctionParams

    u = Input(None, doc="input (any shape: each element through H)")
    y = Output(like="u", doc="H applied to u")

    def matrices(self):
        return realise_tf(self.p.num, self.p.den)


def _matrix(name: str, rows: list[list[float]]) -> np.ndarray:
    if not rows or not rows[0]:
        raise ValueError(f"{name}: an empty matrix")
    if len({len(row) for row in rows}) != 1:
        raise ValueError(f"{name}: the rows must have one length")
    return np.array(rows, dtype=float)


@register("state_space")
class StateSpace(LinearSystem):
    """x' = A x + B u, y = C x + D u (continuous, discretised for the domain's period by
    `method`) or, with `discrete: true`, x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k.

    n states, m inputs, p outputs: A n×n, B n×m, C p×n, D p×m (omitted: zero). Port u is a
    scalar when m = 1, else an m-vector; y a scalar when p = 1, else a p-vector. `x0` is the
    initial state of the discrete recursion (for zoh and euler the continuous state).
    """

    class Params(MethodParams):
        A: list[list[float]] = Field(description="state matrix, n × n (list of rows)")
        B: list[list[float]] = Field(description="input matrix, n × m")
        C: list[list[float]] = Field(description="output matrix, p × n")
        D: list[list[float]] | None = Field(None, description="feedthrough matrix, p × m "
                                                              "(omitted: zero)")
        discrete: bool = Field(False, description="A, B, C, D are already discrete (z)")
        x0: list[float] | None = Field(None, description="initial state, n values")

        @model_validator(mode="after")
        def _shapes(self):
            a, b, c = _matrix("A", self.A), _matrix("B", self.B), _matrix("C", self.C)
            n = a.shape[0]
            if a.shape != (n, n):
                raise ValueError(f"A must be square, got {a.shape[0]} × {a.shape[1]}")
            if b.shape[0] != n:
                raise ValueError(f"B must have n = {n} rows (A is {n} × {n}), got {b.shape[0]}")
            if c.shape[1] != n:
                raise ValueError(f"C must have n = {n} columns (A is {n} × {n}), "
                                 f"got {c.shape[1]}")
            if self.D is not None:
                d = _matrix("D", self.D)
                if d.shape != (c.shape[0], b.shape[1]):
                    raise ValueError(f"D must be p × m = {c.shape[0]} × {b.shape[1]} "
                                     f"(rows of C × columns of B), got {d.shape[0]} × "
                                     f"{d.shape[1]}")
            if self.x0 is not None and len(self.x0) != n:
                raise ValueError(f"x0 has {len(self.x0)} values but the system has {n} states")
            if self.discrete and ("method" in self.model_fields_set
                                  or self.prewarp is not None):
                raise ValueError("a discrete system is not discretised: leave out method "
                                 "and prewarp")
            return self

        def sizes(self) -> tuple[int, int, int]:
            return len(self.A), len(self.B[0]), len(self.C)

    @classmethod
    def ports(cls, params):
        n, m, p = params.sizes()
        return ([PortSpec("u", () if m == 1 else (m,), doc=f"input ({m} values)")],
                [PortSpec("y", () if p == 1 else (p,), doc=f"output ({p} values)")])

    def matrices(self):
        p = self.p
        n, m, rows = p.sizes()
        d = np.zeros((rows, m)) if p.D is None else np.array(p.D, dtype=float)
        a, b, c = (np.array(x, dtype=float) for x in (p.A, p.B, p.C))
        if p.discrete:
            return a, b, c, d
        return discrete_ss(a, b, c, d, self.dt, p.method, p.prewarp)

    def initial_state(self, n):
        return np.zeros(n) if self.p.x0 is None else np.array(self.p.x0, dtype=float)


# ---- filters by corner frequency -------------------------------------------------------

class FilterParams(BlockParams):
    """A first- or second-order filter by its corner frequency (and damping)."""

    order: Literal[1, 2] = Field(1, description="1 or 2")
    cutoff: Hertz = Field(gt=0.0, description="corner frequency [Hz]")
    damping: float = Field(math.sqrt(0.5), gt=0.0, description="damping ratio ζ of the "
                           "second order (> 0: ζ <= 0 is not a stable filter; 0.707: "
                           "Butterworth)")

    @model_validator(mode="after")
    def _damping_with_order_2(self):
        if self.order == 1 and "damping" in self.model_fields_set:
            raise ValueError("damping applies to order 2 only")
        return self


def filter_tf(kind: str, order: int, cutoff: float, damping: float):
    """The continuous prototype, ω = 2π f_c: lowpass ω/(s+ω), ω²/(s² + 2ζωs + ω²);
    highpass s/(s+ω), s²/(s² + 2ζωs + ω²)."""
    w = 2.0 * math.pi * cutoff
    den = [1.0, w] if order == 1 else [1.0, 2.0 * damping * w, w * w]
    if kind == "lowpass":
        num = [w] if order == 1 else [w * w]
    else:
        num = [1.0, 0.0] if order == 1 else [1.0, 0.0, 0.0]
    return num, den


def filter_matrices(kind: str, order: int, cutoff: float, damping: float, dt: float):
    """The filter discretised by tustin prewarped at the corner (its gain at f_c is exact);
    a corner at or above the Nyquist frequency is refused."""
    if cutoff >= 0.5 / dt:
        raise ValueError(f"cutoff {cutoff:g} Hz is not below the Nyquist frequency "
                         f"{0.5 / dt:g} Hz of the domain's period {dt:g} s")
    num, den = filter_tf(kind, order, cutoff, damping)
    return discrete_tf(num, den, dt, "tustin", cutoff)


@register("highpass")
class Highpass(LinearSystem):
    """First order s/(s + ω) or second order s²/(s² + 2ζωs + ω²), ω = 2π cutoff,
    discretised by tustin prewarped at the cutoff (its gain there is exact: 1/√2 for order
    1, 1/(2ζ) for order 2); zero initial state; each element of a vector input by itself."""

    Params = FilterParams

    u = Input(None, doc="input")
    y = Output(like="u", doc="the high-passed input")

    def matrices(self):
        p = self.p
        return filter_matrices("highpass", p.order, p.cutoff, p.damping, self.dt)
