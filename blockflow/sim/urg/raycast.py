"""The emulator's ray cast: `World.cast`'s numbers for a fan of rays, cheaper.

`FanCaster(world, angles).cast(x, y, phi)` returns exactly `world.cast(x, y, phi + angles)` for
a fan of evenly spaced `angles` (the URG-04LX's 769 steps): the same floating-point operations
on the same operands for every ray–segment pair that can hit, so the same bits
(tests/io/test_urg_world.py holds them equal). Two ways:

- compiled (numba installed, an emulator on simulated time): every pair in one compiled loop,
  `first_hits`; ~40 µs for graphs/sim.yaml's room (20 segments) instead of ~250-400 µs.
- numpy: only the pairs whose ray points into the segment's angular extent seen from (x, y),
  widened by two steps. A hit outside would need a rounding error about 1e13 times larger
  than the formula's (the errors of s and its distance from 0..1 scale alike), so none of
  the pairs left out is a hit in `World.cast` either; a segment whose line passes within a
  micrometre of the sensor is tried on every ray. About 2 800 of the 15 380 pairs there.
"""

from __future__ import annotations

import math

import numpy as np

from ...compiler.jit import COMPILED, kernel, load_for

MARGIN_STEPS = 2
"""How far beyond a segment's angular extent (in steps of the fan) its rays are tried."""
NEAR = 1e-6
"""[m] A segment whose line passes nearer than this to the sensor is tried on every ray."""


@kernel
def first_hits(dx, dy, px, py, ex, ey, x, y, out):
    """out[i]: distance along ray i (direction dx[i], dy[i] from (x, y)) to the first of the
    segments p + s e (s in 0..1), inf if none; World.cast's operations, pair by pair (a pair
    that cannot be nearer than the nearest so far is not divided)."""
    m = len(px)
    q0, q1, qxe = np.empty(m), np.empty(m), np.empty(m)
    for j in range(m):
        q0[j], q1[j] = px[j] - x, py[j] - y
        qxe[j] = q0[j] * ey[j] - q1[j] * ex[j]
    for i in range(len(dx)):
        best = np.inf
        di, dj = dx[i], dy[i]
        for j in range(m):
            denom = di * ey[j] - dj * ex[j]
            if abs(denom) > 1e-12:
                t = qxe[j] / denom
                if t >= 0 and t < best:
                    s = (q0[j] * dj - q1[j] * di) / denom
                    if s >= 0 and s <= 1:
                        best = t
        out[i] = best


class FanCaster:
    """`world.cast(x, y, phi + angles)` for one world and one evenly spaced fan `angles`.

    compiled: cast every pair in `first_hits` compiled by numba (when installed; ~40 µs for
    769 rays and 20 segments), for an emulator on simulated time: numba's first call in a
    process takes a second or more, which a unit served on the wall clock cannot wait."""

    def __init__(self, world, angles, compiled: bool = False):
        self.world = world
        self.compiled = compiled and COMPILED
        self.angles = np.asarray(angles, dtype=float)
        n = len(self.angles)
        self._n = n
        self._step = float(self.angles[-1] - self.angles[0]) / (n - 1) if n > 1 else 0.0
        self._even = (n > 1 and self._step > 0 and np.allclose(
            self.angles, self.angles[0] + self._step * np.arange(n), rtol=0, atol=1e-12))
        seg = world.segments
        self._m = len(seg)
        self._p = seg[:, 0:2]
        self._e = seg[:, 2:4] - seg[:, 0:2]           # as World.cast: e = p2 - p1
        self._px, self._py = seg[:, 0].copy(), seg[:, 1].copy()
        self._ex, self._ey = self._e[:, 0].copy(), self._e[:, 1].copy()
        self._length = np.hypot(self._ex, self._ey)
        self._rows = [tuple(map(float, row)) for row in
                      np.column_stack([self._p, self._e, self._length])]
        if self.compiled:            # its machine code now, not in the first scan's tick
            rays = np.empty(n)
            load_for(first_hits, rays, rays, self._px, self._py, self._ex, self._ey, 0.0, 0.0,
                     rays)

    def cast(self, x: float, y: float, phi: float) -> np.ndarray:
        a = phi + self.angles
        if not self._even or self._m == 0:
            return self.world.cast(x, y, a)
        if self.compiled:
            out = np.empty(self._n)
            first_hits.compiled(np.cos(a), np.sin(a), self._px, self._py, self._ex, self._ey,
                                float(x), float(y), out)
            return out
        ri, si = self._pairs(float(x), float(y), float(phi))
        # World.cast's operations, on the pairs kept (d, q, e and the cross products formed
        # as it forms them, component by component)
        dx, dy = np.cos(a), np.sin(a)
        ex, ey = self._ex, self._ey
        q0, q1 = self._px - x, self._py - y
        qxe = q0 * ey - q1 * ex
        d0, d1 = dx[ri], dy[ri]
        e0, e1, q0, q1 = ex[si], ey[si], q0[si], q1[si]
        denom = d0 * e1 - d1 * e0
        ok = np.abs(denom) > 1e-12
        t = np.divide(qxe[si], denom, out=np.full(len(ri), -1.0), where=ok)   # -1: no hit
        s = np.divide(q0 * d1 - q1 * d0, denom, out=np.zeros(len(ri)), where=ok)
        hit = (t >= 0) & (s >= 0) & (s <= 1)
        out = np.full(self._n, np.inf)
        np.minimum.at(out, ri[hit], t[hit])
        return out

    def _pairs(self, x, y, phi):
        """(ray index, segment index) of the pairs to try: per segment, the rays within its
        angular extent seen from (x, y), two steps wider each side (once round)."""
        h, first_angle, n = self._step, float(self.angles[0]), self._n
        turn = 2 * math.pi
        per_turn = round(turn / h)
        starts, counts, segments = [], [], []
        for j, (px, py, ex, ey, length) in enumerate(self._rows):
            qx, qy = px - x, py - y
            if not abs(qx * ey - qy * ex) > NEAR * length:      # on its line, or no length
                lo, hi = 0, n - 1
            else:
                a = math.atan2(qy, qx) - phi
                span = math.atan2(qy + ey, qx + ex) - phi - a
                span = (span + math.pi) % turn - math.pi
                if span < 0:
                    a, span = a + span, -span
                a = (a - first_angle) % turn                     # 0 .. 2 pi from the first ray
                lo = math.ceil(a / h - MARGIN_STEPS)
                hi = math.floor((a + span) / h + MARGIN_STEPS)
                if lo > 0 and hi >= per_turn:                    # also wraps past a turn
                    starts.append(0)
                    counts.append(min(hi - per_turn, n - 1) + 1)
                    segments.append(j)
                lo, hi = max(lo, 0), min(hi, n - 1)
            if hi >= lo:
                starts.append(lo)
                counts.append(hi - lo + 1)
                segments.append(j)
        counts = np.array(counts, dtype=np.int64)
        si = np.repeat(np.array(segments, dtype=np.int64), counts)
        ri = np.arange(len(si)) - np.repeat(
            np.cumsum(counts) - counts - np.array(starts, dtype=np.int64), counts)
        return ri, si
