"""The emulator's ray cast: `World.cast`'s numbers for a fan of rays, without trying every ray
on every segment.

`FanCaster(world, angles).cast(x, y, phi)` returns exactly `world.cast(x, y, phi + angles)` for
a fan of evenly spaced `angles` (the URG-04LX's 769 steps): the same floating-point operations
on the same operands for every ray–segment pair that can hit, so the same bits
(tests/io/test_urg_emulator.py holds the two equal). What it leaves out are the pairs whose
ray points outside the segment's angular extent seen from (x, y), widened by two steps: a
hit there would need a rounding error about 1e13 times larger than the formula's (the
errors of s and of its distance from 0..1 scale alike), so none of them is a hit in
`World.cast` either. A segment whose line passes within a micrometre of the sensor is
tried on every ray. For graphs/sim.yaml's room (20 segments): about 1 300 of the 15 380
pairs, ~100 µs instead of ~400 µs (bench/laser_wire.py).
"""

from __future__ import annotations

import math

import numpy as np

MARGIN_STEPS = 2
"""How far beyond a segment's angular extent (in steps of the fan) its rays are tried."""
NEAR = 1e-6
"""[m] A segment whose line passes nearer than this to the sensor is tried on every ray."""


class FanCaster:
    """`world.cast(x, y, phi + angles)` for one world and one evenly spaced fan `angles`."""

    def __init__(self, world, angles):
        self.world = world
        self.angles = np.asarray(angles, dtype=float)
        n = len(self.angles)
        self._n = n
        self._step = (self.angles[-1] - self.angles[0]) / (n - 1) if n > 1 else 0.0
        self._even = (n > 1 and self._step > 0 and np.allclose(
            self.angles, self.angles[0] + self._step * np.arange(n), rtol=0, atol=1e-12))
        seg = world.segments
        self._m = len(seg)
        self._p = seg[:, 0:2]
        self._e = seg[:, 2:4] - seg[:, 0:2]           # as World.cast: e = p2 - p1
        self._ends = seg[:, 2:4]
        self._length = np.hypot(self._e[:, 0], self._e[:, 1])

    def cast(self, x: float, y: float, phi: float) -> np.ndarray:
        a = phi + self.angles
        if not self._even or self._m == 0:
            return self.world.cast(x, y, a)
        ri, si = self._pairs(x, y, phi)
        # World.cast's operations, on the pairs kept (d, q and e as it forms them)
        dx, dy = np.cos(a), np.sin(a)
        q = self._p - np.array([x, y])
        e = self._e
        qxe = q[:, 0] * e[:, 1] - q[:, 1] * e[:, 0]
        d0, d1 = dx[ri], dy[ri]
        e0, e1 = e[si, 0], e[si, 1]
        denom = d0 * e1 - d1 * e0
        with np.errstate(divide="ignore", invalid="ignore"):
            t = qxe[si] / denom
            s = (q[si, 0] * d1 - q[si, 1] * d0) / denom
        hit = (np.abs(denom) > 1e-12) & (t >= 0) & (s >= 0) & (s <= 1)
        out = np.full(self._n, np.inf)
        np.minimum.at(out, ri[hit], t[hit])
        return out

    def _pairs(self, x, y, phi):
        """(ray index, segment index) of the pairs to try."""
        q = self._p - np.array([x, y])
        r = self._ends - np.array([x, y])
        rel_a = np.arctan2(q[:, 1], q[:, 0]) - phi
        rel_b = np.arctan2(r[:, 1], r[:, 0]) - phi
        span = (rel_b - rel_a + math.pi) % (2 * math.pi) - math.pi     # -pi .. pi
        lo = np.where(span >= 0, rel_a, rel_b)
        lo = (lo + math.pi) % (2 * math.pi) - math.pi
        width = np.abs(span)
        h = self._step
        first = (lo - self.angles[0]) / h - MARGIN_STEPS
        last = first + width / h + 2 * MARGIN_STEPS
        turn = 2 * math.pi / h
        starts = np.ceil(np.concatenate([first - turn, first, first + turn]))
        ends = np.floor(np.concatenate([last - turn, last, last + turn]))
        segment = np.tile(np.arange(self._m), 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            near = ~(np.abs(q[:, 0] * self._e[:, 1] - q[:, 1] * self._e[:, 0])
                     > NEAR * self._length)               # also: zero length, NaN
        if near.any():                                    # every ray, once
            everyone = np.tile(near, 3) & (np.arange(3 * self._m) < self._m)
            starts[everyone], ends[everyone] = 0, self._n - 1
            drop = np.tile(near, 3) & ~everyone
            ends[drop] = starts[drop] - 1
        starts = np.maximum(starts, 0).astype(np.int64)
        ends = np.minimum(ends, self._n - 1).astype(np.int64)
        counts = np.maximum(ends - starts + 1, 0)
        total = int(counts.sum())
        si = np.repeat(segment, counts)
        offset = np.repeat(np.cumsum(counts) - counts - starts, counts)
        ri = np.arange(total) - offset
        return ri, si
