"""Homing of the steering axes (4.3.1.2, Appendix C): the homing torque gate and the offsets.

Sequence (run by the safety system's entry actions, levels Homing_Rad1..3): the axis being
homed turns in positive direction under position and velocity control until its homing sensor
trips; the other axes get zero torque. On the hand-over from a finished axis to the next:
`homing.select(next)`, `offset.latch(finished)` (offset = −encoder integrator + sensor
position), `offset.latch(next, 0.0)` (offset = −encoder integrator), `joint_controller.reset()`.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from . import robot
from ...block import Block, BlockParams, Input, Output, action
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register

SENSOR_POSITIONS = (0.0, 0.0, 0.0) + robot.HOMING_SENSOR_ANGLES
"""Offsets of the six axes at their homing sensors (m-file `offsetEnc`, Appendix C)."""


def _check_axis(block: Block, axis, n: int) -> int:
    if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or not 0 <= axis < n:
        raise ValueError(f"block {block.name!r}: axis must be an integer 0..{n - 1}, got {axis!r}")
    return int(axis)


@kernel
def gate(mask, tau, tau_out) -> None:
    """tau_out = tau · mask (elementwise)."""
    np.multiply(tau, mask, tau_out)


@kernel
def add_offsets(offsets, q, out) -> None:
    """out = q + offsets (elementwise)."""
    np.add(q, offsets, out)


@register("homing")
class Homing(Block):
    """Torque gate of the homing (4.3.1.2, Fig. 60): tau_out = tau · mask.

    mask is 1 for the selected axis and 0 for the others (`select(axis)`), 0 for all
    (`release()`: the motors are regulated to zero torque, so the robot can be pushed by
    hand), or 1 for all (`pass_all()`: normal driving). `initial` sets the mask at start.
    """

    class Params(BlockParams):
        axes: int = Field(6, ge=1, description="number of axes")
        initial: Literal["all", "none"] | int = Field(
            "all", description="'all' (pass every axis), 'none' (zero torque) or an axis index")

    tau = Input(lambda p: (p.axes,), doc="controller torques", unit="Nm")
    tau_out = Output(lambda p: (p.axes,), doc="gated torques", unit="Nm")
    kernels = {"step": Kernel(gate, "_mask, tau, tau_out")}   # actions change _mask in place

    def setup(self):
        self._mask = np.zeros(self.p.axes)
        self.reset()

    @action
    def reset(self):
        """Restore the `initial` mask."""
        if self.p.initial == "all":
            self.pass_all()
        elif self.p.initial == "none":
            self.release()
        else:
            self.select(self.p.initial)

    @action
    def select(self, axis: int):
        """Pass the torque of `axis` only; zero for all others."""
        axis = _check_axis(self, axis, self.p.axes)
        self._mask[:] = 0.0
        self._mask[axis] = 1.0

    @action
    def release(self):
        """Zero torque on every axis (push the robot by hand)."""
        self._mask[:] = 0.0

    @action
    def pass_all(self):
        """Pass every axis's torque (normal driving)."""
        self._mask[:] = 1.0

    @property
    def selected(self) -> list[int]:
        return [int(i) for i in np.flatnonzero(self._mask)]


@register("offset")
class Offset(Block):
    """Per-axis offsets on the encoder positions (Fig. 57): out = q + offset.

    `latch(axis, position)` sets offset[axis] = −q[axis] + position, so that out[axis] equals
    `position` now (4.3.1.2); `position` defaults to the axis's sensor position
    (`sensor_positions`, Appendix C). `latch(axis, 0.0)` is the "−(encoder integrator)" of the
    next axis to home.
    """

    class Params(BlockParams):
        offsets: list[float] = Field([0.0] * 6, description="initial offsets [rad]")
        sensor_positions: list[float] = Field(list(SENSOR_POSITIONS),
                                              description="axis positions at the homing sensors [rad]")

    q = Input(lambda p: (len(p.offsets),), doc="encoder positions", unit="rad")
    out = Output(lambda p: (len(p.offsets),), doc="positions with offsets", unit="rad")
    kernels = {"step": Kernel(add_offsets, "offsets, q, out")}   # actions: offsets in place

    def setup(self):
        if len(self.p.sensor_positions) != len(self.p.offsets):
            raise ValueError(f"block {self.name!r}: sensor_positions has "
                             f"{len(self.p.sensor_positions)} entries, offsets {len(self.p.offsets)}")
        self.offsets = np.asarray(self.p.offsets, dtype=float).copy()

    @action
    def reset(self):
        """Restore the initial offsets."""
        self.offsets[:] = self.p.offsets

    @action
    def latch(self, axis: int, position: float | None = None):
        """offset[axis] := −q[axis] + position (default: the axis's sensor position)."""
        axis = _check_axis(self, axis, len(self.offsets))
        if position is None:
            position = self.p.sensor_positions[axis]
        self.offsets[axis] = float(position) - float(self.q.value[axis])
        self.out.value[axis] = self.q.value[axis] + self.offsets[axis]
