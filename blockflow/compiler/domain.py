"""The domain compiler: a domain's call list → compiled segments and the Python calls between.

A run of consecutive calls that are kernels (`blockflow.compiler.contract`) or timestamp
calls becomes one segment: generated source for one function `(m, t)` that calls the
kernels in the domain's order over the domain's memory (`blockflow.compiler.memory`) and
sets the timestamps the framework's plan gives (`blockflow.stamps`), compiled with numba and
cached on disk (the file is named by its source, which names slots, not values: a retuned
gain changes the params array, not the code). Blocks without a kernel (devices, the safety
system, transitions, the laser driver) stay Python calls between the segments; a segment
copies in the plain signals it reads before it runs and gives plain outputs the stamps it
computed for them after. A segment that raises has the rest of its tick done in Python
(`in_python`): the blocks after the failing kernel step and update through their Python
calls, over the same memory, as an interpreted tick goes on after a handled error.

`plan_domain` lays out the memory and generates the source; its `finish()` (after
`compiler.compile_domains` has compiled what the cache lacks) returns a `CompiledDomain`:
the new call list, which blocks ran compiled and why the others did not (`report`), and
`sync(block)` for a block Python changed.
"""

from __future__ import annotations

import textwrap
import time
from dataclasses import dataclass, field

import numpy as np

from .. import stamps as stamping
from ..signal import Signal
from ..tickcode import in_place
from . import jit
from .contract import arguments, attribute, kernels_of
from .machine import machine_code, segment_signature
from .memory import Memory

COMPILATIONS = 0
"""How many times a domain's code was generated and compiled (or loaded) in this process."""


@dataclass
class CompiledDomain:
    name: str
    calls: list
    compiled: list[str] = field(default_factory=list)
    """The blocks whose ticks run compiled."""
    python: dict[str, str] = field(default_factory=dict)
    """Block → why it runs in Python."""
    memory: Memory | None = None
    segments: list = field(default_factory=list)
    blocks: dict = field(default_factory=dict)
    """Name → block of the compiled ones (for `sync`)."""
    compile_seconds: float = 0.0
    cached: bool = False
    source: object = None
    """The generated module's file (named by its source: the same code, the same file)."""
    literals: list = field(default_factory=list)
    """(block, attribute path, value) of each int or bool the code holds as a literal."""

    def sync(self, block) -> None:
        """A compiled block's params or memory changed in Python: copy them in."""
        if self.memory is not None and self.blocks.get(block.name) is block:
            self.memory.sync(block)

    def changes_code(self, block, candidate) -> str | None:
        """Why `candidate` (the block retuned, or a trial instance with the new params) cannot
        run in this code: an int or bool its kernels read that the code holds as a literal
        would change (the code stays as compiled); None when nothing would."""
        if self.blocks.get(block.name) is not block:
            return None
        for owner, path, value in self.literals:
            if owner is block:
                try:
                    new = attribute(candidate, path)
                except AttributeError:
                    continue
                if _kind_of(new) != "literal" or new != value:
                    return (f"changes the compiled code ({block.name}.{path}: {value!r} -> "
                            f"{new!r}, a literal there): not retunable while compiled")
        return None

    def buffers(self, signal: Signal) -> bool:
        """Does this signal live in the memory (a kernel's output)?"""
        return self.memory is not None and self.memory.buffers(signal)

    def checks(self, signal: Signal) -> bool:
        """Is this signal's finiteness in the memory's check sum?"""
        return self.buffers(signal) and self.memory.signals[id(signal)][1] < \
            self.memory.finite_end

    def release(self) -> None:
        """The run is over: the graph's signals and blocks as they were (values kept)."""
        if self.memory is not None:
            self.memory.release()

    def report(self) -> str:
        lines = [f"domain '{self.name}': {len(self.compiled)} blocks compiled in "
                 f"{len(self.segments)} segment(s)"
                 + (f" ({'from the cache' if self.cached else 'compiled'} in "
                    f"{self.compile_seconds:.2f} s)" if self.segments else "")]
        if self.compiled:
            lines += textwrap.wrap(", ".join(self.compiled), 96, initial_indent="  compiled: ",
                                   subsequent_indent="    ")
        reasons = set(self.python.values())
        if not self.compiled and len(self.python) > 1 and len(reasons) == 1:
            lines.append(f"  Python: every block ({len(self.python)}): {reasons.pop()}")
        else:
            lines += [f"  Python: {name}: {reason}" for name, reason in self.python.items()]
        return "\n".join(lines)


# ---- which calls can be compiled ----------------------------------------------------------

def _call_kind(call, block) -> str | None:
    if call is getattr(block, "step", None) or call == getattr(block, "step", None):
        return "step"
    update = getattr(block, "update", None)
    if update is not None and (call is update or call == update):
        return "update"
    return None


def _why_python(block, graph_policies) -> str | None:
    """None when the block's calls can run compiled, else the reason."""
    cls = type(block)
    kernels = kernels_of(block)
    if not kernels:
        if getattr(cls, "transition", False):
            return "a transition"
        return getattr(block, "python_reason", None) or "no kernel"
    if "step" not in kernels:
        return "no kernel for its step"
    if getattr(block, "update", None) is not None and "update" not in kernels:
        return "no kernel for its update"
    for decl in kernels.values():
        for kind, name in arguments(block, decl):
            if kind != "attribute":
                continue
            try:
                value = attribute(block, name)
            except AttributeError:
                return f"its kernel's argument {name!r} is not an attribute"
            if _kind_of(value) is None:
                return f"its kernel's argument {name!r} is a {type(value).__name__}"
    policies = graph_policies.get(block.name, {})
    returned = {n[1:] for decl in kernels.values() for n in decl.returns if n.startswith("@")}
    for port, policy in policies.items():
        if policy == "self" and port not in returned:
            return f"output {port!r} stamps itself outside its kernel"
    for signal in block.output_signals:
        value = signal.value
        if not (isinstance(value, float) or (isinstance(value, np.ndarray)
                                             and value.dtype.kind == "f")):
            return f"output {signal.name!r} is not a float or a float array"
    return None


def _kind_of(value) -> str | None:
    if isinstance(value, (bool, np.bool_)):
        return "literal"
    if isinstance(value, (int, np.integer)):
        return "literal"
    if isinstance(value, (float, np.floating)):
        return "param"
    if isinstance(value, (list, tuple, np.ndarray)):
        try:
            array = np.asarray(value)
        except (ValueError, TypeError):
            return None
        if array.dtype.kind in "fiub" or array.size == 0:
            return "array"
    return None


# ---- the compiler ----------------------------------------------------------------------------

class _Segment:
    """One compiled segment: its source lines, its blocks, the plain signals it copies in
    (`gathered`) and those it stamps for Python (`scattered`), its items (the domain's calls
    it runs) and the number in `m[1]` of each kernel item (`numbers`: number → position)."""

    def __init__(self, items: list):
        self.items = items
        self.numbers: dict[int, int] = {}
        self.lines: list[str] = []
        self.blocks: list = []
        self.gathered: dict[int, Signal] = {}
        self.scattered: dict[int, Signal] = {}


class Planned:
    """A domain's compiled form, planned: its segments' source generated (`functions`: the
    (module, function name) of each), nothing compiled or bound yet; `finish()` compiles
    (or loads) them and binds the domain's blocks to its memory."""

    def __init__(self, result: CompiledDomain, compiler=None):
        self.result, self.compiler = result, compiler
        self.functions = [] if compiler is None else compiler.functions

    def finish(self) -> CompiledDomain:
        return self.result if self.compiler is None else self.compiler.finish()


def plan_domain(domain, calls: list, graph, policies: dict) -> Planned:
    """The compiled form of `calls` (the domain's call list, in order), planned; `policies`:
    block → {output port: stamp policy}."""
    result = CompiledDomain(domain.name, list(calls))
    numba = jit.load_numba()
    blocks = {}
    for block in domain.order:
        reason = _why_python(block, policies)
        if reason is None:
            blocks[block.name] = block
        else:
            result.python[block.name] = reason
    if numba is None or not blocks:
        return Planned(result)
    items = []
    for call in calls:
        owner = getattr(call, "block", None) or getattr(call, "__self__", None)
        if owner is not None and blocks.get(getattr(owner, "name", None)) is owner:
            kind = _call_kind(call, owner)
            if kind is not None:
                items.append(("kernel", owner, kind, call))
                continue
        if isinstance(call, stamping.NewestStamps):
            items.append(("newest", call))
        elif getattr(call, "__name__", "") == "stamp_clock" and hasattr(call, "signals"):
            items.append(("clock", call))
        else:
            items.append(("python", call))
    compiler = _Compiler(blocks, graph)
    return Planned(result, compiler.plan(result, items, numba))


class _Compiler:
    def __init__(self, blocks: dict, graph):
        self.blocks = blocks
        self.memory = Memory()
        self.produced = {id(s) for b in blocks.values() for s in b.output_signals}
        self.live = {id(s) for b in graph.blocks.values() for s in b.output_signals}
        safety = getattr(graph, "safety", None)
        if safety is not None:
            self.live |= {id(s) for s in safety.output_signals}
        self.kernels: dict = {}
        self._clock_ids: set[int] = set()
        """Buffered outputs stamped with the clock: their producer's segment stamps them."""
        self.kernel_items: list[str] = []
        """The block of each kernel item, by its number in `m[1]` (set while it runs)."""
        self.literals: list[tuple] = []
        """(block, attribute path, value) of every int or bool the code holds as a literal."""
        from .. import finite
        scalars, arrays, unchecked = [], [], []
        for block in blocks.values():
            for signal, is_finite in zip(block.output_signals, finite._declared(block)):
                (unchecked if not is_finite else scalars if signal.shape == () else
                 arrays).append(signal)
        for signal in scalars:
            self.memory.add_signal(signal)
        self.memory.mark_finite_end()
        self.scalar_end = self.memory.finite_end
        for signal in arrays:
            self.memory.add_signal(signal)
        self.memory.mark_finite_end()
        for signal in unchecked:
            self.memory.add_signal(signal)

    # ---- items → segments ----------------------------------------------------------------
    def plan(self, result: CompiledDomain, items: list, numba) -> "_Compiler | None":
        """The segments and their source (`functions`); None: nothing to compile."""
        self.result, self.numba = result, numba
        groups: list = []            # ("python", call) | ("segment", [items])
        run: list = []

        def flush():
            if any(item[0] == "kernel" for item in run):
                groups.append(("segment", list(run)))
            else:
                groups.extend(("python", item[-1]) for item in run)
            run.clear()

        for item in items:
            if item[0] == "clock":
                plain = [s for s in item[1].signals if id(s) not in self.produced]
                self._clock_ids |= {id(s) for s in item[1].signals if id(s) in self.produced}
                if plain:                    # the buffered ones: stamped by their producer
                    flush()
                    groups.append(("python", stamping.clock_stamps(plain)))
            elif item[0] == "python":
                flush()
                groups.append(item)
            else:
                run.append(item)
        flush()
        segments = [self._segment(group[1]) for group in groups if group[0] == "segment"]
        if not segments:
            return None
        self.memory.allocate()
        self.check_lines = _check_lines(self.scalar_end, self.memory.finite_end)
        segments[-1].lines += self.check_lines
        self.groups, self.segments = groups, segments
        self.module = self._generate(segments)
        self.functions = [(self.module, f"segment{i}") for i in range(len(segments))]
        self.fresh = False
        """True: a compile worker compiled some of them just now (`compile_domains`)."""
        self.shared_seconds = 0.0
        """The time the side-by-side compile of the run's missing segments took."""
        return self

    def finish(self) -> CompiledDomain:
        """Compile (or load) the segments, bind the blocks to the memory, make the calls."""
        result, groups, segments = self.result, self.groups, self.segments
        started = time.perf_counter()
        functions, cached = self._machine_code(self.numba)
        result.compile_seconds = self.shared_seconds + time.perf_counter() - started
        result.cached = cached
        result.source = self.source
        for signal_id, (signal, _, _) in self.memory.signals.items():
            if signal_id in self.produced:
                self.memory.buffer(signal)
        self.memory.bind_attributes()
        for segment in segments:
            for signal in segment.gathered.values():
                if id(signal) not in self.live:       # a default: copied in once
                    self._copy_in(signal)
        calls = []
        index = 0
        for group in groups:
            if group[0] == "python":
                calls.append(group[1])
            else:
                calls.append(self._runner(segments[index], functions[index],
                                          last=index == len(segments) - 1))
                index += 1
        result.calls = calls
        result.memory = self.memory
        result.segments = segments
        result.blocks = dict(self.blocks)
        result.compiled = list(dict.fromkeys(b.name for s in segments for b in s.blocks))
        for name in self.blocks:
            if name not in result.compiled:
                result.python[name] = "its calls are not in the domain's tick"
        result.literals = self.literals
        return result

    # ---- one segment's source --------------------------------------------------------------
    def _slot(self, signal: Signal, segment: _Segment) -> tuple[int, int]:
        if id(signal) not in self.produced:
            segment.gathered[id(signal)] = signal
        return self.memory.add_signal(signal)

    def _value_expr(self, signal: Signal, segment: _Segment) -> str:
        start, _ = self._slot(signal, segment)
        shape = signal.shape
        if shape == ():
            return f"sig[{start}]"
        size = int(np.prod(shape))
        expr = f"sig[{start}:{start + size}]"
        return expr if len(shape) == 1 else f"{expr}.reshape({shape!r})"

    def _stamp_expr(self, signal: Signal, segment: _Segment) -> str:
        _, stamp = self._slot(signal, segment)
        return f"ts[{stamp}]"

    def _kernel_name(self, fn) -> str:
        key = (fn.__module__, fn.__name__)
        if key not in self.kernels:
            self.kernels[key] = f"k{len(self.kernels)}"
        return self.kernels[key]

    def _segment(self, items: list) -> _Segment:
        segment = _Segment(items)
        for position, item in enumerate(items):
            if item[0] == "kernel":
                _, block, kind, _ = item
                if block not in segment.blocks:
                    segment.blocks.append(block)
                segment.numbers[len(self.kernel_items)] = position
                self._kernel_lines(block, kind, segment)
            else:
                self._newest_lines(item[1], segment)
        return segment

    def _kernel_lines(self, block, kind: str, segment: _Segment) -> None:
        decl = kernels_of(block)[kind]
        args = []
        for kind_of_arg, name in arguments(block, decl):
            if kind_of_arg == "t":
                args.append("t")
            elif kind_of_arg == "attribute":
                args.append(self._attribute_expr(block, name))
            elif kind_of_arg == "stamp":
                args.append(self._stamp_expr(getattr(block, name), segment))
            else:
                args.append(self._value_expr(getattr(block, name), segment))
        targets = []
        for name in decl.returns:
            signal = getattr(block, name.lstrip("@"))
            if name.startswith("@"):
                targets.append(self._stamp_expr(signal, segment))
            elif signal.shape == ():
                targets.append(self._value_expr(signal, segment))
            else:
                start, _ = self._slot(signal, segment)
                size = int(np.prod(signal.shape))
                targets.append(f"sig[{start}:{start + size}]")
        call = f"{self._kernel_name(decl.fn)}({', '.join(args)})"
        lines = segment.lines
        lines.append(f"    # {block.name}.{kind}")
        lines.append(f"    m[1] = {len(self.kernel_items)}.0")
        self.kernel_items.append(block.name)
        if len(targets) == 1:
            lines.append(f"    {targets[0]} = {_flat(call, decl.returns[0], block)}")
        elif targets:
            lines.append(f"    r = {call}")
            for i, (target, name) in enumerate(zip(targets, decl.returns)):
                lines.append(f"    {target} = {_flat(f'r[{i}]', name, block)}")
        else:
            lines.append(f"    {call}")
        if kind == "step":
            for signal in self._clock_outputs(block):
                lines.append(f"    {self._stamp_expr(signal, segment)} = t")

    def _clock_outputs(self, block) -> list[Signal]:
        return [s for s in block.output_signals if id(s) in self._clock_ids]

    def _attribute_expr(self, block, path: str) -> str:
        value = attribute(block, path)
        kind = _kind_of(value)
        if kind == "literal":
            self.literals.append((block, path, value))
            return repr(bool(value)) if isinstance(value, (bool, np.bool_)) else repr(int(value))
        if kind == "param":
            return f"par[{self.memory.add_param(block, path)}]"
        region, start, shape = self.memory.add_array(block, path, value)
        size = int(np.prod(shape)) if shape else 1
        name = "mem" if region == "memory" else "imem"
        expr = f"{name}[{start}:{start + size}]"
        if len(shape) > 1:
            expr = f"{expr}.reshape({shape!r})"
        elif len(shape) == 0:
            expr = f"{name}[{start}]"
        return expr

    def _newest_lines(self, call, segment: _Segment) -> None:
        lines = segment.lines
        lines.append("    # newest stamps")
        for roots, clock, outputs in call.plan:
            lines.append(f"    s = {'t' if clock else '0'}")
            for root in roots:
                expr = self._stamp_expr(root, segment)
                lines.append(f"    if {expr} > s:")
                lines.append(f"        s = {expr}")
            for signal in outputs:
                _, stamp = self.memory.add_signal(signal)
                if id(signal) not in self.produced:
                    segment.scattered[id(signal)] = signal
                lines.append(f"    ts[{stamp}] = s")

    # ---- source → machine code ------------------------------------------------------------
    def _generate(self, segments: list):
        """The segments' source, as a module of the cache (named by its text)."""
        global COMPILATIONS
        COMPILATIONS += 1
        header = ["import numpy as np", "", "from blockflow.compiler.jit import compiled_form"]
        aliases = list(self.kernels.values())
        digests = {module: jit.outside_digest(module) for module, _ in self.kernels}
        for (module, name), alias in self.kernels.items():
            digest = digests.pop(module, None)      # (once per module)
            if digest:                      # a graph's own file: its text names the code
                header.append(f"# {module}: {digest}")
            header.append(f"from {module} import {name} as _{alias}")
            header.append(f"{alias} = _{alias}")
        if aliases:                  # the segments' kernels compiled, before they compile
            header += ["", "", "def bind():", f"    global {', '.join(aliases)}",
                       f"    {', '.join(aliases)} = "
                       f"{', '.join(f'compiled_form(_{a})' for a in aliases)}"]
        bodies = list(enumerate(segments))
        offsets = self.memory.offsets
        views = [f"    sig = m[{offsets['signals'][0]}:{offsets['signals'][1]}]",
                 f"    par = m[{offsets['params'][0]}:{offsets['params'][1]}]",
                 f"    mem = m[{offsets['memory'][0]}:{offsets['memory'][1]}]",
                 f"    ts = m[{offsets['stamps'][0]}:{offsets['stamps'][1]}].view(np.int64)",
                 f"    imem = m[{offsets['imemory'][0]}:{offsets['imemory'][1]}].view(np.int64)"]
        source = "\n".join(header) + "\n"
        for i, segment in bodies:
            names = ", ".join(b.name for b in segment.blocks)
            source += (f"\n\ndef segment{i}(m, t):\n    \"\"\"{names}\"\"\"\n"
                       + "\n".join(views + segment.lines + ["    m[1] = -1.0"]) + "\n")
        module = jit.generated_module("domain", source)
        self.source = module.__file__
        return module

    def _machine_code(self, numba):
        """(each segment's call over the memory, all from the cache, none compiled by a
        worker?)."""
        cached = not self.fresh
        functions = []
        for module, name in self.functions:
            entry, hit = machine_code(numba, module, name, segment_signature(numba))
            cached = cached and hit
            functions.append(entry)
        return functions, cached

    def _copy_in(self, signal: Signal) -> None:
        start, stamp = self.memory.signals[id(signal)][1:]
        value = signal.value
        if signal.shape == ():
            self.memory.signal_values[start] = value
        else:
            size = int(np.prod(signal.shape))
            self.memory.signal_values[start:start + size] = np.ravel(value)
        self.memory.stamp_values[stamp] = signal.timestamp

    def _runner(self, segment: _Segment, entry, last: bool):
        """The call in the domain's list: copy in what the segment reads from Python, run
        it (`entry(m, t)`), give the plain outputs it stamped their stamps. Its `body`: the
        same statements, for the tick to run in place of the call (`tickcode.straight_line`).
        A scalar is copied in times 1.0 (the same float): a value that is no number (None)
        raises there, not in the memory as NaN. Its `in_python()`: after it raised."""
        gathered = [s for s in segment.gathered.values() if id(s) in self.live]
        scattered = list(segment.scattered.values())
        env = {"run": entry, "m": self.memory.array, "sig": self.memory.signal_values,
               "ts": self.memory.stamp_values}
        lines = []
        for i, signal in enumerate(gathered):
            start, stamp = self.memory.signals[id(signal)][1:]
            env[f"g{i}"] = signal
            if signal.shape == ():
                lines.append(f"sig[{start}] = g{i}.value * 1.0")
            else:
                size = int(np.prod(signal.shape))
                lines.append(f"sig[{start}:{start + size}] = g{i}.value.ravel()"
                             if len(signal.shape) > 1 else
                             f"sig[{start}:{start + size}] = g{i}.value")
            lines.append(f"ts[{stamp}] = g{i}.timestamp")
        lines.append("run(m, t)")
        for i, signal in enumerate(scattered):
            stamp = self.memory.signals[id(signal)][2]
            env[f"o{i}"] = signal
            lines.append(f"o{i}.timestamp = ts.item({stamp})")
        run = in_place("segment", lines, env, "<blockflow segment>")
        run.blocks = [b.name for b in segment.blocks]
        run.in_python = self._in_python(segment, last)
        run.__qualname__ = f"compiled segment ({len(segment.blocks)} blocks)"
        return run

    def _in_python(self, segment: _Segment, last: bool):
        """`in_python()`, after the segment raised: (the Python calls that do what its code
        left undone this tick, the block whose kernel raised). Its kernel items after that
        one step or update through their blocks' Python calls (over the same memory: the
        buffered signals, the attribute views), with the stamps its lines give and the
        finite check's sum; None in place of a block: its copy-in raised (a Python block's
        output that is no number), nothing of it ran, all of it runs in Python, and the
        kernel that cannot take the value raises as interpreted. (The failing kernel is not
        run again: its error is numba's, whose text may differ from Python's: "division by
        zero", not "float division by zero".)"""
        stamps, calls = [], []
        for item in segment.items:
            if item[0] == "kernel":
                _, block, kind, call = item
                clock = self._clock_outputs(block) if kind == "step" else []
                stamps.append([stamping.clock_stamps(clock)] if clock else [])
                calls.append(call)
            else:
                stamps.append([])
                calls.append(item[1])
        check = []
        if last and self.memory.finite_end:
            namespace = {"m": self.memory.array, "sig": self.memory.signal_values}
            exec("def check(t, m=m, sig=sig):\n" + "\n".join(self.check_lines), namespace)
            check = [namespace["check"]]
        done = [[call, *stamp] for call, stamp in zip(calls, stamps)]
        positions, names, marker = segment.numbers, self.kernel_items, self.memory.check

        def in_python():
            number = int(marker[1])
            marker[1] = -1.0                  # (the segment's code leaves it so when it ends)
            at = positions.get(number)
            if at is None:                    # its copy-in raised
                return [c for item in done for c in item] + check, None
            return stamps[at] + [c for item in done[at + 1:] for c in item] + check, \
                names[number]

        return in_python


def _check_lines(scalars: int, end: int) -> list[str]:
    """The finite check's sum of the last segment, into `m[0]`: the checked scalar outputs
    every tick, the arrays (`scalars` to `end`) every `finite.ARRAY_EVERY` ticks, counted
    down in `m[2]` as `finite.DomainCheck` counts its own (it sets `m[2]` when it resets)."""
    from ..finite import ARRAY_EVERY
    if not end:
        return []
    lines = ["    c = 0.0"]
    if scalars:
        lines += [f"    for i in range({scalars}):", "        c += sig[i]"]
    if end > scalars:
        lines += ["    k = m[2] - 1.0", "    if k <= 0.0:", f"        k = {float(ARRAY_EVERY)}",
                  f"        for i in range({scalars}, {end}):", "            c += sig[i]",
                  "    m[2] = k"]
    return lines + ["    m[0] = c"]


def _flat(value: str, name: str, block) -> str:
    """A returned value as stored: n-dimensional arrays flattened into their slots."""
    if name.startswith("@"):
        return value
    signal = getattr(block, name)
    return f"{value}.ravel()" if len(signal.shape) > 1 else value

