"""The kernel contract: a block's tick as a call of one pure function, declared as data.

A block provides a kernel for `step` (and, with state that breaks a cycle, for `update`) by
declaring which of its values the function takes and which outputs it returns::

    @kernel
    def gain(k, u):
        return k * u

    class Gain(Block):
        kernels = {"step": Kernel(gain, "_k, u -> y")}

The function is a module-level `@kernel` (`blockflow.compiler.jit`): plain Python that numba
compiles. Its arguments, left of `->`, are named by

- an input port (`u`): its value, a float or a float64 array (compiled: a view of the
  domain's signal buffer, reshaped to the port's shape);
- an output port: its array, written in place by the kernel (vector outputs);
- `@port`: the timestamp (int, ns) of an input or output port;
- `t`: the tick's time (int, ns);
- anything else: an attribute path of the block (`_k`, `dt`, `p.kp`). A float there is a
  constant the kernel reads (compiled: from the domain's params array, re-read when the block
  is retuned); an int or bool one that picks code (compiled: a literal, part of the code's
  structure); a list or array of floats or ints its memory or table (compiled: a view of the
  domain's memory, and the block's attribute becomes that view, so both paths share it: the
  kernel and the block's actions change it in place, or rebind it and the compiled domain
  copies the new value in at the next sync).

Right of `->`: the output ports the function returns (one name: the value; several: a
tuple, in that order), and `@port` for an output whose timestamp the kernel gives (an output
with the `stamp: self` policy must be given so). Vector outputs are returned as arrays.

A block whose class defines no `step` (or `update`) of its own gets one made from the
declaration (`python_call`), so the interpreted and the compiled path run the same function.
A block may choose its kernels in `setup` (per shape or mode: `self.kernels = {...}`);
`kernels = {}` leaves it to Python; its attribute `python_reason` (a string) says why in the
compiler's report (else "no kernel").
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from .inline import inlined


NAME = re.compile(r"@?[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


@dataclass(frozen=True)
class Kernel:
    """`fn` called with the named arguments, its results into the named outputs."""

    fn: Callable
    signature: str

    def __post_init__(self):
        args, arrow, returns = self.signature.partition("->")
        object.__setattr__(self, "args", _names(args, self.signature))
        object.__setattr__(self, "returns", _names(returns, self.signature) if arrow else ())
        if not hasattr(self.fn, "compiled"):
            raise TypeError(f"kernel {self.fn.__qualname__}: not a @kernel function "
                            "(blockflow.compiler.jit.kernel)")
        if "." in self.fn.__qualname__:
            raise TypeError(f"kernel {self.fn.__qualname__}: must be a module-level function")

    args: tuple[str, ...] = ()
    returns: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"{self.fn.__module__}.{self.fn.__name__}({self.signature})"


def _names(text: str, signature: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    for name in names:
        if not NAME.fullmatch(name):
            raise ValueError(f"kernel signature {signature!r}: {name!r} is not a name")
    return names


def kernels_of(block) -> dict[str, Kernel]:
    """The block's kernels ({} when it has none)."""
    return getattr(block, "kernels", None) or {}


def port_names(block) -> tuple[set[str], set[str]]:
    """(input names, output names) of a built block."""
    cls = type(block)
    try:
        ins, outs = cls.ports(block.p)
    except Exception:
        return set(), set()
    return {p.name for p in ins}, {p.name for p in outs}


def arguments(block, decl: Kernel):
    """Each of the kernel's arguments as (kind, name): ("t", "t"), ("value", port),
    ("stamp", port) or ("attribute", path) — what the names of the contract mean."""
    inputs, outputs = port_names(block)
    for name in decl.args:
        port = name.lstrip("@")
        if name == "t":
            yield "t", name
        elif port in inputs or port in outputs:
            yield ("stamp" if name.startswith("@") else "value"), port
        else:
            yield "attribute", name


def example_arguments(block, decl: Kernel) -> list:
    """The values the block would pass to its kernel now (t as 0): the types of its calls."""
    values = []
    for kind, name in arguments(block, decl):
        if kind == "t":
            values.append(0)
        elif kind == "attribute":
            values.append(attribute(block, name))
        else:
            signal = getattr(block, name)
            values.append(signal.timestamp if kind == "stamp" else signal.value)
    return values


def attribute(block, path: str):
    value = block
    for part in path.split("."):
        value = getattr(value, part)
    return value


def set_attribute(block, path: str, value) -> None:
    *owner, last = path.split(".")
    target = block
    for part in owner:
        target = getattr(target, part)
    setattr(target, last, value)


def python_call(block, kind: str) -> Callable[[int], None]:
    """The interpreted path: `block.<kind>(t)` as one generated function that calls the
    kernel with the declared values and stores what it returns (attributes are read from
    the block every tick, so a retune or a reset that rebinds them is seen); a kernel that
    is one expression is evaluated in place of the call (`inline`)."""
    decl = kernels_of(block)[kind]
    _, outputs = port_names(block)
    env = {"fn": decl.fn}
    args = []
    for kind_of_arg, name in arguments(block, decl):
        if kind_of_arg == "t":
            args.append("t")
        elif kind_of_arg == "attribute":
            args.append(f"self.{name}")
        else:
            env[f"s_{name}"] = getattr(block, name)
            args.append(f"s_{name}.{'timestamp' if kind_of_arg == 'stamp' else 'value'}")
    lines = []
    targets = []
    for name in decl.returns:
        port = name.lstrip("@")
        if port not in outputs:
            raise ValueError(f"block {block.name!r}: kernel {decl}: {port!r} is not an output")
        signal = getattr(block, port)
        env[f"s_{port}"] = signal
        if name.startswith("@"):
            targets.append(f"s_{port}.timestamp")
        elif signal.shape == ():
            targets.append(f"s_{port}.value")
        else:
            targets.append(f"s_{port}.value[...]")
    call = f"fn({', '.join(args)})"
    inline = inlined(decl.fn, args, taken={"t", "r", "fn", "self", *env})
    if inline is not None:                   # one expression: evaluated here, not called
        call, names = inline
        env.update(names)
    if len(targets) == 1:
        lines.append(f"    {targets[0]} = {call}")
    elif targets:
        lines.append(f"    r = {call}")
        lines += [f"    {target} = r[{i}]" for i, target in enumerate(targets)]
    else:
        lines.append(f"    {call}")
    env["self"] = block                  # a local: a failing tick names its block
    defaults = ", ".join(f"{name}={name}" for name in env)      # locals: the fastest reads
    source = f"def {kind}(t, {defaults}):\n" + "\n".join(lines) + "\n"
    names = dict(env)
    exec(compile(source, f"<kernel {kind} of {block.name}>", "exec"), env)
    function = env[kind]
    function.__qualname__ = f"{block.name}.{kind}"
    function.kernel = decl
    function.block = block
    if inline is not None:           # its body, for the tick to run in place of the call
        function.body = ([line.strip() for line in lines], names)
    return function


def bind_kernels(block) -> None:
    """Give the block the `step`/`update` its kernels make, where its class writes none."""
    cls = type(block)
    from ..block import Block
    for kind, decl in kernels_of(block).items():
        own = getattr(cls, kind, None)
        if own is not None and own is not getattr(Block, kind, None):
            continue                       # the class calls its kernel itself
        setattr(block, kind, python_call(block, kind))
