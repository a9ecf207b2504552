"""Frame changes of plane vectors: the rotation R(phi) once, and the `rotate` block.

R(phi) = [[cos phi, -sin phi], [sin phi, cos phi]] turns a vector by phi: from {R} into {L}
(2-5), from {L} into {G} (2-15); its transpose turns back ((2-4), (2-18), (4-11)). The pair
(cos phi, sin phi) is computed by `rotation`, once per angle, and shared by both directions.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from ...block import Block, BlockParams, Input, Output
from ...registry import register

Rotation = tuple[float, float]
"""(cos phi, sin phi) of a plane rotation R(phi)."""


def rotation(phi: float) -> Rotation:
    """R(phi) as (cos phi, sin phi)."""
    return math.cos(phi), math.sin(phi)


def rotate(x: float, y: float, r: Rotation) -> tuple[float, float]:
    """R(phi) (x, y): the vector turned by phi (2-5, 2-15)."""
    c, s = r
    return c * x - s * y, s * x + c * y


def rotate_back(x: float, y: float, r: Rotation) -> tuple[float, float]:
    """R(phi)^T (x, y) = R(-phi) (x, y): the vector turned by -phi (2-4, 2-18, 4-11)."""
    c, s = r
    return c * x + s * y, -s * x + c * y


@register("rotate")
class Rotate(Block):
    """y = R(sign · φ) u: a plane vector seen from a frame turned by φ ((2-4), (2-15)).

    With sign +1 a vector in {L} becomes one in {G} (φ = phi_GL); with −1 the reverse. The
    Hall board is fixed to the robot, so its rod angles (phi_x, phi_y) are tilts in {L}; as
    tilts of a small angle they turn like a vector. `angle` is φ itself or a pose (x, y, φ).
    """

    class Params(BlockParams):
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
        x, y = u.value.tolist()
        out = self._out
        out[0], out[1] = rotate(x, y, rotation(phi))
