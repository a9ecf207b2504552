"""Start-up cost of a graph: imports, then load + build, each in a fresh interpreter.

    python bench/startup.py [GRAPH] [--runs N]

Prints per run, in CPU seconds of the process, the import time (`blockflow.graph`, `blockflow.run`), the block library's
look-up, load (YAML, params, subsystems) and build (validation, instantiation, ordering), and
their medians. `python -X importtime` shows where the import time goes.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
t0 = time.process_time()
from blockflow.graph import build
from blockflow.load import load
import blockflow.run
t1 = time.process_time()
loaded = load(sys.argv[2])
t2 = time.process_time()
graph = build(loaded)
t3 = time.process_time()
print(json.dumps({"import": t1 - t0, "load": t2 - t1, "build": t3 - t2, "blocks": len(graph.blocks)}))
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("graph", nargs="?", default=str(ROOT / "graphs" / "sim.yaml"))
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    rows = []
    for _ in range(args.runs):
        out = subprocess.run([sys.executable, "-c", CHILD, str(ROOT), args.graph],
                             capture_output=True, text=True, check=True).stdout
        rows.append(json.loads(out))
    print(f"{args.graph}: {rows[0]['blocks']} blocks, {args.runs} fresh interpreters")
    print(f"{'':8}{'import s':>10}{'load s':>9}{'build s':>9}{'total s':>9}")
    for i, row in enumerate(rows):
        print(f"{i:<8}{row['import']:>10.3f}{row['load']:>9.3f}{row['build']:>9.3f}"
              f"{row['import'] + row['load'] + row['build']:>9.3f}")
    med = {k: statistics.median(r[k] for r in rows) for k in ("import", "load", "build")}
    print(f"{'median':<8}{med['import']:>10.3f}{med['load']:>9.3f}{med['build']:>9.3f}"
          f"{statistics.median(r['import'] + r['load'] + r['build'] for r in rows):>9.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
