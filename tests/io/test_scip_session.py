"""The driver against the real URG-04LX session (tests/data/scip/), through a pty.

The recorded device bytes are written to the master side of a pseudo-terminal in chunks of
random (seeded) sizes; the driver's client reads the slave side through pyserial exactly as it
would read /dev/ttyACM0.
"""

import ast
import math
import os
import select
import threading
import time
import tty

import numpy as np
import pytest

from blockflow.io.urg import scip
from blockflow.io.urg.client import ScipClient
from blockflow.io.urg.transport import SerialTransport
from scip_reference import reference_dir


REF = reference_dir()
READS = (REF / "urg04lx_session_reads.txt").read_bytes()


def recorded_writes() -> bytes:
    out = b""
    for line in (REF / "urg04lx_session_writes.txt").read_text().splitlines():
        if line.startswith("0") or line.startswith("1"):
            out += ast.literal_eval(line.split(" ", 1)[1])
    return out


def recorded_replies() -> list[bytes]:
    return [b"\n".join(lines) + b"\n\n" for lines in scip.Framer().feed(READS)]


class ReplayDevice(threading.Thread):
    """Answers each command line written to the pty with the next recorded reply, sent in
    chunks of random size with short random pauses."""

    def __init__(self, master: int, replies: list[bytes], seed: int):
        super().__init__(daemon=True)
        self.master, self.replies = master, list(replies)
        self.rng = np.random.default_rng(seed)
        self.received = b""
        self.mismatch = None
        self.chunks = 0

    def run(self):
        splitter = scip.LineSplitter()
        deadline = time.monotonic() + 20
        while self.replies and time.monotonic() < deadline:
            r, _, _ = select.select([self.master], [], [], 0.1)
            if not r:
                continue
            data = os.read(self.master, 1024)
            self.received += data
            for line in splitter.feed(data):
                if not line:
                    continue
                reply = self.replies.pop(0)
                if not reply.startswith(line + b"\n"):
                    self.mismatch = (line, reply[:20])
                    return
                pos = 0
                while pos < len(reply):
                    n = int(self.rng.integers(1, 300))
                    os.write(self.master, reply[pos:pos + n])
                    self.chunks += 1
                    pos += n
                    if self.rng.random() < 0.5:
                        time.sleep(float(self.rng.random()) * 0.003)


@pytest.fixture
def pty_pair():
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    yield master, path
    os.close(master)
    os.close(slave)


@pytest.mark.wall
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_driver_decodes_every_reply_of_the_real_session(pty_pair, seed):
    master, path = pty_pair
    device = ReplayDevice(master, recorded_replies(), seed)
    device.start()
    transport = SerialTransport(path, 115200)
    client = ScipClient(transport, reply_timeout=5.0)
    t_before = time.monotonic_ns()
    try:
        vv1 = client.version()
        vv2 = client.version()
        pp1 = client.parameters()
        ii1 = client.status_info()
        bm = client.laser_on()
        cr = client.set_motor_speed(0)
        vv3 = client.version()
        pp2 = client.parameters()
        ii2 = client.status_info()
        scan = client.get_scan(44, 725, 1, 3)
    finally:
        transport.close()
    device.join(5)
    assert device.mismatch is None
    # the client sent exactly what the real host sent
    assert device.received == recorded_writes()
    assert device.chunks > 10      # more chunks than replies: replies were cut up

    assert vv1 == vv2 == vv3 == {
        "VEND": "Hokuyo Automatic Co.,Ltd.", "PROD": "SOKUIKI Sensor URG-04LX",
        "FIRM": "3.1.04(02/Aug./2007)", "PROT": "SCIP 2.0", "SERI": "H0706400"}
    assert pp1 == pp2 == {
        "MODL": "URG-04LX(Hokuyo Automatic Co.,Ltd.)", "DMIN": "20", "DMAX": "5600",
        "ARES": "1024", "AMIN": "44", "AMAX": "725", "AFRT": "384", "SCAN": "600"}
    assert ii1["SBPS"] == "19200[bps]<-Default setting by user"
    assert ii1["LASR"] == "ON" and ii1["STAT"] == "Sensor works well."
    assert (ii1["TIME"], ii2["TIME"]) == ("6A5404", "6A55F8")
    assert bm == "02"      # BM answered 02R: the laser was already on
    assert cr == "03"      # CR00 answered 03S: already at that speed

    # GD0044072501: timestamp "JUGn" = 26<<18 | 37<<12 | 23<<6 | 62 = 6968830 ms,
    # 6 ms after the II before it reported TIME 6A55F8 = 6968824 ms
    assert scan.device_time_ms == 6968830
    assert scan.device_time_ms - int(ii2["TIME"], 16) == 6
    assert len(scan) == 725 - 44 + 1 == 682
    # first values "068" "068" "067" "061" "05m": 6*64+8 = 392, 392, 391, 6*64+1 = 385,
    # 5*64 + (0x6D-0x30 = 61) = 381 mm
    assert scan.raw[:5].tolist() == [392, 392, 391, 385, 381]
    assert scan.ranges_m[:5] == pytest.approx([0.392, 0.392, 0.391, 0.385, 0.381])
    # error codes below 20 are not distances: the scan holds 0, 7 and 10
    err = scan.raw < 20
    assert set(scan.raw[err].tolist()) == {0, 7, 10}
    assert np.array_equal(np.isnan(scan.ranges_m), err)
    assert np.array_equal(scan.error_codes[err], scan.raw[err])
    assert (scan.error_codes[~err] == -1).all()
    assert np.nanmin(scan.ranges_m) >= 0.020 and np.nanmax(scan.ranges_m) <= 5.600
    # step 44 is (44-384)·2π/1024 = -2.0862 rad, step 725 is +341·2π/1024 = +2.0923 rad
    assert scan.angles[0] == pytest.approx(-340 * 2 * math.pi / 1024)
    assert scan.angles[-1] == pytest.approx(341 * 2 * math.pi / 1024)
    assert t_before <= scan.host_time_ns <= time.monotonic_ns()
    assert client.stats.checksum_errors == 0 and client.stats.discarded == 0
    assert client.stats.split_replies > 0


@pytest.mark.wall
def test_the_whole_session_in_random_chunks_decodes_reply_by_reply(pty_pair):
    """All recorded bytes at once, unprompted: replies split across reads and several
    replies in one read both occur, and every reply still decodes."""
    master, path = pty_pair
    rng = np.random.default_rng(7)
    cuts, pos = [], 0
    while pos < len(READS):
        n = int(rng.integers(1, 400))
        cuts.append((pos, min(pos + n, len(READS))))
        pos += n
    # precondition of the seed: some chunk holds the ends of two replies (BM's and CR00's)
    ends = [i + 2 for i in range(len(READS) - 1) if READS[i:i + 2] == b"\n\n"]
    assert any(sum(a < e <= b for e in ends) >= 2 for a, b in cuts)
    transport = SerialTransport(path, 115200)

    def write():
        for a, b in cuts:
            os.write(master, READS[a:b])
            time.sleep(0.002)

    writer = threading.Thread(target=write, daemon=True)
    client = ScipClient(transport)
    writer.start()
    replies = []
    try:
        while len(replies) < 10:
            r = client.next_reply(time.monotonic() + 5)
            assert r is not None, f"only {len(replies)} replies arrived"
            replies.append(r)
    finally:
        writer.join(5)
        transport.close()
    assert [r.echo for r in replies] == [b"VV", b"VV", b"PP", b"II", b"BM", b"CR00", b"VV",
                                         b"PP", b"II", b"GD0044072501"]
    assert [r.check_status() for r in replies] == ["00"] * 4 + ["02", "03"] + ["00"] * 4
    for r in replies[:9]:
        scip.parse_keyvalues(r.payload)
    ts, values = scip.parse_scan_payload(replies[9].payload, 3)
    assert ts == 6968830 and len(values) == 682
    assert client.framer.split_replies > 0
    assert client.framer.multi_reply_reads > 0
