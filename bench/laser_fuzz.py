"""Fuzzed SCIP 2.0 scan replies through the URG client's framer and decoder: counts per outcome.

    python bench/laser_fuzz.py [--frames 100000] [--seed 1]
    LASER_FUZZ_CODE=/path/to/other/checkout python bench/laser_fuzz.py   # its client instead

Each case is three scan replies in a row, good A, mutated B', good C, cut into reads of random
size and read by `blockflow.io.urg.client.ScipClient` (framer, checksums, decoder and the scan
checks, exactly as the driver reads) on a simulated clock. Sources: the two real URG-04LX
GD replies of tests/data/scip/ (A and C are the two units' replies, read with GD) and an
emulated unit's MD and MS streams (a moving sensor in graphs/worlds/sim_world.yaml, 10 mm
noise, 1 % error codes; A, B, C consecutive scans). Mutations of B: truncated, a span cut
out, bits flipped, bytes replaced, bytes inserted, two adjacent characters swapped, two data
lines swapped, random bytes in place of its end, a data line of random characters with a
correct sum (checksum-valid garbage), one value fewer with correct sums.

Outcomes of B': dropped (by the cause the client gives), delivered intact (the mutation lost
no data, e.g. only its final LF), or delivered garbled. A garbled delivery is "visible" if
the framing or checksums could have seen it: another line structure (line count, lengths,
echo) than B's, a line whose 6-bit sum fails, or a character outside the encoding's range;
those must be 0, as must deliveries of the wrong length or with values outside DMIN..DMAX,
and valid scans (A or C) lost. What is left went through undetected (swapped characters or
lines keep every sum); for it the bench tries cheap checks against the previous scan A
(timestamp not increasing by 1..500 ms; a value ≥ 500 mm off A's while its neighbours
agree within 50 mm; ≥ 10 values ≥ 500 mm off A's), with their false alarms on clean scans.
Figures, not pass/fail.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import time
from collections import Counter, deque
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, os.environ.get("LASER_FUZZ_CODE", str(ROOT)))

from blockflow.io.urg import scip  # noqa: E402
from blockflow.io.urg.client import ScipClient  # noqa: E402
from blockflow.sim.urg import SimClock, UrgEmulator  # noqa: E402

DATA = ROOT / "tests" / "data" / "scip"
CASES = ("truncated", "span cut", "bits flipped", "bytes replaced", "bytes inserted",
         "chars swapped", "lines swapped", "random end", "checksum-valid garbage",
         "one value short")


# ------------------------------------------------------------------ frames

def real_gd_replies() -> list[bytes]:
    session = scip.Framer().feed((DATA / "urg04lx_session_reads.txt").read_bytes())[-1]
    capture = (DATA / "urg04lx_ug01_gd_capture.txt").read_bytes().split(b"\n", 2)[2]
    return [b"\n".join(session) + b"\n\n", capture]


def emulated_stream(name: str, n: int, seed: int) -> list[bytes]:
    """n consecutive MD/MS scan messages of a moving emulated unit (noise, error codes)."""
    clock = SimClock()
    emu = UrgEmulator(ROOT / "graphs" / "worlds" / "sim_world.yaml", pose=(0.0, 0.0, 0.0),
                      noise_mm=10, error_rate=0.01, seed=seed, clock=clock)
    dev = emu.device
    dev.receive(f"{name}0044072501000".encode(), 0.0)
    out: list[bytes] = []
    t = 0.0
    while len(out) < n:
        t += 0.01
        clock.advance_to(t)
        emu.set_pose(0.1 * t, 0.05 * math.sin(t), 0.2 * t)   # 0.1 m/s, turning 0.2 rad/s
        out += [d for d, _ in dev.due(t) if b"\n99b\n" in d[:24]]
    return out[:n]


def truth(frame: bytes, nchars: int) -> tuple[int, np.ndarray]:
    reply = scip.reply_from_lines(scip.Framer().feed(frame)[0])
    return scip.parse_scan_payload(reply.payload, nchars)


# ------------------------------------------------------------------ mutations

def mutate(frame: bytes, kind: str, rng: np.random.Generator, nchars: int) -> bytes:
    b = bytearray(frame)
    n = len(b)

    def rand(k):
        return rng.integers(0, 256, k, dtype=np.uint8).tobytes()

    def at(lo=0, hi=None):
        return int(rng.integers(lo, n if hi is None else hi))
    if kind == "truncated":
        return bytes(b[:at(1, n - 1)])
    if kind == "span cut":
        i = at(0, n - 2)
        return bytes(b[:i] + b[i + int(rng.integers(1, 100)):])
    if kind == "bits flipped":
        for _ in range(int(rng.integers(1, 4))):
            b[at()] ^= 1 << int(rng.integers(0, 8))
        return bytes(b)
    if kind == "bytes replaced":
        for _ in range(int(rng.integers(1, 4))):
            b[at()] = int(rng.integers(0, 256))
        return bytes(b)
    if kind == "bytes inserted":
        i = at()
        return bytes(b[:i]) + rand(int(rng.integers(1, 50))) + bytes(b[i:])
    if kind == "chars swapped":
        i = at(0, n - 3)
        b[i], b[i + 1] = b[i + 1], b[i]
        return bytes(b)
    lines = frame.split(b"\n")
    data = [i for i in range(3, len(lines)) if len(lines[i]) == scip.BLOCK_CHARS + 1]
    if kind == "lines swapped":
        i, j = rng.choice(data, 2, replace=False)
        lines[i], lines[j] = lines[j], lines[i]
        return b"\n".join(lines)
    if kind == "random end":
        return bytes(b[:at(1, n)]) + rand(int(rng.integers(1, 300)))
    if kind == "checksum-valid garbage":
        i = int(rng.choice(data))
        lines[i] = scip.with_sum(rng.integers(0x30, 0x70, scip.BLOCK_CHARS,
                                              dtype=np.uint8).tobytes())
        return b"\n".join(lines)
    if kind == "one value short":
        ts, values = truth(frame, nchars)
        drop = int(rng.integers(0, len(values)))
        return scip.format_reply(lines[0], lines[1][:2].decode(),
                                 scip.scan_payload(ts, np.delete(values, drop), nchars))
    raise ValueError(kind)


def visible(bad: bytes, good: bytes) -> bool:
    """Could the framing or the checksums see that `bad` is not `good`? (an oracle of its
    own: line structure, every line's sum, the encoding's character range)"""
    lb, lg = bad.split(b"\n"), good.split(b"\n")
    if len(lb) != len(lg) or [len(x) for x in lb] != [len(x) for x in lg] or lb[0] != lg[0]:
        return True
    summed = lb[1:-2]                        # status, timestamp, data lines
    if any(line[-1] != scip.checksum(line[:-1]) for line in summed):
        return True
    return any(not 0x30 <= c < 0x70 for line in summed[1:] for c in line[:-1])


# ------------------------------------------------------------------ the client's side

class Replay:
    """A transport that hands the client queued bytes in reads of random size and, for GD,
    answers each request with the next queued frame."""

    is_serial = False
    baudrate = 0
    path = "fuzz"

    def __init__(self, clock: SimClock, rng: np.random.Generator):
        self.clock, self.rng = clock, rng
        self.reads: deque[bytes] = deque()
        self.answers: deque[bytes] = deque()

    def queue(self, data: bytes) -> None:
        i = 0
        while i < len(data):
            k = int(self.rng.integers(1, 3000))
            self.reads.append(data[i:i + k])
            i += k

    def write(self, data: bytes) -> None:
        if data.startswith((b"MD", b"MS")):
            self.queue(data[:-1] + b"\n00P\n\n")
        elif data.startswith(b"GD") and self.answers:
            self.queue(self.answers.popleft())

    def read(self) -> bytes:
        if self.reads:
            return self.reads.popleft()
        self.clock.sleep(0.25)
        return b""

    def flush_input(self) -> None:
        self.reads.clear()

    def set_baudrate(self, rate: int) -> None:
        pass

    def close(self) -> None:
        pass


class Reader:
    """One client reading cases of one source, counting what it raised."""

    def __init__(self, mode: str, nchars: int, rng):
        self.clock = SimClock()
        self.transport = Replay(self.clock, rng)
        self.client = ScipClient(self.transport, clock=self.clock)
        self.mode, self.nchars = mode, nchars
        self.raised: Counter = Counter()
        if mode != "GD":
            self.client.start_continuous(44, 725, 1, nchars)

    def read(self, frames: list[bytes]) -> list:
        got = []
        if self.mode == "GD":
            self.transport.answers.extend(frames)
            for _ in frames:
                got += self._one(lambda: self.client.get_scan(44, 725, 1, 3))
        else:
            self.transport.queue(b"".join(frames))
            while self.transport.reads or self.client._pending:   # until all is read
                got += self._one(lambda: self.client.read_scan(self.clock.now() + 0.05))
        return got

    def _one(self, read) -> list:
        try:
            scan = read()
        except scip.ScipError as exc:
            self.raised[getattr(exc, "cause", type(exc).__name__)] += 1
            return []
        return [] if scan is None else [scan]


# ------------------------------------------------------------------ cheap checks

def timestamp_jump(prev_ts: int, ts: int) -> bool:
    d = (ts - prev_ts) % scip.TIMESTAMP_MODULUS
    return not 0 <= d <= 500


def spike(prev: np.ndarray, now: np.ndarray) -> bool:
    both = (prev >= scip.ERROR_CODE_LIMIT) & (now >= scip.ERROR_CODE_LIMIT)
    d = np.where(both, np.abs(now - prev), 0)
    quiet = np.where(both, d, 10 ** 6) < 50
    big = d >= 500
    return bool((big[1:-1] & quiet[:-2] & quiet[2:]).any())


def many_off(prev: np.ndarray, now: np.ndarray) -> bool:
    both = (prev >= scip.ERROR_CODE_LIMIT) & (now >= scip.ERROR_CODE_LIMIT)
    return int((both & (np.abs(now - prev) >= 500)).sum()) >= 10


CHECKS = {"timestamp not +1..500 ms": lambda a, b: timestamp_jump(a[0], b[0]),
          "isolated value >= 500 mm off": lambda a, b: spike(a[1], b[1]),
          ">= 10 values >= 500 mm off": lambda a, b: many_off(a[1], b[1])}


# ------------------------------------------------------------------ the run

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=100_000, help="mutated frames (cases)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    logging.disable(logging.WARNING)            # the client logs every dropped reply
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    real = real_gd_replies()
    sources = {"GD real": ("GD", 3, real), "MD emulated": ("MD", 3, emulated_stream("MD", 400, 1)),
               "MS emulated": ("MS", 2, emulated_stream("MS", 400, 2))}
    truths = {name: [truth(f, nchars) for f in frames]
              for name, (_, nchars, frames) in sources.items()}
    readers = {name: Reader(mode, nchars, rng) for name, (mode, nchars, _) in sources.items()}
    outcome: Counter = Counter()
    by_kind: dict[str, Counter] = {k: Counter() for k in CASES}
    undetected: list[tuple[str, tuple, tuple]] = []
    lost = wrong_length = out_of_range = visible_through = 0
    names = list(sources)
    for case in range(args.frames):
        name = names[case % len(names)]
        mode, nchars, frames = sources[name]
        if mode == "GD":
            ia, ib, ic = 0, int(rng.integers(0, 2)), 1
        else:
            ia = int(rng.integers(0, len(frames) - 2))
            ib, ic = ia + 1, ia + 2
        kind = CASES[int(rng.integers(0, len(CASES)))]
        bad = mutate(frames[ib], kind, rng, nchars)
        got = readers[name].read([frames[ia], bad, frames[ic]])
        tr = truths[name]

        def key(ts, raw):
            return ts, raw.tobytes()
        expected = Counter([key(*tr[ia]), key(*tr[ic])])   # A and C, once each
        b_key, through = key(*tr[ib]), 0
        for scan in got:
            k = key(scan.device_time_ms, scan.raw)
            if expected[k] > 0:
                expected[k] -= 1
                continue
            through += 1
            if k == b_key:
                outcome["B intact, delivered"] += 1
                by_kind[kind]["intact"] += 1
                continue
            # a garbled scan was delivered: how, and could the framing or sums have seen it?
            if len(scan.raw) != len(tr[ib][1]):
                wrong_length += 1
            if ((scan.raw >= scip.ERROR_CODE_LIMIT) & ((scan.raw < 20) | (scan.raw > 5600))).any():
                out_of_range += 1
            if visible(bad, frames[ib]):
                visible_through += 1
            outcome["B garbled, delivered"] += 1
            by_kind[kind]["undetected"] += 1
            undetected.append((name, tr[ia], (scan.device_time_ms, scan.raw)))
        lost += sum(expected.values())
        if not through:
            outcome["B dropped"] += 1
            by_kind[kind]["dropped"] += 1
    elapsed = time.perf_counter() - t0

    raised: Counter = Counter()
    stats: Counter = Counter()
    for r in readers.values():
        raised.update(r.raised)
        for field in ("malformed", "incomplete", "discarded", "resyncs", "status_errors"):
            stats[field] += getattr(r.client.stats, field, 0)
    print(f"laser fuzz: {args.frames} mutated frames (each between two good scans), "
          f"seed {args.seed}, {elapsed:.1f} s")
    print("  sources: 2 real URG-04LX GD replies; emulated MD and MS streams "
          "(400 scans each, sim_world.yaml, 10 mm noise, 1 % error codes)")
    print("outcome of the mutated frame B':")
    for k in ("B dropped", "B intact, delivered", "B garbled, delivered"):
        print(f"  {k:<24} {outcome[k]:>7}")
    print("  dropped, by the cause the client raised (a frame may raise more than once):")
    for k, v in sorted(raised.items(), key=lambda kv: -kv[1]):
        print(f"    {k:<22} {v:>7}")
    print("    and counted without raising: " + ", ".join(f"{k} {v}" for k, v in stats.items()))
    print("must be 0:")
    print(f"  delivered scans of the wrong length          {wrong_length}")
    print(f"  delivered scans with values out of range     {out_of_range}")
    print(f"  delivered garbled scans framing/sums could see {visible_through}")
    print(f"  valid scans (A or C) lost                    {lost}")
    print("per mutation: dropped / intact / undetected")
    for k in CASES:
        c = by_kind[k]
        print(f"  {k:<24} {c['dropped']:>6} {c['intact']:>6} {c['undetected']:>6}")
    streams = [(a, b) for source, a, b in undetected if source != "GD real"]
    print(f"undetected in the MD/MS streams ({len(streams)} of {len(undetected)}; the two real "
          "replies are of different units, so A is no previous scan there):")
    clean = [(truths[n][i], truths[n][i + 1]) for n in ("MD emulated", "MS emulated")
             for i in range(len(truths[n]) - 1)]
    for label, check in CHECKS.items():
        caught = sum(check(a, b) for a, b in streams)
        false = sum(check(a, b) for a, b in clean)
        print(f"  {label:<30} catches {caught:>5} of {len(streams)}; false alarms on clean "
              f"consecutive scans {false} of {len(clean)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
