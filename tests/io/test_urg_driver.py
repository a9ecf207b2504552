"""UrgDriver end to end against the emulator, over a pty and over TCP (loopback)."""

import math
import threading
import time

import numpy as np
import pytest

from blockflow.io.urg.driver import UrgDriver, make_scan, parse_port_spec
from blockflow.sim.urg_emulator import UrgEmulator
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


@pytest.mark.parametrize("transport", ["pty", "tcp"])
def test_full_scan_equals_ground_truth(emulator, transport):
    emu = emulator(WALL)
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


def test_two_character_scans(emulator):
    emu = emulator(WALL)
    with UrgDriver(emu.serve_pty(), encoding=2) as drv:
        scan = drv.wait_for_scan(5)
    assert scan is not None
    # 2-character values stop at 4095 mm: beyond (|a| > acos(2/4.095) = 60.8°) code 0
    truth = wall_mm(np.arange(44, 726))
    assert scan.raw.tolist() == np.where(truth > 4095, 0, truth).tolist()
    assert scan.raw[384 - 44] == 2000


@pytest.mark.parametrize("encoding", [3, 2])
def test_single_scan_mode_gd_gs(emulator, encoding):
    emu = emulator(WALL)
    with UrgDriver(emu.serve_pty(), start=300, end=468, encoding=encoding,
                   mode="single") as drv:
        first = drv.wait_for_scan(5)
        second = drv.wait_for_scan(5, newer_than=first.seq)
    assert first.raw.tolist() == wall_mm(np.arange(300, 469)).tolist()
    assert second.device_time_ms > first.device_time_ms


def test_clustered_scan_angles_are_group_centres(emulator):
    emu = emulator(WALL)
    with UrgDriver(emu.serve_pty(), cluster=3) as drv:
        scan = drv.wait_for_scan(5)
    assert len(scan) == 228                       # ceil(682 / 3)
    assert np.array_equal(scan.raw, emu.expected(scan.device_time_ms, 44, 725, 3))
    # the first group holds steps 44, 45, 46: centre step 45; the last holds only 725
    assert scan.steps[0] == 45 and scan.steps[-1] == 725
    assert scan.angles[0] == pytest.approx((45 - 384) * 2 * math.pi / 1024)
    # each group reports its nearest valid step: min of 2000/cos over the group
    assert scan.raw[113] == wall_mm(np.arange(383, 386)).min()


def test_corrupted_checksum_scan_is_skipped_and_the_next_used(emulator):
    emu = emulator(WALL)
    seen = []
    with UrgDriver(emu.serve_pty(), on_scan=seen.append) as drv:
        a = drv.wait_for_scan(5)
        emu.corrupt_next(1)
        b = drv.wait_for_scan(5, newer_than=a.seq)
        c = drv.wait_for_scan(5, newer_than=b.seq)
        stats = drv.stats
    assert stats.checksum_errors == 1 and stats.connects == 1
    assert b.raw.tolist() == wall_mm(np.arange(44, 726)).tolist()
    stamps = [s.device_time_ms for s in seen]
    gaps = np.diff(stamps).tolist()
    assert gaps.count(200) == 1 and set(gaps) == {100, 200}   # exactly one scan missing
    assert c.seq == b.seq + 1


def test_truncated_scan_is_dropped(emulator):
    emu = emulator(WALL)
    with UrgDriver(emu.serve_pty()) as drv:
        a = drv.wait_for_scan(5)
        emu.truncate_next(1)
        b = drv.wait_for_scan(5, newer_than=a.seq)
        stats = drv.stats
    assert stats.truncated == 1 and stats.dropped == 1
    assert b.device_time_ms - a.device_time_ms == 200
    assert len(b) == 682


def test_silent_device_times_out_and_the_driver_reconnects(emulator):
    emu = emulator(WALL)
    with UrgDriver(emu.serve_pty(), timeout=0.4, reply_timeout=0.3) as drv:
        a = drv.wait_for_scan(5)
        emu.go_silent(1.0)
        b = drv.wait_for_scan(6, newer_than=a.seq)
        stats = drv.stats
    assert b is not None
    assert stats.timeouts >= 1 and stats.connects >= 2
    assert b.device_time_ms - a.device_time_ms >= 1000


def test_tcp_disconnect_is_survived(emulator):
    emu = emulator(WALL)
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


def test_no_device_never_raises(tmp_path):
    drv = UrgDriver(str(tmp_path / "ttyNONE")).start()
    time.sleep(0.3)
    assert drv.latest() is None and drv.stats.disconnects >= 2
    drv.close()
    drv2 = UrgDriver("127.0.0.1:9").start()          # nothing listens on the discard port
    time.sleep(0.2)
    assert drv2.latest() is None and drv2.stats.disconnects >= 1
    drv2.close()


@pytest.mark.parametrize("state", ["scip1", "tm", "streaming"])
def test_handshake_from_any_state(emulator, state):
    emu = emulator(WALL, scip1=(state == "scip1"))
    if state == "tm":
        emu.device.receive(b"TM0", time.monotonic())
        emu.device.due(time.monotonic())
    if state == "streaming":
        emu.device.receive(b"MS0000076800000", time.monotonic())   # another client's stream
    with UrgDriver(emu.serve_pty()) as drv:
        scan = drv.wait_for_scan(5)
        stats = drv.stats
    assert scan is not None, drv.last_error
    assert not emu.device.scip1 and not emu.device.tm_mode
    assert stats.connects == 1
    assert scan.raw.tolist() == wall_mm(np.arange(44, 726)).tolist()


def test_bit_rate_switch_and_laser_off_on_close(emulator):
    emu = emulator(WALL, baudrate=19200)
    with UrgDriver(emu.serve_pty(), baudrate=115200) as drv:
        assert drv.wait_for_scan(5) is not None
        assert emu.device.baudrate == 115200
        assert drv.info["II"]["SBPS"] == "115200[bps]"
        assert emu.device.laser
    time.sleep(0.2)
    assert not emu.device.laser and emu.device.stream is None   # QT on close


def test_wire_speed_short_scan(emulator):
    """Paced at the real bit rate (19200 until SS115200 is accepted): still decodes."""
    emu = emulator(WALL, wire_speed=True, baudrate=19200)
    with UrgDriver(emu.serve_pty(), start=374, end=394) as drv:
        scan = drv.wait_for_scan(8)
    assert scan is not None and scan.raw.tolist() == wall_mm(np.arange(374, 395)).tolist()


def test_latest_is_never_half_written(emulator):
    emu = emulator(WALL)
    with UrgDriver(emu.serve_pty(), cluster=2) as drv:
        drv.wait_for_scan(5)
        bad = []
        stop = time.monotonic() + 0.6

        def consumer():
            while time.monotonic() < stop:
                s = drv.latest()
                if len(s.raw) != 341 or len(s.angles) != 341 or s.raw.flags.writeable:
                    bad.append(s)
        threads = [threading.Thread(target=consumer) for _ in range(2)]
        for t in threads:
            t.start()
        for k in range(5):
            emu.set_pose(0.1 * k, 0.0, 0.0)
            time.sleep(0.1)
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
