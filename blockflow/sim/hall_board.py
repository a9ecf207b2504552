"""The Hall sensor board under the rod's point, simulated (Appendix D IV, 4.3.1.1): four
12-bit readings from the true rod angles, the inverse of (0-6). The board's numbers are
those of the calibration (`blockflow.blocks.omnimobot.hall`).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from ..block import Block, BlockParams, Input, Output, action
from ..blocks.omnimobot.hall import Quad
from ..blocks.omnimobot.robot import ADC_MAX, ANGLE_OFFSET, HALL_MEANS, HALL_SCALE, MAGNET
from ..registry import register


@register("hall_sensor_sim")
class HallSensorSim(Block):
    """Four 12-bit Hall readings from the true rod angles: the inverse of (0-6).

    n_S1,3 = mean ± (phi_x + bias_x) / (2 * scale) + magnet * present + noise, likewise
    n_S2,4 with phi_y; rounded to whole counts and clipped to 0..4095. Noise is Gaussian
    with `noise` counts std from a generator seeded with `seed` (same seed, same counts).
    Without noise and with whole-count means both sensors of an axis round at the same
    angles, so the reading moves in steps of 2 counts (0.0035 rad); noise dithers that.
    """

    class Params(BlockParams):
        means: Quad = Field(HALL_MEANS, description="sensor readings without the rod [counts]")
        scale: float = Field(HALL_SCALE, gt=0, description="(0-6) [rad/count]")
        magnet: float = Field(MAGNET, description="every sensor's raise by the rod's magnet "
                              "[counts] (present sum 8105 + 4 * 150 = 8705 >= 8400)")
        bias: tuple[float, float] = Field((0.0, -ANGLE_OFFSET[1]), description="error of the "
                                          "board's angle reading (x, y) [rad]; the real rod "
                                          "read 0.024 rad low in y (4.5.1)")
        noise: float = Field(0.0, ge=0, description="noise std per sensor [counts]")
        seed: int = Field(0, description="seed of the noise generator")

    phi = Input(2, unit="rad", doc="the rod's true angles (x, y)")
    present = Input((), default=1.0, doc="1.0 while the rod (and its magnet) is there")
    counts = Output(4, unit="counts", doc="ADC readings of S1..S4 (IN0..IN3), 0..4095")

    def setup(self):
        self._half = 0.5 / self.p.scale
        self.reset()

    @action
    def reset(self):
        self._rng = np.random.default_rng(self.p.seed)
        self._noise, self._next = [], 0      # noise drawn NOISE_BATCH ticks at a time

    def step(self, t):
        p = self.p
        phx, phy = self.phi.value.tolist()
        ux = (phx + p.bias[0]) * self._half
        uy = (phy + p.bias[1]) * self._half
        m1, m2, m3, m4 = p.means
        raw = (m1 + ux, m2 + uy, m3 - ux, m4 - uy)
        lift = p.magnet if self.present.value >= 0.5 else 0.0
        if p.noise > 0:
            # the generator's stream is the same whether drawn 4 or 4 · NOISE_BATCH at a time
            i = self._next
            if i == len(self._noise):
                self._noise, i = (self._rng.standard_normal(4 * NOISE_BATCH) * p.noise).tolist(), 0
            noise = self._noise[i:i + 4]
            self._next = i + 4
        else:
            noise = _ZEROS
        n = self.counts.value
        for i in range(4):
            c = round(raw[i] + lift + noise[i])        # nearest count (half to even)
            n[i] = 0.0 if c < 0 else (ADC_MAX if c > ADC_MAX else float(c))


NOISE_BATCH = 256
_ZEROS = (0.0, 0.0, 0.0, 0.0)
