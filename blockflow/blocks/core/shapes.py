"""Helpers shared by the core blocks: parameter values, shape checks, IEEE division.

Not a block module (it registers nothing). Scalar ports carry Python floats, vector ports
numpy float arrays; `as_value` turns a parameter into the one or the other.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import AfterValidator, AllowInfNan

ScalarOrList = float | list[float]
"""A parameter that is a scalar or one value per element of a vector (finite: block
params refuse inf and nan unless they declare otherwise)."""


def _not_nan(x: float) -> float:
    if math.isnan(x):
        raise ValueError("a limit must be a number or ±inf (.inf, -.inf for none), not nan")
    return x


Limit = Annotated[float, AllowInfNan(True), AfterValidator(_not_nan)]
"""A limit: a number, or `.inf` / `-.inf` for "no limit" on that side (nan is refused)."""

LimitOrList = Limit | list[Limit]
"""A limit that is a scalar or one per element of a vector; each may be ±inf."""


def as_value(x):
    """A scalar parameter as a Python float, a list as a numpy float array."""
    if isinstance(x, (list, tuple, np.ndarray)):
        return np.array(x, dtype=float)
    return float(x)


def shape_of(x) -> tuple[int, ...]:
    """() for a scalar, the array shape otherwise."""
    return tuple(np.shape(x))


def shape_text(shape) -> str:
    return "scalar" if shape == () else f"shape {tuple(shape)}"


def check_shape(block, port: str, actual, expected, hint: str = "") -> None:
    """Raise a ValueError naming the port when `actual` != `expected`.

    Setup errors leave out the block's name: the graph builder prefixes it, with the file
    position. `block` is kept for symmetry with the other checks.
    """
    if tuple(actual) != tuple(expected):
        raise ValueError(f"input {port!r} must be {shape_text(tuple(expected))}, got "
                         f"{shape_text(tuple(actual))}{hint}")


def check_same_shapes(block, ports: list[str]) -> tuple[int, ...]:
    """All named input ports of `block` have one shape; return it."""
    first = getattr(block, ports[0]).shape
    for name in ports[1:]:
        check_shape(block, name, getattr(block, name).shape, first)
    return first


def broadcast_param(block, name: str, value, shape) -> float | np.ndarray:
    """A per-element parameter checked against a port shape (a scalar fits any shape)."""
    if isinstance(value, float):
        return value
    if shape == () or value.shape != tuple(shape):
        raise ValueError(f"param {name!r} has {len(value)} elements but the signal is "
                         f"{shape_text(tuple(shape))}")
    return value


def full(value, shape) -> np.ndarray:
    """A scalar or per-element parameter as an array of `shape`: numpy ufuncs take an array
    operand faster than a Python float (which they convert on every call)."""
    return np.array(np.broadcast_to(value, shape), dtype=float)


def divide(a: float, b: float) -> float:
    """a / b for floats with IEEE results (±inf, nan) instead of ZeroDivisionError."""
    try:
        return a / b
    except ZeroDivisionError:
        if a == 0.0 or math.isnan(a):
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)
