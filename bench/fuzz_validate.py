"""Fuzz `blockflow validate` with mutations of the project's own graph files.

    python bench/fuzz_validate.py [--cases 10000] [--seed 1] [--jobs 2] [--show 5]

Each case copies graphs/ and safety/ once per worker, mutates one file (delete, duplicate or
swap lines, re-indent a line, put an odd value in place of a scalar, insert YAML syntax),
validates the top graph that reads that file in the same process, and puts it back. It
prints the count per outcome: ok, clean error (every problem at FILE:LINE:COL of a file
that exists), error without location, traceback (any exception but ConfigError), hang (no
answer within --timeout s). Target: 0 tracebacks, 0 without location, 0 hangs.
tests/test_fuzz.py runs the same mutations (drawn by hypothesis) on the quicker graphs.
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing
import os
import random
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

TARGETS = {
    # the mutated file (relative to the copy) -> the top graph that reads it
    "graphs/example.yaml": "graphs/example.yaml",
    "graphs/drive.yaml": "graphs/drive.yaml",
    "graphs/avoid.yaml": "graphs/avoid.yaml",
    "graphs/avoid_point.yaml": "graphs/avoid_point.yaml",
    "graphs/worlds/fig66_box.yaml": "graphs/avoid_point.yaml",
    "graphs/sim.yaml": "graphs/sim.yaml",
    "graphs/omnimobot.yaml": "graphs/omnimobot.yaml",
    "graphs/control/control_system.yaml": "graphs/omnimobot.yaml",
    "graphs/control/robot_control.yaml": "graphs/omnimobot.yaml",
    "graphs/control/pendulum_control.yaml": "graphs/omnimobot.yaml",
    "graphs/control/avoidance.yaml": "graphs/omnimobot.yaml",
    "safety/levels.yaml": "graphs/omnimobot.yaml",
    "safety/sim.yaml": "graphs/sim.yaml",
    "graphs/worlds/sim_world.yaml": "graphs/sim.yaml",
}
QUICK = ("graphs/example.yaml", "graphs/drive.yaml", "graphs/avoid_point.yaml",
         "graphs/worlds/fig66_box.yaml")
"""The files tests/test_fuzz.py mutates (their graphs validate in a few ms)."""

ODD_VALUES = [
    ".nan", ".inf", "-.inf", "1e308", "1e309", "-1e300", "1e-320", "-1", "0", "-0.0",
    "99999999999999999999999", "0x7fffffffffffffff", "1_000", "0o17", "''", '""', "null", "~",
    "[]", "{}", "[1, 2, 3]", "{a: 1}", "true", "off", "abc", "!!float abc", "!!int 1.5",
    "!foo x", "!!python/object:os.system x", "!!binary aGk=", "2001-12-14", '"a\\x1b"',
    "*undefined", "&a [*a]", "1ms", "1kHz", "1 parsec", "-5ms", "0Hz", "1e9s", "10 min",
    "'${nothing}'", "'${}'", "'${a.b.c}'", "'${file_dir}/x.yaml'", "x.y", "in.u", "a.b.c",
    "'\u00e9\u4e2d'", "'\U0001f600'", "|\n  text", ">-\n  folded", "? complex", "- item",
]
SYNTAX = [":", ": ", "-", "- ", "[", "]", "{", "}", ",", "&x ", "*x", "!!", "!", "|", ">",
          "'", '"', "#", "\t", "? ", "---\n", "...\n", "<<: *x", "%YAML 1.1\n", "@", "`",
          "\\", "\x00", "\x1b", "\ufeff", "\u2028", "&a [*a]", "*a", "<<: 1", "\n  "]
_SCALAR = re.compile(r"(?<=[:\[,{] )[^\s,\[\]{}#:][^,\[\]{}#]*?(?=\s*(?:[,\]}]|#|$))")


def mutate(text: str, rnd: random.Random, count: int | None = None) -> str:
    """1 to 3 random mutations of a YAML text (`rnd`: a random.Random, or hypothesis's)."""
    lines = text.split("\n")
    for _ in range(count or rnd.randint(1, 3)):
        if not lines:
            lines = [""]
        i = rnd.randrange(len(lines))
        kind = rnd.choice(("delete", "duplicate", "swap", "indent", "scalar", "scalar",
                           "scalar", "syntax", "syntax"))
        line = lines[i]
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, line)
        elif kind == "swap":
            j = rnd.randrange(len(lines))
            lines[i], lines[j] = lines[j], line
        elif kind == "indent":
            lines[i] = ("  " + line) if rnd.random() < 0.5 else line[2:]
        elif kind == "scalar":
            spots = list(_SCALAR.finditer(line))
            if spots:
                spot = rnd.choice(spots)
                lines[i] = line[:spot.start()] + rnd.choice(ODD_VALUES) + line[spot.end():]
            else:
                lines[i] = line + " " + rnd.choice(ODD_VALUES)
        else:
            at = rnd.randint(0, len(line))
            lines[i] = line[:at] + rnd.choice(SYNTAX) + line[at:]
    return "\n".join(lines)


class Hang(BaseException):
    """The case took longer than its time limit (raised by SIGALRM)."""


def _alarm(signum, frame):
    raise Hang()


OUTCOMES = ("ok", "clean error", "error without location", "traceback", "hang")


def classify(top: Path, timeout: float = 10.0) -> tuple[str, str]:
    """Validate `top` as `blockflow validate` does: (outcome, detail)."""
    from blockflow.errors import ConfigError
    from blockflow.graph import build_file

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        build_file(str(top))
        return "ok", ""
    except ConfigError as error:
        for problem in error.problems:
            mark = problem.mark
            if mark.line < 1 or mark.col < 1 or not (mark.path == "--set" or
                                                     os.path.isfile(mark.path)):
                return "error without location", str(problem)
        return "clean error", str(error.problems[0])
    except Hang:
        return "hang", f"no answer within {timeout:g} s"
    except Exception:                       # noqa: BLE001 - what the fuzzing looks for
        return "traceback", traceback.format_exc()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def copy_tree(into: Path, warm: tuple[str, ...] = ()) -> Path:
    """graphs/ and safety/ copied into `into`; the graphs `warm` validated once, and every
    block module imported, so that no case pays for first imports (numba kernels …)."""
    from blockflow import registry
    from blockflow.graph import build_file

    for folder in ("graphs", "safety"):
        shutil.copytree(ROOT / folder, into / folder)
    registry.all_types()
    for name in warm:
        build_file(str(into / name))
    return into


_TREE: Path | None = None


def _worker_init(parent: str) -> None:
    global _TREE
    _TREE = copy_tree(Path(tempfile.mkdtemp(dir=parent)), tuple(set(TARGETS.values())))


def run_case(case: tuple[int, int, str]) -> tuple[str, str, str, float]:
    """(seed, index, file) -> (file, outcome, detail, seconds) in this worker's copy."""
    seed, index, name = case
    rnd = random.Random(f"{seed}:{index}")
    path = _TREE / name
    original = (ROOT / name).read_text(encoding="utf-8")
    mutated = mutate(original, rnd)
    path.write_text(mutated, encoding="utf-8", errors="surrogatepass")
    started = time.perf_counter()
    try:
        outcome, detail = classify(_TREE / TARGETS[name])
    finally:
        path.write_text(original, encoding="utf-8")
    if outcome not in ("ok", "clean error"):
        detail = f"{detail}\n--- mutated {name} (seed {seed}, case {index}) ---\n{mutated}"
    return name, outcome, detail, time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--show", type=int, default=3, help="print this many bad cases in full")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    files = sorted(TARGETS)
    cases = [(args.seed, i, files[i % len(files)]) for i in range(args.cases)]
    counts = collections.Counter()
    per_file = collections.defaultdict(collections.Counter)
    bad = []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="blockflow-fuzz-") as parent, \
            multiprocessing.Pool(args.jobs, initializer=_worker_init, initargs=(parent,)) as pool:
        for name, outcome, detail, _ in pool.imap_unordered(run_case, cases, chunksize=20):
            counts[outcome] += 1
            per_file[name][outcome] += 1
            if outcome not in ("ok", "clean error"):
                bad.append(detail)
    wall = time.perf_counter() - started
    print(f"{args.cases} mutations of {len(files)} files (seed {args.seed}) in {wall:.0f} s:")
    for outcome in OUTCOMES:
        print(f"  {outcome:<24}{counts[outcome]:>7}")
    print("per file (ok / clean error / other):")
    for name in files:
        c = per_file[name]
        print(f"  {name:<40}{c['ok']:>6}{c['clean error']:>7}"
              f"{sum(c.values()) - c['ok'] - c['clean error']:>6}")
    for detail in bad[:args.show]:
        print("\n" + detail[-4000:])
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
