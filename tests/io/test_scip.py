"""SCIP 2.0 wire format: checksums, encodings, framing, parsing (blockflow.io.urg.scip).

Vectors from Hokuyo's SCIP 2.0 specification [S-n] and the real URG-04LX session in
tests/data/scip/ (recorded by gbiggs/hokuyoaist; source and licence in its README).
"""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blockflow.io.urg import scip
from scip_reference import reference_dir


SESSION = (reference_dir() / "urg04lx_session_reads.txt").read_bytes()


def session_replies() -> list[list[bytes]]:
    return scip.Framer().feed(SESSION)


# ------------------------------------------------------------------ checksum and encoding

def test_checksum_vectors():
    # sum of the bytes, lower 6 bits, + 0x30 [S-9]:
    # "00": 0x30+0x30 = 0x60, &0x3F = 0x20, +0x30 = 0x50 'P'
    # "99": 0x39+0x39 = 0x72, &0x3F = 0x32, +0x30 = 0x62 'b'
    # "0E": 0x30+0x45 = 0x75, &0x3F = 0x35, +0x30 = 0x65 'e'
    assert scip.checksum(b"00") == ord("P")
    assert scip.checksum(b"99") == ord("b")
    assert scip.checksum(b"0E") == ord("e")
    assert scip.status_line("02") == b"02R"   # real BM reply
    assert scip.status_line("03") == b"03S"   # real CR00 reply


def test_every_line_of_the_real_session_has_a_valid_checksum():
    checked = 0
    for lines in session_replies():
        reply = scip.reply_from_lines(lines)
        reply.check_status()
        if reply.echo.startswith(b"GD"):
            scip.check_line(reply.payload[0])
            scip.join_data_lines(reply.payload[1:])
            checked += len(reply.payload)
        else:
            checked += len(scip.parse_keyvalues(reply.payload))
        checked += 1
    assert checked == 10 + 5 * 3 + 8 * 2 + 7 * 2 + 1 + 32


def test_encoding_vectors_from_the_specification():
    # [S-6..8]: "CB" = (0x43-0x30)<<6 | (0x42-0x30) = 19*64 + 18 = 1234
    assert scip.decode(b"CB") == 1234
    assert scip.encode(1234, 2) == b"CB"
    # "1Dh" = 1<<12 | 20<<6 | 56 = 4096 + 1280 + 56 = 5432
    assert scip.decode(b"1Dh") == 5432
    assert scip.encode(5432, 3) == b"1Dh"
    # "m2@0" = 61<<18 | 2<<12 | 16<<6 | 0 = 15990784 + 8192 + 1024 = 16000000
    assert scip.decode(b"m2@0") == 16_000_000
    assert scip.encode(16_000_000, 4) == b"m2@0"


def test_decode_rejects_characters_outside_the_range():
    with pytest.raises(scip.FrameError):
        scip.decode(b"0/")          # '/' = 0x2F is below 0x30
    with pytest.raises(scip.FrameError):
        scip.decode_array(b"0p0", 3)  # 'p' = 0x70 is 64, above 63
    with pytest.raises(ValueError):
        scip.encode(4096, 2)


@given(st.lists(st.integers(0, (1 << 18) - 1), max_size=800), st.sampled_from([2, 3]))
@settings(max_examples=60, deadline=None)
def test_array_encoding_round_trip(values, nchars):
    values = [v & ((1 << (6 * nchars)) - 1) for v in values]
    data = scip.encode_array(values, nchars)
    assert len(data) == nchars * len(values)
    assert scip.decode_array(data, nchars).tolist() == values
    lines = scip.data_lines(data)
    assert all(len(x) == 65 for x in lines[:-1])
    assert scip.join_data_lines(lines) == data


def test_full_scan_sizes_match_the_real_capture():
    # 682 values × 3 chars = 2046 = 31 × 64 + 62: 32 blocks, the last of 62 characters
    data = scip.encode_array(np.zeros(682, int), 3)
    lines = scip.data_lines(data)
    assert len(lines) == 32 and len(lines[-1]) == 63
    gd = session_replies()[-1]
    real_bytes = len(b"\n".join(gd)) + 2
    assert real_bytes == 2134
    assert scip.scan_message_bytes(44, 725, 1, 3) == 2134
    assert scip.scan_message_bytes(44, 725, 1, 3, continuous=True) == 2137
    # 2 chars: 1364 data chars = 22 blocks; 13+4+6+1364+44+1 = 1432 bytes
    assert scip.scan_message_bytes(44, 725, 1, 2) == 1432


# ------------------------------------------------------------------ info lines

def test_keyvalue_lines_exclude_the_semicolon_from_the_sum():
    vv = scip.reply_from_lines(session_replies()[0])
    info = scip.parse_keyvalues(vv.payload)
    assert info["SERI"] == "H0706400"
    for line in vv.payload:
        key, _, value = line[:-2].decode().partition(":")
        assert scip.keyvalue_line(key, value) == line


def test_keyvalue_line_with_a_wrong_sum_is_rejected():
    line = bytearray(scip.keyvalue_line("DMIN", "20"))   # b"DMIN:20;4"
    assert bytes(line) == b"DMIN:20;4"
    line[-1] = ord("5")
    with pytest.raises(scip.ChecksumError):
        scip.parse_keyvalues([bytes(line)])


# ------------------------------------------------------------------ framing

@given(st.lists(st.integers(1, 700), min_size=1, max_size=60))
@settings(max_examples=80, deadline=None)
def test_framer_is_independent_of_how_reads_split_the_stream(cuts):
    whole = session_replies()
    f = scip.Framer()
    got, pos, k = [], 0, 0
    while pos < len(SESSION):
        n = cuts[k % len(cuts)]
        got += f.feed(SESSION[pos:pos + n])
        pos += n
        k += 1
    assert got == whole
    assert f.pending == 0


def test_framer_counts_split_replies_and_reads_with_several_replies():
    f = scip.Framer()
    # BM and CR00 (8 + 10 bytes) in one read, then the next VV split between a sum and its LF
    bm_cr = b"BM\n02R\n\nCR00\n03S\n\n"
    assert len(f.feed(bm_cr)) == 2
    assert f.multi_reply_reads == 1 and f.split_replies == 0
    vv = b"\n".join(session_replies()[0]) + b"\n\n"
    i = vv.index(b";[") + 2          # just after the first info line's sum
    assert f.feed(vv[:i]) == []
    assert f.feed(vv[i:]) == [session_replies()[0]]
    assert f.split_replies == 1


def test_a_corrupt_reply_does_not_swallow_the_next():
    replies = session_replies()
    gd = bytearray(b"\n".join(replies[-1]) + b"\n\n")
    gd[500] ^= 0x01                      # one bit flipped inside a data block
    del gd[1000:1003]                    # and three bytes lost in another
    stream = bytes(gd) + b"\n".join(replies[4]) + b"\n\n"   # followed by BM 02R
    out = scip.Framer().feed(stream)
    assert len(out) == 2
    bad = scip.reply_from_lines(out[0])
    with pytest.raises(scip.ScipError):
        scip.parse_scan_payload(bad.payload, 3)
    assert scip.reply_from_lines(out[1]).check_status() == "02"


def test_status_line_checksum_is_verified():
    reply = scip.reply_from_lines([b"BM", b"02S"])
    with pytest.raises(scip.ChecksumError):
        reply.check_status()
    assert scip.reply_from_lines([b"QT", b"E"]).check_status() == "E"  # SCIP 1.1: no sum


def test_truncated_data_block_is_reported_as_truncated():
    lines = scip.data_lines(scip.encode_array(np.arange(100, 300), 3))
    lines[2] = lines[2][:30] + lines[2][35:]
    with pytest.raises(scip.TruncatedError):
        scip.join_data_lines(lines)


# ------------------------------------------------------------------ commands

def test_command_formatting_and_tags():
    assert scip.format_command("GD", scip.scan_params(44, 725, 1)) == b"GD0044072501\n"
    assert scip.format_command("BM", tag="a.b_c+d@1 2") == b"BM;a.b_c+d@1 2\n"
    with pytest.raises(ValueError, match="tag"):
        scip.format_command("BM", tag="x" * 17)
    with pytest.raises(ValueError, match="tag"):
        scip.format_command("BM", tag="bad;tag")
    cmd = scip.parse_command(b"MD0044072501000;scan1")
    assert (cmd.name, cmd.params, cmd.tag) == ("MD", b"0044072501000", b"scan1")
    assert scip.parse_command(b"SCIP2.0").name == "SCIP2.0"


def test_line_splitter_accepts_lf_cr_and_crlf():
    s = scip.LineSplitter()
    assert s.feed(b"VV\nPP\rII\r\nB") == [b"VV", b"PP", b"II", b""]
    assert s.feed(b"M\n") == [b"BM"]


# ------------------------------------------------------------------ resynchronising, scan checks

CAPTURE_B = (reference_dir() / "urg04lx_ug01_gd_capture.txt").read_bytes().split(b"\n", 2)[2]
GD_ECHO = b"GD0044072501"


def real_gd_replies() -> list[bytes]:
    """The two real full-scan GD replies: the URG-04LX session's and the UG01 capture's."""
    session = b"\n".join(session_replies()[-1]) + b"\n\n"
    assert session.startswith(GD_ECHO) and CAPTURE_B.startswith(GD_ECHO)
    return [session, CAPTURE_B]


def framed(stream: bytes, *echoes: bytes, pieces: int = 1) -> list[list[bytes]]:
    f = scip.Framer()
    f.await_echoes(*(scip.echo_pattern(e) for e in echoes))
    step = -(-len(stream) // pieces)
    return [r for i in range(0, len(stream), step) for r in f.feed(stream[i:i + step])]


def decoded(lines: list[bytes], count: int = 682) -> np.ndarray:
    reply = scip.reply_from_lines(lines)
    if reply.check_status() != "00":
        raise scip.StatusError("GD", reply.status)
    _, values = scip.parse_scan_payload(reply.payload, 3)
    return scip.check_scan_values(values, count, 20, 5600)


@pytest.mark.parametrize("which", [0, 1])
def test_a_reply_truncated_anywhere_never_swallows_the_next_scan(which):
    # every cut of a real GD reply (its first k bytes, then the line falls silent) followed by
    # the next GD's reply: the framer cuts at the next echo, so the good scan comes out whole
    # (on main it did so only when the cut left the empty line: in half the cases)
    good = real_gd_replies()[which]
    truth = decoded(scip.Framer().feed(good)[0])
    for k in range(1, len(good) - 1):
        out = framed(good[:k] + good, GD_ECHO, pieces=1 + k % 3)
        assert np.array_equal(decoded(out[-1]), truth), k
        for bad in out[:-1]:      # what came of the cut one: no scan, unless it lost no data
            try:
                values = decoded(bad)
            except scip.ScipError:
                continue
            assert k >= len(good) - 2 and np.array_equal(values, truth), k


def test_random_bytes_in_place_of_a_replys_end_do_not_take_the_next():
    rng = np.random.default_rng(5)
    good = real_gd_replies()[1]
    truth = decoded(scip.Framer().feed(good)[0])
    for _ in range(300):
        k = int(rng.integers(1, len(good)))
        noise = rng.integers(0, 256, int(rng.integers(1, 200)), dtype=np.uint8).tobytes()
        out = framed(good[:k] + noise.replace(b"\n", b"") + good, GD_ECHO)
        assert np.array_equal(decoded(out[-1]), truth)


def test_an_echo_inside_the_data_without_a_status_after_it_is_data():
    # a data line may end in the awaited echo's characters (both are 0x30..0x6F); only an echo
    # followed by a status line starts a reply
    values = np.array([scip.decode(b"0VV")] * 30)            # ...0VV0VV...: "VV" everywhere
    reply = scip.format_reply(GD_ECHO, "00", scip.scan_payload(7, values, 3))
    out = framed(reply, b"VV")
    assert len(out) == 1 and decoded(out[0], 30).tolist() == values.tolist()


def test_a_scan_one_value_short_is_refused_though_its_sums_are_right():
    # steps 0..768 in groups of 3: 257 values (the last group holds step 768 alone); 256 with
    # correct checksums is not the scan asked for
    count = scip.scan_value_count(0, 768, 3)
    assert count == 257
    values = np.full(256, 1000)
    reply = scip.format_reply(b"GD0000076803", "00", scip.scan_payload(7, values, 3))
    lines = scip.reply_from_lines(scip.Framer().feed(reply)[0])
    _, got = scip.parse_scan_payload(lines.payload, 3)           # the sums all pass
    with pytest.raises(scip.WrongLengthError, match="256 values, expected 257"):
        scip.check_scan_values(got, count, 20, 5600)
    with pytest.raises(scip.WrongLengthError):
        scip.check_scan_values(np.full(258, 1000), count, 20, 5600)


def test_values_outside_dmin_dmax_that_are_no_error_code_are_refused():
    ok = np.array([0, 7, 19, 20, 5600])                      # codes 0..19, DMIN, DMAX
    assert scip.check_scan_values(ok, 5, 20, 5600) is ok
    with pytest.raises(scip.OutOfRangeError, match="5601 at index 1"):
        scip.check_scan_values(np.array([20, 5601, 7]), 3, 20, 5600)
    with pytest.raises(scip.OutOfRangeError, match="258000"):
        scip.check_scan_values(np.array([258000]), 1, 20, 5600)   # 258 m: 3 chars hold it
    # a unit whose PP says DMIN:60: 20..59 are neither distances nor codes
    with pytest.raises(scip.OutOfRangeError, match="45 at index 0"):
        scip.check_scan_values(np.array([45, 100]), 2, 60, 5600)


def test_swapped_characters_pass_the_sums_and_are_caught_by_the_range():
    # the 6-bit sum of a line does not change when two of its characters swap: a value's
    # leading character swapped with the next gives ~64x the distance, outside 20..5600
    good = bytearray(real_gd_replies()[0])
    lines = good.split(b"\n")
    i = 3 + 10                                   # a data line in the middle of the scan
    first = -(10 * 64) % 3                       # where its first whole value begins
    j = sum(len(x) + 1 for x in lines[:i]) + first + 3 * 5   # the 6th whole one's 1st char
    good[j], good[j + 1] = good[j + 1], good[j]
    assert good[j] != good[j + 1]
    reply = scip.reply_from_lines(scip.Framer().feed(bytes(good))[0])
    _, values = scip.parse_scan_payload(reply.payload, 3)       # every sum still right
    with pytest.raises(scip.OutOfRangeError):
        scip.check_scan_values(values, 682, 20, 5600)


def test_checksum_valid_garbage_is_no_scan():
    # random characters of the encoding range with correct sums on every line: a 3-character
    # value is 0..262143, so 682 of them never all land in 20..5600 or the codes
    rng = np.random.default_rng(1)
    for _ in range(50):
        data = (rng.integers(0x30, 0x70, 682 * 3, dtype=np.uint8)).tobytes()
        payload = [scip.with_sum(scip.encode(7, 4))] + scip.data_lines(data)
        reply = scip.reply_from_lines(scip.Framer().feed(
            scip.format_reply(GD_ECHO, "00", payload))[0])
        _, values = scip.parse_scan_payload(reply.payload, 3)
        with pytest.raises(scip.OutOfRangeError):
            scip.check_scan_values(values, 682, 20, 5600)
