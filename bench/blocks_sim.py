"""Per-block cost of one tick of a graph's domain: each call in the domain's call list timed.

    python bench/blocks_sim.py [GRAPH] [--domain NAME] [--seconds S] [--repeat N]
                               [--set NAME=VALUE ...]

Runs the graph on the simulated clock with every call of the domain wrapped in a timer
and prints, per call (step, update, transition write), the median and mean cost in µs
over the run, its share of the domain's tick, and the sum. The timer's own overhead (a
call of an empty function, measured first) is subtracted. With --repeat the best (lowest
median) figure of each call over the runs is kept: the machine is shared and noisy.
Figures only, no asserts.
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


class Timed:
    """A call of the domain's list with its cost of every tick kept."""

    def __init__(self, call, capacity):
        self.call = call
        self.samples = np.zeros(capacity, dtype=np.int64)
        self.count = 0
        owner = getattr(call, "__self__", None) or getattr(call, "block", None)  # a kernel's
        self.label = f"{getattr(owner, 'name', type(owner).__name__)}.{call.__name__}" \
            if owner is not None else getattr(call, "__name__", type(call).__name__)
        self.kind = type(owner).__name__ if owner is not None else ""

    def __call__(self, t, _perf=time.perf_counter_ns):
        start = _perf()
        self.call(t)
        end = _perf()
        if self.count < len(self.samples):
            self.samples[self.count] = end - start
            self.count += 1


def _overhead_ns(n=20_000) -> float:
    probe = Timed(lambda t: None, n)
    for t in range(n):
        probe(t)
    return float(np.median(probe.samples))


def run_once(path, overrides, domain_name, seconds):
    graph = build_file(path, overrides)
    domain = graph.domains[domain_name]
    fastest = min(d.period for d in graph.domains.values())
    duration = seconds or 20_000 * fastest
    capacity = int(duration / domain.period) + 2
    timed = [Timed(call, capacity) for call in domain.calls]
    domain.calls[:] = timed
    executor = Executor(graph)
    started = time.perf_counter()
    result = executor.run(duration, "sim")
    wall = time.perf_counter() - started
    if result.error:
        raise SystemExit(f"run failed in block {result.failed_block}: {result.error}")
    stats = executor.stats[domain_name]
    tick = float(np.median(stats.run_ns[:min(stats.ticks, stats.window)]))
    return timed, tick, duration, wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("graph", nargs="?", default="graphs/sim.yaml")
    parser.add_argument("--domain", default=None, help="default: the fastest domain")
    parser.add_argument("--seconds", type=float, default=None,
                        help="simulated time (default: 20,000 ticks of the fastest domain)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args()
    overrides = dict(pair.split("=", 1) for pair in args.set)
    domain_name = args.domain
    if domain_name is None:
        graph = build_file(args.graph, overrides)
        domain_name = min(graph.domains.values(), key=lambda d: d.period_ns).name
    overhead = _overhead_ns()
    best: dict[str, tuple[float, float, str]] = {}
    order: list[str] = []
    best_tick = None
    for _ in range(args.repeat):
        timed, tick, duration, wall = run_once(args.graph, overrides, domain_name, args.seconds)
        best_tick = tick if best_tick is None else min(best_tick, tick)
        for i, call in enumerate(timed):
            key = f"{i:02d} {call.label}"
            samples = call.samples[:call.count]
            median = max(float(np.median(samples)) - overhead, 0.0) / 1e3
            mean = max(float(np.mean(samples)) - overhead, 0.0) / 1e3
            if key not in best:
                order.append(key)
            if key not in best or median < best[key][0]:
                best[key] = (median, mean, call.kind)
    total = sum(m for m, _, _ in best.values())
    print(f"{args.graph}, domain '{domain_name}': {len(order)} calls, {duration:g} s simulated, "
          f"best of {args.repeat}; timer overhead {overhead:.0f} ns subtracted")
    print(f"{'call':<52}{'type':<20}{'median µs':>10}{'mean µs':>9}{'share':>7}")
    for key in sorted(order, key=lambda k: -best[k][0]):
        median, mean, kind = best[key]
        print(f"{key[3:]:<52}{kind:<20}{median:>10.2f}{mean:>9.2f}{100 * median / total:>6.1f}%")
    print(f"{'sum of the calls medians':<72}{total:>10.2f}")
    print(f"{'median tick (timed run, incl. timers)':<72}{best_tick / 1e3:>10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
