"""Simulation kernels: plain Python that numba compiles when it is installed (the `[fast]` extra).

`@kernel` returns the function compiled with `numba.njit(cache=True)` (compiled once per
machine and cached in `__pycache__`; the Python function stays as `.py_func`), or unchanged
without numba or with the environment variable `BLOCKFLOW_NO_NUMBA=1`. numba without
fastmath keeps every floating-point operation and its order, so both paths give the same
numbers (tests/blocks/test_sim_kernels.py holds them equal).

Kernels keep to what both paths run fast: floats, loops, and
- vectors: lists of floats in Python, float64 arrays compiled (`vector`, `to_vector`,
  `floats` at the boundary; kernels only index and slice them);
- constants: a named tuple in Python, a one-element structured array compiled (numba types a
  named tuple argument in ~2 µs per call, an array in ~0.3 µs): made by `constants`, passed
  as `c`, read as `p = c[0]`, then `p.mass`, `p.radius[i]` in both paths.
"""

from __future__ import annotations

import os

import numpy as np

try:
    if os.environ.get("BLOCKFLOW_NO_NUMBA", "") not in ("", "0"):
        raise ImportError("BLOCKFLOW_NO_NUMBA is set")
    import numba
    from numba.extending import overload, register_jitable
except ImportError:
    numba = None

COMPILED = numba is not None
"""True when the kernels run compiled (numba installed and not switched off)."""


def kernel(fn):
    """`fn` compiled with numba (callable from other kernels), or `fn` itself without numba."""
    if not COMPILED:
        return fn
    register_jitable(fn)        # other kernels may call it, also through a closure (`integrate`)
    return numba.njit(cache=True)(fn)


def python_function(fn):
    """The Python function behind a kernel (itself without numba)."""
    return getattr(fn, "py_func", fn)


def vector(n: int):
    """A new vector of n floats (unset): a list in Python, a float64 array compiled."""
    return [0.0] * n


def to_vector(values):
    """`values` (a sequence or array of numbers) as a vector of this path."""
    if COMPILED:
        return np.array(values, dtype=np.float64)
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


def floats(v) -> list:
    """A vector's values as a list of Python floats."""
    return v.tolist() if isinstance(v, np.ndarray) else v


def constants(values):
    """A named tuple of floats, bools and tuples of them as this path's constants record."""
    if not COMPILED:
        return (values,)
    fields = []
    for name, value in zip(values._fields, values):
        first = value[0] if isinstance(value, tuple) else value
        kind = np.uint8 if isinstance(first, (bool, np.bool_)) else np.float64  # no bool arrays
        fields.append((name, kind, len(value)) if isinstance(value, tuple) else (name, kind))
    record = np.zeros(1, dtype=np.dtype(fields))
    for name, value in zip(values._fields, values):
        record[0][name] = value
    return record


if COMPILED:
    @overload(vector)
    def _vector_compiled(n):
        return lambda n: np.empty(n)
