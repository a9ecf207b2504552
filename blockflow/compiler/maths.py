"""Kernel maths: library functions whose compiled form must round as CPython's does.

numba compiles `math.*` to the C library's functions. Most are CPython's too; `math.hypot`
is not: CPython computes it itself (correctly rounded, Modules/mathmodule.c `vector_norm`),
the C library's differs in the last bit for ~0.5 % of arguments. A kernel that calls
`hypot` from here gets `math.hypot` in Python and `cpython_hypot` (the same algorithm,
plain floats) compiled: the same bits on both paths (tests/compiled/test_maths_kernels.py).
"""

from __future__ import annotations

import math
import sys

from .jit import compiled_as, kernel

DBL_MIN = 2.2250738585072014e-308
"""The smallest normal float64."""
HYPOT_312 = sys.version_info >= (3, 12)
"""CPython 3.12 changed math.hypot's algorithm (fma products, fewer terms)."""


@kernel
def _split(x):
    """x = hi + lo, hi with 26 bits (Veltkamp's split, 2**27 + 1)."""
    t = x * 134217729.0
    hi = t - (t - x)
    return hi, x - hi


@kernel
def _exact_product(x, y):
    """x * y and its rounding error, exactly (Dekker's product: C's fma(x, y, -x * y))."""
    z = x * y
    xh, xl = _split(x)
    yh, yl = _split(y)
    return z, ((xh * yh - z) + xh * yl + xl * yh) + xl * yl


@kernel
def cpython_hypot(x, y):
    """CPython's math.hypot for two values (Modules/mathmodule.c, vector_norm: scaled by a
    power of 2, the squares summed about 1 without loss, the root corrected once; 3.11's
    form or 3.12's). numba's math.hypot is the C library's, which differs from it in the
    last bit in ~0.5 % of cases; this gives CPython's bits (tests/compiled)."""
    x, y = abs(x), abs(y)
    if x == math.inf or y == math.inf:
        return math.inf
    if x != x or y != y:
        return math.nan
    top = x if x > y else y
    if top == 0.0:
        return top
    factor = 1.0
    if math.frexp(top)[1] < -1023:             # 2**-e would overflow: subnormals up first
        x, y, top, factor = x / DBL_MIN, y / DBL_MIN, top / DBL_MIN, DBL_MIN
    scale = math.ldexp(1.0, -math.frexp(top)[1])
    x, y = x * scale, y * scale
    if HYPOT_312:
        csum, frac1, frac2 = 1.0, 0.0, 0.0
        for v in (x, y):
            hi, lo = _exact_product(v, v)
            s = csum + hi
            frac2 += (csum - s) + hi
            csum = s
            frac1 += lo
        h = math.sqrt(csum - 1.0 + (frac1 + frac2))
        hi, lo = _exact_product(-h, h)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
        h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
        return factor * (h / scale)
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    for v in (x, y):
        hi, lo = _split(v)
        p = hi * hi
        s = csum + p
        frac1 += (csum - s) + p
        csum = s
        p = 2.0 * hi * lo
        s = csum + p
        frac2 += (csum - s) + p
        csum = s
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    hi, lo = _split(h)
    p = -hi * hi
    s = csum + p
    frac1 += (csum - s) + p
    csum = s
    p = -2.0 * hi * lo
    s = csum + p
    frac2 += (csum - s) + p
    csum = s
    p = -lo * lo
    s = csum + p
    frac3 += (csum - s) + p
    csum = s
    h += (csum - 1.0 + (frac1 + frac2 + frac3)) / (2.0 * h)
    return factor * (h / scale)


@compiled_as(cpython_hypot)
def hypot(x, y):
    """math.hypot in Python; compiled `cpython_hypot`, the same bits."""
    return math.hypot(x, y)


