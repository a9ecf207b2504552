"""The one-pass forms of the SCIP codec (blockflow.io.urg.scip) equal the line-by-line ones:
`decode_data_lines` is `decode_array(join_data_lines(...))` (same values, or the same error),
and the framer's search for awaited echoes over a read's whole lines finds what a search of
each line finds. On the real URG-04LX session in tests/data/scip/ and on generated lines."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blockflow.io.urg import scip
from scip_reference import reference_dir

SESSION = (reference_dir() / "urg04lx_session_reads.txt").read_bytes()


def per_line(lines: list[bytes], nchars: int):
    """What the line-by-line decoder gives: the values, or the error's type and text."""
    try:
        return scip.decode_array(scip.join_data_lines(lines), nchars)
    except scip.ScipError as error:
        return type(error), str(error)


def one_pass(lines: list[bytes], nchars: int):
    try:
        return scip.decode_data_lines(lines, nchars)
    except scip.ScipError as error:
        return type(error), str(error)


def assert_same(got, expected):
    if isinstance(expected, np.ndarray):
        assert isinstance(got, np.ndarray) and got.dtype == expected.dtype
        assert got.tolist() == expected.tolist()
    else:
        assert got == expected


def test_the_real_scans_decode_alike():
    scans = [r for r in scip.Framer().feed(SESSION)
             if r[0][:2] in (b"GD", b"GS", b"MD", b"MS") and len(r) > 3]
    assert scans
    for reply in scans:
        nchars = 3 if reply[0][:2] in (b"GD", b"MD") else 2
        values = scip.decode_data_lines(reply[3:], nchars)
        assert_same(values, per_line(reply[3:], nchars))
        assert len(values) > 0


@st.composite
def data_lines(draw):
    nchars = draw(st.sampled_from([2, 3]))
    values = draw(st.lists(st.integers(0, (1 << (6 * nchars)) - 1), min_size=1, max_size=300))
    lines = scip.data_lines(scip.encode_array(values, nchars))
    for _ in range(draw(st.integers(0, 2))):       # garbled, cut, merged, lost or short lines
        k = draw(st.integers(0, len(lines) - 1))
        line = bytearray(lines[k])
        how = draw(st.sampled_from(["byte", "cut", "merge", "drop", "empty", "sum only"]))
        if not line:
            continue
        if how == "byte":
            line[draw(st.integers(0, len(line) - 1))] = draw(st.integers(0, 255))
            lines[k] = bytes(line)
        elif how == "cut":
            i = draw(st.integers(0, len(line) - 1))
            lines[k] = bytes(line[:i] + line[i + 1:])
        elif how == "merge" and k + 1 < len(lines):
            lines[k:k + 2] = [lines[k] + lines[k + 1]]
        elif how == "drop" and len(lines) > 1:
            del lines[k]
        elif how == "empty":
            lines[k] = b""
        elif how == "sum only":
            lines[k] = line[-1:]
    return lines, nchars


@given(data_lines())
@settings(max_examples=300, deadline=None)
def test_generated_data_lines_decode_alike(case):
    lines, nchars = case
    assert_same(one_pass(lines, nchars), per_line(lines, nchars))


def test_no_data_lines_is_the_same_error():
    assert_same(one_pass([], 3), per_line([], 3))


ECHO = b"MD0044072501001"
STREAM = scip.stream_echo_pattern(ECHO)


@given(st.lists(st.one_of(
    st.binary(max_size=20).map(lambda b: b.replace(b"\n", b"")),
    st.sampled_from([ECHO, b"MD0044072501000", b"xx" + ECHO, ECHO + b"y", b"MD", b"", b"99b"]),
    st.tuples(st.binary(max_size=8), st.sampled_from([ECHO, b"MD0044072501007;t"]))
    .map(lambda p: p[0].replace(b"\n", b"") + p[1])), max_size=12))
@settings(max_examples=300, deadline=None)
def test_echoes_are_found_as_a_search_of_each_line_finds_them(lines):
    framer = scip.Framer()
    framer.await_echoes(scip.echo_pattern(ECHO), STREAM)
    text = b"".join(line + b"\n" for line in lines)
    each = re.compile(rb"(?:" + scip.echo_pattern(ECHO) + rb"|" + STREAM + rb")\Z")
    expected = {i: m.start() for i, line in enumerate(lines) if (m := each.search(line))}
    assert framer._echoes(text) == expected


def test_a_resync_on_an_echo_ending_a_garbled_line_still_cuts_there():
    framer = scip.Framer()
    framer.await_echoes(scip.echo_pattern(ECHO), STREAM)
    garbled = b"0123456789" + ECHO
    replies = framer.feed(b"MD0044072501001\n00P\nabc\n" + garbled + b"\n99b\n0000\n\n")
    assert replies == [[b"MD0044072501001", b"00P", b"abc", b"0123456789"],
                       [ECHO, b"99b", b"0000"]]
    assert framer.resyncs == 1


if __name__ == "__main__":
    pytest.main([__file__])
