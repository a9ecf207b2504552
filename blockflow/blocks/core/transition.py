"""Transition: hand a value from one time domain to another."""

from __future__ import annotations

import numpy as np

from ...block import Block, Input, Output
from ...registry import register


@register("transition")
class Transition(Block):
    """y = the newest u published by the source domain (with u's timestamp).

    `write(t)` runs in the domain of the producer of `u`, after it; it publishes a private
    copy of `u` with one reference assignment, which is atomic, so `step(t)` in this block's
    own domain never sees a half-written value, whatever thread each domain runs in.
    """

    transition = True
    stamp = "self"        # the published sample's stamp (source domain), not this tick's
    u = Input(None)
    y = Output(like="u")

    def setup(self):
        self._published = (self.u.value.copy() if isinstance(self.u.value, np.ndarray)
                           else self.u.value, self.u.timestamp)

    def write(self, t: int) -> None:
        value = self.u.value
        self._published = (value.copy() if isinstance(value, np.ndarray) else value,
                           self.u.timestamp)

    def step(self, t: int) -> None:
        self.y.value, self.y.timestamp = self._published
