"""chain50 (graphs/bench/chain50.yaml) through blockflow, a plain-Python loop, bdsim, pathsim.

    python bench/compare.py [--graph graphs/bench/chain50.yaml] [--rounds 5] [--steps 3000]

The chain is read from the YAML file (a constant through a chain of gain blocks, 50 in
chain50) and built in each library with its own API:
- blockflow: the graph file itself, run by `Executor.run(seconds, "sim")`;
- hand loop: plain Python, the same arithmetic (`y[i+1] = k[i] * y[i]` per block and step,
  the outputs kept in a list as blockflow keeps them in its signals), no framework;
- bdsim (`pip install bdsim`): CONSTANT -> GAIN x 50 -> ZOH on a clock of the graph's
  period (a diagram without continuous states is evaluated once per clock tick; the ZOH is
  the clocked block that gives it its ticks), run by `BDSim.run(bd, T)`, no graphics, no
  progress bar, nothing watched;
- pathsim (`pip install pathsim`): Constant -> Amplifier x 50 joined by Connections, run by
  `Simulation.run(duration, adaptive=False)` at the fixed dt of the graph's period with the
  explicit Euler solver (no block has a state: one evaluation of the chain per step).

Each library runs its own simulation loop, for the same number of steps (--steps) at the
same fixed step (the graph's period, 1 ms), and counts its own steps (blockflow: its ticks
at 0, dt, ...; bdsim: its evaluations; pathsim: its steps). Figures are CPU time (user +
sys) of the run, from the process that ran it: each contender runs in its own process
(started once, only its own library imported, so that e.g. blockflow's gc.collect per run
does not scan bdsim's matplotlib). A round asks each contender for a run of 10 steps and
a run of --steps steps, the contenders in an order rotating from round to round (runs
interleaved, never two at once). Printed per contender: µs per step beyond what the
10-step run costs (median and min over the rounds; this is what the ratio "× hand" is
taken of), the long run's CPU time over its steps (start-up included), and what a run costs
besides its steps. Building the diagrams is not timed. bdsim and pathsim are reported
missing when they are not installed. Figures only; no assertions on time. Each
contender's last output is compared with the hand loop's.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import multiprocessing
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


CONTENDERS = {"blockflow": (blockflow_chain, None), "hand loop": (hand_chain, None),
              "bdsim": (bdsim_chain, "bdsim"), "pathsim": (pathsim_chain, "pathsim")}
SHORT = 10      # steps of the short run that measures what a run costs besides its steps


def worker(connection, name: str, graph: Path) -> None:
    """One contender in its own process (only its own library loaded: blockflow's gc.collect
    per run scans this process's heap, not bdsim's matplotlib): runs of the steps asked for,
    answered with (CPU seconds, steps run, last output, blockflow's tick median)."""
    builder, module = CONTENDERS[name]
    try:
        run = builder(graph, *read_chain(graph))
    except ImportError as error:
        connection.send(f"{error}; pip install {module}")
        return
    run(100)                                                # warm up (lazy imports, caches)
    connection.send(None)
    while (steps := connection.recv()) is not None:
        started = time.process_time()
        done, y = run(steps)
        connection.send((time.process_time() - started, done, y,
                         TICK_MEDIANS[-1] if TICK_MEDIANS else None))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graph", type=Path, default=ROOT / "graphs/bench/chain50.yaml")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=3000, help="steps of each run, the same "
                        "for every contender (bdsim and pathsim take ~0.5 ms a step)")
    args = parser.parse_args()
    _, gains, period, _ = read_chain(args.graph)
    print(f"{args.graph.name}: a constant through {len(gains)} gains, step {period * 1e3:g} ms; "
          f"runs of {args.steps} and {SHORT} steps, {args.rounds} rounds interleaved, each "
          f"contender in its own process; CPU time (user + sys)")
    context = multiprocessing.get_context("spawn")
    workers, missing = [], []
    for name in CONTENDERS:
        mine, theirs = context.Pipe()
        process = context.Process(target=worker, args=(theirs, name, args.graph), daemon=True)
        process.start()
        answer = mine.recv()
        if answer is None:
            workers.append((name, mine, process))
        else:
            missing.append(f"{name} ({answer})")
            process.join()
    whole = {name: [] for name, _, _ in workers}     # µs per step of the long run, all included
    start = {name: [] for name, _, _ in workers}     # ms per run besides its steps
    per_step = {name: [] for name, _, _ in workers}  # µs per step beyond the short run
    outputs, tick_medians = {}, []
    for r in range(args.rounds):
        for name, connection, _ in workers[r % len(workers):] + workers[:r % len(workers)]:
            connection.send(SHORT)
            short_cpu, short, _, _ = connection.recv()
            connection.send(args.steps)
            cpu, steps, outputs[name], tick = connection.recv()
            marginal = (cpu - short_cpu) / (steps - short)
            per_step[name].append(marginal * 1e6)
            whole[name].append(cpu / steps * 1e6)
            start[name].append((short_cpu - short * marginal) * 1e3)
            if tick is not None:
                tick_medians.append(tick)
    for _, connection, process in workers:
        connection.send(None)
        process.join()
    hand = statistics.median(per_step["hand loop"])
    reference = outputs["hand loop"]
    print(f"{'':<11}{'µs/step':>9}{'min':>8}{'µs/block':>10}{'× hand':>9}{'run µs/step':>13}"
          f"{'+ ms/run':>10}  last output")
    for name, _, _ in workers:
        median = statistics.median(per_step[name])
        same = ("= hand" if outputs[name] == reference else
                f"differs by {outputs[name] - reference:.3g}")
        print(f"{name:<11}{median:>9.2f}{min(per_step[name]):>8.2f}{median / len(gains):>10.3f}"
              f"{median / hand:>9.1f}{statistics.median(whole[name]):>13.2f}"
              f"{statistics.median(start[name]):>10.2f}  {outputs[name]!r} ({same})")
    print(f"µs/step: a step's cost beyond what a run of {SHORT} steps costs (median, min over "
          f"rounds); run µs/step: a whole run of {args.steps} steps over its steps; + ms/run: "
          "what a run costs besides its steps (set-up, gc, results)")
    if tick_medians:
        print(f"blockflow's own per-tick timer (the tick's calls, as bench/tick.py prints it; "
              f"wall clock): median {statistics.median(tick_medians):.2f} µs")
    for line in missing:
        print(f"missing: {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
