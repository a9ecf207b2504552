"""The URG-04LX emulator at byte level: replies as the SCIP 2.0 specification and the real
recorded unit (tests/data/scip/) give them."""

import math
import os
import select
import signal
import subprocess
import sys
import termios
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from blockflow.io.urg import scip
from blockflow.io.urg.driver import UrgDriver
from blockflow.sim.urg import SimClock, UrgDevice, UrgEmulator, group_values
from blockflow.sim.urg.cli import main
from blockflow.sim.world import World
from scip_reference import reference_dir


REAL = {}
for _lines in scip.Framer().feed((reference_dir() / "urg04lx_session_reads.txt").read_bytes()):
    REAL.setdefault(_lines[0], b"\n".join(_lines) + b"\n\n")


def flat_world_raw(ts, t=None):
    """Steps 0..768 all reading 1000 + step mm (a stand-in measurement)."""
    return 1000 + np.arange(769)


def device(**kw) -> UrgDevice:
    kw.setdefault("clock", SimClock())
    return UrgDevice(kw.pop("measure", flat_world_raw), **kw)


def ask(dev, *lines, at=0.0, until=None) -> bytes:
    for line in lines:
        dev.receive(line, at)
    return b"".join(d for d, _ in dev.due(at + 1.0 if until is None else until))


# ------------------------------------------------------------------ info commands

def test_vv_pp_bm_cr_match_the_real_unit_byte_for_byte():
    dev = device(serial="H0706400")
    assert ask(dev, b"VV") == REAL[b"VV"]
    assert ask(dev, b"PP") == REAL[b"PP"]
    assert ask(dev, b"BM") == b"BM\n00P\n\n"
    assert ask(dev, b"BM") == REAL[b"BM"] == b"BM\n02R\n\n"
    assert ask(dev, b"CR00") == REAL[b"CR00"] == b"CR00\n03S\n\n"


def test_ii_matches_the_real_unit_except_its_clock():
    dev = device()
    ask(dev, b"BM")
    real = REAL[b"II"].split(b"\n")
    got = ask(dev, b"II").split(b"\n")
    assert len(got) == len(real)
    for a, b in zip(got, real):
        if a.startswith(b"TIME:"):
            assert len(a) == len(b) and scip.parse_keyvalues([a])
        else:
            assert a == b
    dev2 = device()
    ii = scip.parse_keyvalues(ask(dev2, b"II").split(b"\n")[2:-2])
    assert ii["LASR"] == "OFF" and ii["MESM"] == "IDLE"


def test_qt_rs_and_the_scip2_switch_when_already_in_2_0():
    dev = device()
    assert ask(dev, b"QT") == b"QT\n00P\n\n"
    assert ask(dev, b"RS") == b"RS\n00P\n\n"
    assert ask(dev, b"SCIP2.0") == b"SCIP2.0\n0Ee\n\n"


def test_scip1_unit_answers_E_and_switches_with_scip2_0():
    dev = device(scip1=True)
    assert ask(dev, b"QT") == b"QT\nE\n\n"
    assert ask(dev, b"SCIP2.0") == b"SCIP2.0\n0\n\n"
    assert ask(dev, b"QT") == b"QT\n00P\n\n"


def test_tags_are_echoed_and_checked():
    dev = device()
    assert ask(dev, b"BM;abc") == b"BM;abc\n00P\n\n"
    assert ask(dev, b"VV;x.y_z+1@ 2").startswith(b"VV;x.y_z+1@ 2\n00P\n")
    assert ask(dev, b"QT;" + b"a" * 16) == b"QT;" + b"a" * 16 + b"\n00P\n\n"
    # 17 characters → 0G, a character outside [A-Za-z0-9 ._+@] → 0H [S-23];
    # sums: 0x30+0x47 = 0x77 → 0x37+0x30 = 'g', 0x30+0x48 = 0x78 → 'h'
    assert ask(dev, b"QT;" + b"a" * 17) == b"QT;" + b"a" * 17 + b"\n0Gg\n\n"
    assert ask(dev, b"QT;a-b") == b"QT;a-b\n0Hh\n\n"


def test_malformed_commands():
    dev = device()
    assert ask(dev, b"XX") == b"XX\n0Ee\n\n"              # undefined command
    assert ask(dev, b"GD00440725") == b"GD00440725\n0C" + bytes([scip.checksum(b"0C")]) \
        + b"\n\n"                                           # parameters missing
    assert ask(dev, b"") == b""                            # a bare LF is ignored


def test_ss_bit_rate_statuses():
    dev = device(baudrate=19200)
    dev.receive(b"SS115200", 0.0)
    (data, new_baud), = dev.due(0.5)
    assert data == b"SS115200\n00P\n\n" and new_baud == 115200   # rate changes after the reply
    assert ask(dev, b"SS115200") == b"SS115200\n03S\n\n"          # already at that rate
    assert ask(dev, b"SS038400") == b"SS038400\n04T\n\n"          # not a URG-04LX rate
    assert ask(dev, b"SS012345") == b"SS012345\n02R\n\n"          # not a rate at all
    assert ask(dev, b"SS11520x") == b"SS11520x\n01Q\n\n"          # non-numeric
    dev.receive(b"RS", 1.0)                                      # RS restores 19200
    assert dev.due(2.0) == [(b"RS\n00P\n\n", 19200)]


def test_tm_time_adjust_mode():
    dev = device(clock=SimClock())
    assert ask(dev, b"TM1", at=0.0) == b"TM1\n04T\n\n"             # not in adjust mode
    assert ask(dev, b"TM0", at=0.0) == b"TM0\n00P\n\n"
    assert ask(dev, b"TM0", at=0.0) == b"TM0\n02R\n\n"
    assert ask(dev, b"QT", at=0.0) == b"QT\n0Ee\n\n"               # other commands refused
    # at t = 1.234 s the timer reads 1234 ms = "01DR" (0,1,20,34 → '0','1','D','R')
    reply = ask(dev, b"TM1", at=1.234)
    lines = reply.split(b"\n")
    assert lines[:2] == [b"TM1", b"00P"]
    assert scip.decode(scip.check_line(lines[2])) == 1234
    assert ask(dev, b"TM2", at=2.0) == b"TM2\n00P\n\n"
    assert ask(dev, b"TM2", at=2.0) == b"TM2\n03S\n\n"
    assert ask(dev, b"TM5", at=2.0) == b"TM5\n01Q\n\n"


# ------------------------------------------------------------------ scans

def test_gd_reply_has_the_real_structure_and_holds_the_latest_complete_scan():
    dev = device()
    assert ask(dev, b"GD0044072501") == b"GD0044072501\n10" + bytes([scip.checksum(b"10")]) \
        + b"\n\n"                                          # laser off: send BM first
    ask(dev, b"BM")
    # scan 0 starts at t = 0 and passes step 725 at 726/1024·0.1 = 0.0709 s: a GD at 0.03 s
    # waits for it
    dev.receive(b"GD0044072501", 0.03)
    assert dev.due(0.0708) == []
    (first, _), = dev.due(0.0710)
    assert scip.decode(first.split(b"\n")[2][:4]) == 0
    # at 0.25 s scan 1 (0.1 .. 0.1709 s up to step 725) is the latest complete one, scan 2 is
    # still before step 725: the reply is immediate and stamped 100 ms
    dev.receive(b"GD0044072501", 0.25)
    (data, _), = dev.due(0.25)
    lines = data.split(b"\n")
    real = REAL[b"GD0044072501"].split(b"\n")
    assert [len(x) for x in lines] == [len(x) for x in real]
    assert len(data) == 2134
    reply = scip.reply_from_lines(scip.Framer().feed(data)[0])
    ts, values = scip.parse_scan_payload(reply.payload, 3)
    assert ts == 100                                        # timer at step 0 of that scan
    assert values.tolist() == (1000 + np.arange(44, 726)).tolist()


def test_gd_parameter_errors():
    dev = device()
    ask(dev, b"BM")
    st = lambda s: s.encode() + bytes([scip.checksum(s.encode())])  # noqa: E731
    assert ask(dev, b"GDx044072501").split(b"\n")[1] == st("01")
    assert ask(dev, b"GD0044x72501").split(b"\n")[1] == st("02")
    assert ask(dev, b"GD004407250x").split(b"\n")[1] == st("03")
    assert ask(dev, b"GD0044076901").split(b"\n")[1] == st("04")   # end 769 > 768
    assert ask(dev, b"GD0100005001").split(b"\n")[1] == st("05")   # end < start
    one = scip.reply_from_lines(scip.Framer().feed(ask(dev, b"GD0384038401"))[0])
    assert scip.parse_scan_payload(one.payload, 3)[1].tolist() == [1384]


def test_gs_two_character_scan_and_clusters():
    dev = device(measure=lambda ts, t: np.where(np.arange(769) % 5 == 0, 7, 1000 + np.arange(769)))
    ask(dev, b"BM")
    data = ask(dev, b"GS0044072503")
    reply = scip.reply_from_lines(scip.Framer().feed(data)[0])
    _, values = scip.parse_scan_payload(reply.payload, 2)
    # 682 steps in groups of 3 → 228 values (the last group holds one step, 725)
    assert len(values) == 228
    raw = np.where(np.arange(769) % 5 == 0, 7, 1000 + np.arange(769))[44:726]
    assert values.tolist() == group_values(raw, 3).tolist()
    # group 44,45,46: 45 is an error code (7) → min of the valid 1044, 1046
    assert values[0] == 1044
    assert len(data) == scip.scan_message_bytes(44, 725, 3, 2)


def test_group_values_hand_cases():
    assert group_values(np.array([500, 300, 7, 9, 9, 0, 40]), 3).tolist() == [300, 9, 40]
    assert group_values(np.array([500, 300]), 1).tolist() == [500, 300]


def test_md_echo_counts_remaining_scans_and_stops_after_the_last():
    dev = device()
    dev.receive(b"MD0044072501003;t1", 0.01)    # 3 scans, every scan, tag t1
    out = [d for d, _ in dev.due(0.01)]
    assert out == [b"MD0044072501003;t1\n00P\n\n"]
    assert dev.laser                            # MD switches the laser on itself
    echoes, stamps = [], []
    t = 0.01
    while t < 1.0:
        t += 0.01
        for data, _ in dev.due(t):
            lines = data.split(b"\n")
            echoes.append(lines[0])
            assert lines[1] == b"99b"
            assert len(data) == 2137 + len(b";t1")
            stamps.append(scip.decode(scip.check_line(lines[2])))
    assert echoes == [b"MD0044072501002;t1", b"MD0044072501001;t1", b"MD0044072501000;t1"]
    assert stamps == [100, 200, 300]
    assert not dev.laser                        # off again after a finite count


def test_md_interval_and_qt_mid_stream():
    dev = device()
    dev.receive(b"MS0044072501100", 0.0)        # interval 1: every 2nd scan, until QT
    dev.due(0.0)
    stamps = []
    for k in range(1, 60):
        for data, _ in dev.due(k * 0.01):
            lines = data.split(b"\n")
            assert lines[0] == b"MS0044072501100"   # count 00: the field stays 00
            stamps.append(scip.decode(scip.check_line(lines[2])))
    assert stamps == [0, 200, 400]             # scans 0, 2, 4 (scan 0 starts at t = 0)
    dev.receive(b"QT", 0.6)
    assert [d for d, _ in dev.due(2.0)] == [b"QT\n00P\n\n"]
    assert dev.stream is None and not dev.laser


def test_replies_leave_in_command_order():
    dev = device()
    for line in (b"BM", b"GD0044004501", b"VV"):
        dev.receive(line, 0.0)
    out = [d.split(b"\n")[0] for d, _ in dev.due(1.0)]
    assert out == [b"BM", b"GD0044004501", b"VV"]


def test_commands_are_answered_between_streamed_scans():
    dev = device()
    dev.receive(b"MD0044072501000", 0.0)
    dev.due(0.0)
    heads = []
    for k in range(1, 30):
        if k == 12:
            dev.receive(b"VV;mid", 0.12)
        heads += [d.split(b"\n")[0] for d, _ in dev.due(k * 0.01)]
    # scans become due at 0.0709, 0.1709, 0.2709 s; the VV sent at 0.12 s comes in between
    assert heads == [b"MD0044072501000", b"VV;mid", b"MD0044072501000", b"MD0044072501000"]


# ------------------------------------------------------------------ world and faults

def test_ray_cast_ground_truth_against_a_wall():
    # a wall x = 2 m; the sensor at the origin facing +x: step s looks at (s-384)·2π/1024,
    # so it sees the wall at 2000/cos(angle) mm while that is within 5600 mm
    emu = UrgEmulator(World([(2.0, -10.0, 2.0, 10.0)]), pose=(0.0, 0.0, 0.0))
    raw = emu.true_raw()
    a = (np.arange(769) - 384) * 2 * math.pi / 1024
    with np.errstate(divide="ignore"):
        d = 2000.0 / np.cos(a)
    visible = (np.abs(a) < math.pi / 2) & (d <= 5600)
    expect = np.where(visible, np.rint(d), 0)
    expect[:44] = 19
    expect[726:] = 19
    assert raw.tolist() == expect.astype(int).tolist()
    assert raw[384] == 2000
    assert raw[384 + 128] == round(2000 * math.sqrt(2))     # 45° left: 2828 mm
    # turned by 90° to the left (phi = π/2) the wall is on the right, at step 384 - 256
    emu.set_pose(0.0, 0.0, math.pi / 2)
    assert emu.true_raw()[384 - 256] == 2000
    emu.set_pose(1.5, 0.0, 0.0)
    assert emu.true_raw()[384] == 500


def test_a_scan_uses_the_pose_set_when_its_beam_passed_the_front():
    clock = SimClock()
    emu = UrgEmulator(World([(2.0, -10.0, 2.0, 10.0)]), pose=(0.0, 0.0, 0.0), clock=clock)
    emu.set_pose(0.5, 0.0, 0.0)
    t_mid = clock.now()
    clock.sleep(0.01)
    emu.set_pose(1.0, 0.0, 0.0)
    assert emu.pose_at(t_mid) == (0.5, 0.0, 0.0)
    assert emu._measure(1, t_mid)[384] == 1500       # 2 m wall seen from x = 0.5
    assert emu._measure(2)[384] == 1000              # now: from x = 1.0
    assert emu.truth(1)[384] == 1500 and emu.truth(2)[384] == 1000


def test_noise_is_seeded():
    w = World([(2.0, -10.0, 2.0, 10.0)])
    a = UrgEmulator(w, noise_mm=10, seed=3)._measure(0)
    b = UrgEmulator(w, noise_mm=10, seed=3)._measure(0)
    c = UrgEmulator(w, noise_mm=10, seed=4)._measure(0)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert abs(int(a[384]) - 2000) < 60


def test_corrupt_and_truncate_faults():
    dev = device()
    ask(dev, b"BM")
    dev.faults.corrupt_scans = 1
    bad = scip.reply_from_lines(scip.Framer().feed(ask(dev, b"GD0044072501"))[0])
    with pytest.raises(scip.ChecksumError):
        scip.parse_scan_payload(bad.payload, 3)
    good = scip.reply_from_lines(scip.Framer().feed(ask(dev, b"GD0044072501", at=1.0,
                                                        until=2.0))[0])
    scip.parse_scan_payload(good.payload, 3)
    dev.faults.truncate_scans = 1
    data = ask(dev, b"GD0044072501", at=2.0, until=3.0)
    assert len(data) == 2134 - 5
    with pytest.raises(scip.TruncatedError):
        scip.parse_scan_payload(scip.reply_from_lines(scip.Framer().feed(data)[0]).payload, 3)


def test_repeated_requests_for_one_scan_get_the_same_data():
    # a real unit answers a GD asked again before the next scan is complete with the same
    # data (the same timestamp); with noise the emulator used to draw anew for each
    emu = UrgEmulator(World([(2.0, -10.0, 2.0, 10.0)]), noise_mm=10, seed=2, error_rate=0.05,
                      clock=SimClock())
    dev = emu.device
    ask(dev, b"BM")
    first = ask(dev, b"GD0044072501", at=0.25, until=0.25)
    emu.set_pose(0.5, 0.0, 0.0)                   # moved after the scan: it stays as measured
    again = ask(dev, b"GD0044072501", at=0.26, until=0.26)
    part = ask(dev, b"GD0700072502", at=0.27, until=0.27)   # a part of it, grouped by 2
    assert first == again and _scan(first)[0] == 100
    ts, values = _scan(part)
    assert ts == 100 and values.tolist() == group_values(_scan(first)[1][656:], 2).tolist()
    dev.receive(b"MD0044072501001", 0.27)         # a scan begun after it: 0.3 s, new noise
    later = [d for d, _ in dev.due(0.5) if d.startswith(b"MD") and b"\n99b\n" in d]
    assert _scan(later[0])[0] == 300 and not np.array_equal(_scan(later[0])[1], _scan(first)[1])


def _scan(data: bytes):
    return scip.parse_scan_payload(scip.reply_from_lines(scip.Framer().feed(data)[0]).payload, 3)


def test_line_noise_is_never_text():
    from blockflow.sim.urg.links import line_noise
    data = REAL[b"GD0044072501"]
    for sent, read in ((19200, 115200), (115200, 19200), (57600, 19200)):
        noise = line_noise(data, sent, read)
        assert len(noise) == round(len(data) * read / sent)      # as many as fit in the time
        assert min(noise) >= 0x80 and b"\n" not in noise


# ------------------------------------------------------------------ over a pty

def read_some(fd, timeout=0.05) -> bytes:
    """What arrives within `timeout` s."""
    r, _, _ = select.select([fd], [], [], timeout)
    return os.read(fd, 65536) if r else b""


def read_replies(fd, n, timeout=3.0) -> bytes:
    buf = b""
    deadline = time.monotonic() + timeout
    while buf.count(b"\n\n") < n and time.monotonic() < deadline:
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            buf += os.read(fd, 65536)
    return buf


def set_rate(fd, rate):
    """Set the pty's bit rate as a serial client does (termios, both directions)."""
    attrs = termios.tcgetattr(fd)
    attrs[4] = attrs[5] = getattr(termios, f"B{rate}")
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


def open_pty(path, rate=19200):
    """The client's end of the emulator's pty, raw, at `rate` (the unit's power-on 19200)."""
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    set_rate(fd, rate)
    return fd


@pytest.mark.wall
def test_over_a_pty_several_commands_in_one_write_and_crlf():
    emu = UrgEmulator(serial="H0706400")
    path = emu.serve_pty()
    fd = open_pty(path)
    try:
        os.write(fd, b"\nVV\r\nPP\rBM;x\n")          # bare LF, CRLF, CR, LF in one write
        got = read_replies(fd, 3)
        assert got == REAL[b"VV"] + REAL[b"PP"] + b"BM;x\n00P\n\n"
        os.write(fd, b"GD03")                        # a command split across writes
        time.sleep(0.05)
        os.write(fd, b"84038401\n")
        got = read_replies(fd, 1)
        assert got.startswith(b"GD0384038401\n00P\n") and got.endswith(b"\n\n")
    finally:
        os.close(fd)
        emu.close()


@pytest.mark.wall
@pytest.mark.slow
def test_main_help_and_cli_process():
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, "-m", "blockflow.sim.urg", "--pty"],
                            stdout=subprocess.PIPE, text=True, cwd=root)
    try:
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/")
        fd = open_pty(path)
        os.write(fd, b"PP\n")
        assert read_replies(fd, 1) == REAL[b"PP"]
        os.close(fd)
    finally:
        proc.terminate()
        assert proc.wait(60) == 130        # interrupted (README's exit codes); 60 s: a hang guard
    world = root / "graphs" / "worlds" / "corridor_blocked.yaml"
    proc = subprocess.Popen([sys.executable, "-m", "blockflow.sim.urg", "--tcp", "0",
                             "--world", str(world)], stdout=subprocess.PIPE, text=True, cwd=root)
    try:
        spec = proc.stdout.readline().strip()
        assert spec.startswith("127.0.0.1:")
        with UrgDriver(spec) as drv:
            scan = drv.wait_for_scan(5)
        assert scan.raw[384 - 44] == 4000            # the wall closing the corridor
    finally:
        proc.terminate()
        assert proc.wait(60) == 130        # interrupted (README's exit codes); 60 s: a hang guard


@pytest.mark.wall
def test_over_a_pty_the_unit_hears_and_answers_only_at_its_bit_rate():
    # the emulated unit powers on at 19200 (RS-232 default): a client at another rate is not
    # understood; SS switches the unit after its reply, and its answers to a client still at
    # the old rate arrive as line noise, until the client follows
    emu = UrgEmulator(serial="H0706400", baudrate=19200)
    fd = open_pty(emu.serve_pty(), 115200)
    try:
        os.write(fd, b"VV\n")                       # at 115200: noise to a 19200 UART
        deadline = time.monotonic() + 5
        while emu.bytes_misheard < 3 and time.monotonic() < deadline:   # read, not heard
            time.sleep(0.001)
        assert emu.bytes_misheard == 3
        set_rate(fd, 19200)
        os.write(fd, b"PP\n")
        assert read_replies(fd, 1) == REAL[b"PP"]    # nothing came of the VV
        # BM, SS057600 and II in one write: the II reply leaves after the switch to 57600
        os.write(fd, b"BM\nSS057600\nII\n")
        clean = b"BM\n00P\n\nSS057600\n00P\n\n"
        # the real unit's II (laser on) with SBPS:57600[bps] for its default 19200
        ii = len(REAL[b"II"]) - len(b"19200[bps]<-Default setting by user") + len(b"57600[bps]")
        buf = b""
        deadline = time.monotonic() + 5
        while len(buf) < len(clean) + 1 and time.monotonic() < deadline:
            buf += read_some(fd)
        assert buf.startswith(clean)
        while len(buf) < len(clean) + round(ii / 3) and time.monotonic() < deadline:
            buf += read_some(fd)
        noise = buf[len(clean):]
        assert len(noise) == round(ii * 19200 / 57600) and min(noise) >= 0x80
        assert emu.device.baudrate == 57600
        set_rate(fd, 57600)                          # the client follows: understood again
        os.write(fd, b"VV\n")
        assert read_replies(fd, 1) == REAL[b"VV"]
    finally:
        os.close(fd)
        emu.close()


@pytest.mark.parametrize("args", [["--tcp", "99999"], ["--tcp", "-1"], ["--error-rate", "5"],
                                  ["--error-rate", "nan"], ["--noise", "-1"],
                                  ["--drop-every", "-2"], ["--bogus"]])
def test_main_refuses_bad_arguments_as_invalid_input(args, capsys):
    """Exit 1 (README's table), no traceback: --tcp 99999 was an OverflowError from bind
    (exit 3), --error-rate 5 was taken, and argparse's own errors exited 2."""
    from blockflow import cli
    from blockflow.sim.urg.cli import build_parser

    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args(args)         # what main parses first
    assert exit_.value.code == 1
    if args in (["--tcp", "99999"], ["--bogus"]):     # fails at once on the old code too
        with pytest.raises(SystemExit) as exit_:
            cli.main(["emulate", "urg", *args])
        assert exit_.value.code == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "usage: blockflow emulate urg" in err


def test_main_refuses_a_bad_world_file_as_invalid_input(tmp_path, capsys):
    world = tmp_path / "world.yaml"
    world.write_text("walls: [\n")
    assert main(["--world", str(world), "--tcp", "0"]) == 1
    assert main(["--world", str(tmp_path / "nonexist.yaml"), "--tcp", "0"]) == 1
    assert f"{tmp_path / 'nonexist.yaml'}:1:1: file not found" in capsys.readouterr().err
    with pytest.raises(ValueError, match="error_rate is a fraction from 0 to 1, got 5"):
        UrgEmulator(error_rate=5)


@pytest.mark.wall
def test_main_says_a_port_in_use_and_exits_2():
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([sys.executable, "-m", "blockflow", "emulate", "urg", "--tcp",
                               str(port)], capture_output=True, text=True, timeout=60,
                              cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 2
    assert done.stderr.startswith(f"blockflow emulate urg: cannot listen on 127.0.0.1:{port}: ")


@pytest.mark.wall
@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
def test_an_interrupt_exits_130_with_a_one_line_goodbye(number):
    """README's exit codes: 130 when interrupted, for every command (it was 0)."""
    proc = subprocess.Popen([sys.executable, "-m", "blockflow", "emulate", "urg", "--tcp", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parents[2])
    try:
        assert proc.stdout.readline().startswith("127.0.0.1:")      # serving
        proc.send_signal(number)
        assert proc.wait(60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.stderr.read() == f"blockflow emulate urg: stopped by {number.name}\n"
