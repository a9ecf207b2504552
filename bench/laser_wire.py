"""URG-04LX at wire speed: request → decoded time of full scans over a pty, paced at the bit rate;
and the laser domain's cost per tick in graphs/sim.yaml.

    python bench/laser_wire.py [--n 8] [--baud 115200]
    python bench/laser_wire.py --tick-only [--rounds 5] [--compare-with OTHER_CHECKOUT]
    python bench/laser_wire.py --negotiate-only

Negotiation: the emulated unit powers on at 19200 and, over the pty, hears and answers only
at its own rate (as the RS-232 unit does); the driver asking for 115200 finds it at 19200 and
switches both sides with SS, one that stays at 19200 gets a full MD scan per ~1.1 s.

The emulator paces its output at 10 bits per byte (8N1). Expected for a full 44..725 scan in
3-character encoding (GD): 2134 bytes, 2134 · 10 / 115200 = 185.2 ms on the wire; MD messages
are 2137 bytes. Also prints the scan period the continuous modes reach when the wire is slower
than the 100 ms scan period. Figures, not pass/fail.

Laser domain per tick: graphs/sim.yaml simulated for 10 s (59 ticks of 170 ms), each round in
a fresh process; the executor's run time of the laser domain's ticks (laser_pose, the
scanner, collision_detection, transition_laser_data.write) and the CPU time of the scanner
block's steps. --compare-with runs the same in another checkout (e.g. the commit before),
alternating rounds, and prints both medians.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from blockflow.io.urg.scip import scan_message_bytes  # noqa: E402
from blockflow.io.urg.client import ScipClient  # noqa: E402
from blockflow.io.urg.driver import UrgDriver  # noqa: E402
from blockflow.io.urg.transport import SerialTransport  # noqa: E402
from blockflow.sim.urg import UrgEmulator  # noqa: E402
from blockflow.sim.world import World  # noqa: E402

ROOM = World.from_dict({"walls": [[[-2, -2], [4, -2], [4, 2], [-2, 2], [-2, -2]]]})


class TimedTransport(SerialTransport):
    """Records when the first byte after a write arrives."""

    def write(self, data):
        self.first_byte = None
        super().write(data)

    def read(self):
        data = super().read()
        if data and self.first_byte is None:
            self.first_byte = time.perf_counter()
        return data


def single_scans(baud: int, n: int, encoding: int) -> None:
    emu = UrgEmulator(ROOM, wire_speed=True, baudrate=baud)
    try:
        transport = TimedTransport(emu.serve_pty(), baud)
        client = ScipClient(transport, reply_timeout=2.0)
        client.handshake(baud)
        client.parameters()
        client.laser_on()
        total, wire = [], []
        for _ in range(n):
            t0 = time.perf_counter()
            scan = client.get_scan(44, 725, 1, encoding)
            t1 = time.perf_counter()
            assert len(scan) == 682
            total.append((t1 - t0) * 1e3)
            wire.append((t1 - transport.first_byte) * 1e3)
        nbytes = scan_message_bytes(44, 725, 1, encoding)
        name = "GD" if encoding == 3 else "GS"
        print(f"{name} full scan 44..725, {encoding}-char, {baud} baud: {nbytes} bytes, "
              f"expected wire time {nbytes * 10 / baud * 1e3:.1f} ms")
        print(f"  request → decoded   mean {statistics.mean(total):6.1f} ms  "
              f"min {min(total):6.1f}  max {max(total):6.1f}  (n = {n})")
        print(f"  first byte → decoded mean {statistics.mean(wire):6.1f} ms")
        transport.close()
    finally:
        emu.close()


def continuous(baud: int, seconds: float, encoding: int, cluster: int) -> None:
    emu = UrgEmulator(ROOM, wire_speed=True, baudrate=baud)
    try:
        stamps = []
        drv = UrgDriver(emu.serve_pty(), cluster=cluster, encoding=encoding, baudrate=baud,
                        on_scan=lambda s: stamps.append((s.device_time_ms, s.host_time_ns)))
        with drv:
            drv.wait_for_scan(5)
            time.sleep(seconds)
        # age on arrival: host time of the last byte minus the scan's step-0 time, both on
        # time.monotonic (the emulator's timer started at device._t0)
        t0 = emu.device._t0
        ages = [(host_ns / 1e9 - (t0 + ts / 1e3)) * 1e3 for ts, host_ns in stamps[1:]]
        periods = [b[0] - a[0] for a, b in zip(stamps[1:], stamps[2:])]
        name = "MD" if encoding == 3 else "MS"
        nbytes = scan_message_bytes(44, 725, cluster, encoding, continuous=True)
        print(f"{name} 44..725 cluster {cluster}, {baud} baud: {nbytes} bytes = "
              f"{nbytes * 10 / baud * 1e3:.1f} ms on the wire; scans every "
              f"{statistics.mean(periods):.0f} ms (device clock), "
              f"{emu.device.scans_skipped} skipped while the wire was busy; age on arrival "
              f"{statistics.mean(ages):.0f} ms")
    finally:
        emu.close()


def negotiated(seconds: float) -> None:
    for want in (19200, 115200):
        emu = UrgEmulator(ROOM, wire_speed=True, baudrate=19200)
        stamps = []
        try:
            t0 = time.monotonic()
            drv = UrgDriver(emu.serve_pty(), baudrate=want,
                            on_scan=lambda s: stamps.append((s.device_time_ms, time.monotonic())))
            with drv:
                drv.wait_for_scan(10)
                first = time.monotonic() - t0
                time.sleep(seconds)
                stats = drv.stats
            periods = [b[0] - a[0] for a, b in zip(stamps, stamps[1:])]
            print(f"unit powered on at 19200, driver asks {want}: unit now at "
                  f"{emu.device.baudrate}, first scan after {first:.2f} s, then a full MD scan "
                  f"every {statistics.mean(periods) if periods else float('nan'):.0f} ms "
                  f"(device clock; {len(stamps)} scans in all); "
                  f"bytes misheard by the unit {emu.bytes_misheard}, handshake timeouts "
                  f"{stats.connect_failures + stats.timeouts}")
        finally:
            emu.close()


TICK_PROBE = """
import json, sys, time
from blockflow.graph import build_file
from blockflow.run import Executor
graph = build_file("graphs/sim.yaml")
laser = graph.blocks["laser"]
step, cpu = laser.step, []
def timed(t):
    t0 = time.process_time_ns()
    step(t)
    cpu.append(time.process_time_ns() - t0)
laser.step = timed
for domain in graph.domains.values():
    domain.calls[:] = [timed if c == step else c for c in domain.calls]
result = Executor(graph).run(10.0, "sim")
assert result.error is None, result.error
s = result.stats["laser"]
print(json.dumps({"run_p50_us": s["run_p50_us"], "run_max_us": s["run_max_us"],
                  "block_cpu_us": sorted(cpu)[len(cpu) // 2] / 1e3, "ticks": s["ticks"]}))
"""


def tick_cost(checkout: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(checkout))
    out = subprocess.run([sys.executable, "-c", TICK_PROBE], cwd=checkout, env=env,
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def laser_tick(rounds: int, other: Path | None) -> None:
    here = Path(__file__).resolve().parents[1]
    trees = {"this checkout": here} | ({f"{other}": other} if other else {})
    runs: dict[str, list[dict]] = {name: [] for name in trees}
    for _ in range(rounds):
        for name, tree in trees.items():
            runs[name].append(tick_cost(tree))
    for name, rs in runs.items():
        med = {k: statistics.median(r[k] for r in rs) for k in ("run_p50_us", "run_max_us",
                                                                "block_cpu_us")}
        print(f"laser domain of graphs/sim.yaml ({name}, {rs[0]['ticks']} ticks, median of "
              f"{rounds} runs): tick {med['run_p50_us']:.0f} us (p50; max "
              f"{med['run_max_us']:.0f} us); scanner block CPU {med['block_cpu_us']:.0f} us")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=8, help="single scans to time")
    p.add_argument("--baud", type=int, default=115200)
    p.add_argument("--rounds", type=int, default=5, help="runs of the laser-tick figure")
    p.add_argument("--compare-with", type=Path, help="another checkout to measure alike")
    p.add_argument("--tick-only", action="store_true", help="only the laser-tick figure")
    p.add_argument("--negotiate-only", action="store_true", help="only the bit-rate figure")
    args = p.parse_args(argv)
    if args.negotiate_only:
        negotiated(3.0)
        return 0
    laser_tick(args.rounds, args.compare_with)
    if args.tick_only:
        return 0
    single_scans(args.baud, args.n, 3)
    single_scans(args.baud, max(args.n // 2, 2), 2)
    for encoding, cluster in ((3, 1), (2, 1), (3, 2)):
        continuous(args.baud, 1.5, encoding, cluster)
    negotiated(3.0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
