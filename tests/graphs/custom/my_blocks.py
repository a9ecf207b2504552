"""A block defined next to its graph (tests/test_library_imports.py)."""

from pydantic import Field

from blockflow.block import Block, BlockParams, Input, Output
from blockflow.registry import register


@register("affine_test")
class Affine(Block):
    """y = a · u + b."""

    class Params(BlockParams):
        a: float = Field(1.0, description="slope")
        b: float = Field(0.0, description="offset")

    u = Input(())
    y = Output(())

    def step(self, t):
        self.y.value = self.p.a * self.u.value + self.p.b
