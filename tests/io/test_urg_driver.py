"""UrgDriver end to end against the emulator: over a pty and over TCP (loopback) on the wall
clock, and over the emulator's in-memory line on a simulated clock (`on_sim`), where scan
periods, timeouts and back-offs pass without waiting and faults land on a chosen scan."""

import math
import threading
import time

import numpy as np
import pytest

from blockflow.io.urg import scip
from blockflow.io.urg.driver import UrgDriver
from blockflow.io.urg.scan import make_scan
from blockflow.io.urg.transport import parse_port_spec
from blockflow.sim.urg import SimClock, UrgEmulator
from blockflow.sim.world import World

WALL = World([(2.0, -10.0, 2.0, 10.0)])   # a wall 2 m ahead of the sensor at the origin


def wall_mm(steps) -> np.ndarray:
    """Hand-computed ground truth: step s looks at a = (s-384)·2π/1024 and meets the wall
    x = 2 m after 2000/cos(a) mm; beyond 5600 mm the device reports code 0."""
    a = (np.asarray(steps) - 384) * 2 * math.pi / 1024
    d = 2000.0 / np.cos(a)
    return np.where((np.abs(a) < math.pi / 2) & (d <= 5600), np.rint(d), 0).astype(int)


@pytest.fixture
def emulator():
    emus = []

    def make(*args, **kw):
        emu = UrgEmulator(*args, **kw)
        emus.append(emu)
        return emu

    yield make
    for emu in emus:
        emu.close()


def port_of(emu, transport):
    return emu.serve_pty() if transport == "pty" else f"127.0.0.1:{emu.serve_tcp(0)}"


def on_sim(emu, **kw) -> UrgDriver:
    """A driver on the emulator's in-memory line and simulated clock."""
    return UrgDriver("memory", clock=emu.clock, open_line=emu.open_link, **kw)


def eventually(condition, timeout=10.0):
    """Wait (on the wall clock, for the reader thread) until condition() holds."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "condition not met"
        time.sleep(0.001)


@pytest.mark.wall
@pytest.mark.parametrize("transport", ["pty", "tcp"])
def test_full_scan_equals_ground_truth(emulator, transport):
    emu = emulator(WALL, scan_period=0.02)        # 50 scans/s on the wall clock
    t0 = time.monotonic_ns()
    with UrgDriver(port_of(emu, transport)) as drv:
        scan = drv.wait_for_scan(5)
        assert scan is not None, drv.last_error
        t1 = time.monotonic_ns()
        stats = drv.stats
    assert len(scan) == 682 and (scan.start, scan.end, scan.cluster) == (44, 725, 1)
    assert scan.raw.tolist() == wall_mm(np.arange(44, 726)).tolist()
    assert np.array_equal(scan.raw, emu.expected(scan.device_time_ms, 44, 725))
    # straight ahead 2.000 m, 45° to the left 2.828 m; beyond ±69° (2/cos > 5.6) no echo
    assert scan.ranges_m[384 - 44] == 2.0 and scan.angles[384 - 44] == 0.0
    assert scan.ranges_m[384 + 128 - 44] == pytest.approx(2.828)
    assert np.isnan(scan.ranges_m[0]) and scan.error_codes[0] == 0
    assert t0 < scan.host_time_ns < t1
    assert stats.connects == 1 and stats.dropped == 0 and stats.timeouts == 0
    assert drv.info["PP"]["AFRT"] == "384"


def sim(emulator, *args, **kw):
    return emulator(*args, clock=SimClock(), **kw)


def test_two_character_scans(emulator):
    emu = sim(emulator, WALL)
    with on_sim(emu, encoding=2) as drv:
        scan = drv.wait_for_scan(5)
    assert scan is not None
    # 2-character values stop at 4095 mm: beyond (|a| > acos(2/4.095) = 60.8°) code 0
    truth = wall_mm(np.arange(44, 726))
    assert scan.raw.tolist() == np.where(truth > 4095, 0, truth).tolist()
    assert scan.raw[384 - 44] == 2000


@pytest.mark.parametrize("encoding", [3, 2])
def test_single_scan_mode_gd_gs(emulator, encoding):
    emu = sim(emulator, WALL)
    with on_sim(emu, start=300, end=468, encoding=encoding, mode="single") as drv:
        first = drv.wait_for_scan(5)
        second = drv.wait_for_scan(5, newer_than=first.seq)
        stats = drv.stats
    assert first.raw.tolist() == wall_mm(np.arange(300, 469)).tolist()
    assert second.device_time_ms > first.device_time_ms
    # GD asked again before the next scan was complete returns the same scan: not published
    assert stats.repeats >= 1


def test_clustered_scan_angles_are_group_centres(emulator):
    emu = sim(emulator, WALL)
    with on_sim(emu, cluster=3) as drv:
        scan = drv.wait_for_scan(5)
    assert len(scan) == 228                       # ceil(682 / 3)
    assert np.array_equal(scan.raw, emu.expected(scan.device_time_ms, 44, 725, 3))
    # the first group holds steps 44, 45, 46: centre step 45; the last holds only 725
    assert scan.steps[0] == 45 and scan.steps[-1] == 725
    assert scan.angles[0] == pytest.approx((45 - 384) * 2 * math.pi / 1024)
    # each group reports its nearest valid step: min of 2000/cos over the group
    assert scan.raw[113] == wall_mm(np.arange(383, 386)).min()


def fault_after(first_seq, fault):
    """on_scan hook: inject `fault` once, right after scan `first_seq` (in the reader thread,
    so it lands on the very next scan)."""
    def hook(scan):
        if scan.seq == first_seq:
            fault()
    return hook


def test_corrupted_checksum_scan_is_skipped_and_the_next_used(emulator):
    emu = sim(emulator, WALL)
    seen = []
    hook = fault_after(1, lambda: emu.corrupt_next(1))
    with on_sim(emu, on_scan=lambda s: (seen.append(s), hook(s))) as drv:
        eventually(lambda: len(seen) >= 4)
        stats = drv.stats
    a, b, c = seen[:3]
    assert stats.checksum_errors == 1 and stats.connects == 1
    assert b.raw.tolist() == wall_mm(np.arange(44, 726)).tolist()
    assert b.device_time_ms - a.device_time_ms == 200          # the scan between: dropped
    gaps = np.diff([s.device_time_ms for s in seen]).tolist()
    assert gaps.count(200) == 1 and set(gaps) == {100, 200}   # exactly one scan missing
    assert c.seq == b.seq + 1


def test_truncated_scan_is_dropped(emulator):
    emu = sim(emulator, WALL)
    seen = []
    hook = fault_after(1, lambda: emu.truncate_next(1))
    with on_sim(emu, on_scan=lambda s: (seen.append(s), hook(s))) as drv:
        eventually(lambda: len(seen) >= 2)
        stats = drv.stats
    a, b = seen[:2]
    assert stats.truncated == 1 and stats.dropped == 1
    assert b.device_time_ms - a.device_time_ms == 200
    assert len(b) == 682


def test_silent_device_times_out_and_the_driver_reconnects(emulator):
    emu = sim(emulator, WALL)
    seen = []
    hook = fault_after(1, lambda: emu.go_silent(1.0))
    with on_sim(emu, timeout=0.4, reply_timeout=0.3,
                on_scan=lambda s: (seen.append(s), hook(s))) as drv:
        eventually(lambda: len(seen) >= 2)
        stats = drv.stats
    a, b = seen[:2]
    assert stats.timeouts >= 1 and stats.connects >= 2
    assert b.device_time_ms - a.device_time_ms >= 1000


@pytest.mark.wall
def test_tcp_disconnect_is_survived(emulator):
    emu = emulator(WALL, scan_period=0.02)
    with UrgDriver(f"127.0.0.1:{emu.serve_tcp(0)}") as drv:
        a = drv.wait_for_scan(5)
        before = drv.stats
        emu.disconnect()
        b = drv.wait_for_scan(5, newer_than=a.seq)
        stats = drv.stats
    assert b is not None and stats.disconnects == 1 and stats.connects == 2
    # counters carry over the reconnect: VV, PP, II, QT, SS?, MD ack and scans again
    assert stats.replies >= before.replies + 6 and stats.scans > before.scans
    assert b.raw.tolist() == a.raw.tolist()


def test_in_memory_disconnect_is_survived(emulator):
    emu = sim(emulator, WALL)
    seen = []
    hook = fault_after(2, emu.disconnect)
    with on_sim(emu, on_scan=lambda s: (seen.append(s), hook(s))) as drv:
        eventually(lambda: len(seen) >= 3)
        stats = drv.stats
    assert stats.disconnects == 1 and stats.connects == 2
    # lines opened: at 115200 (no answer from the unit at 19200), at 19200, then after the
    # drop at 115200 at once (the unit kept the rate set with SS)
    assert emu.connections == 3
    assert seen[2].raw.tolist() == seen[0].raw.tolist()


def test_no_device_never_raises(tmp_path):
    drv = UrgDriver(str(tmp_path / "ttyNONE")).start()
    eventually(lambda: drv.stats.disconnects >= 2)
    assert drv.latest() is None
    drv.close()
    drv2 = UrgDriver("127.0.0.1:9").start()          # nothing listens on the discard port
    eventually(lambda: drv2.stats.disconnects >= 1)
    assert drv2.latest() is None
    drv2.close()


@pytest.mark.parametrize("state", ["scip1", "tm", "streaming"])
def test_handshake_from_any_state(emulator, state):
    emu = sim(emulator, WALL, scip1=(state == "scip1"))
    if state == "tm":
        emu.device.receive(b"TM0", 0.0)
        emu.device.due(0.0)
    if state == "streaming":
        emu.device.receive(b"MS0000076800000", 0.0)   # another client's stream
    with on_sim(emu) as drv:
        scan = drv.wait_for_scan(5)
        stats = drv.stats
    assert scan is not None, drv.last_error
    assert not emu.device.scip1 and not emu.device.tm_mode
    assert stats.connects == 1
    assert scan.raw.tolist() == wall_mm(np.arange(44, 726)).tolist()


def test_bit_rate_switch_and_laser_off_on_close(emulator):
    emu = sim(emulator, WALL, baudrate=19200)
    with on_sim(emu, baudrate=115200) as drv:
        assert drv.wait_for_scan(5) is not None
        assert emu.device.baudrate == 115200
        assert drv.info["II"]["SBPS"] == "115200[bps]"
        assert emu.device.laser
        stats = drv.stats
    assert not emu.device.laser and emu.device.stream is None   # QT on close
    # the line opened at 115200 first got no answer from the unit at 19200 (a timeout of
    # the handshake, no connect), then at the fallback 19200 the handshake switched it
    assert stats.connects == 1 and emu.connections == 2


def test_a_unit_left_at_another_rate_is_found_by_the_fallback_rates(emulator):
    emu = sim(emulator, WALL, baudrate=57600)          # as after an SS057600 by someone else
    with on_sim(emu, baudrate=115200) as drv:
        scan = drv.wait_for_scan(5)
    assert scan is not None and emu.device.baudrate == 115200
    assert emu.connections == 3                         # 115200, 19200, then 57600


def test_wire_speed_short_scan(emulator):
    """Paced at the real bit rate (19200 until SS115200 is accepted): still decodes."""
    emu = emulator(WALL, wire_speed=True, baudrate=19200, scan_period=0.02)
    with UrgDriver(emu.serve_pty(), start=374, end=394) as drv:
        scan = drv.wait_for_scan(8)
    assert scan is not None and scan.raw.tolist() == wall_mm(np.arange(374, 395)).tolist()


def test_wire_speed_in_memory_full_scans_skip_while_the_wire_is_busy(emulator):
    # 2137 bytes at 115200 baud take 185.5 ms > the 100 ms scan period: every other scan is
    # skipped (device clock 200 ms apart), and each arrives 70.9 ms (beam to step 725) plus
    # its wire time after its step 0
    emu = sim(emulator, WALL, wire_speed=True)
    seen = []
    with on_sim(emu, on_scan=seen.append):
        eventually(lambda: len(seen) >= 4)
    gaps = np.diff([s.device_time_ms for s in seen[1:4]]).tolist()
    assert gaps == [200, 200] and emu.device.scans_skipped >= 2
    t0 = emu.device._t0
    age = seen[2].host_time_ns / 1e9 - (t0 + seen[2].device_time_ms / 1e3)
    assert age == pytest.approx(726 / 1024 * 0.1 + 2137 * 10 / 115200, abs=0.021)
    assert seen[2].raw.tolist() == wall_mm(np.arange(44, 726)).tolist()


def test_latest_is_never_half_written(emulator):
    emu = sim(emulator, WALL)
    seen = []

    def moved(scan):                          # the sensor moves between scans
        seen.append(scan.seq)
        emu.set_pose(0.01 * (scan.seq % 50), 0.0, 0.0)

    with on_sim(emu, cluster=2, on_scan=moved) as drv:
        drv.wait_for_scan(5)
        bad = []
        done = threading.Event()

        def consumer():
            while not done.is_set():
                s = drv.latest()
                if len(s.raw) != 341 or len(s.angles) != 341 or s.raw.flags.writeable:
                    bad.append(s)
        threads = [threading.Thread(target=consumer) for _ in range(2)]
        for t in threads:
            t.start()
        eventually(lambda: len(seen) >= 40)
        done.set()
        for t in threads:
            t.join()
        last = drv.latest()
    assert not bad
    assert np.array_equal(last.raw, emu.expected(last.device_time_ms, 44, 725, 2))


def test_make_scan_error_codes_and_port_specs():
    s = make_scan(np.array([0, 19, 20, 5600]), start=383, end=386, cluster=1,
                  host_time_ns=5, device_time_ms=7)
    assert s.error_codes.tolist() == [0, 19, -1, -1]
    assert np.isnan(s.ranges_m[:2]).all() and s.ranges_m[2:].tolist() == [0.02, 5.6]
    assert s.angles[1] == 0.0
    assert parse_port_spec("/dev/ttyACM0") == ("serial", "/dev/ttyACM0", 0)
    assert parse_port_spec("192.168.0.10:10940") == ("tcp", "192.168.0.10", 10940)
    assert parse_port_spec("tcp://localhost:10940") == ("tcp", "localhost", 10940)
    with pytest.raises(ValueError, match="encoding"):
        UrgDriver("/dev/null", encoding=4)
    with pytest.raises(ValueError, match="step range"):
        UrgDriver("/dev/null", start=500, end=100)


# ---- garbled bytes on the wire, the age of the latest scan ----------------------------------

def _values(data: bytes) -> tuple[int, np.ndarray]:
    reply = scip.reply_from_lines(scip.Framer().feed(data)[0])
    return scip.parse_scan_payload(reply.payload, 3)


def _rebuilt(data: bytes, values) -> bytes:
    """The MD scan message `data` with other values, every checksum right."""
    ts, _ = _values(data)
    return scip.format_reply(data.split(b"\n", 1)[0], "99", scip.scan_payload(ts, values, 3))


def _swapped(data: bytes) -> bytes:
    """Two characters of one value swapped inside a data line: every sum stays right, the
    value leaves 20..5600 mm."""
    lines = data.split(b"\n")
    for i in range(3 + 15, len(lines) - 2):
        offset = (i - 3) * 64
        for p in range(-offset % 3, 63, 3):
            line = bytearray(lines[i])
            line[p], line[p + 1] = line[p + 1], line[p]
            if line != lines[i] and scip.decode(bytes(line[p:p + 3])) > 5600:
                assert scip.check_line(bytes(line))          # the sum does not see it
                lines[i] = bytes(line)
                return b"\n".join(lines)
    raise AssertionError("no value to swap")


def garbler(seed: int):
    """Mutations of scan messages as sent: (kind, function)."""
    rng = np.random.default_rng(seed)

    def noise(n):
        return rng.integers(0, 256, n, dtype=np.uint8).tobytes()
    return [
        ("one value short", lambda d: _rebuilt(d, _values(d)[1][:-1])),
        ("6 m", lambda d: _rebuilt(d, np.where(np.arange(682) == 100, 6000, _values(d)[1]))),
        ("swapped characters", _swapped),
        ("cut", lambda d: d[:int(rng.integers(1, len(d) - 2))]),
        ("random end", lambda d: d[:int(rng.integers(1, len(d)))] + noise(200).replace(b"\n", b"")),
        ("inserted bytes", lambda d: (lambda p: d[:p] + noise(int(rng.integers(1, 40))) + d[p:])(
            int(rng.integers(20, len(d) - 2)))),
    ]


@pytest.mark.wall
def test_garbled_bytes_on_a_pty_never_become_a_scan_nor_cost_the_next(emulator):
    # the emulator writes every other scan message garbled into the pty (the driver reads it
    # through pyserial as from the device): a scan one value short or with a 6 m value (right
    # checksums both), two characters swapped (the 6-bit sums do not see it), a cut message
    # (no end), random bytes in place of its end, bytes inserted. None is delivered, each is
    # counted, and the clean scan after each arrives.
    emu = emulator(WALL, scan_period=0.02)
    kinds = garbler(7)
    sent = []                                 # (device timestamp, kind or None), as sent

    def mutate(data):
        ts, _ = _values(data)
        n = len(sent)
        kind = kinds[(n // 2) % len(kinds)] if n % 2 and n < 2 * 60 else None
        sent.append((ts, kind and kind[0]))
        return data if kind is None else kind[1](data)

    emu.faults.mutate = mutate
    seen = []
    with UrgDriver(emu.serve_pty(), on_scan=seen.append) as drv:
        eventually(lambda: len(sent) > 2 * 60 + 4 and seen and seen[-1].device_time_ms
                   > sent[2 * 60 + 1][0], timeout=30)
        stats = drv.stats
    kind_of = dict(sent)
    got = [s.device_time_ms for s in seen]
    assert all(kind_of[t] is None for t in got)                 # nothing garbled delivered
    for s in seen:
        assert np.array_equal(s.raw, emu.expected(s.device_time_ms, 44, 725))
    clean = [t for t, k in sent if k is None and got[0] <= t <= got[-1]]
    assert got == clean                                         # and no clean scan lost
    assert stats.wrong_length == 10 and stats.out_of_range == 20
    assert stats.dropped >= 60 and stats.connects == 1 and stats.timeouts == 0


def test_after_a_hang_up_latest_says_how_old_it_is(emulator):
    emu = sim(emulator, WALL)
    seen = []
    hook = fault_after(2, lambda: emu.go_silent(1e6))        # hung for good after scan 2
    with on_sim(emu, max_age=1.0, on_scan=lambda s: (seen.append(s), hook(s))) as drv:
        eventually(lambda: drv.stats.timeouts >= 2)
        age = drv.age()
        stale, fresh_only = drv.latest(None), drv.latest()
        eventually(lambda: drv.age() > age + 1.0)               # and it keeps growing
        stats = drv.stats
    assert len(seen) == 2 and stale is seen[-1]
    assert age > 1.0 and fresh_only is None                   # older than max_age: None
    assert stats.scans == 2


def test_the_age_of_a_fresh_scan_is_its_time_since_arrival(emulator):
    emu = sim(emulator, WALL)
    with on_sim(emu, max_age=1.0) as drv:
        scan = drv.wait_for_scan(5)
        assert scan is not None and drv.latest() is not None    # scans keep coming: fresh
        assert 0 <= drv.age() <= 1.0
    assert drv.latest(max_age=None) is not None
    assert UrgDriver("memory").age() is None and UrgDriver("memory").latest() is None


@pytest.mark.wall
def test_the_driver_negotiates_the_bit_rate_of_the_pty(emulator):
    # the emulated unit powers on at 19200 and understands nothing at another rate: the driver
    # finds it at 19200 (after no answer at 115200), switches both with SS115200
    import termios
    emu = emulator(WALL, scan_period=0.02, baudrate=19200)
    path = emu.serve_pty()
    with UrgDriver(path, baudrate=115200) as drv:
        scan = drv.wait_for_scan(8)
        assert scan is not None, drv.last_error
        speed = termios.tcgetattr(emu._link.slave)[5]
        stats = drv.stats
    assert speed == termios.B115200 and emu.device.baudrate == 115200
    assert drv.info["II"]["SBPS"] == "115200[bps]"
    assert stats.connects == 1 and stats.connect_failures + stats.timeouts == 0


@pytest.mark.wall
def test_laser_scanner_fresh_goes_false_when_the_unit_stops_answering(emulator):
    # the block's `fresh` (a safety levels file's input) is 1 while scans come and drops to
    # 0 once the newest is older than max_age; `age` keeps growing; the last scan stays
    from blockflow.block import make
    emu = emulator(WALL, scan_period=0.02)
    block, _ = make("laser_scanner", {"port": emu.serve_pty(), "max_age": "300ms"}, dt=0.17)
    block.start()
    try:
        def ticked(condition):
            def check():
                block.step(time.monotonic_ns())
                return condition()
            return check
        eventually(ticked(lambda: block.fresh.value == 1.0 and block.scans >= 1), 15)
        assert 0 <= block.age.value <= 0.3
        emu.go_silent(1e6)
        eventually(ticked(lambda: block.fresh.value == 0.0), 15)
        scans, ranges = block.scans, block.ranges.value.copy()
        eventually(ticked(lambda: block.age.value > 0.6), 15)
        assert block.fresh.value == 0.0 and block.scans == scans
        assert np.array_equal(block.ranges.value, ranges, equal_nan=True)
        assert block.age.timestamp > block.ranges.timestamp
    finally:
        block.close()


def test_single_mode_a_gd_reply_that_never_ends_costs_one_request(emulator):
    # a GD reply cut short (no LF LF) leaves the request waiting: at its timeout the partial
    # reply is dropped (counted as incomplete) and the next GD gets its own scan, without a
    # reconnect, and the cut one's lines do not stick to the next reply
    emu = sim(emulator, WALL)
    cut = []

    def mutate(data):
        if not cut and len(data) > 1000:
            cut.append(_values(data)[0])
            return data[:1000]
        return data
    seen = []
    with on_sim(emu, mode="single", on_scan=seen.append) as drv:
        emu.faults.mutate = mutate
        eventually(lambda: cut and len(seen) >= 3)
        stats = drv.stats
    assert stats.incomplete == 1 and stats.connects == 1 and stats.timeouts == 0
    for s in seen:
        assert len(s) == 682 and np.array_equal(s.raw, emu.expected(s.device_time_ms, 44, 725))


def test_a_scan_of_256_of_257_values_is_not_delivered(emulator):
    # steps 0..768 in groups of 3 are 257 values; the unit sends one scan with the last one
    # missing, every checksum right: dropped as wrong_length, the next delivered
    emu = sim(emulator, WALL)
    short = []

    def mutate(data):
        ts, values = _values(data)
        if not short and len(values) == 257:
            short.append(ts)
            return scip.format_reply(data.split(b"\n", 1)[0], "99",
                                     scip.scan_payload(ts, values[:256], 3))
        return data
    emu.faults.mutate = mutate
    seen = []
    with on_sim(emu, start=0, end=768, cluster=3, on_scan=seen.append) as drv:
        eventually(lambda: short and len(seen) >= 2)
        stats = drv.stats
    assert stats.wrong_length == 1 and short[0] not in [s.device_time_ms for s in seen]
    assert all(len(s) == 257 for s in seen)


def test_single_mode_a_late_gd_reply_is_not_taken_for_the_next_ones(emulator):
    # the unit answers nothing for 1.8 s after scan 1: the GD sent 0.5 s later times out
    # (1 s), the next is sent, and both replies come at 1.8 s, the late one first. Without a
    # tag per GD it was taken for the waiting one's, and from then on every scan was the
    # previous GD's reply (a period older than it looked, for good)
    emu = sim(emulator, WALL)
    seen = []
    hook = fault_after(1, lambda: emu.answer_late(1.8))
    with on_sim(emu, mode="single", period=0.5,
                on_scan=lambda s: (seen.append((s, emu.clock.now())), hook(s))) as drv:
        eventually(lambda: len(seen) >= 8)
        stats = drv.stats
    t0 = emu.device._t0
    ages = [received - (t0 + scan.device_time_ms / 1000) for scan, received in seen]
    assert max(ages[-5:]) < 0.25 and stats.discarded == 1 and stats.connects == 1


def test_a_line_that_never_pauses_is_no_reply():
    # noise without a pause (a wrong bit rate, another device on the port): the request
    # waited for as long as bytes came, and with it the fall-back rates, the reconnect and
    # close()
    import os
    import tty
    from blockflow.io.urg.client import ScipClient, ScipTimeout
    from blockflow.io.urg.transport import SerialTransport

    master, slave = os.openpty()
    tty.setraw(slave)
    stop = threading.Event()

    def noise():
        os.set_blocking(master, False)
        while not stop.is_set():
            try:
                os.write(master, bytes(0x80 | (i * 37 & 0x7F) for i in range(64)))
                os.read(master, 4096)             # what the host writes
            except OSError:
                pass
            time.sleep(0.005)
    threading.Thread(target=noise, daemon=True).start()
    transport = SerialTransport(os.ttyname(slave), 115200)
    client = ScipClient(transport, reply_timeout=0.3)
    outcome = []

    def ask():
        try:
            client.request("QT")
        except ScipTimeout as error:
            outcome.append(error)
    asking = threading.Thread(target=ask, daemon=True)
    asking.start()
    asking.join(30)                                          # (a hang guard)
    stop.set()
    transport.close()
    os.close(master)
    os.close(slave)
    assert outcome and client.stats.bytes_received > 0


def test_a_bit_rate_the_urg_04lx_has_not_is_refused_before_the_start(tmp_path, capsys):
    # 38400 passed `blockflow validate`; at the start SS answered 04, and the driver tried
    # the handshake again and again, never a scan
    from blockflow.cli import main

    graph = tmp_path / "laser.yaml"
    graph.write_text("blockflow: 1\ndomains: {laser: {period: 100ms}}\nblocks:\n"
                     "  laser: {type: laser_scanner, params: {port: /dev/null,\n"
                     "                                        baudrate: 38400}}\n")
    assert main(["validate", str(graph)]) == 1
    err = capsys.readouterr().err
    assert f"{graph}:5:" in err and "baudrate" in err and "115200" in err
    with pytest.raises(ValueError, match="baudrate 38400: the URG-04LX's are 19200, 57600, 115200"):
        UrgDriver("/dev/null", baudrate=38400)


def test_a_pp_reply_of_no_resolution_is_said_and_the_urg_04lxs_used(emulator, caplog):
    # ARES:0 with every checksum right: each scan was a ZeroDivisionError, counted as an
    # internal error ("a bug in blockflow"), and the driver reconnected for ever
    emu = sim(emulator, WALL)
    emu.device.parameters["ARES"] = "0"
    seen = []
    with on_sim(emu, on_scan=seen.append) as drv:
        eventually(lambda: len(seen) >= 2)
        stats = drv.stats
    assert stats.internal_errors == 0 and stats.connects == 1
    assert seen[0].raw.tolist() == wall_mm(np.arange(44, 726)).tolist()
    assert seen[0].angles[384 - 44] == 0.0                  # the URG-04LX's front, 384 of 1024
    assert "PP says AFRT 384, ARES 0" in caplog.text


def test_a_scan_with_a_garbled_echo_is_a_dropped_scan(emulator):
    # the echo has no checksum: a scan whose echo lost a character was discarded as "not
    # for us", counted nowhere a user looks (every other scan gone, the summary all 0)
    emu = sim(emulator, WALL)
    sent = [0]

    def mutate(data):
        sent[0] += 1
        return data if sent[0] % 2 else data[:5] + b"5" + data[6:]      # MD004... -> MD005...
    emu.faults.mutate = mutate
    seen = []
    with on_sim(emu, on_scan=seen.append) as drv:
        eventually(lambda: len(seen) >= 6)
        stats = drv.stats
    assert stats.malformed >= 5 and stats.dropped == stats.malformed and stats.discarded == 0
    assert set(np.diff([s.device_time_ms for s in seen]).tolist()) == {200}   # every other one


def test_a_handshake_with_a_unit_still_streaming_at_19200_waits_for_the_scan():
    # a reconnect: the unit streams full scans (~1.1 s each at 19200 baud); the QT's reply
    # leaves after the scan on the wire. The request's deadline (1 s, held while bytes come
    # since 32ac122) ran out first: a failed connect of 4.4 s (the fall-back rates tried)
    from blockflow.io.urg.client import ScipClient

    emu = UrgEmulator(WALL, clock=SimClock(), wire_speed=True, baudrate=19200)
    try:
        streaming = ScipClient(emu.open_link(19200), clock=emu.clock)
        streaming.handshake(None)
        streaming.start_continuous()
        assert streaming.read_scan(emu.clock.now() + 3) is not None
        line = emu.open_link(19200)
        got = 0
        while got < 2200:                     # a scan is 2137 bytes: the next one just began
            got += len(line.read())
        client = ScipClient(line, clock=emu.clock, reply_timeout=1.0)
        assert client.handshake(None) == "scip2"
    finally:
        emu.close()


def test_a_pp_reply_of_a_zero_padded_front_is_taken_without_a_word(emulator, caplog):
    # AFRT:0384 is 384: it was said to be no front step (the text was compared, not the number)
    emu = sim(emulator, WALL)
    emu.device.parameters["AFRT"] = "0384"
    seen = []
    with on_sim(emu, on_scan=seen.append):
        eventually(lambda: len(seen) >= 1)
    assert seen[0].angles[384 - 44] == 0.0 and "PP says" not in caplog.text
