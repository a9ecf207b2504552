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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import attrgetter

import numpy as np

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
    """An output found not finite: its block, its signal, the safety system's level changes
    then and the level its fault leads to (it stays out of the check there)."""

    block: str
    signal: object
    changes: int
    fault_level: object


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
        self.out: list[_Out] = []
        """The outputs found not finite, out of the check."""
        self.fast_sum = [True]
        """[False] once the compiled sum is no longer the check (`fast`)."""
        self._resolve()

    def _resolve(self) -> None:
        compiled = self.compiled
        own = [s for _, s in self.signals if compiled is None or not compiled.checks(s)]
        # (after a compiled output was found non-finite the sum stays so: `compiled` is None)
        scalars = [s for s in own if not isinstance(s.value, np.ndarray)]
        arrays = [s for s in own if isinstance(s.value, np.ndarray)]
        self.countdown = 1                   # the arrays in the first tick, then every 8th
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
        back = [out for out in self.out if not _is_float(out.signal.value)
                or np.all(np.isfinite(out.signal.value))
                or (changes > out.changes and level is not out.fault_level)]
        if back:
            self.out = [out for out in self.out if out not in back]
            self.signals += [(out.block, out.signal) for out in back]
            self._resolve()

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

    def _find(self, t: int) -> None:
        found, kept = [], []
        changes, level = self._level()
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
        self._resolve()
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
    for domain in executor.domains:
        check = DomainCheck(domain, safety, report, executor)
        if check.signals:
            executor.calls[domain.name].append(check.fast() or check)
    return report


def _declared(block):
    """Per output of the block: must it be finite? (False: `Output(finite=False)`.)"""
    try:
        _, outputs = type(block).ports(block.p)
    except Exception:          # a block built otherwise (the safety system): all finite
        return [True] * len(block.output_signals)
    finite = [getattr(port, "finite", True) for port in outputs]
    return finite if len(finite) == len(block.output_signals) else [True] * len(block.output_signals)


def _is_float(value) -> bool:
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "f"
    return isinstance(value, float)


def _show(value) -> str:
    if isinstance(value, np.ndarray):
        bad = value[~np.isfinite(value)]
        return f"{bad.flat[0]} in {value.size} values"
    return str(value)
