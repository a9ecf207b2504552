"""The Hall sensor board under the rod's point, simulated (Appendix D IV, 4.3.1.1): four
12-bit readings from the true rod angles, the inverse of (0-6). The board's numbers are
those of the calibration (`blockflow.blocks.omnimobot.hall`).

The counts are a kernel (`hall_counts`); the noise is drawn in Python from numpy's Generator
(its stream, seeded, is the run's: it stays the same), so a board with noise runs in Python
also in a compiled domain, one without noise compiled.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from ..block import Block, BlockParams, Input, Output, action
from ..blocks.omnimobot.hall import Quad
from ..blocks.omnimobot.robot import ADC_MAX, ANGLE_OFFSET, HALL_MEANS, HALL_SCALE, MAGNET
from ..compiler.contract import Kernel
from ..compiler.jit import COMPILED, entry_at_start, kernel, to_vector
from ..registry import register


@kernel
def adc(y):
    """round(y) (half to even) clipped to 0..ADC_MAX, in floats (nan stays nan)."""
    if y != y:
        return y
    if y < -1.0:                        # rounds below 0
        y = -1.0
    elif y > ADC_MAX + 1.0:             # rounds above ADC_MAX
        y = ADC_MAX + 1.0
    f = math.floor(y) + 0.0
    d = y - f                           # exact
    if d > 0.5 or (d == 0.5 and f % 2.0 != 0.0):
        f += 1.0
    return 0.0 if f < 0.0 else (ADC_MAX if f > ADC_MAX else f)


@kernel
def hall_counts(phi, present, means, bias, half, magnet, noise, counts):
    """The inverse of (0-6): n_S1,3 = mean ± (phi_x + bias_x) half, n_S2,4 likewise with
    phi_y, raised by the magnet while the rod is present, plus the noise; into `counts`."""
    ux = (phi[0] + bias[0]) * half
    uy = (phi[1] + bias[1]) * half
    lift = magnet if present >= 0.5 else 0.0
    counts[0] = adc(means[0] + ux + lift + noise[0])
    counts[1] = adc(means[1] + uy + lift + noise[1])
    counts[2] = adc(means[2] - ux + lift + noise[2])
    counts[3] = adc(means[3] - uy + lift + noise[3])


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
        p = self.p
        self._half = 0.5 / p.scale
        self._means, self._bias = to_vector(p.means), to_vector(p.bias)
        self._magnet = float(p.magnet)
        self._zeros = to_vector([0.0] * 4)
        self.kernels = {} if p.noise > 0 else {"step": Kernel(hall_counts, STEP)}
        self.reset()
        self._compile_kernel = entry_at_start(
            self, "_hall_counts", hall_counts, np.zeros(2), 0.0, self._means, self._bias,
            self._half, self._magnet, self._zeros, np.zeros(4))

    def start(self):
        self._compile_kernel()          # its compiled kernel now, not in the first tick

    @action
    def reset(self):
        self._rng = np.random.default_rng(self.p.seed)
        self._noise, self._next = [], 0      # noise drawn NOISE_BATCH ticks at a time
        self._source = self._usable = None   # the angles' array last looked at, and if as is

    def _angles(self):
        """The input's angles as the entry point reads any array, unchecked: float64,
        C-contiguous, two. The source's array is looked at again only when it is another
        object; another dtype or a strided view is converted, each tick (its values change)."""
        phi = self.phi.value
        if phi is not self._source:
            self._source = phi
            self._usable = (isinstance(phi, np.ndarray) and phi.dtype == np.float64
                            and phi.flags.c_contiguous and phi.shape == (2,))
        return phi if self._usable else np.ascontiguousarray(phi, dtype=np.float64).reshape(2)

    def step(self, t):
        """The kernel, called compiled, with this tick's noise."""
        noise = self._zeros
        if self.p.noise > 0:
            # the generator's stream is the same whether drawn 4 or 4 · NOISE_BATCH at a time
            i = self._next
            if i == len(self._noise):
                drawn = self._rng.standard_normal((NOISE_BATCH, 4)) * self.p.noise
                self._noise, i = (drawn if COMPILED else drawn.tolist()), 0
            noise = self._noise[i]
            self._next = i + 1
        self._hall_counts(self._angles(), float(self.present.value), self._means, self._bias,
                          self._half, self._magnet, noise, self.counts.value)


STEP = "phi, present, _means, _bias, _half, _magnet, _zeros, counts"
"""The kernel's arguments without noise (`HallSensorSim.step` calls it so)."""
NOISE_BATCH = 256
