"""`blockflow emulate urg` (and `python -m blockflow.sim.urg`): serve an emulated URG-04LX
on a pty or TCP until interrupted."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

from ...cli import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OK, _Parser, within
from ...errors import ConfigError
from .emulator import DEFAULT_TCP_PORT, UrgEmulator


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="blockflow emulate urg",
        description="Emulate a Hokuyo URG-04LX laser scanner (SCIP 2.0) in a 2-D world.")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true",
                       help="serve on a pseudo-terminal and print its path (the default)")
    where.add_argument("--tcp", nargs="?", type=within(int, 0, 65535), const=DEFAULT_TCP_PORT,
                       metavar="PORT",
                       help=f"listen on TCP (default port {DEFAULT_TCP_PORT})")
    p.add_argument("--host", default="127.0.0.1", help="TCP address to bind (default 127.0.0.1)")
    p.add_argument("--world", type=Path, help="world YAML file (walls, boxes, segments)")
    p.add_argument("--pose", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("X", "Y", "PHI"), help="sensor pose in m, m, rad")
    p.add_argument("--noise", type=within(float, 0.0), default=0.0, metavar="MM",
                   help="standard deviation of range noise in mm")
    p.add_argument("--error-rate", type=within(float, 0.0, 1.0), default=0.0,
                   help="fraction of steps replaced by error codes (0 to 1)")
    p.add_argument("--seed", type=int, help="random seed for noise and errors")
    p.add_argument("--wire-speed", action="store_true",
                   help="pace output at the current bit rate (115200 baud: ~185 ms per full scan)")
    p.add_argument("--baud", type=within(int, 1), default=19200,
                   help="power-on bit rate (default 19200); over the pty the unit hears and "
                   "answers only at its rate: a client sets it on the pty and may switch it "
                   "with SS, as on the RS-232 unit")
    p.add_argument("--scip1", action="store_true", help="start in SCIP 1.1 (as after power-up)")
    p.add_argument("--corrupt-every", type=within(int, 0), default=0, metavar="N",
                   help="give every Nth scan reply a bad checksum")
    p.add_argument("--drop-every", type=within(int, 0), default=0, metavar="N",
                   help="drop bytes from every Nth scan reply")
    p.add_argument("--silent-after", type=within(float, 0.0), metavar="S",
                   help="go silent S seconds after start (for --silent-for seconds)")
    p.add_argument("--silent-for", type=within(float, 0.0), default=3.0, metavar="S",
                   help="length of the silence (default 3 s)")
    return p


def main(argv: list[str] | None = None) -> int:
    """`blockflow emulate urg ...`: serve until interrupted (SIGINT, SIGTERM: exit 130)."""
    args = build_parser().parse_args(argv)
    stop, caught = threading.Event(), []

    def on_signal(number, frame) -> None:
        caught.append(signal.Signals(number).name)
        stop.set()

    handlers = {}
    if threading.current_thread() is threading.main_thread():
        for number in (signal.SIGINT, signal.SIGTERM):
            handlers[number] = signal.signal(number, on_signal)
    try:
        status = _serve(args, stop)
    finally:
        for number, handler in handlers.items():
            signal.signal(number, handler)
    if caught and status == EXIT_OK:
        print(f"blockflow emulate urg: stopped by {caught[0]}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return status


def _serve(args, stop: threading.Event) -> int:
    """Serve as `args` say until `stop` is set; the exit status."""
    try:
        emu = UrgEmulator(args.world, tuple(args.pose), noise_mm=args.noise,
                          error_rate=args.error_rate, seed=args.seed,
                          wire_speed=args.wire_speed, baudrate=args.baud, scip1=args.scip1)
    except (ConfigError, OSError, ValueError) as exc:     # the world file, a value
        print(f"blockflow emulate urg: {exc}", file=sys.stderr)
        return EXIT_INVALID
    try:
        emu.faults.corrupt_every = args.corrupt_every
        emu.faults.truncate_every = args.drop_every
        if args.tcp is not None:
            try:
                port = emu.serve_tcp(args.tcp, args.host)
            except OSError as exc:
                print(f"blockflow emulate urg: cannot listen on {args.host}:{args.tcp}: {exc}",
                      file=sys.stderr)
                return EXIT_FAILED
            print(f"{args.host}:{port}", flush=True)
        else:
            print(emu.serve_pty(), flush=True)
        started = time.monotonic()
        silenced = args.silent_after is None
        while not stop.wait(0.1):
            if not silenced and time.monotonic() - started >= args.silent_after:
                emu.go_silent(args.silent_for)
                silenced = True
    finally:
        emu.close()
    return EXIT_OK
