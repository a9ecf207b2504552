"""Validate a large graph: 20,000 blocks (~1.2 MB of YAML), as `blockflow validate` does.

    python bench/big_graph.py [--blocks N] [--keep FILE]

Writes the graph (a constant, then a chain of gains and sums, one domain), then runs
`blockflow validate` on it in a fresh interpreter and prints the file size, the wall and CPU
time of the validation (imports excluded) and the peak resident memory of that process. Target for
20,000 blocks: <= 3 s and <= 150 MB.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import contextlib, io, json, resource, sys, time
sys.path.insert(0, sys.argv[1])
import blockflow.cli, blockflow.graph, blockflow.run
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
out = io.StringIO()
t0, c0 = time.perf_counter(), time.process_time()
with contextlib.redirect_stdout(out):
    status = blockflow.cli.main(["validate", sys.argv[2]])
t1, c1 = time.perf_counter(), time.process_time()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"wall": t1 - t0, "cpu": c1 - c0, "peak_mb": peak / 1024,
                  "import_mb": before / 1024, "status": status, "line": out.getvalue().strip()}))
"""


def write_graph(path: Path, blocks: int) -> None:
    lines = ["blockflow: 1", "name: big", "params:", "  k: 0.999", "domains:",
             "  control: {period: 1ms}", "blocks:",
             "  b0: {type: constant, params: {value: 1.0}}"]
    for i in range(1, blocks):
        if i % 2:
            lines.append(f"  b{i}: {{type: gain, params: {{k: 0.999}}, inputs: {{u: b{i - 1}.y}}}}")
        else:
            lines.append(f"  b{i}: {{type: sum, params: {{signs: '+-'}}, "
                         f"inputs: {{u0: b{i - 1}.y, u1: b0.y}}}}")
    path.write_text("\n".join(lines) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, default=20_000)
    parser.add_argument("--keep", metavar="FILE", help="write the graph here and keep it")
    parser.add_argument("--root", default=str(ROOT), help="the checkout to measure")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.keep) if args.keep else Path(tmp) / "big.yaml"
        write_graph(path, args.blocks)
        size = path.stat().st_size
        out = subprocess.run([sys.executable, "-c", CHILD, args.root, str(path)],
                             capture_output=True, text=True, env={**os.environ, "PYTHONPATH": args.root})
        if out.returncode:
            print(out.stderr[-3000:], file=sys.stderr)
            return 1
        figures = json.loads(out.stdout.strip().splitlines()[-1])
    if figures["status"] != 0:
        print(f"validate failed: {figures['line']}", file=sys.stderr)
        return 1
    print(f"{figures['line']}: {size / 1e6:.2f} MB of YAML ({args.root})")
    print(f"validate: {figures['wall']:.2f} s wall, {figures['cpu']:.2f} s CPU "
          f"(target <= 3 s)")
    print(f"peak memory: {figures['peak_mb']:.0f} MB (after imports: {figures['import_mb']:.0f} MB; "
          f"target <= 150 MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
