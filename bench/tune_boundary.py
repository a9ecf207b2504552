"""What the tune boundary (blockflow.tune: one call at the head of every domain's tick)
costs: graphs/sim.yaml for a few simulated seconds with and without it, interleaved.
Prints the control domain's run time per tick (p50, mean) of each."""

import statistics
import sys
from pathlib import Path

from blockflow.graph import build_file
from blockflow.run import Executor

GRAPH = str(Path(__file__).resolve().parents[1] / "graphs" / "sim.yaml")


def once(with_boundary: bool, seconds: float) -> tuple[float, float]:
    executor = Executor(build_file(GRAPH))
    if not with_boundary:
        for domain in executor.graph.domains.values():
            del domain.calls[0]                 # the tuner's boundary call
    result = executor.run(seconds)
    stats = executor.stats["control"]
    n = min(stats.ticks, stats.window)
    return result.stats["control"]["run_p50_us"], float(stats.run_ns[:n].mean() / 1e3)


def main(rounds: int = 4, seconds: float = 3.0) -> None:
    figures = {True: [], False: []}
    for _ in range(rounds):
        for with_boundary in (False, True):
            figures[with_boundary].append(once(with_boundary, seconds))
    for with_boundary, runs in figures.items():
        p50 = statistics.median(r[0] for r in runs)
        mean = statistics.median(r[1] for r in runs)
        label = "with the boundary   " if with_boundary else "without the boundary"
        print(f"{label}: control run p50 {p50:.1f} us, mean {mean:.1f} us "
              f"(median of {rounds} runs of {seconds:g} s)")


if __name__ == "__main__":
    main(*(float(a) if i else int(a) for i, a in enumerate(sys.argv[1:])))
