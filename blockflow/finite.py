"""Non-finite signals: a NaN or an infinity in a block's output is found within a few
ticks of appearing (an unstable loop does not run on to `inf` and end as if all were well).

Resolved when the run starts: per domain, the float outputs of its blocks, scalars and
arrays, but those declared `Output(finite=False)` (NaN rows for no obstacle, inf for none).
One check per tick (`DomainCheck`, the last call of the domain's call list): the sum of the
scalars is finite (a NaN or an infinity anywhere makes it non-finite); every `ARRAY_EVERY`
ticks, so is the sum of the arrays, concatenated into a buffer allocated once (numpy's
per-array overhead makes the arrays the costly part: ~0.3 µs each, 58 in graphs/sim.yaml's
control domain; a compiled domain's sum of its kernels' outputs, `blockflow.compiler.memory`,
counts the same ticks). Only when a sum is not finite are the outputs looked at one by one: each
non-finite output is reported (`Found`: block, port, the tick it was found, value) and leaves
the check (it is not reported every tick it stays so), and

- with a safety system: the system faults (its emergency level) and the run goes on;
- without one: the tick raises `NonFiniteSignal` and the run ends (nothing could handle it).

Either way the run's summary warns with block, port and time, and `blockflow run` exits
non-zero. (A sum of finite values that overflows is not a fault: no output is found.) Every
`ARRAY_EVERY` ticks the outputs found are looked at again: one finite again is back in the
check (its next NaN is found and reported again); one still not finite is back in it once
the safety level has changed since it was found to another than the one its fault leads to
(a level entered with it, as by a reset to a powered level, faults again).

Shapes (`blockflow.signal.misshapen`): an output given a value of another shape than it
declares (a list or an array in a scalar, an array of another shape or a non-array in a
vector) is blamed on the block that wrote it: `OutputShapeError` (block, port, the declared
shape, what it got), raised by the check, which the executor treats as that block's error
(a safety system faults, as for any block's error, and the run goes on; without one the
run ends). Nothing of it runs per tick on the normal path:

- the first tick's check looks at the shape of every output of the domain (a block that
  writes the wrong shape from the start, read by no one or by a block that copes);
- a value of the wrong shape later makes the sum raise or not finite (a list or an array in
  a scalar) or the arrays' concatenation raise (an array of another size, a scalar in a
  vector): the outputs are looked at one by one, their shapes first;
- a block that raises is first checked against its inputs (`blame`, an `on_error` listener
  ahead of the others): if one holds a value of the wrong shape, the error is not the
  reader's, and the check at the end of the tick raises the writer's instead.

An output found so leaves the check (it is not reported every tick it stays so) and comes
back as a non-finite one does: with its shape right again, or after the safety level changed.
Meanwhile a reader's error is said once as a warning (its own or the value's: it is not
counted as a fault every tick, nor dropped without a word).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from operator import attrgetter

import numpy as np

from .signal import OutputShapeError, ValueMisfit, misshapen
from .tickcode import in_place

_VALUE = attrgetter("value")
ARRAY_EVERY = 8
"""The arrays are checked every this many ticks (the scalars every tick)."""


@dataclass(frozen=True)
class Found:
    """An output that was not finite: the first tick it was."""

    block: str
    port: str
    t_ns: int
    value: str

    def __str__(self) -> str:
        return (f"block '{self.block}' output '{self.port}' is not finite ({self.value}) "
                f"at t = {self.t_ns * 1e-9:.6g} s")


@dataclass(frozen=True, eq=False)
class _Out:
    """An output found not finite (or of the wrong shape: `shaped`, with its port and
    whether it was in the sum, `summed`): its block, its signal, the safety system's level
    changes then and the level its fault leads to (it stays out of the check there)."""

    block: str
    signal: object
    changes: int
    fault_level: object
    shaped: bool = False
    port: str = ""
    summed: bool = False


def _again() -> float:
    """The sum in place of `total` when the next check must look at the outputs one by one
    (the first tick's, a reader's error put down to its input): not finite."""
    return math.nan


class NonFiniteSignal(ArithmeticError):
    """A block's output became NaN or infinite, and no safety system handles it."""

    def __init__(self, found: Found):
        super().__init__(str(found))
        self.found = found
        self.block = found.block


class DomainCheck:
    """The per-tick check of one domain's float outputs (see the module docstring)."""

    def __init__(self, domain, safety, report: list[Found], executor):
        self.domain, self.safety, self.report = domain, safety, report
        self.executor = executor             # its origin_ns: times since the run's start
        self.compiled = executor.compiled.get(domain.name)
        """A compiled domain sums its kernels' finite outputs itself (`blockflow.compiler`)."""
        self.signals = [(block.name, signal) for block in domain.order
                        for signal, finite in zip(block.output_signals, _declared(block))
                        if finite and _is_float(signal.value)]
        self.shaped = [(block.name, port, signal) for block in domain.order
                       for port, signal in _shaped(block)]
        """(block, port, signal) of every output of a known shape (`finite=False` ones and
        ints too): their shapes are looked at whenever the outputs are one by one."""
        self.index = {id(entry[2]): entry for entry in self.shaped}
        """The same by id(signal), those out of the check too."""
        self.inputs = {block.name: block.input_signals for block in domain.order}
        self.out: list[_Out] = []
        """The outputs found not finite or of the wrong shape, out of the check."""
        self.fast_sum = [True]
        """[False] once the compiled sum is no longer the check (`fast`)."""
        self.blamed: tuple | None = None
        """(block, port, signal, note): the output a reader's error was put down to
        (`blame`), raised by the next check."""
        self.masked: set = set()
        """(reader, id(signal)): a reader whose error was said as a warning while that input
        of the wrong shape, said already, stays so (said once)."""
        self._resolve()
        self._look_closer()                  # the first tick: every output's shape

    def _look_closer(self) -> None:
        """The next check looks at the outputs one by one (`_find`), their shapes first."""
        self.total = _again
        self.fast_sum[0] = False

    def _resolve(self, countdown: int = 1) -> None:
        compiled = self.compiled
        own = [s for _, s in self.signals if compiled is None or not compiled.checks(s)]
        # (after a compiled output was found non-finite the sum stays so: `compiled` is None)
        scalars = [s for s in own if not isinstance(s.value, np.ndarray)]
        arrays = [s for s in own if isinstance(s.value, np.ndarray)]
        self.countdown = countdown           # the arrays in the first tick, then every 8th
        if len(own) < len(self.signals):
            scalars.append(compiled.memory.check_sum)
            compiled.memory.check[2] = self.countdown   # its arrays' countdown, in step
        self.scalars, self.arrays = scalars, arrays
        self.total = _summing(scalars)
        self.buffer = np.empty(sum(s.value.size for s in arrays))
        self.flat = all(s.value.ndim == 1 for s in arrays)

    def __call__(self, t: int) -> None:
        try:
            if math.isfinite(self.total()):
                self.countdown -= 1
                if self.countdown or not self.arrays or math.isfinite(np.concatenate(
                        list(map(_VALUE, self.arrays)) if self.flat else
                        [a.value.ravel() for a in self.arrays], out=self.buffer).sum()):
                    if not self.countdown:
                        self.countdown = ARRAY_EVERY
                        if self.out:
                            self._look_again()
                    return
        except (TypeError, ValueError):      # an output changed its type or size: look closer
            pass
        self.countdown = ARRAY_EVERY
        self._find(t)

    def _look_again(self) -> None:
        """The outputs found back in the check: those finite again, and all once the safety
        level has changed since they were found, to another than their fault's."""
        changes, level = self._level()
        back = [out for out in self.out
                if (changes > out.changes and level is not out.fault_level)
                or (misshapen(out.signal.value, out.signal.shape) is None if out.shaped else
                    not _is_float(out.signal.value) or np.all(np.isfinite(out.signal.value)))]
        if back:
            self.out = [out for out in self.out if out not in back]
            self.signals += [(out.block, out.signal) for out in back
                             if not out.shaped or out.summed]
            self.shaped += [(out.block, out.port, out.signal) for out in back if out.shaped]
            returned = {id(out.signal) for out in back}
            self.masked = {m for m in self.masked if m[1] not in returned}   # said anew
            self._resolve()
            if any(out.shaped for out in back):
                self._look_closer()          # (one still of the wrong shape: found again)

    def fast(self):
        """When only a compiled domain's sum is checked: the call that looks at it alone
        (0.1 µs, not 0.6), and calls the check itself when it is not finite."""
        memory = getattr(self.compiled, "memory", None)     # (None: no kernel block)
        if memory is None or self.arrays or len(self.scalars) != 1 \
                or self.scalars[0] is not memory.check_sum:
            return None
        return in_place(f"finite check ({self.domain.name}, compiled)",
                        ["fast[0] and isfinite(item(0)) or check(t)"],
                        {"fast": self.fast_sum, "isfinite": math.isfinite,
                         "item": memory.check.item, "check": self})

    def _level(self) -> tuple:
        """(the safety system's level changes so far, its level); (0, None) without one (the
        run then ends at the first output found)."""
        level = getattr(self.safety, "level", None)
        return (0, None) if level is None else (self.safety.changes, level)

    def blame(self, block: str | None, error: BaseException) -> bool:
        """`on_error`: does `block`'s error come from an input of the wrong shape (for a call
        of no block's, a recorder's: the signal its `ValueMisfit` names; any other error of
        such a call is its own)? Then it is the writer's, the first upstream (`_root`: a
        gain passes an array on): True (not the reader's), and the check at the end of the
        tick raises the writer's `OutputShapeError`. Once that is said, a reader's error
        while the input stays wrong is said as a warning, once (not a fault each tick, nor
        dropped without a word). (The safety system failing still ends the run.)"""
        graph = self.executor.graph
        reader = None if block is None else graph.blocks.get(block)
        if isinstance(error, OutputShapeError) or block is not None and (
                reader is None or block == getattr(graph.safety, "name", None)):
            return False
        if reader is None:
            read = getattr(error, "signal", None) if isinstance(error, ValueMisfit) else None
            signals = [self.index[id(read)]] if id(read) in self.index else []
        else:
            signals = [self.index[id(s)] for s in reader.input_signals if id(s) in self.index]
        who = "a call that is no block's" if reader is None else f"block '{block}'"
        for entry in signals:
            if misshapen(entry[2].value, entry[2].shape) is None:
                continue
            root = self._root(entry)
            if self._said(root):             # said already: not counted again, said once
                if (block, id(root[2])) not in self.masked:
                    self.masked.add((block, id(root[2])))
                    print(f"warning: {who} raised {type(error).__name__}: {error}, reading "
                          f"'{root[0]}.{root[1]}' of the wrong shape (said above); its errors "
                          f"are not counted while that stays so", file=sys.stderr)
                return True
            if self.blamed is None:
                through = "" if root is entry else f" through '{entry[0]}.{entry[1]}'"
                note = f" ({who}, reading it{through}, raised {type(error).__name__}: {error})"
                self.blamed = (*root, note)
                self._look_closer()
            return True                      # the writer's error, raised at the tick's end
        return False

    def _root(self, entry: tuple) -> tuple:
        """The output of the wrong shape that `entry` (block, port, signal), of the wrong
        shape, came from: up through the inputs of the wrong shape of its block."""
        seen = {id(entry[2])}
        while True:
            for signal in self.inputs.get(entry[0], ()):
                up = self.index.get(id(signal))
                if up is not None and id(signal) not in seen \
                        and misshapen(signal.value, signal.shape) is not None:
                    entry = up
                    seen.add(id(signal))
                    break
            else:
                return entry

    def _said(self, entry: tuple) -> bool:
        """Is its shape error out of the check (raised already)?"""
        return not any(shaped[2] is entry[2] for shaped in self.shaped)

    def _misshapen(self) -> tuple | None:
        """The output of the wrong shape to raise, if any, the one a reader's error was put
        down to first (none that comes from one raised already): (block, port, signal,
        note)."""
        blamed, self.blamed = self.blamed, None
        if blamed is not None and not self._said(blamed) \
                and misshapen(blamed[2].value, blamed[2].shape) is not None:
            return blamed
        for entry in self.shaped:
            if misshapen(entry[2].value, entry[2].shape) is not None:
                root = self._root(entry)
                if not self._said(root):
                    return (*root, "")
        return None

    def _find(self, t: int) -> None:
        closer = self.total is _again        # (every array looked at: the next in 8 ticks)
        self.fast_sum[0] = self.compiled is not None
        wrong = self._misshapen()
        changes, level = self._level()
        if wrong is not None:                # the block's error: out of the check, raised
            name, port, signal, note = wrong
            got = misshapen(signal.value, signal.shape)
            fault_level = None if level is None else \
                level.accepts.get(self.safety.levels.cause_event("error"))
            summed = any(s is signal for _, s in self.signals)
            self.out.append(_Out(name, signal, changes, fault_level, True, port, summed))
            self.shaped = [entry for entry in self.shaped if entry[2] is not signal]
            self.signals = [entry for entry in self.signals if entry[1] is not signal]
            if self.compiled is not None and self.compiled.checks(signal):
                self.compiled = None         # its sum stays wrong: one by one from now
                self.fast_sum[0] = False
            self._resolve()
            self._look_closer()              # the next check: another one, or all is well
            raise OutputShapeError(name, port, signal.shape, got, note)
        found, kept = [], []
        fault_level = None if level is None else \
            level.accepts.get(self.safety.levels.cause_event("nonfinite"))
        for name, signal in self.signals:
            value = signal.value
            if not _is_float(value):
                continue                      # no longer a number: not this check's business
            if np.all(np.isfinite(value)):
                kept.append((name, signal))
            else:
                port = signal.name.rpartition(".")[2]
                found.append(Found(name, port, t - self.executor.origin_ns, _show(value)))
                self.out.append(_Out(name, signal, changes, fault_level))
        if self.compiled is not None and any(self.compiled.checks(o.signal) for o in self.out):
            self.compiled = None             # its sum stays non-finite: one by one from now
            self.fast_sum[0] = False
        self.signals = kept
        self._resolve(ARRAY_EVERY if closer and not found else 1)
        self.report.extend(found)
        if not found:
            return
        if self.safety is not None:
            for item in found:
                self.safety.report("nonfinite", str(item))
            return
        raise NonFiniteSignal(found[0])


SUM_CHUNK = 256


def _summing(signals: list):
    """`total()`: the sum of the signals' values as one generated expression (`s0.value +
    s1.value + ...`: a quarter of `sum(map(attrgetter("value"), signals))`'s cost); more
    than `SUM_CHUNK` signals are summed a chunk per function."""
    if len(signals) > SUM_CHUNK:
        parts = [_summing(signals[i:i + SUM_CHUNK]) for i in range(0, len(signals), SUM_CHUNK)]
        return lambda: sum(part() for part in parts)
    names = [f"s{i}" for i in range(len(signals))]
    source = (f"def total({''.join(f'{n}={n}, ' for n in names)}):\n"
              f"    return 0.0{''.join(f' + {n}.value' for n in names)}\n")
    namespace = dict(zip(names, signals))
    exec(source, namespace)
    return namespace["total"]


def install(executor) -> list[Found]:
    """Put a check at the end of every domain's call list; returns the list it reports to."""
    report: list[Found] = []
    safety = executor.graph.safety
    checks = {}
    for domain in executor.domains:
        check = DomainCheck(domain, safety, report, executor)
        if check.signals:
            executor.calls[domain.name].append(check.fast() or check)
            checks[domain.name] = check

    def blame(domain, block, error) -> bool:
        check = checks.get(domain.name)
        return check is not None and check.blame(block, error)

    blame.blames_shapes = True
    executor.on_error[:] = [blame] + [listener for listener in executor.on_error
                                      if not getattr(listener, "blames_shapes", False)]
    return report


def _outputs(block) -> list | None:
    """The block's output port specs, one per output signal; None for a block built
    otherwise (the safety system)."""
    try:
        _, outputs = type(block).ports(block.p)
    except Exception:
        return None
    return outputs if len(outputs) == len(block.output_signals) else None


def _shaped(block) -> list[tuple[str, object]]:
    """(port, signal) of the block's outputs of a known shape (not `Output(None)`, nor `like=`
    an input of no known shape: `Signal.shape_known`); none of a block built otherwise."""
    outputs = _outputs(block) or []
    return [(spec.name, signal) for spec, signal in zip(outputs, block.output_signals)
            if signal.shape_known]


def _declared(block):
    """Per output of the block: must it be finite? (False: `Output(finite=False)`; a block
    built otherwise: all.)"""
    outputs = _outputs(block)
    if outputs is None:
        return [True] * len(block.output_signals)
    return [getattr(port, "finite", True) for port in outputs]


def _is_float(value) -> bool:
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "f"
    return isinstance(value, float)


def _show(value) -> str:
    if isinstance(value, np.ndarray):
        bad = value[~np.isfinite(value)]
        return f"{bad.flat[0]} in {value.size} values"
    return str(value)
