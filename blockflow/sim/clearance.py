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
from ..registry import register


def distance_to_segments(segments: np.ndarray, x: float, y: float) -> float:
    """Shortest distance from (x, y) to the segments (rows x1, y1, x2, y2)."""
    px, py = segments[:, 0], segments[:, 1]
    ex, ey = segments[:, 2] - px, segments[:, 3] - py
    length2 = ex * ex + ey * ey
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(((x - px) * ex + (y - py) * ey) / length2, 0.0, 1.0)
    s = np.where(length2 > 0.0, s, 0.0)
    return float(np.hypot(px + s * ex - x, py + s * ey - y).min())


@register("world_clearance")
class WorldClearance(Block):
    """min over the run of the distance from the robot centre (x, y) to the world.

    Cheap per tick: the exact distance d (to every segment) is computed only when the robot
    may have come nearer than the minimum so far, i.e. while d_last - (path since d_last)
    < minimum; elsewhere a tick costs one hypot. The minimum is exact all the same.
    """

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
        self._segments = World.from_file(self.p.world).segments
        if not len(self._segments):
            raise ValueError(f"world {self.p.world!r} has no segments")
        self.reset()

    @action
    def reset(self):
        self.min_distance = math.inf
        """[m] the smallest distance so far."""
        self.at = None
        """(t [s], x, y) where it was."""
        self._bound = -math.inf            # d at the last exact computation minus path since
        self._last = None
        self.exact = 0
        """Ticks that computed the exact distance."""

    def step(self, t):
        pose = self.pose.value
        x, y = float(pose[0]), float(pose[1])
        if self._last is not None:
            self._bound -= math.hypot(x - self._last[0], y - self._last[1])
        self._last = (x, y)
        if self._bound < self.min_distance:
            d = distance_to_segments(self._segments, x, y)
            self.exact += 1
            self._bound = d
            if d < self.min_distance:
                self.min_distance, self.at = d, (t * 1e-9, x, y)

    def summary(self):
        if self.at is None:
            return {}
        t, x, y = self.at
        kept = "kept" if self.min_distance >= self.p.min_distance else "NOT kept"
        return {"min distance to obstacles [m]":
                f"{self.min_distance:.3f} at {t:.3f} s, ({x:.3f}, {y:.3f}); "
                f"r = {self.p.min_distance:g} m {kept}"}
