"""trajectory: piecewise-linear velocity profiles and their exact integral (3.1.1)."""

import pytest
from pydantic import ValidationError

from blockflow.block import make

S = 1_000_000_000


def started(params=None):
    """The block after its first tick at t = 0 (the profiles' time counts from it)."""
    block, _ = make("trajectory", params)
    block.step(0)
    return block


def at(block, seconds):
    block.step(int(round(seconds * S)))
    return block.tip_ref.value.tolist(), block.tip_vel.value.tolist(), block.w_ref.value


def test_segments_with_jumps():
    # vx: 0 until 1 s, 0.5 m/s from 1 s to 3 s, then 0: x = 0.5 (t - 1) on [1, 3], 1.0 after
    b = started({"vx": {"times": [1, 1, 3, 3], "values": [0, 0.5, 0.5, 0]}})
    assert at(b, 0.5) == ([0.0, 0.0], [0.0, 0.0], 0.0)
    assert at(b, 1.0)[1] == [0.5, 0.0]
    ref, vel, _ = at(b, 2.2)
    assert ref[0] == pytest.approx(0.6) and vel == [0.5, 0.0]
    assert at(b, 3.0) == ([1.0, 0.0], [0.0, 0.0], 0.0)
    assert at(b, 10.0)[0][0] == pytest.approx(1.0)


def test_ramps_and_holds():
    # vy ramps 0 → 1 m/s over [0, 2] (y = t^2 / 4), then holds 1 (y = 1 + (t - 2))
    # w: 0.5 rad/s before 4 s (held), ramps to -0.5 at 6 s
    b = started({"vy": {"times": [0, 2], "values": [0, 1]},
                 "w": {"times": [4, 6], "values": [0.5, -0.5]},
                 "start": [0.2, -0.1]})
    ref, vel, w = at(b, 1.0)
    assert ref == pytest.approx([0.2, -0.1 + 0.25]) and vel == pytest.approx([0.0, 0.5])
    assert w == 0.5
    ref, vel, w = at(b, 3.5)
    assert ref[1] == pytest.approx(-0.1 + 1.0 + 1.5) and vel[1] == 1.0
    assert at(b, 5.0)[2] == pytest.approx(0.0)
    assert at(b, 7.0)[2] == -0.5


def test_first_value_held_from_zero():
    # the first breakpoint at 2 s: 0.3 m/s holds from 0 s, so x(1 s) = 0.3
    b = started({"vx": {"times": ["2s", "3000ms"], "values": [0.3, 0.3]}})
    assert at(b, 1.0)[0][0] == pytest.approx(0.3)


def test_the_profiles_count_from_the_first_tick():
    """On the wall clock a tick's t is the monotonic clock's (78,000 s after boot here): the
    profiles' times count from the block's first tick, as the sources' do, and from its
    reset."""
    boot = 78_000.0
    b, _ = make("trajectory", {"vx": {"times": [1, 1, 3, 3], "values": [0, 0.5, 0.5, 0]},
                               "start": [0.2, -0.1]})
    assert at(b, boot) == ([0.2, -0.1], [0.0, 0.0], 0.0)
    ref, vel, _ = at(b, boot + 2.2)
    assert ref[0] == pytest.approx(0.2 + 0.6) and vel == [0.5, 0.0]
    b.reset()
    assert at(b, boot + 5.0) == ([0.2, -0.1], [0.0, 0.0], 0.0)
    assert at(b, boot + 6.0)[1] == [0.5, 0.0]


def test_timestamps_are_the_clock():
    b, _ = make("trajectory")
    b.step(123 * S)
    assert b.tip_ref.timestamp == b.tip_vel.timestamp == b.w_ref.timestamp == 123 * S


def test_bad_profiles():
    with pytest.raises(ValidationError, match="one value per time"):
        make("trajectory", {"vx": {"times": [0, 1], "values": [0]}})
    with pytest.raises(ValidationError, match="ascending"):
        make("trajectory", {"vy": {"times": [0, 2, 1], "values": [0, 1, 2]}})
    with pytest.raises(ValidationError, match="negative"):
        make("trajectory", {"w": {"times": [-1], "values": [0]}})
    with pytest.raises(ValidationError, match="speed"):
        make("trajectory", {"speed": 1})
