"""Compiled domains against interpreted ones (issue 16), on this machine's python3.

    python bench/compiled.py [--rounds 3] [--skip-sim]

Prints, each figure the median over interleaved rounds (compiled, interpreted, compiled …):
- chain50 / chain1000 (a constant through N gains): µs per tick (`bench/tick.py`'s timer:
  the tick's calls), compiled and interpreted;
- graphs/sim.yaml: 20 s simulated over the CPU time (user + sys) of the whole
  `blockflow run graphs/sim.yaml --duration 20` process (start-up included), with
  `--compile` and without;
- the same run alone: 20 s simulated over the CPU time of `Executor.run` in a process that
  has built the graph and run it once for 50 ms before (imports, build, numba and the
  cache's machine code excluded), compiled and interpreted;
- the first compile of graphs/sim.yaml (an empty cache) and a cached start (import, build
  and the compiled domains loaded from the cache), each in a fresh process: wall seconds,
  and CPU seconds of the process and the compile workers it started; the domains that
  `blockflow run --compile` compiles (not the laser domain, which says `compile: false`).

The OmniMoBot's control tick compiled (without the plants): `bench/control_tick.py --compile`.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

SIM = str(ROOT / "graphs" / "sim.yaml")


def chain(n: int, folder: Path) -> Path:
    """A constant through n scalar gains (graphs/bench/chain50.yaml's shape)."""
    lines = ["blockflow: 1", f"name: chain{n}", "domains:", "  control: {period: 1ms}",
             "blocks:", "  source: {type: constant, params: {value: 1.0}}"]
    previous = "source"
    for i in range(1, n + 1):
        lines.append(f"  g{i}: {{type: gain, params: {{k: 1.0001}}, inputs: {{u: {previous}.y}}}}")
        previous = f"g{i}"
    path = folder / f"chain{n}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def tick_median(path: Path, compile: bool, ticks: int = 20_000) -> float:
    from blockflow.graph import build_file
    from blockflow.run import Executor
    graph = build_file(str(path))
    executor = Executor(graph, compile=compile)
    result = executor.run((ticks - 1) * 1e-3, "sim")
    assert result.error is None, result.error
    (stats,) = executor.stats.values()
    return float(np.median(stats.run_ns[:min(stats.ticks, stats.window)])) / 1e3


def process_cpu(args: list[str], env=None) -> float:
    """CPU seconds (user + sys) of a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


START = r"""
import sys
from blockflow.command import prepare
prepare()                                    # as the blockflow command starts
from blockflow.graph import build_file
from blockflow.run import Executor
from blockflow.compiler import compile_domains
graph = build_file(sys.argv[1])
executor = Executor(graph, compile=True)
compile_domains(graph, [(d, list(d.calls)) for d in executor.compiles()])
"""


RUN = r"""
import sys, time
from blockflow.command import prepare
prepare()                                    # as the blockflow command starts
from blockflow.graph import build_file
from blockflow.run import Executor
compile = sys.argv[2] == "1"
Executor(build_file(sys.argv[1]), compile=compile).run(0.05)     # numba, the cache, warm
executor = Executor(build_file(sys.argv[1]), compile=compile)
started = time.process_time()
executor.run(20.0)
print(time.process_time() - started)
"""


def run_alone(compile: bool) -> float:
    """20 s of graphs/sim.yaml over the CPU seconds of `Executor.run` alone."""
    done = subprocess.run([sys.executable, "-c", RUN, SIM, "1" if compile else "0"],
                          check=True, capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    return 20.0 / float(done.stdout.split()[-1])


def start_seconds(cache: str) -> tuple[float, float]:
    """(wall, CPU) seconds of a fresh process that imports, builds and compiles (or loads)
    the domains of graphs/sim.yaml that `--compile` compiles (CPU: its own and its compile
    workers')."""
    env = dict(os.environ, BLOCKFLOW_CACHE=cache, PYTHONPATH=str(ROOT))
    started = time.perf_counter()
    cpu = process_cpu([sys.executable, "-c", START, SIM], env)
    return time.perf_counter() - started, cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--skip-sim", action="store_true", help="only the chains")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp())
    chains = {n: chain(n, folder) for n in (50, 1000)}
    figures: dict[str, list[float]] = {}

    def add(name, value):
        figures.setdefault(name, []).append(value)

    for n, path in chains.items():
        tick_median(path, True, 100)                        # compile (or load) once
    for _ in range(args.rounds):
        for n, path in chains.items():
            for compile in (True, False):
                add(f"chain{n} µs/tick {'compiled' if compile else 'interpreted'}",
                    tick_median(path, compile, 20_000 if n == 50 else 3_000))
        if not args.skip_sim:
            run = [sys.executable, "-m", "blockflow", "run", SIM, "--duration", "20"]
            env = dict(os.environ, PYTHONPATH=str(ROOT))
            for compile in (True, False):
                cpu = process_cpu(run + (["--compile"] if compile else []), env)
                add(f"sim.yaml × real time (20 s / process CPU) "
                    f"{'compiled' if compile else 'interpreted'}", 20.0 / cpu)
            for compile in (True, False):
                add(f"sim.yaml × real time, the run alone (20 s / CPU of Executor.run) "
                    f"{'compiled' if compile else 'interpreted'}", run_alone(compile))
    if not args.skip_sim:
        with tempfile.TemporaryDirectory() as cache:
            wall, cpu = start_seconds(cache)
            add("sim.yaml first compile, wall s (empty cache, fresh process)", wall)
            add("sim.yaml first compile, CPU s (with its compile workers)", cpu)
            for _ in range(args.rounds):
                wall, cpu = start_seconds(cache)
                add("sim.yaml cached start, wall s (import + build + load)", wall)
                add("sim.yaml cached start, CPU s", cpu)
    width = max(len(name) for name in figures)
    for name, values in figures.items():
        print(f"{name:<{width}}  {statistics.median(values):10.3f}   "
              f"(runs: {', '.join(f'{v:.3f}' for v in values)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
