"""Table kernels shared by profile, lookup_table, lookup_table_2d and from_file.

Not a block module (it registers nothing). Breakpoints are strictly increasing vectors;
tables are flat row-major vectors (lists of floats in Python, float64 arrays compiled:
`blockflow.compiler.jit`).
"""

from __future__ import annotations

from ...compiler.jit import kernel

LINEAR, PREVIOUS = 0, 1
"""Interpolation between breakpoints: linear, or the previous breakpoint's value (a hold)."""
CLIP, EXTEND = 0, 1
"""Extrapolation beyond the ends: the end value (clip), or the end segment's line (extend)."""


@kernel
def at_or_before(xs, x):
    """The last i with xs[i] <= x (xs non-decreasing; −1 when x < xs[0]): bisect_right − 1."""
    lo, hi = 0, len(xs)
    while lo < hi:
        mid = (lo + hi) // 2
        if x < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo - 1


@kernel
def segment(xs, x):
    """i with xs[i] <= x < xs[i+1], clamped to the first and last segment (0 … n−2); n >= 2."""
    lo, hi = 0, len(xs) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@kernel
def interp1(xs, table, stride, column, x, mode, extrapolation):
    """Column `column` of `table` (row i at breakpoint xs[i], `stride` values a row) at x:
    y = y_i + (y_{i+1} − y_i)(x − x_i)/(x_{i+1} − x_i) (mode LINEAR) or y_i (PREVIOUS);
    beyond the ends the end value (CLIP) or the end segment's line (EXTEND, LINEAR only)."""
    n = len(xs)
    if n == 1:
        return table[column]
    if extrapolation == CLIP or mode == PREVIOUS:
        if x <= xs[0]:
            return table[column]
        if x >= xs[n - 1]:
            return table[(n - 1) * stride + column]
    i = segment(xs, x)
    y0 = table[i * stride + column]
    if mode == PREVIOUS:
        return y0
    y1 = table[(i + 1) * stride + column]
    return y0 + (y1 - y0) * (x - xs[i]) / (xs[i + 1] - xs[i])


@kernel
def interp2(xs, ys, table, x, y, extrapolation):
    """Bilinear interpolation of table[i][j] at (xs[i], ys[j]) (flat, a row per x), with the
    extrapolation of `interp1` in each direction."""
    nx, ny = len(xs), len(ys)
    if extrapolation == CLIP:
        x = xs[0] if x < xs[0] else (xs[nx - 1] if x > xs[nx - 1] else x)
        y = ys[0] if y < ys[0] else (ys[ny - 1] if y > ys[ny - 1] else y)
    i = segment(xs, x)
    j = segment(ys, y)
    fx = (x - xs[i]) / (xs[i + 1] - xs[i])
    fy = (y - ys[j]) / (ys[j + 1] - ys[j])
    t00, t01 = table[i * ny + j], table[i * ny + j + 1]
    t10, t11 = table[(i + 1) * ny + j], table[(i + 1) * ny + j + 1]
    return (t00 * (1.0 - fx) * (1.0 - fy) + t10 * fx * (1.0 - fy)
            + t01 * (1.0 - fx) * fy + t11 * fx * fy)
