"""Write tests/data/sim_reference.npz: every output of every block of graphs/sim.yaml.

Run once on the commit whose numbers are the reference (git log of this file says which):
    python tests/data/make_sim_reference.py
For each output signal it stores the SHA-256 of its whole history (values as float64 and
timestamps as int64, every tick of its domain: the bit-for-bit check) and its values at
every 50th tick (the 1e-12 check where an integrator's operation order changed).
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

DECIMATION = 50


def record_everything(graph_path: str, duration: float | None = None, overrides=None,
                      compile: bool | None = None):
    from blockflow.graph import build_file
    from blockflow.run import Executor

    graph = build_file(graph_path, overrides)
    if duration is None:
        duration = graph.loaded.spec.run.duration
    executor = Executor(graph, compile=compile)
    for block in graph.blocks.values():
        for signal in block.output_signals:
            executor.record(signal.name)
    return executor.run(duration, "sim")


def digest(result) -> dict[str, np.ndarray]:
    arrays = {}
    for name, rec in sorted(result.recorders.items()):
        values = np.ascontiguousarray(rec.values[:rec.count], dtype=np.float64)
        stamps = np.ascontiguousarray(rec.stamps[:rec.count], dtype=np.int64)
        arrays[f"{name}:sha256"] = np.array(hashlib.sha256(values.tobytes() + stamps.tobytes()).hexdigest())
        arrays[f"{name}:every{DECIMATION}"] = values[::DECIMATION]
    return arrays


if __name__ == "__main__":
    result = record_everything(str(ROOT / "graphs" / "sim.yaml"))
    assert result.error is None, result.error
    out = Path(__file__).with_name("sim_reference.npz")
    np.savez_compressed(out, **digest(result))
    print(f"wrote {out} ({out.stat().st_size} bytes, {len(result.recorders)} signals)")
