"""Start-up cost of a graph: imports, then load + build, each in a fresh interpreter.

    python bench/startup.py [GRAPH] [--runs N] [--compare OTHER_CHECKOUT] [--compiled]

Prints the medians, in CPU seconds of a child process that starts as the `blockflow`
command does (`blockflow.command.prepare`: one BLAS thread), of the import time
(`blockflow.graph`, `.load`, `.run`), load (YAML, params, subsystems) and build (block
look-up, validation, instantiation, ordering), with the bytecode cached (as for an installed
package) and without (PYTHONDONTWRITEBYTECODE=1: every module compiled on each start, as
this machine's environment sets it). `python -X importtime` shows where imports go.
`--compiled` (numba installed) adds the rest of a cached start of `blockflow run --compile`:
numba's import and the compiled domains' machine code loaded from the cache (a first run
of each tree fills it).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, os, sys, time
sys.path.insert(0, sys.argv[1])
# as the blockflow command starts (one BLAS thread); an older tree's sets nothing (looked for
# in the tree: an import would find this checkout's, which pip's editable install points to)
if os.path.exists(os.path.join(sys.argv[1], "blockflow", "command.py")):
    from blockflow.command import prepare
    prepare()
t0 = time.process_time()
from blockflow.graph import build
from blockflow.load import load
import blockflow.run
t1 = time.process_time()
loaded = load(sys.argv[2])
t2 = time.process_time()
graph = build(loaded)
t3 = time.process_time()
times = {"import": t1 - t0, "load": t2 - t1, "build": t3 - t2}
if sys.argv[3] == "1":
    import numba
    t4 = time.process_time()
    from blockflow.compiler import compile_domains
    executor = blockflow.run.Executor(graph, compile=True)
    compile_domains(graph, [(d, list(d.calls)) for d in executor.compiles()])
    times.update(numba=t4 - t3, machine=time.process_time() - t4)
print(json.dumps(times))
"""

COLUMNS = ("import", "load", "build")
COMPILED = ("numba", "machine")


def run_once(root: str, graph: str, cached: bool, cache_dir: str, compiled: bool) -> dict:
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if cached:                      # bytecode cached, as for any installed package
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = cache_dir
    else:                           # every module compiled from source on each start
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    out = subprocess.run([sys.executable, "-c", CHILD, root, graph, "1" if compiled else "0"],
                         env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("graph", nargs="?", default="graphs/sim.yaml",
                        help="relative to each tree (default graphs/sim.yaml)")
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--compare", metavar="TREE", action="append", default=[],
                        help="another checkout to measure interleaved with this one")
    parser.add_argument("--compiled", action="store_true",
                        help="also numba's import and the compiled domains' cached machine code")
    args = parser.parse_args()
    trees = [str(ROOT), *args.compare]
    columns = COLUMNS + (COMPILED if args.compiled else ())
    rows: dict[tuple, list[dict]] = {}
    with tempfile.TemporaryDirectory() as cache_dir:
        for tree in trees:                 # warm the bytecode caches (and numba's)
            run_once(tree, str(Path(tree) / args.graph), True, cache_dir, args.compiled)
        for _ in range(args.runs):
            for cached in (True, False):
                for tree in trees:
                    rows.setdefault((tree, cached), []).append(run_once(
                        tree, str(Path(tree) / args.graph), cached, cache_dir, args.compiled))
    print(f"{args.graph}: {', '.join(columns)}; CPU s, median of {args.runs} fresh "
          f"interpreters each, interleaved")
    print(f"{'tree':<28}{'bytecode':>10}" + "".join(f"{c:>9}" for c in columns) + f"{'total':>9}")
    for (tree, cached), runs in rows.items():
        med = [statistics.median(r[c] for r in runs) for c in columns]
        total = statistics.median(sum(r[c] for c in columns) for r in runs)
        print(f"{tree[-28:]:<28}{'cached' if cached else 'none':>10}"
              + "".join(f"{m:>9.3f}" for m in med) + f"{total:>9.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
