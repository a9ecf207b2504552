"""The main job as a user runs it: `blockflow run graphs/sim.yaml --duration 20`, the whole
process (start-up, run, exit), as 20 s simulated over the process's CPU time (user + sys,
its compile workers included), compiled (`--compile`, from a warm cache) and interpreted.

    python bench/whole_run.py [--rounds N] [--compare OTHER_TREE]

Each round runs both modes in this tree (and in OTHER_TREE, alternating which goes first:
the shared machine's noise falls on both). Prints each mode's median and its runs. Figures
only.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIMULATED = 20.0


def real_time_factor(tree: Path, compile: bool) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("PYTHONDONTWRITEBYTECODE", None)          # as an installed package: bytecode kept
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-m", "blockflow", "run", "graphs/sim.yaml", "--duration",
                    f"{SIMULATED:g}", *(["--compile"] if compile else [])], cwd=tree, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return SIMULATED / (after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--compare", metavar="OTHER_TREE", type=Path)
    args = parser.parse_args()
    trees = [ROOT] + ([args.compare.resolve()] if args.compare else [])
    for tree in trees:                                  # compiled code into the cache first
        real_time_factor(tree, True)
    figures: dict[tuple, list[float]] = {}
    for k in range(args.rounds):
        for tree in trees if k % 2 == 0 else trees[::-1]:
            for compile in (True, False):
                figures.setdefault((tree, compile), []).append(real_time_factor(tree, compile))
    for (tree, compile), runs in figures.items():
        print(f"{str(tree):<28} {'compiled   ' if compile else 'interpreted'}  "
              f"{statistics.median(runs):5.2f}x real time  "
              f"(runs: {', '.join(f'{r:.2f}' for r in runs)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
