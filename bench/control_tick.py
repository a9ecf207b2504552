"""The OmniMoBot's control tick: graphs/sim.yaml at 400 Hz, its control blocks timed one by one.

    python bench/control_tick.py [--seconds S] [--repeat N] [--tree PATH]
    python bench/control_tick.py --compare OTHER_TREE [--rounds N]

The control domain of graphs/sim.yaml holds the control system and the simulated world. The
control tick is what the robot itself would run: every call of the domain except those of
the world's blocks (`WORLD`: the robot plant, the rod, the Hall board and its rotation with
the robot, the scenario figures, the clearance, the operator panel, the watchdog relay, the
transition that hands the true pose to the emulated laser). Printed: each control call's
median µs (every call timed alone, bench/blocks_sim.py's timer, its own overhead subtracted)
and the control tick: in a second run only each unbroken run of control calls is timed (so
the timers' cost, which in the middle of a tick is more than their measured overhead, is
paid a few times instead of once per call), their sum per tick, median over the ticks.

--tree runs another checkout's blockflow (e.g. `git archive main | tar -x -C /tmp/main`);
--compare runs this tree and OTHER_TREE alternately (--rounds each, fresh processes, so the
shared machine's noise falls on both) and prints both medians side by side. Figures only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]

WORLD = ("plant", "rod", "board", "rod_on_board", "scenario", "clearance", "buttons", "relay",
         "laser_pose")
"""Top-level blocks of graphs/sim.yaml that stand for the world, not the robot's control."""


class Segment:
    """An unbroken run of calls of the domain's list, timed as one per tick."""

    def __init__(self, calls, capacity):
        self.calls = calls
        self.samples = [0] * capacity
        self.count = 0

    def __call__(self, t, _perf=time.perf_counter_ns):
        start = _perf()
        for call in self.calls:
            call(t)
        end = _perf()
        if self.count < len(self.samples):
            self.samples[self.count] = end - start
            self.count += 1


def label(call) -> str:
    owner = getattr(call, "__self__", None)
    if owner is None:                       # a framework call (stamps, recorder): no block
        return getattr(call, "__name__", type(call).__name__)
    return f"{getattr(owner, 'name', type(owner).__name__)}.{call.__name__}"


def segmented_run(path: str, seconds: float, compile: bool = False):
    """The domain's control calls timed in unbroken runs: per-tick sums of control, world [ns].
    `compile`: the domain compiled with the world's blocks left to Python (so that its
    segments hold control blocks only)."""
    import numpy as np

    from blockflow.graph import build_file
    from blockflow.run import Executor
    graph = build_file(path, {"rate": "400Hz"})
    domain = graph.domains["control"]
    capacity = int(seconds / domain.period) + 2
    executor = Executor(graph)
    own = list(domain.calls)
    if compile:
        from blockflow.compiler import compile_calls
        for name, block in graph.blocks.items():
            if name.split(".")[0] in WORLD:
                block.kernels = {}
        compiled = compile_calls(graph, domain, own)
        own = compiled.calls
        print(compiled.report(), file=sys.stderr)
    calls, segments = [], {"control": [], "world": []}
    for call in own:
        part = "world" if label(call).split(".")[0] in WORLD else "control"
        if not calls or calls[-1][0] != part:
            calls.append((part, []))
        calls[-1][1].append(call)
    domain.calls[:] = []
    for part, run in calls:
        segment = Segment(run, capacity)
        segments[part].append(segment)
        domain.calls.append(segment)
    result = executor.run(seconds, "sim")
    if result.error:
        raise SystemExit(f"run failed in block {result.failed_block}: {result.error}")
    count = min(s.count for part in segments.values() for s in part)
    return {part: np.sum([np.asarray(s.samples[:count]) for s in segs], axis=0)
            for part, segs in segments.items()}, {p: len(s) for p, s in segments.items()}


def measure(tree: Path, seconds: float, repeat: int) -> dict:
    """Per-call medians [µs] (best of `repeat` runs) and the control and world tick sums."""
    sys.path.insert(0, str(tree))
    import numpy as np

    import blockflow.graph  # noqa: F401  (from `tree`, before blocks_sim puts ROOT first)
    sys.path.insert(0, str(HERE.parent))
    from blocks_sim import _overhead_ns, run_once

    overhead = _overhead_ns()
    best: dict[str, float] = {}
    ticks = {"control": [], "world": []}
    path = str(tree / "graphs" / "sim.yaml")
    for _ in range(repeat):
        timed, _, _, _ = run_once(path, {"rate": "400Hz"}, "control", seconds)
        for i, call in enumerate(timed):
            key = f"{i:02d} {call.label}"
            median = max(float(np.median(call.samples[:call.count])) - overhead, 0.0) / 1e3
            best[key] = min(best.get(key, median), median)
        sums, segments = segmented_run(path, seconds)
        for part in ticks:
            ticks[part].append((float(np.median(sums[part])) - overhead * segments[part]) / 1e3)
    return {"calls": best, "control_tick": min(ticks["control"]),
            "world_tick": min(ticks["world"])}


def is_world(key: str) -> bool:
    return key[3:].split(".")[0] in WORLD


def print_one(figures: dict) -> None:
    calls = figures["calls"]
    control = {k: v for k, v in calls.items() if not is_world(k)}
    print(f"{'control call':<52}{'median µs':>10}")
    for key in sorted(control, key=lambda k: -control[k]):
        print(f"{key[3:]:<52}{control[key]:>10.2f}")
    print(f"{'sum of the control calls medians':<52}{sum(control.values()):>10.2f}")
    print(f"{'control tick (its runs of calls timed, summed)':<52}{figures['control_tick']:>10.2f}")
    print(f"{'world tick (the plants and figures, not counted)':<52}"
          f"{figures['world_tick']:>10.2f}")


def compare(other: Path, rounds: int, seconds: float) -> None:
    import numpy as np
    trees = {"this": ROOT, "other": other}
    runs: dict[str, list[dict]] = {name: [] for name in trees}
    for _ in range(rounds):
        for name, tree in trees.items():
            out = subprocess.run([sys.executable, str(HERE), "--tree", str(tree), "--json",
                                  "--repeat", "1", "--seconds", str(seconds)],
                                 check=True, capture_output=True, text=True,
                                 env={**os.environ, "PYTHONPATH": str(tree)}).stdout
            runs[name].append(json.loads(out))

    def median(name, get):
        return float(np.median([get(r) for r in runs[name]]))

    keys = [k for k in runs["this"][0]["calls"] if not is_world(k)]
    print(f"control tick of graphs/sim.yaml at 400 Hz, {seconds:g} s simulated, {rounds} "
          f"interleaved rounds, medians of the rounds [µs]")
    print(f"{'control call':<52}{'other':>9}{'this':>9}")
    for key in sorted(keys, key=lambda k: -median("other", lambda r: r["calls"].get(k, 0.0))):
        a = median("other", lambda r: r["calls"].get(key, 0.0))
        b = median("this", lambda r: r["calls"].get(key, 0.0))
        print(f"{key[3:]:<52}{a:>9.2f}{b:>9.2f}")
    for label, field in (("control tick", "control_tick"), ("world tick (not counted)",
                                                             "world_tick")):
        a, b = median("other", lambda r: r[field]), median("this", lambda r: r[field])
        print(f"{label:<52}{a:>9.2f}{b:>9.2f}   this/other {b / a:.2f}")
    print(f"other: {other}\nthis:  {ROOT}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated time per run")
    parser.add_argument("--repeat", type=int, default=3, help="runs; each call's best median")
    parser.add_argument("--tree", type=Path, default=ROOT, help="the checkout to measure")
    parser.add_argument("--compare", type=Path, default=None, metavar="OTHER_TREE")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--compile", action="store_true", help="the control tick with the "
                        "domain compiled (the world's blocks in Python): its runs of calls "
                        "timed, summed, interleaved with the interpreted one")
    args = parser.parse_args()
    if args.compile:
        import numpy as np
        path = str(args.tree.resolve() / "graphs" / "sim.yaml")
        ticks = {True: [], False: []}
        for _ in range(args.repeat):
            for compile in (True, False):
                sums, counts = segmented_run(path, args.seconds, compile)
                ticks[compile].append(float(np.median(sums["control"])) / 1e3)
        print(f"graphs/sim.yaml at 400 Hz, {args.seconds:g} s simulated, {args.repeat} "
              f"interleaved rounds: the control tick (its runs of calls, summed; median µs)")
        for compile in (True, False):
            print(f"  {'compiled' if compile else 'interpreted':<12} {min(ticks[compile]):8.2f}"
                  f"   (runs: {', '.join(f'{v:.2f}' for v in ticks[compile])})")
        return 0
    if args.compare is not None:
        compare(args.compare.resolve(), args.rounds, args.seconds)
        return 0
    figures = measure(args.tree.resolve(), args.seconds, args.repeat)
    if args.json:
        print(json.dumps(figures))
    else:
        print(f"graphs/sim.yaml at 400 Hz, {args.seconds:g} s simulated, best of {args.repeat}")
        print_one(figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
