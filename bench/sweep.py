"""`blockflow sweep` on Dask: runs per minute with 1 and 2 local workers, the scaling, and
the scheduling overhead per run (issue 14: >= 1.8x from 1 to 2 workers, <= 0.2 s a run).

    python bench/sweep.py [--grid 10] [--duration 0.5] [--graph graphs/balance.yaml]

A grid x grid sweep of short runs (pendulum.tip.f0 x pendulum.angle.f0) of the graph. For
each worker count: a LocalCluster of that many single-threaded worker processes, started and
warmed up (one run on each worker: imports, numba's cache) outside the timing; then the
sweep (engine.run: connect, submit, results streamed into a Parquet folder) is timed.
Overhead per run: workers x wall minus the runs' own time (each task's wall_s), per run:
what Dask, the transfer of the files and the results cost, and idle workers at the tail.
The same runs in this process without Dask give the serial reference. The load averages
before and after say how busy the (shared) machine was.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from blockflow.sweep import engine, results  # noqa: E402
from blockflow.sweep.plan import Plan, parse_spec  # noqa: E402
from blockflow.sweep.task import run_one  # noqa: E402


def timed_sweep(sweep, workers: int) -> tuple[float, list[dict]]:
    from distributed import Client, LocalCluster
    import logging

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        with Client(cluster) as client:          # warm-up: one run on every worker
            warm = [client.submit(run_one, sweep.files, {}, 0.1, [], pure=False,
                                  workers=[address], allow_other_workers=False)
                    for address in client.scheduler_info()["workers"]]
            client.gather(warm)
        with tempfile.TemporaryDirectory() as folder:
            out = os.path.join(folder, "r.parquet")
            started = time.perf_counter()
            outcome = engine.run(sweep, out, scheduler=cluster.scheduler_address)
            wall = time.perf_counter() - started
            assert outcome.ran == len(sweep.plan.runs), outcome
            return wall, results.read(out).to_pylist()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", type=int, default=10)
    parser.add_argument("--duration", type=float, default=0.5)
    parser.add_argument("--graph", default=str(ROOT / "graphs" / "balance.yaml"))
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    n = args.grid
    plan = Plan(args.graph, {"pendulum.tip.f0": parse_spec(f"0.6:1.2:{n}"),
                             "pendulum.angle.f0": parse_spec(f"2.5:4:{n}")})
    sweep = engine.prepare(plan, args.graph, args.duration)
    print(f"{n} x {n} = {len(plan.runs)} runs of {args.duration:g} s of "
          f"{os.path.relpath(args.graph, ROOT)}; {os.cpu_count()} cores; load average "
          f"before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")

    serial = plan.runs[:10]                      # the reference: no Dask, this process
    run_one(sweep.files, {}, 0.1, [])
    started = time.perf_counter()
    for run in serial:
        run_one(sweep.files, run["overrides"], args.duration, [])
    per_run = (time.perf_counter() - started) / len(serial)
    print(f"serial, in this process: {per_run:.3f} s a run = {60 / per_run:.0f} runs/min "
          f"(of {len(serial)})")

    rates = {}
    for workers in args.workers:
        wall, rows = timed_sweep(sweep, workers)
        own = sum(r["wall_s"] for r in rows)
        rates[workers] = len(rows) / wall * 60
        overhead = (workers * wall - own) / len(rows)
        print(f"{workers} worker{'s' if workers > 1 else ' '}: {wall:6.1f} s, "
              f"{rates[workers]:5.0f} runs/min; a run's own time {own / len(rows):.3f} s; "
              f"overhead {overhead:.3f} s a run (workers x wall - runs' time)")
    if 1 in rates and 2 in rates:
        print(f"scaling 1 -> 2 workers: {rates[2] / rates[1]:.2f}x (target >= 1.8x)")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
