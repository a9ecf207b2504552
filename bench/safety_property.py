"""Property benchmark of the safety system (issue 10): random event sequences from every
source (inputs, e-stop, checks, timeouts, script/socket/keyboard events, operator commands,
faults of every cause, overruns, missed ticks, block exceptions, stalls) against
safety/levels.yaml on the stub graph (tests/safety/graphs/stub.yaml), and the violations of:
no duty > 0 in a level that forbids it; e-stop open => a level without it and duty 0 in that
tick, the watchdog stopped from the next; at most one level change per tick; guards hold.
See tests/safety/property_runner.py.

    python bench/safety_property.py [--sequences 100000] [--steps 12] [--seed 1]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "safety")]

from property_runner import PROPERTIES, Runner  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequences", type=int, default=100_000)
    parser.add_argument("--steps", type=int, default=12, help="random steps per sequence")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    runner = Runner(seed=args.seed)
    started = time.perf_counter()
    chunk = max(1, args.sequences // 10)
    done = 0
    while done < args.sequences:
        n = min(chunk, args.sequences - done)
        runner.run(n, args.steps)
        done += n
        print(f"  {done:,} sequences, {runner.ticks:,} ticks, "
              f"{time.perf_counter() - started:.0f} s", flush=True)
    print(f"safety/levels.yaml on tests/safety/graphs/stub.yaml, seed {args.seed}, "
          f"{args.steps} steps per sequence, {time.perf_counter() - started:.0f} s")
    print(runner.report())
    return 0 if not any(runner.violations[p] for p in PROPERTIES) else 1


if __name__ == "__main__":
    sys.exit(main())
