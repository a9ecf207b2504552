"""`world_clearance`: how near the simulated robot came to the world's obstacles.

A figure of a simulation run (like `scenario`), from the true pose of the plant and the
world file the laser emulator scans: the smallest distance of the robot centre to any
segment of the world over the run, with when and where, in `summary()`. The avoidance's
own `nearest` is its estimate from scans and odometry; this is the truth.
"""

from __future__ import annotations

import math
import os

import numpy as np
from pydantic import Field

from ..block import Block, BlockParams, Input, action
from ..blocks.core.sources import elapsed
from ..compiler.contract import Kernel
from ..compiler.jit import COMPILED, integers, kernel, to_vector
from ..registry import register


# the block's state (`s`): the minimum so far, the bound (d at the last exact computation
# minus the path since), the last position (and whether there is one), where the minimum was
MIN, BOUND, LAST_X, LAST_Y, HAS_LAST, AT_T, AT_X, AT_Y = range(8)


@kernel
def distance_to_segments(segments, x, y):
    """Shortest distance from (x, y) to the segments (rows x1, y1, x2, y2): to the nearest
    point px + s e of each, s = clamp((p - p1) · e / |e|^2, 0, 1) (0 for a point)."""
    best = math.inf
    for k in range(len(segments)):
        px, py = segments[k][0], segments[k][1]
        ex, ey = segments[k][2] - px, segments[k][3] - py
        length2 = ex * ex + ey * ey
        s = 0.0
        if length2 > 0.0:
            s = ((x - px) * ex + (y - py) * ey) / length2
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        dx, dy = px + s * ex - x, py + s * ey - y
        d = math.sqrt(dx * dx + dy * dy)
        if d < best:
            best = d
    return best


@kernel
def clearance_step(t, clock, pose, segments, s, exact):
    """One tick of `WorldClearance` (its doc): the bound lowered by the path since the last
    tick; the exact distance only where the bound is below the minimum; its time since the
    first tick (`elapsed` over `clock`: on the wall clock t is the monotonic clock's)."""
    t = elapsed(clock, t)
    x, y = float(pose[0]), float(pose[1])
    if s[HAS_LAST] != 0.0:
        dx, dy = x - s[LAST_X], y - s[LAST_Y]
        s[BOUND] -= math.sqrt(dx * dx + dy * dy)
    s[LAST_X], s[LAST_Y], s[HAS_LAST] = x, y, 1.0
    if s[BOUND] < s[MIN]:
        d = distance_to_segments(segments, x, y)
        exact[0] += 1
        s[BOUND] = d
        if d < s[MIN]:
            s[MIN], s[AT_T], s[AT_X], s[AT_Y] = d, t * 1e-9, x, y


@register("world_clearance")
class WorldClearance(Block):
    """min over the run of the distance from the robot centre (x, y) to the world.

    Cheap per tick: the exact distance d (to every segment) is computed only when the robot
    may have come nearer than the minimum so far, i.e. while d_last - (path since d_last)
    < minimum; elsewhere a tick costs one hypot. The minimum is exact all the same.
    """

    calls_compiled_kernels = True

    class Params(BlockParams):
        world: str = Field(description="world file (blockflow/sim/world.py format), as the "
                           "laser emulator's")
        min_distance: float = Field(0.4, ge=0, description="r [m]: the summary says whether "
                                    "the robot kept it")

    pose = Input(None, unit="m", doc="the robot's true position in {G}: (x, y) or (x, y, phi)")

    def setup(self):
        from .world import World
        if not os.path.isfile(self.p.world):
            raise ValueError(f"world file not found: {self.p.world!r}")
        segments = World.from_file(self.p.world).segments
        if not len(segments):
            raise ValueError(f"world {self.p.world!r} has no segments")
        self._segments = np.array(segments, dtype=np.float64) if COMPILED else segments.tolist()
        self.reset()

    @action
    def reset(self):
        self._s = to_vector([math.inf, -math.inf, 0.0, 0.0, 0.0, math.nan, math.nan, math.nan])
        self._exact = integers([0])
        self._clock = integers([0, 0])         # [started, the first tick's t] (`elapsed`)

    kernels = {"step": Kernel(clearance_step, "t, _clock, pose, _segments, _s, _exact")}

    def step(self, t):
        """The kernel, called compiled (a Python loop over the segments is slow)."""
        clearance_step.compiled(t, self._clock, self.pose.value, self._segments, self._s,
                                self._exact)

    @property
    def min_distance(self) -> float:
        """[m] the smallest distance so far."""
        return float(self._s[MIN])

    @property
    def at(self) -> tuple[float, float, float] | None:
        """(t [s], x, y) where it was."""
        if math.isnan(self._s[AT_T]):
            return None
        return float(self._s[AT_T]), float(self._s[AT_X]), float(self._s[AT_Y])

    @property
    def exact(self) -> int:
        """Ticks that computed the exact distance."""
        return int(self._exact[0])

    def summary(self):
        if self.at is None:
            return {}
        t, x, y = self.at
        kept = "kept" if self.min_distance >= self.p.min_distance else "NOT kept"
        return {"min distance to obstacles [m]":
                f"{self.min_distance:.3f} at {t:.3f} s, ({x:.3f}, {y:.3f}); "
                f"r = {self.p.min_distance:g} m {kept}"}
