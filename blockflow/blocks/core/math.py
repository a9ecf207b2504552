"""Arithmetic blocks: gain, sum, product, saturation.

Outputs carry the newest input timestamp (the framework's default stamp). Vector outputs are
written in place into the block's own output array; scalars are plain Python floats: `step`
is the scalar code, `step_array` the array code, and the framework binds the one for the
output's shape (`blockflow.block`), so a tick does no shape tests. Vector paths call numpy ufuncs
with positional `out` and array (not float) operands: that halves their cost on 6-vectors.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field, model_validator

from ...block import Block, BlockParams, Input, Output, PortSpec
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register
from .shapes import LimitOrList, as_value, broadcast_param, check_same_shapes, check_shape, \
    divide, full, shape_of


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


@register("sum")
class Sum(Block):
    """y = Σ s_i · u_i with signs s_i from `signs` ("+-+" → u0 − u1 + u2); one shape for all."""

    class Params(BlockParams):
        signs: str = Field("++", pattern=r"^[+-]+$",
                           description='one sign per input, e.g. "+-" for u0 - u1')

    @classmethod
    def ports(cls, params):
        return _same_shape_inputs(len(params.signs), "a term")

    def setup(self):
        names = _input_names(len(self.p.signs))
        shape = check_same_shapes(self, names)
        self._inputs = [getattr(self, name) for name in names]
        self._plus = [s for s, sign in zip(self._inputs, self.p.signs) if sign == "+"]
        self._minus = [s for s, sign in zip(self._inputs, self.p.signs) if sign == "-"]
        if shape == ():
            if self.p.signs == "+-":
                self._a, self._b = self._inputs
                self.step = self._step_difference
        else:
            self._out = self.y.value
            first, *rest = zip(self.p.signs, self._inputs)
            self._first = first
            self._rest = [(np.add if sign == "+" else np.subtract, s) for sign, s in rest]

    def _step_difference(self, t):
        self.y.value = self._a.value - self._b.value

    def step(self, t):
        total = 0.0
        for s in self._plus:
            total += s.value
        for s in self._minus:
            total -= s.value
        self.y.value = total

    def step_array(self, t):
        out = self._out
        sign, s = self._first
        if sign == "+":
            out[...] = s.value
        else:
            np.negative(s.value, out)
        for ufunc, s in self._rest:
            ufunc(out, s.value, out)


@register("product")
class Product(Block):
    """y = Π u_i^(±1) elementwise, `ops` "*" multiplies, "/" divides ("**/" → u0·u1/u2).

    A scalar division by zero gives ±inf or nan (IEEE), not an exception.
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
        self._inputs = [getattr(self, name) for name in names]
        self._terms = [(op == "/", s) for op, s in zip(self.p.ops, self._inputs)]
        if shape != ():
            self._out = self.y.value
            self._first = self._terms[0]
            self._rest = [(np.divide if div else np.multiply, s) for div, s in self._terms[1:]]

    def step(self, t):
        value = 1.0
        for div, s in self._terms:
            if div:
                try:
                    value /= s.value
                except ZeroDivisionError:
                    value = divide(value, s.value)
            else:
                value *= s.value
        self.y.value = value

    def step_array(self, t):
        out = self._out
        div, s = self._first
        if div:
            np.divide(1.0, s.value, out)
        else:
            out[...] = s.value
        for ufunc, s in self._rest:
            ufunc(out, s.value, out)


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
        if shape != ():
            self._lower, self._upper = full(self._lower, shape), full(self._upper, shape)
            self._out = self.y.value

    def retune(self, changed):
        """New limits: setup derives nothing else and keeps no state."""
        self.setup()

    def step(self, t):
        v = self.u.value
        lower, upper = self._lower, self._upper
        self.y.value = lower if v < lower else (upper if v > upper else v)

    def step_array(self, t):
        out = self._out
        np.maximum(self.u.value, self._lower, out=out)
        np.minimum(out, self._upper, out=out)
