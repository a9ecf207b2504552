"""Block: the base class of every library block.

A block declares its ports as class attributes and its parameters as a `BlockParams` model::

    @register("gain")
    class Gain(Block):
        '''y = k · u.'''
        class Params(BlockParams):
            k: float = 1.0
        u = Input()
        y = Output(like="u")

        def step(self, t):
            self.y.value = self.p.k * self.u.value

The class keeps its port declarations in a table (`Block.declared_ports`), not as class
attributes: at build time every input is bound, on the instance, to the producer's `Signal`
itself and every output to a fresh `Signal` the block owns, and `step(t)` reads
`self.<input>.value` and writes `self.<output>.value` as plain instance attributes (a class
attribute of the same name would defeat CPython's attribute caches on every access).

Contract:
- `step(t)` runs once per tick of the block's time domain, in topological order; `t` is the
  clock's time in ns.
- Timestamps are the framework's: every output carries the timestamp its declared `stamp`
  policy gives (see `blockflow.stamps`): "newest" (the default: the newest of the block's
  connected inputs; the clock time t when none is connected), "clock" (t) or "self" (the
  block sets `.timestamp` itself in `step`: devices, transitions, held state). A block that
  is not feedthrough defaults to "clock"; a class `stamp = "..."` sets the default of all its
  outputs. (A block that assigns `.timestamp` without declaring "self" is treated as "self".)
- Blocks with state whose outputs do not depend on the current inputs (unit delay,
  integrator) set `feedthrough = False`: they compute outputs from state in `step` and advance
  the state from the inputs in `update(t)`, which runs after every `step` of the tick. Such a
  block breaks a cycle; any other cycle is an algebraic loop.
- Shape variants: a block whose code differs for scalars (Python floats) and arrays (numpy,
  written in place) writes `step` for scalars and `step_array` for arrays (likewise `update`
  and `update_array`); when the ports are bound the framework binds, on the instance, the
  variant for the shape of the port named by `variant_port` (default: the first output), so
  a tick tests no shapes. `setup()` may still choose another method (`self.step = ...`).
- `reset()` restores the initial state. Methods marked `@action` can be called by name from
  the safety system's entry actions (`reset`, `latch`, `select` …).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict

from . import registry
from .signal import Shape, Signal

ShapeSpec = Shape | None
"""A port shape: a tuple (`()` scalar, `(3,)` vector …) or None for any shape."""

STAMPS = ("newest", "clock", "self")
"""The timestamp policies of an output (see `blockflow.stamps`)."""

COMPONENT = re.compile(r"[a-z][a-z0-9_]*")
"""A vector port's component name (`x`, `phi`, `wdot`): a field name in recordings."""


class BlockParams(BaseModel):
    """The base of every block's `Params`: strict (an unknown key is an error). Its
    validator is built when the type is first used, not when its module is imported (a
    library module defines several blocks; a graph uses a few)."""

    model_config = ConfigDict(extra="forbid", defer_build=True, allow_inf_nan=False)
    tunable: ClassVar[tuple[str, ...] | None] = None
    """The fields that may change while the block runs (`blockflow tune`); None: every
    float field (gains, limits, setpoints), never shapes, sizes, names, files or modes.
    A nested model's own `tunable` says which of its fields are (`tip.f0`)."""


NoParams = BlockParams
"""A block without parameters (the default `Params`)."""


class Port:
    """A port declaration on a Block class. `unit`: one unit, or one per component separated
    by ", " ("m, m, rad"); `components`: the names of a vector's components (("x", "y",
    "phi")), the field names of its recording (else 0, 1, ...)."""

    def __init__(self, shape: ShapeSpec | int | Callable[[Any], Shape] = (), *,
                 like: str | None = None, doc: str = "", unit: str = "", default=None,
                 stamp: str | None = None, components: tuple[str, ...] | None = None,
                 finite: bool = True):
        if stamp is not None and stamp not in STAMPS:
            raise ValueError(f"stamp must be one of {', '.join(STAMPS)}, got {stamp!r}")
        for name in components or ():
            if not COMPONENT.fullmatch(name):
                raise ValueError(f"component name {name!r}: lower-case letters, digits, _")
        self.components = tuple(components) if components else None
        self.shape = shape
        self.default = default
        self.like = like
        self.doc = doc
        self.unit = unit
        self.stamp = stamp
        self.finite = finite
        """An output that may carry NaN or inf by design (`finite=False`: NaN rows for no
        obstacle, inf for none yet); any other is checked every tick (`blockflow.finite`)."""
        self.name = ""

    def __set_name__(self, owner, name):
        self.name = name

    def resolve(self, params) -> "PortSpec":
        shape = self.shape(params) if callable(self.shape) else self.shape
        if isinstance(shape, int):
            shape = (shape,)
        if self.like is not None:
            shape = None
        return PortSpec(self.name, None if shape is None else tuple(shape), self.like,
                        self.doc, self.unit, self.default, self.stamp, self.components,
                        self.finite)


class Input(Port):
    """An input port: bound at build time to the producer's Signal.

    An input with a `default` may be left unconnected; it then reads that constant.
    """


class Output(Port):
    """An output port: a Signal owned by the block. `like="u"` takes input u's shape;
    `stamp` its timestamp policy ("newest", "clock", "self"; see `blockflow.stamps`)."""


class PortSpec:
    """A port resolved for one block instance: name, shape (None = any), like, doc."""

    __slots__ = ("name", "shape", "like", "doc", "unit", "default", "stamp", "components",
                 "finite")

    def __init__(self, name: str, shape: ShapeSpec, like: str | None = None, doc: str = "",
                 unit: str = "", default=None, stamp: str | None = None,
                 components: tuple[str, ...] | None = None, finite: bool = True):
        self.name, self.shape, self.like, self.doc, self.unit = name, shape, like, doc, unit
        self.default = default
        self.stamp = stamp
        self.components = components
        self.finite = finite

    def __repr__(self):
        return f"PortSpec({self.name!r}, {self.shape!r}, like={self.like!r})"


def action(method):
    """Mark a block method as callable from safety entry actions."""
    method.__blockflow_action__ = True
    return method


class Block:
    """Base class of all blocks. See the module docstring for the contract."""

    type_name: ClassVar[str] = ""
    Params: ClassVar[type[BaseModel]] = BlockParams
    feedthrough: ClassVar[bool] = True
    transition: ClassVar[bool] = False
    """A transition block: its input lives in one domain, its outputs in its own."""
    stamp: ClassVar[str | None] = None
    """The timestamp policy of every output that declares none (None: by the rules above)."""
    variant_port: ClassVar[str | None] = None
    """The port whose shape picks `step_array`/`update_array` over `step`/`update` when it is
    not scalar (None: the first output)."""
    kernels: ClassVar[dict] = {}
    """"step" (and "update") → `blockflow.compiler.contract.Kernel`: the pure function the
    tick calls, declared as data, so the domain compiler can run it compiled; a class without
    its own `step`/`update` gets them made from these. `setup` may choose them per shape."""
    declared_ports: ClassVar[dict[str, Port]] = {}
    """Port name → declaration, the base classes' first (a subclass may redeclare a port)."""

    def __init_subclass__(cls, **kwargs):
        """Move the class's Input/Output attributes into `declared_ports`."""
        super().__init_subclass__(**kwargs)
        table: dict[str, Port] = {}
        for klass in reversed(cls.__mro__[1:]):
            for name, port in vars(klass).get("declared_ports", {}).items():
                table.pop(name, None)
                table[name] = port
        for name, value in list(vars(cls).items()):
            if isinstance(value, Port):
                table.pop(name, None)
                table[name] = value
                delattr(cls, name)
        cls.declared_ports = table

    def __init__(self, name: str, params: BaseModel | None = None, dt: float = 0.001):
        self.name = name
        self.p = params if params is not None else self.Params()
        self.dt = dt
        """The period of the block's time domain in seconds."""
        self.input_signals: list[Signal] = []
        self.output_signals: list[Signal] = []

    # ---- declaration -----------------------------------------------------------------
    @classmethod
    def ports(cls, params) -> tuple[list[PortSpec], list[PortSpec]]:
        """Input and output ports for these params. Override for a variable port set."""
        ports = cls.declared_ports.values()
        return ([p.resolve(params) for p in ports if isinstance(p, Input)],
                [p.resolve(params) for p in ports if isinstance(p, Output)])

    @classmethod
    def needs(cls, params) -> list:
        """What the block needs from the graph for these params (`blockflow.needs`: a safety
        system, a domain, a file); `blockflow validate` checks them. None by default."""
        return []

    @classmethod
    def actions(cls) -> dict[str, Callable]:
        return {name: getattr(cls, name) for name in dir(cls)
                if getattr(getattr(cls, name, None), "__blockflow_action__", False)}

    # ---- life cycle ------------------------------------------------------------------
    def setup(self) -> None:
        """Called once after the ports are bound: precompute from params, allocate state.
        Must not touch hardware (`blockflow validate` calls it)."""

    def start(self) -> None:
        """Open devices, start threads: called once just before the first tick."""

    calls_compiled_kernels: bool = False
    """True when its Python `step`/`update` call its declared kernels compiled
    (`kernel.compiled`, with the declared arguments): a run loads numba and their machine
    code for the arguments' types before its first tick (a wall clock's first tick must not
    wait ~1 s for numba, ~40 ms for each kernel), the build does not (`blockflow validate`
    need not)."""

    @action
    def reset(self) -> None:
        """Restore the initial state (blocks with state override this)."""

    def step(self, t: int) -> None:
        """Compute the outputs for the tick at time t (ns)."""
        raise NotImplementedError

    update: Callable[[int], None] | None = None
    """Optional: advance the state from the inputs after all steps of the tick."""

    def close(self) -> None:
        """Release devices, files, threads. Called once when the run ends."""

    retune: Callable[[tuple[str, ...]], None] | None = None
    """Optional: `retune(changed)` recomputes what the block derived from its params in
    `setup()` after `self.p` was replaced at a tick boundary (`changed`: the param paths,
    e.g. "tip.f0"). A block that overrides `setup` without it keeps its params fixed while
    it runs; one that reads `self.p` in every tick needs none (see blockflow.tune)."""

    def summary(self) -> dict[str, Any]:
        """Figures for the run summary (e.g. a plant's max error). Empty by default."""
        return {}

    def __repr__(self):
        return f"<{type(self).__name__} {self.name!r}>"


def instantiate(cls: type[Block], name: str, params: BaseModel | dict | None,
                inputs: dict[str, Signal], dt: float = 0.001,
                outputs: dict[str, Signal] | None = None, ports=None) -> Block:
    """Create a block, bind its inputs to the given Signals, bind or create its outputs,
    set it up.

    `params` may be a dict (validated by `cls.Params`) or a Params instance. The graph
    builder and the tests use this one function, so a block behaves the same in both.
    Timestamps are not applied here: the graph builder plans them per domain
    (`blockflow.stamps`), `make` per block. `ports`: `cls.ports(params)` when the caller
    has it already (the graph builder).
    """
    if not isinstance(params, BaseModel):
        params = cls.Params(**(params or {}))
    block = cls(name, params, dt)
    in_specs, out_specs = ports if ports is not None else cls.ports(params)
    missing = [p.name for p in in_specs if p.name not in inputs]
    if missing:
        raise ValueError(f"block {name!r}: inputs not given: {', '.join(missing)}")
    for port in in_specs:
        setattr(block, port.name, inputs[port.name])
        block.input_signals.append(inputs[port.name])
    for port in out_specs:
        if outputs is not None:
            signal = outputs[port.name]
        else:
            shape = inputs[port.like].shape if port.like else (port.shape or ())
            known = inputs[port.like].shape_known if port.like else port.shape is not None
            signal = Signal(f"{name}.{port.name}", shape, shape_known=known)
        setattr(block, port.name, signal)
        block.output_signals.append(signal)
    bind_variants(block, cls.variant_port or (out_specs[0].name if out_specs else None))
    block.setup()
    if block.kernels:
        from .compiler.contract import bind_kernels
        bind_kernels(block)
    return block


VARIANTS = ("step", "update")
"""The methods that may have an `_array` variant (see the module docstring)."""


def bind_variants(block: Block, port: str | None) -> None:
    """Bind `step_array`/`update_array` as the block's `step`/`update` when `port`'s signal
    is not a scalar (a class without such variants is left as it is)."""
    cls = type(block)
    if port is None or getattr(block, port).shape == ():
        return
    for name in VARIANTS:
        variant = getattr(cls, f"{name}_array", None)
        if variant is not None:
            setattr(block, name, variant.__get__(block))


def make(type_or_cls: str | type[Block], params: dict | None = None, dt: float = 0.001,
         name: str = "block", **input_values) -> tuple[Block, dict[str, Signal]]:
    """For tests and scripts: a block with free input Signals holding `input_values`.

    Returns (block, inputs); set `inputs[port].value` / `.timestamp`, call `block.step(t)`:
    the step also stamps the outputs by their policies (every input counts as connected).
    """
    import numpy as np

    from .stamps import stamping_step

    cls = registry.get(type_or_cls) if isinstance(type_or_cls, str) else type_or_cls
    if cls is None:
        raise KeyError(f"unknown block type {type_or_cls!r}")
    params_model = cls.Params(**(params or {}))
    in_specs, _ = cls.ports(params_model)
    inputs = {}
    for port in in_specs:
        value = input_values.get(port.name, port.default)
        if value is None:
            shape = port.shape or ()
            value = 0.0 if shape == () else np.zeros(shape)
        elif not isinstance(value, float) and not np.isscalar(value):
            value = np.asarray(value, dtype=float)
        else:
            value = float(value)
        inputs[port.name] = Signal(f"in.{port.name}", np.shape(value), value)
    block = instantiate(cls, name, params_model, inputs, dt)
    block.step = stamping_step(block)
    return block, inputs
