"""Frame changes of plane vectors."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from ...block import Block, Input, Output
from ...registry import register


@register("rotate")
class Rotate(Block):
    """y = R(sign · φ) u: a plane vector seen from a frame turned by φ ((2-4), (2-15)).

    With sign +1 a vector in {L} becomes one in {G} (φ = phi_GL); with −1 the reverse. The
    Hall board is fixed to the robot, so its rod angles (phi_x, phi_y) are tilts in {L}; as
    tilts of a small angle they turn like a vector. `angle` is φ itself or a pose (x, y, φ).
    """

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        sign: Literal[1, -1] = Field(1, description="+1: {L} → {G}; −1: {G} → {L}")

    u = Input((2,), doc="vector in the source frame")
    angle = Input(None, doc="φ, or a pose (x, y, φ) whose last element is φ", unit="rad")
    y = Output((2,), doc="the vector in the target frame")

    def setup(self):
        if self.angle.shape not in ((), (3,)):
            raise ValueError(f"input 'angle' must be a scalar or a pose (3,), got {self.angle.shape}")
        self._pose = self.angle.shape == (3,)
        self._sign = self.p.sign
        self._out = self.y.value

    def step(self, t):
        u, angle = self.u, self.angle
        phi = self._sign * (angle.value.item(2) if self._pose else float(angle.value))
        c, s = math.cos(phi), math.sin(phi)
        x, y = u.value.tolist()
        out = self._out
        out[0] = c * x - s * y
        out[1] = s * x + c * y
        self.y.timestamp = u.timestamp if u.timestamp > angle.timestamp else angle.timestamp
