"""A sweep's rows as a Parquet dataset: a folder of part files (`-o results.parquet/`).

Rows stream in as runs finish; every `flush_s` seconds (and at the end, or on Ctrl-C) the
rows so far become one part file, written under a hidden name and renamed into place: an
interrupt loses at most the last seconds, never a file. `pyarrow.parquet.read_table(folder)`
or `pandas.read_parquet(folder)` read the whole sweep (they skip the hidden names). Every
part has the sweep's one schema (`schema`), known before the first run: the key and the
varied values, status, message, timing, and the metrics (float64 or string).

Resume: `done(folder)` gives the keys of the runs already there (all but the `lost`); a
sweep writes only the others. A folder holding another sweep's columns, graph (its files'
texts: `graph_sha256`, GraphFiles.digest) or duration is refused.
"""

from __future__ import annotations

import glob
import json
import os
import time
import uuid

import pyarrow as pa
import pyarrow.parquet as pq

from ..atomic import replacing
from .task import LOST

COLUMNS = [("run", pa.string()), ("case", pa.string()), ("sample", pa.int64()),
           ("status", pa.string()), ("message", pa.string()), ("wall_s", pa.float64()),
           ("worker", pa.string()), ("graph", pa.string()), ("graph_sha256", pa.string()),
           ("duration_s", pa.float64())]
"""The columns before the varied values and the metrics."""


def schema(varied: dict[str, list], metrics: dict[str, type]) -> pa.Schema:
    """varied: path → every value it takes (float64 when all are numbers, else their JSON
    text); metrics: name → float or str."""
    fields = list(COLUMNS)
    taken = {name for name, _ in fields}
    for name, values in varied.items():
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        fields.append((name, pa.float64() if numeric else pa.string()))
    for name, kind in metrics.items():
        if name in taken or name in varied:
            raise ValueError(f"metric '{name}' has the name of a column")
        fields.append((name, pa.float64() if kind is float else pa.string()))
    return pa.schema(fields)


def cell(value, kind: pa.DataType):
    """A value as its column holds it."""
    if value is None:
        return None
    if kind == pa.string() and not isinstance(value, str):
        return json.dumps(value, sort_keys=True)
    return float(value) if kind == pa.float64() else value


class Parts:
    """Writes rows into `folder` as part files (see the module)."""

    def __init__(self, folder: str, schema: pa.Schema, flush_s: float = 2.0):
        if os.path.exists(folder) and not os.path.isdir(folder):
            raise ValueError(f"{folder}: a file, not a results folder (a sweep writes a "
                             f"folder of part files)")
        self.folder, self.schema, self.flush_s = folder, schema, flush_s
        self.rows: list[dict] = []
        self.written = 0
        self._last = time.monotonic()

    def add(self, row: dict) -> None:
        self.rows.append({f.name: cell(row.get(f.name), f.type) for f in self.schema})
        if time.monotonic() - self._last >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        self._last = time.monotonic()
        if not self.rows:
            return
        table = pa.Table.from_pylist(self.rows, schema=self.schema)
        if not os.path.isdir(self.folder):       # at the first row: none when none ran
            os.mkdir(self.folder)
        name = f"part-{time.time_ns()}-{uuid.uuid4().hex[:8]}.parquet"
        with replacing(os.path.join(self.folder, name)) as hidden:
            pq.write_table(table, hidden)
        self.written += len(self.rows)
        self.rows = []


def parts(folder: str) -> list[str]:
    return sorted(glob.glob(os.path.join(glob.escape(folder), "part-*.parquet")))


def read(folder: str) -> pa.Table:
    """Every row of a results folder (its part files; the newest row of a run wins)."""
    files = parts(folder)
    if not files:
        raise ValueError(f"{folder}: no results")
    table = pa.concat_tables([pq.read_table(f) for f in files])
    keys = table.column("run").to_pylist()
    last = {key: i for i, key in enumerate(keys)}
    return table.take(sorted(last.values())) if len(last) < len(keys) else table


def done(folder: str, schema: pa.Schema, graph: str, digest: str,
         duration: float) -> set[str]:
    """The keys of the runs `folder` already holds (not the lost ones); ValueError when it
    holds another sweep (other columns, another graph, graph text or duration)."""
    files = parts(folder) if os.path.isdir(folder) else []
    keys = set()
    for name in files:
        there = pq.read_schema(name)
        if not there.equals(schema):
            theirs, ours = set(there.names), set(schema.names)
            differ = sorted(theirs ^ ours) or [f.name for f in schema
                                               if there.field(f.name).type != f.type]
            raise ValueError(f"{folder} holds another sweep (columns differ: "
                             f"{', '.join(differ[:5])}); use another -o")
        table = pq.read_table(name, columns=["run", "status", "graph", "graph_sha256",
                                             "duration_s"])
        for key, status, their_graph, their_digest, their_duration in zip(
                *(c.to_pylist() for c in table.columns)):
            if (their_graph, their_duration) != (graph, duration):
                raise ValueError(f"{folder} holds a sweep of {their_graph} for "
                                 f"{their_duration:g} s, not of {graph} for {duration:g} s; "
                                 f"use another -o")
            if their_digest != digest:
                raise ValueError(f"{folder} holds a sweep of {graph} as its files read then "
                                 f"(sha256 {their_digest[:12]}), not as they read now "
                                 f"({digest[:12]}): the graph or a file it names has changed; "
                                 f"use another -o")
            if status != LOST:
                keys.add(key)
    return keys
