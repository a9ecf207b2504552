"""Frame changes of plane vectors: the rotation R(phi) once, and the `rotate` block.

R(phi) = [[cos phi, -sin phi], [sin phi, cos phi]] turns a vector by phi: from {R} into {L}
(2-5), from {L} into {G} (2-15); its transpose turns back ((2-4), (2-18), (4-11)). The pair
(cos phi, sin phi) is computed by `rotation`, once per angle, and shared by both directions.
These are kernels (`blockflow.compiler.jit`): the compiled blocks call them too.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from ...block import Block, BlockParams, Input, Output
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register

Rotation = tuple[float, float]
"""(cos phi, sin phi) of a plane rotation R(phi)."""


@kernel
def rotation(phi: float) -> Rotation:
    """R(phi) as (cos phi, sin phi); (nan, nan) for an infinite angle, as for a nan one
    (Python's math.cos raises for ±inf, the compiled one returns nan: both paths agree)."""
    try:
        return math.cos(phi), math.sin(phi)
    except Exception:
        return math.nan, math.nan


@kernel
def rotate(x: float, y: float, r: Rotation) -> tuple[float, float]:
    """R(phi) (x, y): the vector turned by phi (2-5, 2-15)."""
    c, s = r
    return c * x - s * y, s * x + c * y


@kernel
def rotate_back(x: float, y: float, r: Rotation) -> tuple[float, float]:
    """R(phi)^T (x, y) = R(-phi) (x, y): the vector turned by -phi (2-4, 2-18, 4-11)."""
    c, s = r
    return c * x + s * y, -s * x + c * y


@kernel
def turn(sign, u, angle, y):
    """y = R(sign · angle) u."""
    x, v = u
    y[0], y[1] = rotate(x, v, rotation(sign * angle))


@kernel
def turn_by_pose(sign, u, pose, y):
    """y = R(sign · pose[2]) u (`turn` written out: one Python call less per tick)."""
    x, v = u
    y[0], y[1] = rotate(x, v, rotation(sign * pose[2]))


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
        self._sign = self.p.sign
        if self.angle.shape == (3,):
            self.kernels = {"step": Kernel(turn_by_pose, "_sign, u, angle, y")}
            self.step = self._step_pose
        else:
            self.kernels = {"step": Kernel(turn, "_sign, u, angle, y")}

    def step(self, t):
        """The kernel on the inputs as Python floats (faster than numpy's)."""
        turn(self._sign, self.u.value.tolist(), self.angle.value, self.y.value)

    def _step_pose(self, t):
        turn_by_pose(self._sign, self.u.value.tolist(), self.angle.value.tolist(), self.y.value)
