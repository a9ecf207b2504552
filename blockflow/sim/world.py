"""A 2-D world of line segments (walls, boxes) and ray casting, for the laser emulator.

World file (YAML, metres, world frame {G})::

    walls:                         # polylines: consecutive points are joined
      - [[-1, -2], [8, -2], [8, 2], [-1, 2], [-1, -2]]
    boxes:                         # rectangles: centre, size (x, y), rotation in rad
      - {center: [3.0, 0.0], size: [0.5, 0.5], angle: 0.0}
    segments:                      # single segments
      - [[2, 1], [2, 1.5]]
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..errors import ConfigError, Problem

Point = tuple[float, float]


class WorldFileError(ConfigError, ValueError):
    """A problem in a world file, at its FILE:LINE:COL (a ConfigError, as a graph's); a
    ValueError too, for callers that catch that."""


class Box(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    center: Point = Field(description="centre of the rectangle in m")
    size: Point = Field(description="extent along its own x and y in m")
    angle: float = Field(0.0, description="rotation about the centre in rad, CCW")

    @field_validator("size")
    @classmethod
    def _positive(cls, v):
        if v[0] <= 0 or v[1] <= 0:
            raise ValueError(f"box size must be positive, got {v}")
        return v

    def corners(self) -> list[Point]:
        cx, cy = self.center
        hx, hy = self.size[0] / 2, self.size[1] / 2
        c, s = math.cos(self.angle), math.sin(self.angle)
        return [(cx + c * x - s * y, cy + s * x + c * y)
                for x, y in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]


class WorldSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    walls: list[list[Point]] = Field(default_factory=list, description="polylines in m")
    boxes: list[Box] = Field(default_factory=list)
    segments: list[tuple[Point, Point]] = Field(default_factory=list, description="in m")

    @field_validator("walls")
    @classmethod
    def _two_points(cls, v):
        for i, line in enumerate(v):
            if len(line) < 2:
                raise ValueError(f"wall {i} needs at least two points, got {len(line)}")
        return v


class World:
    """Line segments (N, 4) as rows x1, y1, x2, y2; `cast` finds the first hit of rays."""

    def __init__(self, segments=()):
        seg = np.asarray(segments, dtype=float).reshape(-1, 4)
        self.segments = seg
        self._p = seg[:, 0:2]
        self._e = seg[:, 2:4] - seg[:, 0:2]

    @classmethod
    def from_spec(cls, spec: WorldSpec) -> "World":
        segs = []
        for line in spec.walls:
            segs += [(*a, *b) for a, b in zip(line[:-1], line[1:])]
        for box in spec.boxes:
            c = box.corners()
            segs += [(*c[i], *c[(i + 1) % 4]) for i in range(4)]
        segs += [(*a, *b) for a, b in spec.segments]
        return cls(segs)

    @classmethod
    def from_dict(cls, data: dict, source: str = "<world>") -> "World":
        try:
            return cls.from_spec(WorldSpec.model_validate(data or {}))
        except ValidationError as exc:
            problems = "; ".join(f"{'.'.join(map(str, e['loc'])) or 'world'}: {e['msg']}"
                                 for e in exc.errors())
            raise ValueError(f"{source}: invalid world: {problems}") from None

    @classmethod
    def from_file(cls, path: str | Path) -> "World":
        """Read a world file with the graph files' loader: a problem in it (YAML syntax, a
        limit, a bad value) is a ConfigError at its FILE:LINE:COL."""
        from ..spec import validate
        from ..yamlfile import read
        try:
            doc = read(path)
        except ConfigError as error:
            raise WorldFileError(error.problems) from None
        if doc.data is not None and not isinstance(doc.data, dict):
            raise WorldFileError([Problem(doc.mark(()), "a world file is a mapping with "
                                                "walls/boxes/segments")])
        spec, problems = validate(WorldSpec, doc.data or {}, doc, context="world: ")
        if spec is None:
            raise WorldFileError(problems)
        return cls.from_spec(spec)

    def cast(self, x: float, y: float, angles) -> np.ndarray:
        """Distance in m from (x, y) along each world angle to the first segment; inf if none.

        Ray o + t d, segment p + s e: t = (q × e) / (d × e), s = (q × d) / (d × e), q = p − o.
        """
        angles = np.asarray(angles, dtype=float)
        if len(self.segments) == 0:
            return np.full(angles.shape, np.inf)
        d = np.stack([np.cos(angles.ravel()), np.sin(angles.ravel())], axis=1)   # (N, 2)
        q = self._p - np.array([x, y])                                             # (M, 2)
        e = self._e
        denom = d[:, 0:1] * e[:, 1] - d[:, 1:2] * e[:, 0]                          # (N, M)
        qxe = q[:, 0] * e[:, 1] - q[:, 1] * e[:, 0]                                # (M,)
        qxd = q[:, 0] * d[:, 1:2] - q[:, 1] * d[:, 0:1]                            # (N, M)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = qxe / denom
            s = qxd / denom
        hit = (np.abs(denom) > 1e-12) & (t >= 0) & (s >= 0) & (s <= 1)
        t = np.where(hit, t, np.inf)
        return t.min(axis=1).reshape(angles.shape)
