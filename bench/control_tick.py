"""The OmniMoBot's control tick: graphs/sim.yaml at 400 Hz, its control blocks timed one by one.

    python bench/control_tick.py [--seconds S] [--repeat N] [--tree PATH]
    python bench/control_tick.py --compare OTHER_TREE [--rounds N]

The control domain of graphs/sim.yaml holds the control system and the simulated world. The
control tick is what the robot itself would run: every call of the domain except those of
the world's blocks (`WORLD`: the robot plant, the rod, the Hall board and its rotation with
the robot, the scenario figures, the clearance, the operator panel, the watchdog relay, the
transition that hands the true pose to the emulated laser). Each call is timed per tick
(bench/blocks_sim.py's timer, its own overhead subtracted); printed: each control call's
median µs, the median over the ticks of their sum (the control tick), and the world's.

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
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]

WORLD = ("plant", "rod", "board", "rod_on_board", "scenario", "clearance", "buttons", "relay",
         "laser_pose")
"""Top-level blocks of graphs/sim.yaml that stand for the world, not the robot's control."""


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
    for _ in range(repeat):
        timed, _, _, _ = run_once(str(tree / "graphs" / "sim.yaml"), {"rate": "400Hz"},
                                  "control", seconds)
        count = min(call.count for call in timed)
        sums = {"control": np.zeros(count), "world": np.zeros(count)}
        for i, call in enumerate(timed):
            samples = call.samples[:count] - overhead
            part = "world" if call.label.split(".")[0] in WORLD else "control"
            sums[part] += samples
            key = f"{i:02d} {call.label}"
            median = max(float(np.median(samples)), 0.0) / 1e3
            best[key] = min(best.get(key, median), median)
        for part in ticks:
            ticks[part].append(float(np.median(sums[part])) / 1e3)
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
    print(f"{'control tick (median of the per-tick sums)':<52}{figures['control_tick']:>10.2f}")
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
    args = parser.parse_args()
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
