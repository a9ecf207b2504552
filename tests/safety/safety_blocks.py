"""Test-only blocks for the safety tests (registered when a test imports this module)."""

from __future__ import annotations

import time

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from blockflow.block import Block, PortSpec, action
from blockflow.registry import register


@register("safety_test_signals")
class Signals(Block):
    """Outputs the test sets (`set(name, value)`, `set_element(name, i, value)`); inputs it
    remembers as seen in each tick (`seen[name]`, copied in update: no feedthrough)."""

    feedthrough = False

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        values: dict[str, float | list[float]] = Field(default_factory=dict)
        inputs: dict[str, int] = Field(default_factory=dict, description="name: size, 0 = scalar")
        lag_ns: int = Field(0, description="outputs are stamped t - lag_ns (data taken earlier)")

    @classmethod
    def ports(cls, params):
        ins = [PortSpec(n, () if size == 0 else (size,), default=0.0 if size == 0 else [0.0] * size)
               for n, size in params.inputs.items()]
        outs = [PortSpec(n, np.shape(v)) for n, v in params.values.items()]
        return ins, outs

    def setup(self):
        self._outs = {n: getattr(self, n) for n in self.p.values}
        self._ins = {n: getattr(self, n) for n in self.p.inputs}
        self.reset()

    @action
    def reset(self):
        self.values = {n: (float(v) if np.ndim(v) == 0 else np.array(v, dtype=float))
                       for n, v in self.p.values.items()}
        self.seen = {n: None for n in self.p.inputs}
        self.seen_stamp = {n: None for n in self.p.inputs}

    @action
    def set(self, name: str, value):
        self.values[name] = float(value) if np.ndim(value) == 0 else np.array(value, dtype=float)

    def set_element(self, name: str, index: int, value: float):
        self.values[name][index] = value

    def step(self, t):
        for name, signal in self._outs.items():
            value = self.values[name]
            if isinstance(value, np.ndarray):
                signal.value[...] = value
            else:
                signal.value = value
            signal.timestamp = t - self.p.lag_ns

    def update(self, t):
        for name, signal in self._ins.items():
            value = signal.value
            self.seen[name] = value.copy() if isinstance(value, np.ndarray) else value
            self.seen_stamp[name] = signal.timestamp


@register("safety_test_sleeper")
class Sleeper(Block):
    """Sleeps `sleep` seconds in every tick from tick `from_tick` on (forces overruns), in
    `ticks` ticks only if not 0, in those that `pattern` marks (repeated) if not empty;
    `woke` holds the monotonic time after each sleep."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        sleep: float = 0.0
        from_tick: int = 0
        ticks: int = 0
        pattern: list[bool] = []

    def setup(self):
        self.ticks = 0
        self.woke = []

    def step(self, t):
        self.ticks += 1
        slept = self.ticks - self.p.from_tick
        pattern = self.p.pattern
        if slept > 0 and self.p.sleep > 0 and (self.p.ticks == 0 or slept <= self.p.ticks) \
                and (not pattern or pattern[(slept - 1) % len(pattern)]):
            time.sleep(self.p.sleep)
            if len(self.woke) < 100:
                self.woke.append(time.monotonic_ns())


@register("safety_test_raiser")
class Raiser(Block):
    """Raises RuntimeError in tick number `at_tick` (counting from 1) and after (`once`:
    only then)."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        at_tick: int = 1
        once: bool = False

    def setup(self):
        self.ticks = 0

    def step(self, t):
        self.ticks += 1
        if self.ticks == self.p.at_tick or (self.ticks > self.p.at_tick and not self.p.once):
            raise RuntimeError(f"test failure in tick {self.ticks}")


@register("safety_test_sink")
class Sink(Block):
    """A device: every value it is given, (monotonic ns, t, u, closed yet?), in `given`."""

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")

    @classmethod
    def ports(cls, params):
        return [PortSpec("u", ())], []

    def setup(self):
        self.given, self.closed = [], False

    def step(self, t):
        self.given.append((time.monotonic_ns(), t, self.u.value, self.closed))

    def close(self):
        self.closed = True
