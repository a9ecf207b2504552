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


def _awkward_poses(world, rng, n_random):
    """Random poses, and poses on, at the ends of and just beside every segment (the cases
    where a ray grazes an end or runs along a wall)."""
    poses = [tuple(p) for p in np.column_stack([rng.uniform(-6, 10, n_random),
                                                rng.uniform(-6, 6, n_random),
                                                rng.uniform(-20, 20, n_random)])]
    for x1, y1, x2, y2 in world.segments:
        a, b = np.array([x1, y1]), np.array([x2, y2])
        normal = np.array([y1 - y2, x2 - x1])
        normal = normal / (np.hypot(*normal) or 1.0)
        for base in (a, b):
            for off in (0.0, 1e-7):
                x, y = base + off * normal
                for phi in (-2.5, math.atan2(y2 - y1, x2 - x1)):
                    poses.append((x, y, phi))
    return poses


def test_the_emulators_fan_cast_gives_world_casts_bits():
    # the emulator casts its 769 steps with FanCaster (compiled, or in numpy only the
    # ray-segment pairs that can hit): bit for bit what World.cast gives, in every world
    # file and in random worlds
    from blockflow.sim.urg.raycast import FanCaster
    angles = (np.arange(769) - 384) * (2 * math.pi / 1024)
    rng = np.random.default_rng(7)
    worlds = [World.from_file(path) for path in sorted(WORLDS.glob("*.yaml"))]
    for scale in (1e-3, 1.0, 100.0):
        worlds.append(World(rng.uniform(-5, 5, (12, 4)) * scale))
    worlds.append(World([(0, 0, 1, 0), (1, 1, 1, 1), (-1, -1, 1, 1)]))   # one of no length
    checked = 0
    for world in worlds:
        fans = FanCaster(world, angles), FanCaster(world, angles, compiled=True)
        for x, y, phi in _awkward_poses(world, rng, 20):
            expected = world.cast(x, y, phi + angles)
            for fan in fans:       # numpy, and compiled (numba installed: else numpy again)
                assert np.array_equal(fan.cast(x, y, phi), expected), (world.segments, (x, y, phi))
            checked += 1
    assert checked > 900
    # an uneven fan, or an empty world: World.cast itself
    assert np.array_equal(FanCaster(worlds[0], [0.0, 0.1, 0.5]).cast(0.2, 0.1, 0.3),
                          worlds[0].cast(0.2, 0.1, [0.3, 0.4, 0.8]))
    assert np.all(FanCaster(World(), angles).cast(0.0, 0.0, 0.0) == np.inf)
