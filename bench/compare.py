"""chain50 (graphs/bench/chain50.yaml) through blockflow, a plain-Python loop, bdsim, pathsim.

    python bench/compare.py [--graph graphs/bench/chain50.yaml] [--rounds 7] [--ticks 20000]

The chain is read from the YAML file (a constant through a chain of gain blocks, 50 in
chain50) and built in each library with its own API:
- blockflow: the graph file itself, run by `Executor.run(seconds, "sim")`;
- hand loop: plain Python, the same arithmetic (`y[i+1] = k[i] * y[i]` per block and tick,
  outputs kept in a list as blockflow keeps them in its signals), no framework;
- bdsim (`pip install bdsim`): CONSTANT -> GAIN x 50 -> ZOH on a 1 ms clock (a stateless
  diagram is evaluated once per clock tick; the ZOH is the clocked block that gives the
  diagram its ticks), run with `BDSim.run(bd, T)`, no graphics, no progress, no watch;
- pathsim (`pip install pathsim`): Constant -> Amplifier x 50 with Connections, run with
  `Simulation.run(duration, adaptive=False)` at a fixed dt = 1 ms with the explicit Euler
  solver (no block has a state, so one evaluation of the algebraic chain per step).
Each library is measured with its own simulation loop over a number of steps at a fixed
step of the graph's period (1 ms); µs per tick = CPU time (user + sys of this process) of
that loop over the steps it ran (bdsim and pathsim count their own steps; blockflow's run
includes its start-up of the blocks and its per-tick statistics). Building the diagrams is
not timed. The contenders run interleaved: one run of each per round, the order rotating
from round to round; the median over the rounds is printed, with the ratio to the hand
loop. bdsim and pathsim are reported missing when not installed. Figures only; no
assertions on time. Each contender's last output is checked against the hand loop's.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import yaml  # noqa: E402

from blockflow.graph import build_file  # noqa: E402
from blockflow.run import Executor  # noqa: E402
from blockflow.units import parse_seconds  # noqa: E402


def read_chain(path: Path):
    """(value of the constant, [k of each gain in chain order], period [s]) of a graph that
    is one constant through a chain of scalar gains."""
    spec = yaml.safe_load(path.read_text())
    blocks = spec["blocks"]
    sources = [n for n, b in blocks.items() if b["type"] == "constant"]
    if len(sources) != 1 or any(b["type"] not in ("constant", "gain") for b in blocks.values()):
        raise SystemExit(f"{path}: not one constant through a chain of gains")
    fed_by = {b["inputs"]["u"].split(".")[0]: n for n, b in blocks.items() if b["type"] == "gain"}
    order, name = [], sources[0]
    while name in fed_by:
        name = fed_by[name]
        order.append(name)
    if len(order) != len(blocks) - 1:
        raise SystemExit(f"{path}: the gains do not form a single chain")
    (period,) = [d["period"] for d in spec["domains"].values()]
    return (float(blocks[sources[0]]["params"]["value"]),
            [float(blocks[n]["params"]["k"]) for n in order], parse_seconds(period), order[-1])


# ---- the contenders: each a builder returning run(ticks) -> (ticks run, last output) ---------
TICK_MEDIANS: list[float] = []     # blockflow's own per-tick figure (bench/tick.py's), µs


def blockflow_chain(path: Path, value, gains, period, last):
    graph = build_file(str(path))
    signal = graph.signal(f"{last}.y")

    def run(ticks):
        executor = Executor(graph)
        result = executor.run((ticks - 1) * period, "sim")      # ticks at 0, period, ...
        if result.error:
            raise RuntimeError(f"blockflow run failed: {result.error}")
        (stats,) = executor.stats.values()
        TICK_MEDIANS.append(statistics.median(stats.run_ns[:min(stats.ticks, stats.window)]) / 1e3)
        return stats.ticks, float(signal.value)
    return run


def hand_chain(path, value, gains, period, last):
    n = len(gains)
    ks = list(gains)
    ys = [0.0] * (n + 1)

    def run(ticks):
        for _ in range(ticks):
            ys[0] = value
            for i in range(n):
                ys[i + 1] = ks[i] * ys[i]
        return ticks, ys[n]
    return run


def bdsim_chain(path, value, gains, period, last):
    with contextlib.redirect_stdout(io.StringIO()):     # it lists toolboxes it did not find
        import bdsim
        sim = bdsim.BDSim(banner=False, sysargs=False, graphics=False, animation=False,
                          progress=False, quiet=True)
    bd = sim.blockdiagram()
    clock = bd.clock(period, "s")
    block = bd.CONSTANT(value)
    for k in gains:
        gain = bd.GAIN(k)
        bd.connect(block, gain)
        block = gain
    hold = bd.ZOH(clock)
    bd.connect(block, hold)
    with contextlib.redirect_stdout(io.StringIO()):
        bd.compile()
    out = sim.run(bd, T=2 * period, watch=[block])      # the value, checked once (not timed)
    last_value = float(out.y[-1, 0])

    def run(ticks):
        out = sim.run(bd, T=(ticks - 1) * period)            # evaluated at t = 0 and each tick
        return len(out.t), last_value
    return run


def pathsim_chain(path, value, gains, period, last):
    from pathsim import Connection, Simulation
    from pathsim.blocks import Amplifier, Constant
    from pathsim.solvers import EUF
    blocks = [Constant(value)] + [Amplifier(k) for k in gains]
    connections = [Connection(a, b) for a, b in zip(blocks, blocks[1:])]
    sim = Simulation(blocks, connections, dt=period, Solver=EUF, log=False)

    def run(ticks):
        stats = sim.run(duration=ticks * period, reset=True, adaptive=False)
        return stats["total_steps"], float(blocks[-1].outputs[0])
    return run


CONTENDERS = [  # name, builder, ticks per round as a fraction of --ticks, module needed
    ("blockflow", blockflow_chain, 1.0, None),
    ("hand loop", hand_chain, 1.0, None),
    ("bdsim", bdsim_chain, 0.025, "bdsim"),
    ("pathsim", pathsim_chain, 0.05, "pathsim"),
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graph", type=Path, default=ROOT / "graphs/bench/chain50.yaml")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--ticks", type=int, default=20000,
                        help="ticks per round for blockflow and the hand loop (bdsim: 1/40 "
                        "of it, pathsim: 1/20: they are ~100x slower)")
    args = parser.parse_args()
    value, gains, period, last = read_chain(args.graph)
    print(f"{args.graph.name}: a constant through {len(gains)} gains, period {period * 1e3:g} ms; "
          f"{args.rounds} rounds, interleaved; CPU time (user + sys) per tick")
    runs, missing = [], []
    for name, builder, share, module in CONTENDERS:
        try:
            run = builder(args.graph, value, gains, period, last)
        except ImportError as error:
            missing.append(f"{name} ({error}; pip install {module})")
            continue
        runs.append((name, run, max(10, int(args.ticks * share))))
    for name, run, ticks in runs:
        run(min(ticks, 100))                                 # warm up (imports, caches)
    samples = {name: [] for name, _, _ in runs}
    outputs = {}
    for r in range(args.rounds):
        order = runs[r % len(runs):] + runs[:r % len(runs)]
        for name, run, ticks in order:
            started = time.process_time()
            done, y = run(ticks)
            samples[name].append((time.process_time() - started) / done * 1e6)
            outputs[name] = y
    hand = statistics.median(samples["hand loop"])
    reference = outputs["hand loop"]
    print(f"{'':<11}{'ticks/round':>12}{'median µs':>11}{'min µs':>9}{'µs/block':>10}"
          f"{'× hand':>9}  last output")
    for name, _, ticks in runs:
        median = statistics.median(samples[name])
        same = "= hand" if outputs[name] == reference else f"differs by {outputs[name] - reference:.3g}"
        print(f"{name:<11}{ticks:>12}{median:>11.2f}{min(samples[name]):>9.2f}"
              f"{median / len(gains):>10.3f}{median / hand:>9.1f}  {outputs[name]!r} ({same})")
    if "blockflow" in samples:
        print(f"blockflow's tick alone (median of its own per-tick timer, as bench/tick.py "
              f"prints it; wall clock): {statistics.median(TICK_MEDIANS[-args.rounds:]):.2f} µs")
    for line in missing:
        print(f"missing: {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
