"""Timestamps: the framework stamps every output by its declared policy.

- "newest" (the default): the newest timestamp of the block's connected inputs, the time its
  data was taken; a block with no connected input (a source) gets the clock time t.
- "clock": the tick's time t (measurements of a simulated state, sources).
- "self": the block sets `.timestamp` itself in `step` (devices: the measurement time;
  transitions: the source domain's stamp; held state: the stamp its state came from).

`policy` resolves one output's policy. Two paths apply them:

- `stamping_step(block, connected)`: the readable one, per block (`block.make`): after the
  block's step, each output gets the max of its block's input stamps (or t).
- `plan(...)`: the graph's, resolved at build time per domain. A "newest" stamp is the max
  of its inputs' stamps, so, followed back through the framework-stamped blocks, it is the max
  over a set of roots: the clock (t, for an input stamped "clock" in the same domain) and
  the outputs stamped "self". Outputs whose only root is the clock get t in one assignment
  pass at the start of the tick; the others are computed from their roots, each distinct
  root set once, in one call before the first block that needs them after the last block
  stamping itself. A chain of blocks fed by a source costs one store per output per tick.

A block that assigns `.timestamp` in its own code without declaring a policy stamps itself
(the old contract: it keeps working unchanged).
"""

from __future__ import annotations

import dis
from collections.abc import Callable
from functools import cache

from .signal import Signal

CLOCK = "clock"
_CLOCK_ONLY = frozenset((CLOCK,))
"""The root standing for the tick's time t."""


def policy(cls, spec) -> str:
    """The stamp policy of output `spec` (a PortSpec) of block class `cls`."""
    if spec.stamp is not None:
        return spec.stamp
    if cls.stamp is not None:
        return cls.stamp
    if assigns_timestamps(cls):
        return "self"
    return "newest" if cls.feedthrough else "clock"


@cache
def assigns_timestamps(cls) -> bool:
    """Does the class's own code (not Block's) store a `.timestamp`?"""
    for klass in cls.__mro__:
        if klass.__module__ == "blockflow.block" or klass is object:
            continue
        for value in vars(klass).values():
            value = getattr(value, "__func__", value)
            if isinstance(value, property):
                value = value.fget
            code = getattr(value, "__code__", None)
            if code is not None and _stores_timestamp(code):
                return True
    return False


_STORE_ATTR = dis.opmap["STORE_ATTR"]
_EXTENDED_ARG = dis.opmap["EXTENDED_ARG"]


def _stores_timestamp(code) -> bool:
    """Does `code` (or a function nested in it) contain `<x>.timestamp = ...`? A scan of the
    raw bytecode (opcode, argument pairs; dis.get_instructions costs 2 ms a class)."""
    if "timestamp" in code.co_names:
        wanted = code.co_names.index("timestamp")
        raw, extended = code.co_code, 0
        for i in range(0, len(raw), 2):
            op, arg = raw[i], raw[i + 1] | extended
            if op == _EXTENDED_ARG:
                extended = arg << 8
                continue
            extended = 0
            if op == _STORE_ATTR and arg == wanted:
                return True
    return any(_stores_timestamp(c) for c in code.co_consts if hasattr(c, "co_names"))


# ---- the readable path: one block -------------------------------------------------------

def stamping_step(block, connected: list[str] | None = None) -> Callable[[int], None]:
    """The block's step followed by its outputs' stamps ("newest": the max over its
    `connected` inputs, default all; read from the block when it steps, so a test may
    rewire them)."""
    step = block.step
    in_specs, out_specs = type(block).ports(block.p)
    names = [spec.name for spec in in_specs] if connected is None else list(connected)
    by_policy = {"newest": [], "clock": [], "self": []}
    for spec in out_specs:
        by_policy[policy(type(block), spec)].append(spec.name)
    if not names:
        by_policy["clock"] += by_policy.pop("newest")

    def step_and_stamp(t: int) -> None:
        step(t)
        if by_policy.get("newest"):
            stamp = max(getattr(block, name).timestamp for name in names)
            for name in by_policy["newest"]:
                getattr(block, name).timestamp = stamp
        for name in by_policy["clock"]:
            getattr(block, name).timestamp = t

    return step_and_stamp


# ---- the graph's path: one domain ------------------------------------------------------

def clock_stamps(signals: list[Signal]) -> Callable[[int], None]:
    """The call that stamps every one of `signals` with t: straight-line stores, generated
    once (a Python loop over 50 signals costs 0.6 µs per tick, the stores alone 0.2 µs).
    Equivalent to `for s in signals: s.timestamp = t`; `.signals` lists them. More than
    `CLOCK_CHUNK` signals are stamped by one such function per chunk, called in turn (one
    function of 20,000 lines takes ~80 MB to compile)."""
    if len(signals) > CLOCK_CHUNK:
        chunks = [clock_stamps(signals[i:i + CLOCK_CHUNK])
                  for i in range(0, len(signals), CLOCK_CHUNK)]

        def stamp_clock(t, chunks=tuple(chunks)):
            for chunk in chunks:
                chunk(t)
        stamp_clock.signals = list(signals)
        return stamp_clock
    names = [f"s{i}" for i in range(len(signals))]
    source = (f"def stamp_clock(t, {', '.join(f'{n}={n}' for n in names)}):\n"
              + "".join(f"    {n}.timestamp = t\n" for n in names))
    namespace = dict(zip(names, signals))
    exec(source, namespace)
    call = namespace["stamp_clock"]
    call.signals = list(signals)
    return call


CLOCK_CHUNK = 256


class NewestStamps:
    """Outputs stamped with the newest of their roots (self-stamped outputs, and t)."""

    def __init__(self):
        self.groups: dict[frozenset, list[Signal]] = {}

    def add(self, roots: frozenset, signal: Signal) -> None:
        self.groups.setdefault(roots, []).append(signal)

    def freeze(self, rank: dict[int, int]) -> None:
        """The per-tick form: (roots, with the clock?, outputs) per distinct root set, the
        roots in the order the domain first met them (`rank`: a set of Signals iterates by
        their ids, which differ between processes; a compiled domain's generated code, and
        so its cache, must not)."""
        self.plan = [(sorted((r for r in roots if r is not CLOCK), key=lambda r: rank[id(r)]),
                      CLOCK in roots, outputs)
                     for roots, outputs in self.groups.items()]
        self.body = self._statements()

    def _statements(self) -> tuple[list[str], dict]:
        """`__call__` as statements the domain's tick runs in place (`tickcode.straight_line`):
        per root set `r = max(t, a.timestamp, ...)` (0 in place of t without the clock: the
        same first maximum as the loop's `>`), then one chained store into its outputs."""
        lines, names = [], {}
        for g, (roots, clock, outputs) in enumerate(self.plan):
            names.update((f"g{g}r{k}", root) for k, root in enumerate(roots))
            names.update((f"g{g}o{k}", signal) for k, signal in enumerate(outputs))
            start = "t" if clock else "0"
            reads = "".join(f", g{g}r{k}.timestamp" for k in range(len(roots)))
            lines.append(f"r = max({start}{reads})" if roots else f"r = {start}")
            lines.append("".join(f"g{g}o{k}.timestamp = " for k in range(len(outputs))) + "r")
        return lines, names

    def __call__(self, t: int) -> None:
        for roots, clock, outputs in self.plan:
            stamp = t if clock else 0
            for root in roots:
                if root.timestamp > stamp:
                    stamp = root.timestamp
            for signal in outputs:
                signal.timestamp = stamp


def plan(order: list, outputs: dict, inputs: dict) -> tuple[Callable | None, list]:
    """Stamp calls for one domain.

    `order`: the domain's blocks in step order; `outputs[block]`: its (Signal, policy)
    pairs (a block not listed stamps itself, e.g. the safety system); `inputs[block]`: its
    connected input Signals. Returns the clock pass (None if empty) and (block, call) pairs:
    each call runs just before that block's step.
    """
    roots_of: dict[int, frozenset] = {}
    rank: dict[int, int] = {}               # id(root) -> when first met
    clock: list[Signal] = []
    calls: list = []
    current: NewestStamps | None = None
    for block in order:
        pairs = outputs.get(block)
        if pairs is None:                   # stamps itself: later roots are newer
            current = None
            continue
        own: set = set()
        for signal in inputs.get(block, ()):
            rank.setdefault(id(signal), len(rank))
            own |= roots_of.get(id(signal), frozenset((signal,)))
        own = frozenset(own) if own and own != _CLOCK_ONLY else _CLOCK_ONLY
        for signal, stamp in pairs:
            if stamp == "self":
                continue
            roots = _CLOCK_ONLY if stamp == "clock" else own
            roots_of[id(signal)] = roots
            if roots == {CLOCK}:
                clock.append(signal)
            else:
                if current is None:
                    current = NewestStamps()
                    calls.append((block, current))
                current.add(roots, signal)
        if any(stamp == "self" for _, stamp in pairs):
            current = None
    for _, call in calls:
        call.freeze(rank)
    return (clock_stamps(clock) if clock else None), calls
