"""Recording a run: chosen outputs, decimated per signal, streamed to a crash-safe MCAP file
while the graph runs (or kept in memory for tests and scripts), and read back as tables.

Writing (`Recording`, driven by the executor):
- Signals are grouped by (time domain, decimation `every`); each group has one call at the
  end of its domain's call list. The call only appends one row to the group's preallocated
  ring (one `struct` call packs the float64 vectors' bytes, joined from memoryviews held on
  their arrays while the blocks write into the same ones, and the scalars; the tick time,
  and the timestamps when kept, go to a second array): no lock, no disk.
- A writer thread takes the rows at least every `flush` seconds (1 s; `record: {flush:}`),
  writes them as MCAP chunks (zstd, with the chunk's CRC) and fsyncs, so after a crash, a
  SIGKILL or a power loss every chunk written before reads back. The tick never waits on
  the disk on the wall clock: a full ring drops the row, counts it and writes the span as a
  gap (channel `blockflow/gaps`). On the simulated clock nothing is real time, so the tick
  waits for the writer instead (a simulation's recording is complete). A failing disk (full,
  file size limit) stops the writing with one error; the run goes on, what was written
  stays readable. In memory the ring grows by blocks instead.
- The file: one channel per signal (topic `block.port`, ROS 2 `ros2msg` schema, CDR
  messages: named `float64` fields with their units as comments, e.g. plant.pose ->
  `float64 x  # [m]`, `y`, `phi  # [rad]`; a scalar is `float64 value`, a vector without
  component names `float64[N] value`); the channel's metadata repeats the columns, units,
  domain, shape and decimation. A message's log_time is the tick (unix ns: the start time +
  the time since the run's start), its publish_time the same, or with `record: {stamps:
  true}` the signal's timestamp (the time its data was taken). JSON channels `blockflow/levels` (safety level changes, the start level
  first), `blockflow/events` (every safety event: accepted or ignored) and `blockflow/tuning`
  (every param retuned while it ran), and metadata
  records `blockflow` (version, start time, clock, command), `params` (after --set),
  `domains` (periods in s), `files` (the graph files' and levels files' text),
  `blockflow/end` (written when the run ends: the ticks per domain, the rows and the rows
  dropped per group (JSON), why it stopped, the error, the wall time). Foxglove and
  PlotJuggler open it as it is.

Reading (`read(PATH)`, `export`), the contract the plots build on:
- `frames: dict[str, pandas.DataFrame]`: one per time domain (a decimated group is its own
  frame, named `DOMAIN-everyN`): column `t` (s since the run's start), then one column per
  signal component: `block.port` for a scalar, `block.port.NAME` for a vector's named
  components (`plant.pose.x`, `.y`, `.phi`), else `block.port.0`, `.1`, ... (row-major);
- `units: dict[column, str]`; `levels: list[(t_s, level_name)]` (the start level at 0);
  `events`: DataFrame t, event, origin, outcome; `gaps`: DataFrame group, t_start, t_end,
  dropped; `tuning`: DataFrame t, block, param, old, new; `meta: dict` (version, start_time, clock, params, periods, files, signals, end);
  `truncated`: the file ended without its summary (a crash): read up to its last whole chunk.
"""

from __future__ import annotations

import datetime
import errno
import json
import os
import struct
import threading
import time
import zlib
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from . import __version__
from .atomic import replacing
from .signal import Signal, ValueMisfit, misshapen

FLUSH_S = 1.0
MEMORY_ROWS = 4096            # rows per block of a recording kept in memory
RING_SECONDS = 4.0            # a file's ring holds this many flush intervals of ticks ...
RING_BYTES = 64 << 20         # ... but at most this much per group
CHUNK_BYTES = 4 << 20         # uncompressed MCAP chunk size at most (a flush may write several)
HOLDS = 100                   # a group's vector arrays re-held at most this often (`Group._hold`)
FORMATS = {".mcap": "mcap", ".npz": "npz"}
"""The extensions `-o` accepts: .mcap (streamed), .npz (arrays written at the end; older)."""

CDR_HEADER = 0x0100           # CDR little-endian encapsulation (bytes 00 01 00 00)


def file_format(path: str) -> str:
    """The format an output path's extension picks; ValueError with the choices else."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise ValueError(f"{path}: unknown recording format '{ext or '(no extension)'}'; "
                         f"use {' or '.join(FORMATS)} (to get parquet or csv: blockflow export "
                         f"REC.mcap --to parquet)")
    return FORMATS[ext]


# ---- what a signal is, for a recording -----------------------------------------------------

@dataclass
class SignalInfo:
    name: str
    signal: Signal
    domain: str
    every: int
    size: int
    columns: list[str]
    units: list[str]
    fields: list[str] | None
    """The components' names (a ros2msg field each), None: one `value` field."""
    doc: str = ""
    cols: slice = field(default_factory=lambda: slice(0))
    """Its columns in the group's value rows."""
    finite: bool = True
    """False for an output declared `Output(finite=False)` (NaN or inf by design): its
    non-finite values are not counted (`McapWriter._check`)."""


def describe(graph, signal: Signal, domain: str, every: int, name: str | None = None) -> SignalInfo:
    """Columns, units and field names of a signal from its port's declaration (an output
    `like` an input takes the names and units of the signal feeding that input)."""
    size = int(np.prod(signal.shape)) if signal.shape else 1
    components, unit, doc, finite = _port_meta(graph, signal.name)
    if components is not None and len(components) != size:
        components = None
    units = [u.strip() for u in unit.split(",")] if unit else [""]
    if len(units) != size:
        units = [unit] * size
    name = name or signal.name
    if signal.shape == ():
        columns, fields = [name], None
    elif components:
        columns, fields = [f"{name}.{c}" for c in components], list(components)
    else:
        columns, fields = [f"{name}.{i}" for i in range(size)], None
    return SignalInfo(name, signal, domain, every, size, columns, units, fields, doc,
                      finite=finite)


def _output_spec(graph, name: str):
    """(the block, the PortSpec of its output `name`, 'block.port'); None for what is not."""
    block_name, _, port = name.rpartition(".")
    block = graph.blocks.get(block_name)
    if block is None:
        return None, None
    try:
        _, outputs = type(block).ports(block.p)
    except Exception:               # a block without declared ports (the safety system)
        return block, None
    return block, next((o for o in outputs if o.name == port), None)


def _port_meta(graph, name: str, depth: int = 0):
    block, spec = _output_spec(graph, name)
    if spec is None or depth > 32:
        return None, "", "", True
    components, unit = spec.components, spec.unit
    if spec.like and (components is None or not unit):
        source = getattr(block, spec.like, None)
        if isinstance(source, Signal):
            c, u, _, _ = _port_meta(graph, source.name, depth + 1)
            components, unit = components or c, unit or u
    return components, unit, spec.doc, spec.finite


def _check_shape_known(graph, reference: str, signal: Signal) -> None:
    """A signal of no declared shape (`Output(None)`, or `like=` an input fed by one) is
    recorded as a number: ValueError, before the run, when it (or, for a `like=` output,
    the output it follows) holds something else after its block's set-up (a vector of the
    size the block decides): its rows would not fit."""
    if signal.shape_known:
        return
    for followed in _followed(graph, signal):
        what = misshapen(followed.value, ())
        if what is not None:
            holder = "its block's set-up it" if followed is signal else \
                f"set-up {followed.name}, whose shape it follows (like=),"
            raise ValueError(f"record {reference}: no port declares its shape (Output(None)), "
                             f"and after {holder} holds {what}: a recording takes each "
                             f"signal's shape before the run (one of no declared shape: a "
                             f"number); declare the port's shape to record it")


def _followed(graph, signal: Signal) -> list[Signal]:
    """`signal`, and for a `like=` output the outputs it follows, input by input, to the
    one that declares no shape."""
    chain = [signal]
    while True:
        block, spec = _output_spec(graph, chain[-1].name)
        source = getattr(block, spec.like, None) if spec is not None and spec.like else None
        if not isinstance(source, Signal) or any(source is s for s in chain):
            return chain
        chain.append(source)


# ---- the per-group ring the tick appends to ------------------------------------------------

def _writer(scalars: tuple[Signal, ...], vectors: tuple[Signal, ...], pack_row):
    """`write(group, mv, offset)`: one row of the values into `mv` at `offset`, as generated
    straight-line code (each signal's value read once, no loop, no list; as
    `tickcode.straight_line`): the vector arrays, when the same objects as held (tuple == compares
    identity first; a new array makes it False or raise), give the bytes of the views held,
    else `Group._hold` takes the new ones; one `pack_row` writes their bytes and the scalars."""
    s = [f"s{k}" for k in range(len(scalars))]
    v = [f"v{k}" for k in range(len(vectors))]
    source = (f"def make(pack_row, join, {''.join(f'{n}, ' for n in s + v)}):\n"
              f"    def write(group, mv, offset):\n"
              f"        values = ({''.join(f'{n}.value, ' for n in v)})\n"
              f"        data = join(group.views) if values == group.held else group._hold(values)\n"
              f"        pack_row(mv, offset, data, {''.join(f'{n}.value, ' for n in s)})\n"
              f"    return write\n")
    namespace: dict = {}
    exec(source, namespace)
    return namespace["make"](pack_row, b"".join, *scalars, *vectors)


def _reader(signals: tuple[Signal, ...], attribute: str):
    """A function returning the tuple of the signals' `attribute`s (generated, as `_writer`)."""
    names = [f"s{k}" for k in range(len(signals))]
    source = (f"def make({''.join(f'{n}, ' for n in names)}):\n"
              f"    return lambda: ({''.join(f'{n}.{attribute}, ' for n in names)})\n")
    namespace: dict = {}
    exec(source, namespace)
    return namespace["make"](*signals)


class Group:
    """The recorded signals of one (domain, every): a ring of rows; `tick` is the call in the
    domain's call list. Rows: the values (vectors, then scalars; float64) and, in a second
    array, the tick time and every signal's timestamp (int64)."""

    def __init__(self, domain: str, every: int, period_ns: int):
        self.domain, self.every, self.period_ns = domain, every, period_ns
        self.key = domain if every == 1 else f"{domain}-every{every}"
        self.infos: list[SignalInfo] = []
        self.head = self.tail = 0          # rows appended / rows taken (by the writer)
        self.skip = 0
        self.dropped = 0
        self.gap = None                    # [first t, last t, rows] of the drops going on
        self.unrecordable: dict[str, list] = {}
        """Signal → [its first tick time, why] for values no float64 holds (NaN written)."""
        self.gaps: deque = deque()
        self.mode = "grow"                 # grow (memory), wait (sim clock), drop (wall clock)
        self.space = threading.Event()
        self.blocks: list[tuple[np.ndarray, np.ndarray]] = []    # memory: the full blocks

    # set-up, before the first tick
    def compile(self, rows: int, stamps: bool = True, compiled=None) -> None:
        """The row layout and the writers. A row: the values of the signals a compiled
        domain buffers (`compiled`: its CompiledDomain; copied by compiled code,
        blockflow.compiler.recording), then the plain vectors' bytes, then the plain
        scalars. Stamps: the tick time, then the signals' timestamps in the same order."""
        buffered = [i for i in self.infos if compiled is not None and compiled.buffers(i.signal)]
        plain = [i for i in self.infos if i not in buffered]
        scalars = [i for i in plain if i.signal.shape == ()]
        vectors = [i for i in plain if i.signal.shape != ()]
        self.infos = buffered + scalars + vectors     # the channels' order
        in_memory = sorted(vectors, key=lambda i: _address(i.signal.value))   # few pieces
        column = 0
        for info in buffered + in_memory + scalars:
            info.cols = slice(column, column + info.size)
            column += info.size
        self.width = column
        self.scalars = tuple(i.signal for i in scalars)
        self.vectors = tuple(i.signal for i in in_memory)
        self.sizes = tuple(i.size for i in in_memory)
        self.signals = tuple(i.signal for i in self.infos)
        self.stamped = self.signals if stamps else ()
        self.rowbytes = 8 * self.width
        self.tbytes = 8 * (1 + len(self.stamped))
        self.plain_offset = 8 * sum(i.size for i in buffered)
        vbytes = self.rowbytes - self.plain_offset - 8 * len(scalars)
        pack_row = struct.Struct(f"<{vbytes}s{len(scalars)}d").pack_into
        self.write = _writer(self.scalars, self.vectors, pack_row)
        self.plain = bool(plain)
        if buffered:
            from .compiler.recording import copier
            self.copy = copier(buffered, self.stamped, compiled.memory)
            plain_stamped = self.stamped[len(buffered):]
            self.stamp_offset = 8 * (1 + len(buffered))       # after t and the buffered ones
        else:
            self.copy = None
            plain_stamped = self.stamped
            self.stamp_offset = 0
        self.pack_stamps = struct.Struct(
            f"<{len(plain_stamped) + (0 if buffered else 1)}q").pack_into
        self.read_stamps = _reader(plain_stamped, "timestamp")
        self.plain_stamped = bool(plain_stamped)
        self.rows = rows
        self.held = self.views = None
        self.holds = 0
        self._allocate()
        self.skip = 0

    def _allocate(self) -> None:
        self.values = np.zeros((self.rows, self.width))
        self.stamps = np.zeros((self.rows, 1 + len(self.stamped)), dtype=np.int64)
        self.mv = memoryview(self.values).cast("B")
        self.tmv = memoryview(self.stamps).cast("B")
        self.times = self.tmv.cast("q")    # the tick times when no timestamps are kept

    # the tick
    def tick(self, t: int) -> None:
        if self.skip:
            self.skip -= 1
            return
        self.skip = self.every - 1
        n = self.head
        if n - self.tail >= self.rows and not self._full(t):
            return
        if self.gap is not None:
            self.gaps.append(self.gap)
            self.gap = None
        i = n % self.rows
        try:
            if self.copy is not None:          # compiled: the buffered part, t, their stamps
                self.copy(self.values, self.stamps, i, t)
                if self.plain:
                    self.write(self, self.mv, i * self.rowbytes + self.plain_offset)
                if self.plain_stamped:
                    self.pack_stamps(self.tmv, i * self.tbytes + self.stamp_offset,
                                     *self.read_stamps())
            else:
                self.write(self, self.mv, i * self.rowbytes)
                if self.stamped:
                    self.pack_stamps(self.tmv, i * self.tbytes, t, *self.read_stamps())
                else:
                    self.times[i] = t
        except (TypeError, ValueError, BufferError, struct.error, OverflowError):
            misfit = self._row_by_numpy(i, t)   # a value not float64 or not contiguous: converted
            if misfit is not None:              # the row kept (NaN for it), then its error
                self.head = n + 1
                raise misfit
        self.head = n + 1

    def _hold(self, values: tuple) -> bytes:
        """New arrays in the vector signals: their bytes, when all are float64 and C-contiguous
        of the ports' sizes (else TypeError: `_row_by_numpy` converts them). Held as memoryviews
        (their export costs the join half of an array's) when all have more than one element
        (so that `==` on the tuple never says True for another array)."""
        self.holds += 1
        if not all(isinstance(v, np.ndarray) and v.dtype == np.float64 and v.flags.c_contiguous
                   and v.size == size for v, size in zip(values, self.sizes)):
            raise TypeError("not float64 arrays of the ports' sizes")
        if self.holds < HOLDS and all(v.size > 1 for v in values):
            self.held, self.views = values, _pieces(values)
        else:                   # (a block that makes a new array every tick: just join them)
            self.held = self.views = None
        return b"".join(values)

    def _row_by_numpy(self, i: int, t: int) -> ValueMisfit | None:
        """The row, each value converted; a value of another size than its signal's is NaN
        in it, and the first such is returned (a block's bug: the run ends, or its safety
        system faults, and the other signals' rows go on)."""
        self.held = self.views = None
        row = self.values[i]
        misfit = None
        for info in self.infos:
            try:
                value = np.ravel(np.asarray(info.signal.value, dtype=float))
            except (TypeError, ValueError, OverflowError) as error:   # 10**400, a complex
                row[info.cols] = np.nan
                self.unrecordable.setdefault(info.name, [t, f"{type(error).__name__}: {error}"])
                continue
            if value.size != info.size:
                row[info.cols] = np.nan
                misfit = misfit or ValueMisfit(
                    f"record {info.name}: {value.size} values, not the {info.size} of its "
                    f"port's shape {info.signal.shape}", info.signal)
                continue
            row[info.cols] = value
        self.stamps[i] = [t, *[int(s.timestamp) for s in self.stamped]]
        return misfit

    def _full(self, t: int) -> bool:
        """The ring is full: make room (True) or drop this row (False)."""
        if self.mode == "grow":
            self.blocks.append((self.values, self.stamps))
            self._allocate()
            self.tail = self.head
            return True
        if self.mode == "wait":
            while self.head - self.tail >= self.rows and self.mode == "wait":
                self.space.clear()
                self.wake()
                self.space.wait(0.1)
            if self.head - self.tail < self.rows:
                return True
        self.dropped += 1
        if self.gap is None:
            self.gap = [t, t, 0]
        self.gap[1] = t
        self.gap[2] += 1
        return False

    wake = staticmethod(lambda: None)
    """Set by the writer: wakes it up early (a waiting tick)."""

    # the writer's side
    def take(self, limit: int) -> tuple[np.ndarray, np.ndarray]:
        """Copy out up to `limit` of the rows not taken yet and free their place."""
        head, tail = self.head, self.tail
        n = min(head - tail, limit)
        index = np.arange(tail, tail + n) % self.rows
        values, stamps = self.values[index], self.stamps[index]
        self.tail = tail + n
        self.space.set()
        return values, stamps

    def memory(self) -> tuple[np.ndarray, np.ndarray]:
        """All rows kept in memory (grow mode): values (N, width), stamps (N, 1 + signals);
        joined once for as long as no row is added (every signal's view reads them)."""
        if not hasattr(self, "values"):
            return np.zeros((0, 0)), np.zeros((0, 1), dtype=np.int64)
        head, joined = getattr(self, "_joined", (-1, None))
        if head != self.head:
            n = self.head - self.tail
            parts = self.blocks + [(self.values[:n], self.stamps[:n])]
            joined = (np.concatenate([p[0] for p in parts]),
                      np.concatenate([p[1] for p in parts]))
            self._joined = (self.head, joined)
        return joined


def _address(value) -> int:
    """Where an array's data starts (0: not an array)."""
    return value.__array_interface__["data"][0] if isinstance(value, np.ndarray) else 0


def _pieces(arrays) -> list[memoryview]:
    """The C-contiguous `arrays`' memory as memoryviews, in order; arrays that follow each
    other in one C-contiguous array's memory (a domain's outputs: graph._output_signals)
    as one."""
    views: list[memoryview] = []
    run: list = []                        # arrays following each other in one owner's memory
    for array in [*arrays, None]:
        if run and array is not None and array.base is run[0].base is not None \
                and _address(array) == _address(run[-1]) + run[-1].nbytes:
            run.append(array)
            continue
        if len(run) > 1 and isinstance(run[0].base, np.ndarray) and run[0].base.flags.c_contiguous:
            offset = _address(run[0]) - _address(run[0].base)
            size = _address(run[-1]) + run[-1].nbytes - _address(run[0])
            views.append(memoryview(run[0].base).cast("B")[offset:offset + size])
        else:
            views.extend(memoryview(a) for a in run)
        run = [array]
    return views


class SignalView:
    """One recorded signal kept in memory, as `Result.signal` reads it: `times` (ns),
    `values` (N, *shape), `stamps` (ns), `count`."""

    def __init__(self, group: Group, info: SignalInfo):
        self.group, self.info = group, info
        self._cache = (-1, None)

    @property
    def count(self) -> int:
        return self.group.head

    @property
    def signal(self) -> Signal:
        return self.info.signal

    @property
    def shape(self) -> tuple:
        return self.info.signal.shape

    def _arrays(self):
        head, arrays = self._cache
        if head != self.group.head or arrays is None:
            values, stamps = self.group.memory()
            info = self.info
            index = self.group.infos.index(info)
            # its own columns, copied: a view would keep the whole group's rows alive for
            # each signal (every output of sim.yaml read back: 4.7 GB instead of ~0.3)
            arrays = (values[:, info.cols].reshape((len(values), *info.signal.shape)).copy(),
                      stamps[:, 0].copy(), stamps[:, 1 + index].copy())
            self._cache = (self.group.head, arrays)
        return arrays

    @property
    def values(self) -> np.ndarray:
        return self._arrays()[0]

    @property
    def times(self) -> np.ndarray:
        return self._arrays()[1]

    @property
    def stamps(self) -> np.ndarray:
        return self._arrays()[2]


# ---- the recording the executor drives ---------------------------------------------------

class Recording:
    """The signals a run records and where to (memory, or an MCAP file: `to_file`)."""

    def __init__(self, graph):
        self.graph = graph
        self.groups: dict[tuple[str, int], Group] = {}
        self.views: dict[str, SignalView] = {}
        self.path: str | None = None
        self.flush = FLUSH_S
        self.writer: McapWriter | None = None
        self.meta: dict = {}
        self.origin_ns = 0
        self.stamps = False
        """A file keeps each signal's timestamp (as the message's publish_time) only when
        asked: packing them costs the tick about as much as the values (in memory: always)."""

    def add(self, reference: str, every: int = 1) -> tuple[SignalView, Group | None]:
        """Record output 'block.port' every `every`-th tick of its domain. Returns its view and
        the group when the group is new (its `tick` goes into the domain's call list)."""
        if reference in self.views:
            view = self.views[reference]
            if view.group.every != int(every):
                raise ValueError(f"record {reference}: asked every {view.group.every} and "
                                 f"every {int(every)} ticks (the graph's record:, --record, a "
                                 f"figure): a signal is recorded at one rate")
            return view, None
        signal = self.graph.signal(reference)
        _check_shape_known(self.graph, reference, signal)
        domain = self.graph.domain_of[signal.name.rpartition(".")[0]]
        key = (domain, int(every))
        group = self.groups.get(key)
        new = group is None
        if new:
            group = self.groups[key] = Group(domain, int(every), self.graph.domains[domain].period_ns)
        info = describe(self.graph, signal, domain, int(every), reference)
        group.infos.append(info)
        view = self.views[reference] = SignalView(group, info)
        return view, group if new else None

    def to_file(self, path: str, flush: float = FLUSH_S, meta: dict | None = None,
                stamps: bool = False) -> None:
        """Stream to this .mcap file (opened when the run starts)."""
        self.path, self.flush, self.meta, self.stamps = path, flush, dict(meta or {}), stamps

    @property
    def infos(self) -> list[SignalInfo]:
        return [info for group in self.groups.values() for info in group.infos]

    def open(self, clock: str, compiled: dict | None = None) -> None:
        """Before the blocks start: allocate the rings, open the file (an unwritable path
        fails here, before any device is touched). `compiled`: domain → CompiledDomain."""
        compiled = compiled or {}
        for group in self.groups.values():
            if self.path is None:
                group.compile(MEMORY_ROWS, compiled=compiled.get(group.domain))
                continue
            per_second = 1e9 / (group.period_ns * group.every)
            rows = int(max(64, RING_SECONDS * max(self.flush, 0.05) * per_second))
            width_bytes = 8 * (sum(i.size for i in group.infos) + len(group.infos) + 1)
            group.compile(max(16, min(rows, RING_BYTES // width_bytes)), stamps=self.stamps,
                          compiled=compiled.get(group.domain))
            group.mode = "wait" if clock == "sim" else "drop"
        if self.path is not None:
            self.writer = McapWriter(self, clock)
            self.writer.open()

    def begin(self, origin_ns: int) -> None:
        """Just before the first tick (at `origin_ns` on the run's clock): the start time,
        the metadata, the writer thread."""
        self.origin_ns = origin_ns
        if self.writer is not None:
            self.writer.begin(origin_ns)

    def close(self, end: dict | None = None) -> None:
        """After the last tick: write what is left, the summary and the footer."""
        for group in self.groups.values():
            if group.gap is not None:
                group.gaps.append(group.gap)
                group.gap = None
        if self.writer is not None:
            self.writer.close(end or {})

    # for the summary
    def report(self) -> dict:
        """Rows, drops, gaps, the file's size, the writer's error, non-finite values, values
        no float64 holds."""
        writer = self.writer
        return {
            "path": self.path,
            "signals": len(self.infos),
            "rows": sum(g.head for g in self.groups.values()),
            "dropped": sum(g.dropped for g in self.groups.values()),
            "bytes": writer.bytes if writer else 0,
            "error": writer.error if writer else None,
            "lost": writer.lost if writer else 0,
            "nonfinite": dict(writer.nonfinite) if writer else {},
            "unrecordable": {name: ((t - self.origin_ns) * 1e-9, why)
                             for g in self.groups.values()
                             for name, (t, why) in g.unrecordable.items()},
        }


# ---- MCAP writing ------------------------------------------------------------------------

def _row_dtype(sizes: list[int]) -> np.dtype:
    """One row of a group as MCAP message records, one per signal (opcode, length, channel,
    sequence, log time, publish time, CDR header, values): a packed structured dtype."""
    names, formats, offsets = [], [], []
    offset = 0
    for c, size in enumerate(sizes):
        for name, fmt, width in (("o", "u1", 1), ("l", "<u8", 8), ("c", "<u2", 2), ("q", "<u4", 4),
                                 ("t", "<u8", 8), ("p", "<u8", 8), ("e", "<u4", 4),
                                 ("v", ("<f8", (size,)) if size > 1 else "<f8", 8 * size)):
            names.append(f"{name}{c}")
            formats.append(fmt)
            offsets.append(offset)
            offset += width
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": offset})


def _gather_index(dtype: np.dtype, group: Group) -> np.ndarray:
    """For each byte of a row of message records (`_row_dtype`), where it comes from in
    [constant bytes of the template (itemsize) | log time 8 | sequence 4 | values 8 per
    column | timestamps 8 per signal, when kept]: a row is then one `take`."""
    size = dtype.itemsize
    index = np.arange(size)
    log, sequence, values = size, size + 8, size + 12
    stamps = values + 8 * group.width
    for c, info in enumerate(group.infos):
        publish = stamps + 8 * c if group.stamped else log
        for name, source, width in (("t", log, 8), ("p", publish, 8), ("q", sequence, 4),
                                    ("v", values + 8 * info.cols.start, 8 * info.size)):
            offset = dtype.fields[f"{name}{c}"][1]
            index[offset:offset + width] = np.arange(source, source + width)
    return index


def _ros2msg(info: SignalInfo) -> str:
    head = f"# {info.name}: {info.doc}".rstrip(": ") + "\n"
    if info.fields:
        return head + "".join(f"float64 {name}" + (f"  # [{unit}]" if unit else "") + "\n"
                              for name, unit in zip(info.fields, info.units))
    unit = f"  # [{info.units[0]}]" if info.units[0] else ""
    if info.signal.shape == ():
        return head + f"float64 value{unit}\n"
    return head + f"float64[{info.size}] value{unit}\n"


class McapWriter:
    """The file and the writer thread of a `Recording` (see the module docstring)."""

    def __init__(self, recording: Recording, clock: str):
        from mcap import records
        from mcap.data_stream import RecordBuilder

        self.records, self.Builder = records, RecordBuilder
        self.recording = recording
        self.origin = 0
        self.clock = clock
        self.start_unix_ns = time.time_ns()
        self.thread = None
        self.error: OSError | None = None
        self.lost = 0
        self.bytes = 0
        self.nonfinite: dict[str, list] = {}      # signal -> [rows, first t in s]
        self.schemas, self.channels = [], []
        self.chunk_indexes, self.metadata_indexes = [], []
        self.message_count = 0
        self.channel_counts: dict[int, int] = {}
        self.time_range = [None, None]
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._safety_seen = [None, None, None]    # log ring, last change, last ignored written
        self._tuned = 0                           # the tuner's changes written
        self.layouts: dict[Group, tuple] = {}
        """Per group: the message records' template, the channel ids, the gather index, the
        columns not checked for NaN and inf (those of `finite=False` outputs)."""
        self._pending_json: list = []

    # -- set-up --
    def open(self) -> None:
        import zstandard

        self.compress = zstandard.ZstdCompressor(level=1).compress
        path = self.recording.path
        folder, name = os.path.split(path)
        self.temporary = os.path.join(folder, f".{name}.tmp-{os.getpid()}")
        """Written until the run begins, then renamed to the path: a run that does not
        start (a device missing) leaves a recording already there as it was."""
        try:
            if os.path.isdir(path):           # (found now, before any block starts)
                raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), path)
            self.handle = open(self.temporary, "wb")
        except OSError as error:              # said of the path asked for, not the temporary
            raise type(error)(error.errno, error.strerror, path) from None
        records = self.records
        builder = self.Builder()
        builder._buffer.write(MAGIC)
        records.Header(profile="ros2", library=f"blockflow {__version__}").write(builder)
        channel_id = 0
        for group in self.recording.groups.values():
            group.wake = self._wake.set
            ids = []
            for info in group.infos:
                channel_id += 1
                schema = records.Schema(id=channel_id, name=f"blockflow/{info.name}",
                                        encoding="ros2msg", data=_ros2msg(info).encode())
                channel = records.Channel(id=channel_id, topic=info.name, message_encoding="cdr",
                                          schema_id=channel_id, metadata={
                                              "group": group.key, "domain": group.domain,
                                              "every": str(group.every),
                                              "period_s": repr(group.period_ns * 1e-9),
                                              "shape": json.dumps(list(info.signal.shape)),
                                              "columns": json.dumps(info.columns),
                                              "units": json.dumps(info.units)})
                schema.write(builder)
                channel.write(builder)
                self.schemas.append(schema)
                self.channels.append(channel)
                ids.append(channel_id)
            template = np.zeros(1, _row_dtype([i.size for i in group.infos]))
            for c, (info, cid) in enumerate(zip(group.infos, ids)):
                template[f"o{c}"] = 0x05
                template[f"l{c}"] = 2 + 4 + 8 + 8 + 4 + 8 * info.size
                template[f"c{c}"] = cid
                template[f"e{c}"] = CDR_HEADER
            unchecked = np.zeros(group.width, dtype=bool)
            for info in group.infos:
                unchecked[info.cols] = not info.finite
            self.layouts[group] = (template, ids, _gather_index(template.dtype, group),
                                   unchecked)
        self.json_ids = {}
        for topic, title in (("blockflow/levels", "a safety level change"),
                             ("blockflow/events", "a safety event, accepted or ignored"),
                             ("blockflow/gaps", "ticks not recorded: the writer fell behind"),
                             ("blockflow/tuning", "a param retuned while it ran (blockflow tune)")):
            channel_id += 1
            schema = records.Schema(id=channel_id, name=topic, encoding="jsonschema",
                                    data=json.dumps({"title": title, "type": "object"}).encode())
            channel = records.Channel(id=channel_id, topic=topic, message_encoding="json",
                                      schema_id=channel_id, metadata={})
            schema.write(builder)
            channel.write(builder)
            self.schemas.append(schema)
            self.channels.append(channel)
            self.json_ids[topic] = channel_id
        self._write(builder)
        self._sync()

    def begin(self, origin_ns: int) -> None:
        os.replace(self.temporary, self.recording.path)
        self.temporary = None
        _sync_folder(self.recording.path)        # the new name survives a power loss too
        self.origin = origin_ns
        self.start_unix_ns = time.time_ns()
        for name, data in self._metadata().items():
            self._metadata_record(name, data)
        safety = self.recording.graph.safety
        if safety is not None:
            start = safety.levels.levels[safety.levels.start]
            self._pending_json = [("blockflow/levels", 0, {
                "t": 0.0, "level": start.name, "label": f"{start.name} ({start.number})",
                "from": None, "event": None, "origin": "start"})]
        else:
            self._pending_json = []
        self._sync()
        self.thread = threading.Thread(target=self._loop, name="recording", daemon=True)
        self.thread.start()

    def _metadata(self) -> dict[str, dict[str, str]]:
        graph = self.recording.graph
        loaded = graph.loaded
        texts = {}
        for path in loaded.files():
            try:
                with open(path, encoding="utf-8") as handle:
                    texts[path] = handle.read()
            except OSError as error:
                texts[path] = f"(not readable: {error})"
        start = datetime.datetime.fromtimestamp(self.start_unix_ns / 1e9, datetime.timezone.utc)
        info = {"version": __version__, "start_time": start.isoformat(),
                "start_unix_ns": str(self.start_unix_ns), "clock": self.clock,
                "graph": os.path.abspath(loaded.path)}   # (a later plot, from anywhere)
        info.update({k: str(v) for k, v in self.recording.meta.items()})
        return {
            "blockflow": info,
            "params": {"json": json.dumps(loaded.spec.params, default=str)},
            "domains": {name: repr(d.period) for name, d in graph.domains.items()},
            "files": texts,
        }

    # -- low level --
    def _write(self, builder) -> None:
        data = builder.end()
        if self.error is not None:
            return
        try:
            self.handle.write(data)
            self.bytes += len(data)
        except OSError as error:
            self._failed(error)

    def _sync(self) -> None:
        if self.error is not None:
            return
        try:
            self.handle.flush()
            os.fsync(self.handle.fileno())
        except OSError as error:
            self._failed(error)

    def _failed(self, error: OSError) -> None:
        self.error = error
        import sys
        print(f"blockflow: recording {self.recording.path}: "
              f"{getattr(error, 'strerror', None) or error}: the "
              f"recording stops here ({self.bytes / 1e6:.2f} MB written, readable); the run "
              f"goes on", file=sys.stderr, flush=True)

    def _metadata_record(self, name: str, data: dict[str, str]) -> None:
        builder = self.Builder()
        self.records.Metadata(name=name, metadata=data).write(builder)
        offset, size = self.bytes, builder.count
        self._write(builder)
        self.metadata_indexes.append(self.records.MetadataIndex(offset=offset, length=size,
                                                                name=name))

    def _chunk(self, data, start: int, end: int, counts: dict[int, int]) -> None:
        """`data`: the chunk's records (bytes, or a contiguous uint8 array)."""
        records = self.records
        compressed = self.compress(data)
        size = data.nbytes if isinstance(data, np.ndarray) else len(data)
        chunk = records.Chunk(compression="zstd", data=compressed, message_start_time=start,
                              message_end_time=end, uncompressed_crc=zlib.crc32(data),
                              uncompressed_size=size)
        builder = self.Builder()
        chunk.write(builder)
        offset, size = self.bytes, builder.count
        self._write(builder)
        if self.error is not None:
            return
        self.chunk_indexes.append(records.ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=offset,
            chunk_length=size, message_index_offsets={}, message_index_length=0,
            compression="zstd", compressed_size=len(compressed), uncompressed_size=size))
        for cid, n in counts.items():
            self.channel_counts[cid] = self.channel_counts.get(cid, 0) + n
            self.message_count += n
        lo, hi = self.time_range
        self.time_range = [start if lo is None else min(lo, start), end if hi is None else max(hi, end)]

    def _unix(self, t_ns) -> np.ndarray:
        return np.maximum(np.asarray(t_ns, dtype=np.int64) - self.origin, 0) + self.start_unix_ns

    # -- the thread --
    def _loop(self) -> None:
        flush = max(self.recording.flush, 0.01)
        while not self._stop.is_set():
            self._wake.wait(flush)
            self._wake.clear()
            if not self._stop.is_set():
                try:
                    self.drain()
                except Exception as error:    # a bug must not hang a tick waiting for room
                    self._failed(error)
                    for group in self.recording.groups.values():
                        group.mode = "drop"
                    return

    def drain(self) -> None:
        """Write every group's rows taken from its ring, the safety log, the gaps; fsync.
        The rows there when it starts (the ticks go on adding: those wait for the next
        flush), in chunks of equal size up to CHUNK_BYTES."""
        for group in self.recording.groups.values():
            template, ids, index, unchecked = self.layouts[group]
            limit = max(1, CHUNK_BYTES // template.dtype.itemsize)
            head = group.head
            while group.tail < head:
                pending = head - group.tail
                chunks = -(-pending // limit)         # as few as fit (ceil), equally full
                values, stamps = group.take(-(-pending // chunks))
                if self.error is not None:
                    self.lost += len(values)
                    continue
                self._check(group, unchecked, values, stamps)
                self._rows(group, template, ids, index, values, stamps)
        self._json()
        self._sync()

    def _rows(self, group: Group, template, ids, index, values, stamps) -> None:
        """The rows as message records: one gather of bytes from [the template's constant
        bytes | log time | sequence | values | timestamps] (`_gather_index`)."""
        n = len(values)
        log = self._unix(stamps[:, 0])
        sequence = (np.arange(n, dtype=np.int64) + (group.tail - n)).astype("<u4")
        parts = [np.broadcast_to(template.view(np.uint8), (n, template.dtype.itemsize)),
                 log.astype("<u8").view(np.uint8).reshape(n, 8),
                 sequence.view(np.uint8).reshape(n, 4),
                 np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(n, -1)]
        if group.stamped:
            parts.append(self._unix(stamps[:, 1:]).astype("<u8").view(np.uint8).reshape(n, -1))
        rows = np.concatenate(parts, axis=1).take(index, axis=1)
        self._chunk(rows, int(log[0]), int(log[-1]), {cid: n for cid in ids})

    def _check(self, group: Group, unchecked, values, stamps) -> None:
        """Count the rows with a non-finite value, per signal that must be finite (the
        summary warns; `finite=False` outputs carry NaN by design). Three numpy calls a
        chunk while all is finite: each call over a chunk lets go of the GIL and takes it
        back from the ticks, and two a signal (graphs/sim.yaml's laser and avoidance
        outputs always hold some NaN) doubled the writer's wall time."""
        fine = np.isfinite(values)
        fine |= unchecked
        if fine.all():
            return
        for info in group.infos:
            rows = ~fine[:, info.cols].all(axis=1)
            count = int(rows.sum())
            if count:
                entry = self.nonfinite.setdefault(info.name, [0, None])
                entry[0] += count
                if entry[1] is None:
                    entry[1] = (int(stamps[np.argmax(rows), 0]) - self.origin) * 1e-9

    def _json(self) -> None:
        pending = self._pending_json
        self._pending_json = []
        safety = self.recording.graph.safety
        if safety is not None:               # its rings keep the latest
            seen = self._safety_seen
            if seen[0] is not safety.log:
                seen[:] = [safety.log, None, None]
            changes, seen[1] = _since(safety.log, seen[1])
            for change in changes:
                t = change.t                 # already since the run's start
                name = change.target.rsplit(" (", 1)[0]
                pending.append(("blockflow/levels", t, {"t": t, "level": name, "label": change.target,
                                                        "from": change.source, "event": change.event,
                                                        "origin": change.origin}))
                pending.append(("blockflow/events", t, {"t": t, "event": change.event,
                                                        "origin": change.origin,
                                                        "outcome": f"{change.source} -> {change.target}"}))
            ignored, seen[2] = _since(safety.ignored, seen[2])
            for item in ignored:
                t = item.t
                pending.append(("blockflow/events", t, {"t": t, "event": item.event, "origin": item.origin,
                                                        "outcome": f"ignored in {item.level}: {item.reason}"}))
        tuner = getattr(self.recording.graph, "_tuner", None)
        if tuner is not None:
            tuned = tuner.log[self._tuned:]      # (it only grows; taken once)
            self._tuned += len(tuned)
            for t_ns, block, param, old, value in tuned:
                t = (t_ns - self.origin) * 1e-9
                pending.append(("blockflow/tuning", t, {"t": t, "block": block, "param": param,
                                                        "old": _jsonable(old), "new": _jsonable(value)}))
        for group in self.recording.groups.values():
            while group.gaps:
                first, last, rows = group.gaps.popleft()
                t = (first - self.origin) * 1e-9
                pending.append(("blockflow/gaps", t, {"group": group.key, "t_start": t,
                                                      "t_end": (last - self.origin) * 1e-9,
                                                      "dropped": rows}))
        if not pending or self.error is not None:
            return
        builder = self.Builder()
        counts: dict[int, int] = {}
        times = []
        pending.sort(key=lambda item: item[1])
        for topic, t, body in pending:
            cid = self.json_ids[topic]
            log = self.start_unix_ns + max(0, round(t * 1e9))
            self.records.Message(channel_id=cid, sequence=0, log_time=log, publish_time=log,
                                 data=json.dumps(body).encode()).write(builder)
            counts[cid] = counts.get(cid, 0) + 1
            times.append(log)
        self._chunk(builder.end(), min(times), max(times), counts)

    def close(self, end: dict) -> None:
        if self.temporary is not None:        # the run did not begin: no recording of it
            self.handle.close()
            os.unlink(self.temporary)
            return
        self._stop.set()
        self._wake.set()
        if self.thread is not None:
            self.thread.join()
        else:
            self._pending_json = []
        try:
            self.drain()
            groups = self.recording.groups.values()
            end = {**end, "rows": json.dumps({g.key: g.head for g in groups}),
                   "dropped": json.dumps({g.key: g.dropped for g in groups})}
            self._metadata_record("blockflow/end", {k: str(v) for k, v in end.items()})
            self._finish()
        except Exception as error:            # the run's result must not be lost to it
            if self.error is None:
                self._failed(error)
        try:
            self.handle.close()
        except OSError as error:
            if self.error is None:
                self._failed(error)

    def _finish(self) -> None:
        """DataEnd, the summary section (schemas, channels, statistics, chunk and metadata
        indexes, their offsets) and the footer, as the MCAP specification lays them out."""
        records = self.records
        from mcap.opcode import Opcode

        builder = self.Builder()
        records.DataEnd(data_section_crc=0).write(builder)
        self._write(builder)
        summary_start = self.bytes
        summary = self.Builder()
        offsets = []

        def group(opcode, items):
            begin = summary.count
            for item in items:
                item.write(summary)
            offsets.append(records.SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                                 group_length=summary.count - begin))

        lo, hi = self.time_range
        group(Opcode.SCHEMA, self.schemas)
        group(Opcode.CHANNEL, self.channels)
        group(Opcode.STATISTICS, [records.Statistics(
            message_count=self.message_count, schema_count=len(self.schemas),
            channel_count=len(self.channels), attachment_count=0,
            metadata_count=len(self.metadata_indexes), chunk_count=len(self.chunk_indexes),
            message_start_time=lo or 0, message_end_time=hi or 0,
            channel_message_counts=dict(self.channel_counts))])
        group(Opcode.CHUNK_INDEX, self.chunk_indexes)
        group(Opcode.METADATA_INDEX, self.metadata_indexes)
        offset_start = summary_start + summary.count
        for item in offsets:
            item.write(summary)
        data = summary.end()
        crc = zlib.crc32(data)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), crc)
        builder = self.Builder()
        builder._buffer.write(data)
        records.Footer(summary_start=summary_start, summary_offset_start=offset_start,
                       summary_crc=crc).write(builder)
        builder._buffer.write(MAGIC)
        self._write(builder)
        self._sync()


MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])


# ---- reading -------------------------------------------------------------------------------

@dataclass
class Recorded:
    """A recording read back (see the module docstring for the contract)."""

    frames: dict = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    levels: list[tuple[float, str]] = field(default_factory=list)
    events: object = None
    gaps: object = None
    tuning: object = None
    """The params retuned while it ran: a DataFrame t, block, param, old, new."""
    meta: dict = field(default_factory=dict)
    truncated: bool = False


def read(path: str) -> Recorded:
    """Read an MCAP recording written by blockflow (one cut short by a crash too: up to its
    last whole chunk) into DataFrames."""
    import pandas as pd
    import zstandard
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, DataEnd, Header, Message, Metadata
    from mcap.stream_reader import StreamReader, breakup_chunk, get_chunk_data_stream

    channels: dict[int, Channel] = {}
    metadata: dict[str, dict] = {}
    parts: dict[str, list] = {}              # group -> [(log, [values per channel])]
    json_rows: dict[str, list] = {}
    layouts: dict[int, tuple] = {}           # first channel id of a group -> (dtype, ids, key)
    complete = False
    header = None

    def layout_of(first_id: int):
        if first_id not in layouts:
            key = channels[first_id].metadata.get("group")
            ids = [c.id for c in channels.values() if c.metadata.get("group") == key]
            sizes = [len(json.loads(channels[c].metadata["columns"])) for c in ids]
            layouts[first_id] = (_row_dtype(sizes), ids, key)
        return layouts[first_id]

    def messages(records):
        for record in records:
            if isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    continue
                if channel.message_encoding == "json":
                    json_rows.setdefault(channel.topic, []).append(json.loads(record.data))
                else:
                    values = np.frombuffer(record.data, "<f8", offset=4)
                    parts.setdefault(channel.metadata["group"], []).append(
                        ("single", record.channel_id, record.log_time, values))

    with open(path, "rb") as handle:
        reader = StreamReader(handle, emit_chunks=True, skip_magic=False)
        try:
            for record in reader.records:
                if isinstance(record, Header):
                    header = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, DataEnd):
                    complete = True
                    break
                elif isinstance(record, Chunk):
                    stream, size = get_chunk_data_stream(record, validate_crc=True)
                    data = stream.read(size) if hasattr(stream, "read") else bytes(stream)
                    if not _fast_chunk(data, channels, layout_of, parts):
                        messages(breakup_chunk(record))
                elif isinstance(record, Message):
                    messages([record])
        except (McapError, struct.error, ValueError, zlib.error, zstandard.ZstdError):
            pass                  # a record written in part (a crash): the end of what is readable
        if header is None:
            raise ValueError(f"{path}: not an MCAP recording")
        if complete:                         # and the summary and footer after it
            handle.seek(-len(MAGIC), os.SEEK_END)
            complete = handle.tell() > len(MAGIC) and handle.read() == MAGIC
    start_unix = int(metadata.get("blockflow", {}).get("start_unix_ns", 0))
    result = Recorded(truncated=not complete)
    by_group: dict[str, list[Channel]] = {}
    for channel in channels.values():
        if channel.message_encoding == "cdr" and "group" in channel.metadata:
            by_group.setdefault(channel.metadata["group"], []).append(channel)
            for column, unit in zip(json.loads(channel.metadata["columns"]),
                                    json.loads(channel.metadata["units"])):
                result.units[column] = unit
    for key, members in by_group.items():
        result.frames[key] = _frame(pd, key, members, parts.get(key, []), start_unix)
    levels = json_rows.get("blockflow/levels", [])
    result.levels = [(row["t"], row["level"]) for row in sorted(levels, key=lambda r: r["t"])]
    result.events = pd.DataFrame(json_rows.get("blockflow/events", []),
                                 columns=["t", "event", "origin", "outcome"])
    result.gaps = pd.DataFrame(json_rows.get("blockflow/gaps", []),
                               columns=["group", "t_start", "t_end", "dropped"])
    result.tuning = pd.DataFrame(json_rows.get("blockflow/tuning", []),
                                 columns=["t", "block", "param", "old", "new"])
    meta = dict(metadata.get("blockflow", {}))
    meta["params"] = json.loads(metadata.get("params", {}).get("json", "{}"))
    meta["periods"] = {k: float(v) for k, v in metadata.get("domains", {}).items()}
    meta["files"] = metadata.get("files", {})
    meta["end"] = metadata.get("blockflow/end", {})
    meta["signals"] = {c.topic: {k: (json.loads(v) if k in ("shape", "columns", "units") else v)
                                 for k, v in c.metadata.items()}
                       for c in channels.values() if c.message_encoding == "cdr"}
    result.meta = meta
    return result


def _fast_chunk(data: bytes, channels, layout_of, parts) -> bool:
    """A chunk as blockflow writes it (rows of one group's messages): parsed by numpy at once.
    False: not such a chunk (parse it record by record)."""
    if len(data) < 12 or data[0] != 0x05:
        return False
    first = int.from_bytes(data[9:11], "little")
    if first not in channels or "group" not in channels[first].metadata:
        return False
    dtype, ids, key = layout_of(first)
    if ids[0] != first or len(data) % dtype.itemsize:
        return False
    rows = np.frombuffer(data, dtype)
    for c, cid in enumerate(ids):
        if not (np.all(rows[f"o{c}"] == 5) and np.all(rows[f"c{c}"] == cid)):
            return False
    values = [np.asarray(rows[f"v{c}"]).reshape(len(rows), -1) for c in range(len(ids))]
    parts.setdefault(key, []).append(("rows", None, rows["t0"].astype(np.int64), values))
    return True


def _frame(pd, key: str, members: list, parts: list, start_unix: int):
    ids = [c.id for c in members]
    columns = [col for c in members for col in json.loads(c.metadata["columns"])]
    blocks, logs = [], []
    singles: dict[int, dict[int, np.ndarray]] = {}
    for kind, cid, log, values in parts:
        if kind == "rows":
            blocks.append(np.concatenate(values, axis=1))
            logs.append(log)
        else:
            singles.setdefault(int(log), {})[cid] = values
    for log, by_channel in sorted(singles.items()):     # messages written one by one
        if all(cid in by_channel for cid in ids):
            blocks.append(np.concatenate([by_channel[cid] for cid in ids])[None, :])
            logs.append(np.array([log], dtype=np.int64))
    width = len(columns)
    values = np.concatenate(blocks) if blocks else np.zeros((0, width))
    log = np.concatenate(logs) if logs else np.zeros(0, dtype=np.int64)
    order = np.argsort(log, kind="stable")
    values, log = values[order], log[order]
    data = {"t": (log - start_unix) * 1e-9}
    data.update({name: values[:, j] for j, name in enumerate(columns)})
    return pd.DataFrame(data)


# ---- export ------------------------------------------------------------------------------

def export(path: str, to: str, out: str | None = None) -> list[str]:
    """Write one table per frame (and the events, gaps and tuning) as parquet or csv files
    named OUT.FRAME.EXT (OUT: the recording's path without .mcap). Returns the paths."""
    return export_recording(read(path), to, out if out is not None else os.path.splitext(path)[0])


def export_recording(recording: "Recorded", to: str, base: str) -> list[str]:
    """`export` of a recording already read."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if to not in ("parquet", "csv"):
        raise ValueError(f"export: --to parquet or csv, not {to!r}")
    from .load import RECORDING_TABLES

    tables = dict(recording.frames)
    for name in RECORDING_TABLES:                  # (no domain takes their names: load)
        if len(getattr(recording, name)):
            tables[name] = getattr(recording, name)
    if "tuning" in tables:                         # a param's value: a number or a list
        tables["tuning"] = tables["tuning"].assign(
            **{c: tables["tuning"][c].map(json.dumps) for c in ("old", "new")})
    written = []
    for name, frame in tables.items():
        target = f"{base}.{name}.{to}"
        with replacing(target) as temporary:      # a failed export leaves the file before it
            if to == "csv":
                frame.to_csv(temporary, index=False, float_format=_float_text)
            else:
                table = pa.Table.from_pandas(frame, preserve_index=False)
                fields = [f.with_metadata({"unit": recording.units[f.name]})
                          if recording.units.get(f.name) else f for f in table.schema]
                meta = {"blockflow": json.dumps({k: v for k, v in recording.meta.items()
                                                 if k != "files"}, default=str)}
                schema = pa.schema(fields, metadata={**(table.schema.metadata or {}), **meta})
                pq.write_table(table.cast(schema), temporary)
        written.append(target)
    return written


def _float_text(value) -> str:
    """The shortest text that reads back as the same float: -0.0 and 1.0 stay floats (with
    `%.17g` they read back as the int 0 and 1)."""
    return repr(float(value))


def _sync_folder(path: str) -> None:
    """fsync the folder holding `path` (a rename is durable once its folder is)."""
    try:
        folder = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(folder)
    except OSError:                          # a file system that cannot: nothing more to do
        pass
    finally:
        os.close(folder)


def _since(ring, last) -> tuple[list, object]:
    """(the items of a ring (a deque with maxlen) after `last`, the newest item): all it
    holds when `last` is None or gone. Taken from one copy of the ring, so that an item a
    domain thread appends meanwhile is neither lost nor taken twice (the next call has it)."""
    items = list(ring)
    for i in range(len(items) - 1, -1, -1):
        if items[i] is last:
            return items[i + 1:], items[-1]
    return items, (items[-1] if items else last)


def _jsonable(value):
    """A param value for a JSON channel (numpy numbers and arrays as plain ones)."""
    return value.tolist() if hasattr(value, "tolist") else value
