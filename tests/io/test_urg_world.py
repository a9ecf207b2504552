"""The emulator's 2-D world: YAML files and ray casting (blockflow.sim.world)."""

import math
from pathlib import Path

import numpy as np
import pytest

from blockflow.sim.world import World

WORLDS = Path(__file__).resolve().parents[2] / "graphs" / "worlds"


def test_ray_cast_hand_cases():
    w = World([(2.0, -1.0, 2.0, 1.0)])            # a 2 m long wall at x = 2
    d = w.cast(0.0, 0.0, [0.0, math.pi / 4, math.atan2(1.0, 2.0), math.pi / 2, math.pi])
    # ahead 2; at 45° the ray meets x = 2 at y = 2 > 1, so it misses; at atan(1/2) it hits
    # the wall's end (2, 1) after sqrt(5); sideways and backwards nothing
    assert d[0] == pytest.approx(2.0)
    assert d[1] == np.inf
    assert d[2] == pytest.approx(math.sqrt(5))
    assert d[3] == np.inf and d[4] == np.inf


def test_nearest_of_several_segments_and_rays_from_inside_a_box():
    w = World.from_dict({"boxes": [{"center": [0, 0], "size": [2, 1]}],
                         "segments": [[[0.5, -5], [0.5, 5]]]})
    d = w.cast(0.0, 0.0, [0.0, math.pi / 2, math.pi])
    assert d.tolist() == pytest.approx([0.5, 0.5, 1.0])


def test_rotated_box():
    # a 1 m square turned by 45° has a corner pointing at the sensor, half a diagonal
    # (sqrt(2)/2) in front of its centre 2 m away: hit at 2 - sqrt(2)/2
    w = World.from_dict({"boxes": [{"center": [2, 0], "size": [1, 1], "angle": math.pi / 4}]})
    assert w.cast(0, 0, [0.0])[0] == pytest.approx(2 - math.sqrt(2) / 2)


def test_world_files_load_and_have_walls_around_the_start():
    for name in ("room.yaml", "box_ahead.yaml", "corridor_blocked.yaml"):
        w = World.from_file(WORLDS / name)
        assert len(w.segments) >= 3
        ahead = w.cast(0.0, 0.0, [0.0])[0]
        assert 1.0 < ahead < 6.0, name
    box = World.from_file(WORLDS / "box_ahead.yaml")
    assert box.cast(0, 0, [0.0])[0] == pytest.approx(3.0 - 0.25)   # box face at x = 2.75
    corridor = World.from_file(WORLDS / "corridor_blocked.yaml")
    assert corridor.cast(0, 0, [0.0, math.pi / 2])[0] == pytest.approx(4.0)
    assert corridor.cast(0, 0, [math.pi / 2])[0] == pytest.approx(0.6)


def test_bad_world_files_say_what_and_where(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("walls:\n  - [[0, 0]]\n")
    with pytest.raises(ValueError, match=r"bad.yaml.*wall 0 needs at least two points"):
        World.from_file(bad)
    bad.write_text("boxes:\n  - {center: [0, 0], size: [0, 1]}\n")
    with pytest.raises(ValueError, match=r"bad.yaml.*size must be positive"):
        World.from_file(bad)
    bad.write_text("wals: []\n")
    with pytest.raises(ValueError, match=r"bad.yaml.*wals"):
        World.from_file(bad)
    bad.write_text("- 1\n")
    with pytest.raises(ValueError, match="mapping"):
        World.from_file(bad)
