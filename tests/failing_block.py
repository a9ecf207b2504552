"""A test-only block that raises after a number of ticks."""

from pydantic import BaseModel

from blockflow.block import Block, BlockParams, Input, Output
from blockflow.compiler.contract import Kernel
from blockflow.compiler.jit import kernel
from blockflow.registry import register


@register("fail_after")
class FailAfter(Block):
    class Params(BaseModel):
        ticks: int = 1

    u = Input(())
    y = Output(())

    def setup(self):
        self.count = 0

    def step(self, t):
        self.count += 1
        if self.count > self.p.ticks:
            raise RuntimeError("boom")
        self.y.value, self.y.timestamp = self.u.value, self.u.timestamp


@register("thread_probe")
class ThreadProbe(Block):
    """Records the scheduling policy and CPU affinity of the thread that runs it."""

    y = Output(())

    def setup(self):
        self.policy = self.cpus = None

    def step(self, t):
        import os
        if self.policy is None:
            self.policy = os.sched_getscheduler(0)
            self.cpus = os.sched_getaffinity(0)
        self.y.value, self.y.timestamp = 1.0, t


@register("no_device")
class NoDevice(Block):
    """Opens a device at start (fails when asked to); records that it was closed."""

    class Params(BaseModel):
        fail: bool = True

    y = Output(())

    def setup(self):
        self.closed = False

    def start(self):
        if self.p.fail:
            raise FileNotFoundError("/dev/nothing")

    def close(self):
        self.closed = True

    def step(self, t):
        self.y.value, self.y.timestamp = 0.0, t


@kernel
def reciprocal(u):
    """1 / u: raises ZeroDivisionError at u = 0 on both paths (numba's Python error model)."""
    return 1.0 / u


@register("reciprocal")
class Reciprocal(Block):
    """y = 1 / u, a kernel that raises at u = 0 (the compiled segment names it)."""

    u = Input(())
    y = Output(())
    kernels = {"step": Kernel(reciprocal, "u -> y")}


@register("retune_fails")
class RetuneFails(Block):
    """y = k · u; its retune hook raises for k above 10 (which its setup accepts)."""

    class Params(BlockParams):
        k: float = 1.0

    u = Input(())
    y = Output(())

    def setup(self):
        self.k = self.p.k

    def retune(self, changed):
        if self.p.k > 10:
            raise RuntimeError("k above 10")
        self.k = self.p.k

    def step(self, t):
        self.y.value = self.k * self.u.value


@register("setup_divides")
class SetupDivides(Block):
    """y = u / (a·k − 5): its setup raises ZeroDivisionError for a·k = 5 (a = 1 with k = 5
    is fine for each alone against the other's default)."""

    class Params(BlockParams):
        a: float = 0.0
        k: float = 1.0

    u = Input(())
    y = Output(())

    def setup(self):
        self.g = 1.0 / (self.p.a * self.p.k - 5.0)

    def retune(self, changed):
        self.setup()

    def step(self, t):
        self.y.value = self.g * self.u.value


@register("slow_start")
class SlowStart(Block):
    """Takes `seconds` to start (as a device that opens slowly), then passes its input on."""

    class Params(BlockParams):
        seconds: float = 0.3

    u = Input(())
    y = Output(())

    def start(self):
        import time
        time.sleep(self.p.seconds)

    def step(self, t):
        self.y.value, self.y.timestamp = self.u.value, self.u.timestamp
