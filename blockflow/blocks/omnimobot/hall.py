"""The Hall sensor board under the rod's point (Appendix D IV, 4.3.1.1, 4.5.1).

Four Hall sensors S1..S4 (ADC channels IN0..IN3, 12 bit). The board reads the rod's angles
differentially (0-6):

    phi_x = 0.00175 (n_S1 - n_S3),   phi_y = 0.00175 (n_S2 - n_S4)

after each sensor's mean without the rod (Hall0..Hall3 = 2020, 2013, 2044, 2028 counts) is
subtracted. The rod's magnet raises the sum of the four readings above 8400 counts; if it
never gets there, there is no rod (4.3.1.1). The balanced real rod read 0.024 rad too low in
y, so the calibration adds 0.024 rad to phi_y (4.5.1).

`hall_sensor_sim` (`blockflow.sim.hall_board`) turns true angles into counts (the inverse
of (0-6), split symmetrically between the two sensors of an axis); `hall_calibration` turns
counts into angles. Their defaults agree: the simulated rod reads 0.024 rad low in y and the calibration corrects it.
"""

from __future__ import annotations

from pydantic import Field

from ...block import Block, BlockParams, Input, Output
from ...compiler.contract import Kernel
from ...compiler.jit import kernel
from ...registry import register
from .robot import ANGLE_OFFSET, HALL_MEANS, HALL_SCALE, PRESENCE_SUM, SENSOR_LIMITS

Quad = tuple[float, float, float, float]


@kernel
def hall_angles(scale, dx, dy, ox, oy, presence_sum, limits, counts, phi):
    """(0-6) with the means' differences dx, dy subtracted and the offsets ox, oy added
    (4.5.1), into phi; returns (rod present (4.3.1.1), every sensor at its limit), 0.0 / 1.0."""
    n1, n2, n3, n4 = counts[0], counts[1], counts[2], counts[3]
    phi[0] = scale * (n1 - n3 - dx) + ox                                        # (0-6)
    phi[1] = scale * (n2 - n4 - dy) + oy
    present = 1.0 if n1 + n2 + n3 + n4 >= presence_sum else 0.0
    ok = 1.0 if (n1 >= limits[0] and n2 >= limits[1] and n3 >= limits[2]
                 and n4 >= limits[3]) else 0.0
    return present, ok


@register("hall_calibration")
class HallCalibration(Block):
    """Counts → rod angles (0-6) with the means subtracted and the angle offsets added (4.5.1).

    rod_present = 1 when the sum of the four counts reaches `presence_sum` (4.3.1.1);
    angle_ok = 1 when every sensor reads at least its `limits` value (a sensor below its limit
    means the angle is too large to balance). Both are 0.0 / 1.0.
    """

    class Params(BlockParams):
        means: Quad = Field(HALL_MEANS, description="Hall0..Hall3 means without the rod [counts]")
        scale: float = Field(HALL_SCALE, gt=0, description="(0-6) [rad/count]")
        angle_offset: tuple[float, float] = Field(ANGLE_OFFSET, description="added to "
                                                  "(phi_x, phi_y) [rad] (4.5.1: y + 0.024)")
        presence_sum: float = Field(PRESENCE_SUM, description="rod present when the sum of "
                                    "the counts reaches this [counts]")
        limits: Quad = Field(SENSOR_LIMITS, description="per-sensor lower limits [counts]; "
                             "the defaults follow the simulated board (magnet 150 counts, "
                             "0.4 rad); measure them on the real robot")

    counts = Input(4, unit="counts", doc="ADC readings of S1..S4")
    phi = Output(2, unit="rad", doc="rod angles (x, y)", components=("x", "y"))
    rod_present = Output((), doc="1.0 when the counts' sum reaches presence_sum")
    angle_ok = Output((), doc="1.0 when every sensor is at or above its limit")

    kernels = {"step": Kernel(hall_angles, "p.scale, _dx, _dy, _ox, _oy, p.presence_sum, "
                              "_limits, counts, phi -> rod_present, angle_ok")}

    def setup(self):
        m = self.p.means
        self._dx, self._dy = m[0] - m[2], m[1] - m[3]
        self._ox, self._oy = self.p.angle_offset
        self._limits = [float(v) for v in self.p.limits]

    def step(self, t):
        self.rod_present.value, self.angle_ok.value = hall_angles(
            self.p.scale, self._dx, self._dy, self._ox, self._oy, self.p.presence_sum,
            self._limits, self.counts.value.tolist(), self.phi.value)
