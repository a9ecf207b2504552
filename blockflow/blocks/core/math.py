"""Arithmetic blocks: gain, sum, product, saturation.

Outputs carry the newest input timestamp (the framework's default stamp). Each tick is a
kernel (`blockflow.compiler.contract`), chosen in `setup` for the shape: scalars are plain
Python floats, vector outputs are written in place into the block's own output array, with
numpy ufuncs given a positional `out` and array (not float) operands (that halves their cost
on 6-vectors) or, for the clamp, by comparisons element by element (numpy and numba order
±0 differently in `np.maximum`).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, model_validator

from ...block import Block, BlockParams, Input, Output, PortSpec
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register
from .shapes import LimitOrList, as_value, broadcast_param, check_same_shapes, check_shape, \
    full, shape_of


@kernel
def gain(k, u):
    """y = k · u (scalars)."""
    return k * u


@kernel
def gain_elementwise(k, u, y):
    """y_i = k_i · u_i, into y."""
    y[:] = k * u


@register("gain")
class Gain(Block):
    """y = k · u: scalar k on any shape; a list k elementwise (n → n); a matrix k (m×n) times an
    n-vector → m-vector."""

    class Params(BlockParams):
        k: float | list[float] | list[list[float]] = Field(
            1.0, description="gain: a number, a list (elementwise) or a matrix (list of rows)")
        tunable = ("k",)          # of the same shape (blockflow.tune keeps the ports)

        @model_validator(mode="after")
        def _rectangular(self):
            if isinstance(self.k, list):
                if not self.k:
                    raise ValueError("k: an empty list")
                if isinstance(self.k[0], list) and len({len(row) for row in self.k}) != 1:
                    raise ValueError("k: the rows of a matrix must have one length")
                if isinstance(self.k[0], list) and not self.k[0]:
                    raise ValueError("k: a matrix with empty rows")
            return self

    u = Input(None, doc="input (any shape for scalar k)")
    y = Output(like="u", doc="k · u")

    @classmethod
    def ports(cls, params):
        k_shape = shape_of(params.k)
        if k_shape == ():
            return [PortSpec("u", None, doc="input")], [PortSpec("y", None, like="u", doc="k·u")]
        n = k_shape[-1]
        m = k_shape[0]
        return [PortSpec("u", (n,), doc="input vector")], [PortSpec("y", (m,), doc="k·u")]

    def setup(self):
        self._k = as_value(self.p.k)
        k_shape = shape_of(self._k)
        if k_shape == ():
            if self.u.shape != ():
                self._k = full(self._k, self.u.shape)
        else:
            check_shape(self, "u", self.u.shape, k_shape[-1:])
        if len(k_shape) == 2:
            self.kernels = {}                  # numpy's dot (BLAS): Python
            self.step = self._step_matrix
        elif self.u.shape == ():
            self.kernels = {"step": Kernel(gain, "_k, u -> y")}
        else:
            self.kernels = {"step": Kernel(gain_elementwise, "_k, u, y")}

    def retune(self, changed):
        """k changed (same shape): setup derives nothing else and keeps no state."""
        self.setup()

    def _step_matrix(self, t):
        np.dot(self._k, self.u.value, self.y.value)


def _input_names(n: int) -> list[str]:
    return [f"u{i}" for i in range(n)]


def _same_shape_inputs(n: int, doc: str):
    """Ports of an n-input elementwise block: u0..u{n-1} of any (one) shape, y like u0."""
    inputs = [PortSpec(name, None, doc=doc) for name in _input_names(n)]
    return inputs, [PortSpec("y", None, like="u0")]


@kernel
def signed_sum(negate, *u):
    """y = ±u0 ± u1 ± …, left to right (negate[i]: − u_i)."""
    y = -u[0] if negate[0] else u[0]
    for i in range(1, len(u)):
        y = y - u[i] if negate[i] else y + u[i]
    return y


@kernel
def signed_sum_array(negate, y, *u):
    """y = ±u0 ± u1 ± … elementwise, into y."""
    if negate[0]:
        np.negative(u[0], y)
    else:
        y[...] = u[0]
    for i in range(1, len(u)):
        if negate[i]:
            np.subtract(y, u[i], y)
        else:
            np.add(y, u[i], y)


@register("sum")
class Sum(Block):
    """y = s0·u0 + s1·u1 + … with signs s_i from `signs` ("+-+" → u0 − u1 + u2), added left
    to right; one shape for all."""

    class Params(BlockParams):
        signs: str = Field("++", pattern=r"^[+-]+$",
                           description='one sign per input, e.g. "+-" for u0 - u1')

    @classmethod
    def ports(cls, params):
        return _same_shape_inputs(len(params.signs), "a term")

    def setup(self):
        names = _input_names(len(self.p.signs))
        shape = check_same_shapes(self, names)
        self._negate = [sign == "-" for sign in self.p.signs]
        terms = ", ".join(names)
        self.kernels = {"step": Kernel(signed_sum, f"_negate, {terms} -> y") if shape == ()
                        else Kernel(signed_sum_array, f"_negate, y, {terms}")}


@kernel
def quotient(a, b):
    """a / b by IEEE 754: ±inf or nan for b = 0 (no ZeroDivisionError; as `shapes.divide`)."""
    if b == 0.0:
        if a == 0.0 or a != a:
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)
    return a / b


@kernel
def product(divide, *u):
    """y = u0^(±1) · u1^(±1) · …, left to right (divide[i]: / u_i; a leading / is 1 / u0)."""
    y = quotient(1.0, u[0]) if divide[0] else u[0]
    for i in range(1, len(u)):
        y = quotient(y, u[i]) if divide[i] else y * u[i]
    return y


@kernel
def product_array(divide, y, *u):
    """y = u0^(±1) · u1^(±1) · … elementwise, into y (IEEE: x / 0 is ±inf or nan)."""
    if divide[0]:
        np.divide(1.0, u[0], y)
    else:
        y[...] = u[0]
    for i in range(1, len(u)):
        if divide[i]:
            np.divide(y, u[i], y)
        else:
            np.multiply(y, u[i], y)


@register("product")
class Product(Block):
    """y = Π u_i^(±1) elementwise, `ops` "*" multiplies, "/" divides ("**/" → u0·u1/u2).

    A division by zero gives ±inf or nan (IEEE), not an exception.
    """

    class Params(BlockParams):
        ops: str = Field("**", pattern=r"^[*/]+$",
                         description='one operator per input, e.g. "*/" for u0 / u1')

    @classmethod
    def ports(cls, params):
        return _same_shape_inputs(len(params.ops), "a factor")

    def setup(self):
        names = _input_names(len(self.p.ops))
        shape = check_same_shapes(self, names)
        self._divide = [op == "/" for op in self.p.ops]
        factors = ", ".join(names)
        self.kernels = {"step": Kernel(product, f"_divide, {factors} -> y") if shape == ()
                        else Kernel(product_array, f"_divide, y, {factors}")}


@kernel
def saturate(lower, upper, u):
    """min(max(u, lower), upper) (nan passes)."""
    return lower if u < lower else (upper if u > upper else u)


@kernel
def saturate_array(lower, upper, u, y):
    """y_i = min(max(u_i, lower_i), upper_i) (nan passes; by comparisons, not
    np.maximum/np.minimum: numpy and numba order ±0 differently)."""
    for i in range(len(y)):
        v, low, high = u[i], lower[i], upper[i]
        y[i] = low if v < low else (high if v > high else v)


@kernel
def saturate_each(lower, upper, u, y):
    """`saturate_array` for arrays of any shape (a matrix: its flat views; the limits of its
    shape)."""
    if y.ndim > 1:
        n = y.size
        saturate_array(lower.reshape(n), upper.reshape(n), u.reshape(n), y.reshape(n))
    else:
        saturate_array(lower, upper, u, y)


@register("saturation")
class Saturation(Block):
    """y = min(max(u, lower), upper); the limits are scalars or one per element."""

    class Params(BlockParams):
        lower: LimitOrList = Field(description="lower limit (scalar or per element; -.inf: "
                                   "none)")
        upper: LimitOrList = Field(description="upper limit (scalar or per element; .inf: none)")
        tunable = ("lower", "upper")

        @model_validator(mode="after")
        def _ordered(self):
            lower, upper = as_value(self.lower), as_value(self.upper)
            if np.shape(lower) and np.shape(upper) and np.shape(lower) != np.shape(upper):
                raise ValueError(f"lower and upper have different lengths "
                                 f"({np.size(lower)} and {np.size(upper)})")
            if np.any(np.asarray(lower) > np.asarray(upper)):
                raise ValueError(f"lower {self.lower} exceeds upper {self.upper}")
            return self

    u = Input(None)
    y = Output(like="u", doc="u clamped to [lower, upper]")

    def setup(self):
        shape = self.u.shape
        self._lower = broadcast_param(self, "lower", as_value(self.p.lower), shape)
        self._upper = broadcast_param(self, "upper", as_value(self.p.upper), shape)
        if shape == ():
            self.kernels = {"step": Kernel(saturate, "_lower, _upper, u -> y")}
            return
        # vectors: the limits as lists and the input given as one (Python indexes a list
        # ~3x faster than an array); a matrix runs flat, in Python only
        self._lower = full(self._lower, shape).ravel().tolist()
        self._upper = full(self._upper, shape).ravel().tolist()
        self._out = self.y.value.reshape(-1)
        self.kernels = {"step": Kernel(saturate_array, "_lower, _upper, u, y")} \
            if len(shape) == 1 else {}

    def retune(self, changed):
        """New limits: setup derives nothing else and keeps no state."""
        self.setup()

    def step(self, t):
        self.y.value = saturate(self._lower, self._upper, self.u.value)

    def step_array(self, t):
        saturate_array(self._lower, self._upper, self.u.value.ravel().tolist(), self._out)
