"""Differential checks of a kernel: its Python path against its compiled one.

`same_paths(fn, *args)` calls `fn` as the interpreted path does (floats, lists, numpy arrays
as given) and `fn.compiled` as a compiled domain does (every list or array a float64 (or
int64) array), each on its own copy of the arguments, and asserts that both return the same
and leave the same in every argument they write (bit for bit: NaN equals NaN, -0.0 is not
0.0; `tolerance` > 0 for kernels whose compiled maths may round differently, stated per
kernel). Strategies: `FLOATS` draws any float64 (subnormals included), one in ten of them
nan, ±inf or -0.0 on purpose; `finite` only finite ones; `STAMPS` any timestamp a run can
give (ns on its clock, from 0 to 2**62 ns = 146 years: their int64 differences never
overflow).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st

from blockflow.compiler import jit

examples = settings(deadline=None)
"""The settings of a kernel's differential test (its first compiled call compiles): as many
examples as the profile says (hypothesis's default 100; `HYPOTHESIS_PROFILE=thorough`,
tests/conftest.py, runs 1000)."""

SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, -0.0])
FLOATS = st.integers(0, 9).flatmap(
    lambda k: SPECIAL if k == 9 else st.floats(allow_nan=True, allow_infinity=True, width=64))
"""Any float64; one in ten is nan, inf, -inf or -0.0 (hypothesis's own floats drew them
rarely: nan 4, ±inf 2 and -0.0 once in 2000 draws here), and a failing example shrinks
towards ordinary floats (k → 0)."""
STAMPS = st.integers(0, 1 << 62)


def finite(low: float = -1e6, high: float = 1e6):
    return st.floats(low, high, allow_nan=False, allow_infinity=False, width=64)


def vectors(n: int, elements=FLOATS):
    return st.lists(elements, min_size=n, max_size=n)


def compiled_arguments(args):
    """The arguments as a compiled domain passes them."""
    out = []
    for arg in args:
        if isinstance(arg, (list, tuple)) or isinstance(arg, np.ndarray):
            array = np.asarray(arg)
            out.append(array.astype(np.int64 if array.dtype.kind in "iub" else np.float64,
                                    copy=True))
        else:
            out.append(arg)
    return out


def same(a, b, tolerance: float = 0.0, where: str = "") -> None:
    if isinstance(a, tuple) and not isinstance(b, np.ndarray):
        assert isinstance(b, tuple) and len(a) == len(b), f"{where}: {a!r} != {b!r}"
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, tolerance, f"{where}[{i}]")
        return
    x = np.asarray(a, dtype=float) if not isinstance(a, np.ndarray) else a.astype(float)
    y = np.asarray(b, dtype=float) if not isinstance(b, np.ndarray) else b.astype(float)
    assert x.shape == y.shape, f"{where}: shapes {x.shape} != {y.shape}"
    for i, (p, q) in enumerate(zip(x.ravel(), y.ravel())):
        if math.isnan(p) or math.isnan(q):
            assert math.isnan(p) and math.isnan(q), f"{where}[{i}]: {p!r} != {q!r}"
        elif tolerance == 0.0 or math.isinf(p) or math.isinf(q):
            assert p == q and math.copysign(1, p) == math.copysign(1, q), \
                f"{where}[{i}]: {p!r} != {q!r}"
        else:
            assert abs(p - q) <= tolerance * max(1.0, abs(p)), f"{where}[{i}]: {p!r} != {q!r}"


def same_paths(fn, *args, tolerance: float = 0.0):
    """Run both paths on copies of `args`; assert equal results and written arguments.
    Returns the Python path's result. An exception must be the same on both paths.
    Skipped without numba (or with BLOCKFLOW_NO_NUMBA=1): then there is one path only."""
    if not jit.COMPILED:
        pytest.skip("numba not installed or switched off: one path only")
    python_args = copy.deepcopy(list(args))
    compiled_args = compiled_arguments(copy.deepcopy(list(args)))
    try:
        expected = fn(*python_args)
    except (ZeroDivisionError, ValueError, OverflowError) as error:
        try:
            fn.compiled(*compiled_args)
        except type(error):
            return None
        raise AssertionError(f"{fn.__name__}: Python raised {error!r}, compiled did not")
    got = fn.compiled(*compiled_args)
    if expected is None:
        assert got is None
    else:
        same(expected, got, tolerance, f"{fn.__name__} result")
    for i, (p, c) in enumerate(zip(python_args, compiled_args)):
        if isinstance(p, (list, np.ndarray)):
            same(np.asarray(p, dtype=float), c, tolerance, f"{fn.__name__} argument {i}")
    return expected
