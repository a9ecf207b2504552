"""Cost of one tick per domain of a graph, on the simulated clock.

    python bench/tick.py GRAPH [--seconds S] [--set NAME=VALUE ...]

Prints, per domain, the median and p99 cost of one tick in µs and the ticks per second,
and the whole run's speed-up over real time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from blockflow.graph import build_file  # noqa: E402
from blockflow.run import Executor  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("graph")
    parser.add_argument("--seconds", type=float, default=None,
                        help="simulated time (default: 20,000 ticks of the fastest domain)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--repeat", type=int, default=3, help="runs; the best median is kept")
    parser.add_argument("--compile", action="store_true", help="every domain compiled")
    args = parser.parse_args()
    overrides = dict(pair.split("=", 1) for pair in args.set)
    best = None
    for _ in range(args.repeat):
        graph = build_file(args.graph, overrides)
        fastest = min(d.period for d in graph.domains.values())
        seconds = args.seconds or 20_000 * fastest
        executor = Executor(graph, compile=True if args.compile else None)
        started = time.perf_counter()
        result = executor.run(seconds, "sim")
        wall = time.perf_counter() - started
        if result.error:
            print(f"run failed in block {result.failed_block}: {result.error}", file=sys.stderr)
            return 1
        medians = {n: s.run_ns[:min(s.ticks, s.window)] for n, s in executor.stats.items()}
        if best is None or sum(np.median(v) for v in medians.values()) < best[0]:
            best = (sum(np.median(v) for v in medians.values()), medians, seconds, wall, graph)
    _, samples, seconds, wall, graph = best
    print(f"{args.graph}: {len(graph.blocks)} blocks, {seconds:g} s simulated")
    print(f"{'domain':<12}{'blocks':>7}{'ticks':>9}{'median µs':>11}{'p99 µs':>9}{'µs/block':>10}"
          f"{'ticks/s':>11}")
    for name, run_ns in samples.items():
        blocks = len(graph.domains[name].order)
        median, p99 = np.median(run_ns) / 1e3, np.percentile(run_ns, 99) / 1e3
        print(f"{name:<12}{blocks:>7}{len(run_ns):>9}{median:>11.2f}{p99:>9.2f}"
              f"{median / max(blocks, 1):>10.3f}{1e6 / median:>11.0f}")
    for compiled in executor.compiled.values():
        print(compiled.report())
    print(f"whole run: {wall:.3f} s wall for {seconds:g} s simulated = {seconds / wall:.1f}x real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
