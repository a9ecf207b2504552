"""The main job as a user runs it: `blockflow run graphs/sim.yaml --duration 20`, the whole
process (start-up, run, exit), as 20 s simulated over the process's CPU time (user + sys,
its compile workers included), compiled (`--compile`, from a warm cache) and interpreted;
beside it the run's own real-time factor, as its summary gives it: 20 s over the wall time
of its ticks (the process's start-up and the run's set-up, its compiled domains loaded and
its blocks started, not counted: `setup_time_s`).

    python bench/whole_run.py [--rounds N] [--compare OTHER_TREE]

Each round runs both modes in this tree (and in OTHER_TREE, alternating which goes first:
the shared machine's noise falls on both). Prints each mode's median and its runs. Figures
only.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIMULATED = 20.0


def real_time_factor(tree: Path, compile: bool) -> tuple[float, float]:
    """(20 s over the whole process's CPU time, 20 s over the wall time of the run's ticks)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("PYTHONDONTWRITEBYTECODE", None)          # as an installed package: bytecode kept
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run([sys.executable, "-m", "blockflow", "run", "graphs/sim.yaml",
                           "--duration", f"{SIMULATED:g}", "--summary", "json",
                           *(["--compile"] if compile else [])], cwd=tree, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                          check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    summary = json.loads(done.stdout)
    ticking = summary["wall_time_s"] - summary.get("setup_time_s", 0.0)   # (an older tree: 0)
    return (SIMULATED / (after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime),
            SIMULATED / ticking)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--compare", metavar="OTHER_TREE", type=Path)
    args = parser.parse_args()
    trees = [ROOT] + ([args.compare.resolve()] if args.compare else [])
    for tree in trees:                                  # compiled code into the cache first
        real_time_factor(tree, True)
    figures: dict[tuple, list[tuple[float, float]]] = {}
    for k in range(args.rounds):
        for tree in trees if k % 2 == 0 else trees[::-1]:
            for compile in (True, False):
                figures.setdefault((tree, compile), []).append(real_time_factor(tree, compile))
    print(f"{'tree':<28} {'mode':<11}  {'whole process (CPU)':>19}   {'its ticks (wall)':>16}")
    for (tree, compile), runs in figures.items():
        process, ticks = ([r[i] for r in runs] for i in (0, 1))
        print(f"{str(tree)[-28:]:<28} {'compiled' if compile else 'interpreted':<11}  "
              f"{statistics.median(process):8.2f}x real time   {statistics.median(ticks):6.2f}x"
              f"   (runs: {', '.join(f'{a:.2f}/{b:.2f}' for a, b in zip(process, ticks))})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
