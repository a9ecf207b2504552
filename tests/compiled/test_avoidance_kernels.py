"""The avoidance's kernels (blockflow/blocks/omnimobot/avoidance.py): Python path = compiled
path, bit for bit, on any floats (nan, ±inf, -0.0 included); and a small graph of every
avoidance block, run interpreted and compiled, records the same outputs."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.omnimobot.avoidance import (
    _descending_insertion, commanded_offset, descending, detect_obstacles,
    important_points, limit_velocity, obstacle_rows, radial_speed, rotate, rotate_by_pose)
from blockflow.blocks.omnimobot.laser import ROW, carry_obstacles
from blockflow.compiler import jit

from .kernel_check import FLOATS, STAMPS, examples, finite, same_paths, vectors

SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 0.0, 1e-13, 5e-324])
NEAR = st.one_of(finite(-3.0, 3.0), SPECIAL)
"""Distances and speeds of the scale the blocks see, and the special values."""


def bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


# ---- safety_velocity_desired ----------------------------------------------------------------

@examples
@given(NEAR, finite(0.0, 1.0), finite(0.0, 10.0), finite(0.0, 20.0), st.booleans(),
       finite(1e-4, 0.1))
def test_radial_speed(s, r, k, two_a, proportional, dt):
    same_paths(radial_speed, s, r, k, two_a, proportional, dt)


@examples
@given(st.one_of(FLOATS, st.integers(-3, 40).map(float)), st.integers(1, 32))
def test_obstacle_rows(count, rows):
    n = same_paths(obstacle_rows, count, rows)
    assert 0 <= n <= rows


@examples
@given(st.lists(st.one_of(st.sampled_from([0.0, -0.0, 1.0, -1.0, math.inf, -math.inf]),
                          st.floats(allow_nan=False)), max_size=12))
def test_descending(keys):
    """sorted(reverse=True) in Python, an insertion sort compiled: the same order, ties too."""
    order = descending(keys, len(keys))
    assert order == sorted(range(len(keys)), key=lambda i: (-keys[i], i))
    assert list(same_paths(_descending_insertion, keys, len(keys))) == order


@st.composite
def limit_cases(draw):
    r = draw(finite(0.0, 1.0))
    danger = r + draw(finite(0.01, 2.0))
    constants = (r, draw(finite(0.1, 3.0)) / (danger - r), 2.0 * draw(finite(0.1, 8.0)),
                 draw(st.booleans()), draw(st.sampled_from([0.001, 0.0025, 0.01])),
                 draw(finite(0.1, 1.0)), draw(st.booleans()), draw(finite(0.0, 1.0)),
                 draw(st.integers(1, 8)))
    rows = draw(st.integers(1, 6))
    obstacles = [draw(vectors(2, NEAR)) for _ in range(rows)]
    count = draw(st.one_of(st.integers(-1, rows + 1).map(float), FLOATS))
    command = draw(vectors(draw(st.sampled_from([2, 3])), NEAR))
    offset = draw(st.one_of(st.just([0.0, 0.0]), vectors(2, NEAR)))
    age = draw(st.one_of(finite(0.0, 1.0), SPECIAL))
    return constants, command, obstacles, count, age, offset


@examples
@given(limit_cases())
def test_limit_velocity(case):
    constants, command, obstacles, count, age, offset = case
    same_paths(limit_velocity, *constants, [0, 0, 0], [math.inf], command, obstacles, count,
               age, offset, np.zeros(len(command)))


def test_limit_velocity_limits_and_stops():
    """Not only the shortcut: a limited command, a stop, a stale tick, counted alike."""
    law = (0.4, 2.0 / 0.6, 8.0, True, 0.0025, 0.5, True, 0.0, 8)
    corner = [[0.4 * math.cos(a), 0.4 * math.sin(a)] for a in (0.5, -0.5)]
    for command, obstacles, age, offset in (
            ([1.5, 0.0, 0.3], [[0.7, 0.0]], 0.0, [0.0, 0.0]),
            ([1.0, 0.0], corner, 0.0, [0.0, 0.0]),
            ([1.0, 0.2], [[0.6, 0.1], [0.5, -0.6], [0.1, 0.7]], 0.0, [0.1, -0.05]),
            ([0.5, 0.2, 0.3], [[0.0, 0.0], [0.9, 0.0]], 0.0, [0.0, 0.0]),
            ([0.5, 0.2], [], 0.6, [0.0, 0.0])):
        counts, nearest = [0, 0, 0], [math.inf]
        rows = obstacles or [[math.nan, math.nan]]
        same_paths(limit_velocity, *law, counts, nearest, command, rows,
                   float(len(obstacles)), age, offset, np.zeros(len(command)))
    counts = [0, 0, 0]
    limit_velocity(*law, counts, [math.inf], [1.0, 0.0], corner, 2.0, 0.0, [0.0, 0.0],
                   np.zeros(2))
    assert counts == [1, 1, 0]


# ---- frames, commanded point ----------------------------------------------------------------

@examples
@given(FLOATS, FLOATS, st.sampled_from([2, 3]).flatmap(lambda n: vectors(n)))
def test_rotate(c, s, u):
    same_paths(rotate, c, s, u, np.zeros(len(u)))


@examples
@given(FLOATS, st.sampled_from([1.0, -1.0]), st.sampled_from([2, 3]).flatmap(vectors),
       vectors(3))
def test_rotate_by_pose(phi_ls, sign, u, pose):
    same_paths(rotate_by_pose, phi_ls, sign, u, pose, np.zeros(len(u)))


@examples
@given(FLOATS, vectors(3), vectors(2), FLOATS, STAMPS, STAMPS, STAMPS)
def test_commanded_offset(phi_ls, pose, point, select, pose_stamp, point_stamp, select_stamp):
    stamp = same_paths(commanded_offset, phi_ls, pose, point, select, pose_stamp, point_stamp,
                       select_stamp, np.zeros(2))
    assert stamp == (max(pose_stamp, point_stamp, select_stamp) if select >= 0.5
                     else select_stamp)


# ---- collision_detection --------------------------------------------------------------------

RAYS = np.linspace(-2.0, 2.0, 24)


@examples
@given(vectors(24, st.one_of(finite(0.0, 2.5), SPECIAL)), finite(0.1, 2.0), finite(0.0, 0.05))
def test_important_points(ranges, radius, tolerance):
    points = np.column_stack((np.multiply(ranges, np.cos(RAYS)), np.multiply(ranges, np.sin(RAYS))))
    k = same_paths(important_points, points, radius, tolerance, np.zeros(24, dtype=np.int64))
    assert 0 <= k <= 24


@examples
@given(vectors(24, st.one_of(finite(0.0, 2.5), SPECIAL)), st.one_of(st.just(None), vectors(24)),
       vectors(2, finite(-0.3, 0.3)), finite(0.1, 2.0), finite(0.0, 0.05), st.integers(1, 8))
def test_detect_obstacles(ranges, angles, offset, radius, tolerance, rows):
    angles = RAYS if angles is None else np.array(angles)
    same_paths(detect_obstacles, np.array(offset), radius, tolerance, [0], np.array(ranges),
               angles, np.zeros((rows, 2)))


# ---- the blocks in a graph, interpreted and compiled ----------------------------------------

ANGLES = np.linspace(-2.0, 2.0, 81)
ROOM = np.minimum(np.where(np.cos(ANGLES) > 0.2, 0.9 / np.maximum(np.cos(ANGLES), 0.2), 3.0),
                  np.where(np.abs(np.sin(ANGLES)) > 0.2,
                           0.7 / np.maximum(np.abs(np.sin(ANGLES)), 0.2), 3.0))
"""A box round the scanner: 0.9 m ahead, 0.7 m to either side, 3 m elsewhere."""


def graph_text() -> str:
    def sine(name, domain="control", **params):
        return f"  {name}: {{type: sine, domain: {domain}, params: {params}}}\n".replace("'", "")

    text = ("blockflow: 1\nname: avoidance-kernels\n"
            "domains:\n  control: {period: 2ms}\n  laser: {period: 20ms}\nblocks:\n")
    text += sine("vx", amplitude=1.2, frequency=0.7) + sine("vy", amplitude=0.9, frequency=1.1,
                                                           phase=1.0)
    text += sine("w", amplitude=0.5, frequency=0.3) + sine("px", amplitude=0.3, frequency=0.4)
    text += sine("py", amplitude=0.2, frequency=0.5) + sine("phi", amplitude=3.0, frequency=0.2)
    text += sine("tx", amplitude=0.5, frequency=0.6, offset=0.1)
    text += sine("ty", amplitude=0.4, frequency=0.9) + sine("select", frequency=1.5, offset=0.5)
    text += f"""\
  command: {{type: mux, domain: control, params: {{sizes: [1, 1, 1]}}, inputs: {{u0: vx.y, u1: vy.y, u2: w.y}}}}
  pose: {{type: mux, domain: control, params: {{sizes: [1, 1, 1]}}, inputs: {{u0: px.y, u1: py.y, u2: phi.y}}}}
  point: {{type: mux, domain: control, params: {{sizes: [1, 1]}}, inputs: {{u0: tx.y, u1: ty.y}}}}
  command_s: {{type: to_scanner_frame, domain: control, params: {{frame: G}}, inputs: {{u: command.y, pose: pose.y}}}}
  actual_s: {{type: to_scanner_frame, domain: control, params: {{frame: L}}, inputs: {{u: command.y}}}}
  point_l: {{type: to_scanner_frame, domain: control, params: {{frame: L}}, inputs: {{u: point.y}}}}
  offset: {{type: commanded_point, domain: control, inputs: {{pose: pose.y, point: point.y, select: select.y}}}}
  base: {{type: constant, domain: laser, params: {{value: {ROOM.tolist()}}}}}
  angles: {{type: constant, domain: laser, params: {{value: {ANGLES.tolist()}}}}}
  jitter: {{type: noise, domain: laser, params: {{seed: 3, std: 0.02, shape: {ANGLES.size}}}}}
  ranges: {{type: sum, domain: laser, inputs: {{u0: base.y, u1: jitter.y}}}}
  detection: {{type: collision_detection, domain: laser, params: {{max_obstacles: 6}}, inputs: {{ranges: ranges.y, angles: angles.y}}}}
  obstacles: {{type: transition_laser_data, domain: control, params: {{scan_latency: 10ms}},
              inputs: {{detected: detection.obstacles, detected_count: detection.count, velocity: actual_s.y}}}}
  limit: {{type: safety_velocity_desired, domain: control,
          inputs: {{command: command_s.y, obstacles: obstacles.obstacles, count: obstacles.count, age: obstacles.age, offset: offset.offset}}}}
  braking: {{type: safety_velocity_desired, domain: control, params: {{law: braking, blind_speed: null}},
            inputs: {{command: command_s.y, obstacles: obstacles.obstacles, count: obstacles.count}}}}
  back_g: {{type: from_scanner_frame, domain: control, params: {{frame: G}}, inputs: {{u: limit.velocity, pose: pose.y}}}}
  back_l: {{type: from_scanner_frame, domain: control, params: {{frame: L}}, inputs: {{u: braking.velocity}}}}
"""
    return text


OUTPUTS = ("command_s.y", "actual_s.y", "point_l.y", "offset.offset", "detection.obstacles",
           "detection.count", "limit.velocity", "limit.nearest", "braking.velocity",
           "braking.nearest", "back_g.y", "back_l.y")
BLOCKS = ("command_s", "actual_s", "point_l", "offset", "detection", "limit", "braking",
          "back_g", "back_l")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from blockflow.graph import build_file
    from blockflow.run import Executor

    path = tmp_path_factory.mktemp("avoidance") / "avoidance.yaml"
    path.write_text(graph_text())
    results = {}
    for compiled in (False, True):
        executor = Executor(build_file(str(path)), compile=compiled)
        for name in OUTPUTS:
            executor.record(name)
        result = executor.run(3.0)
        assert result.error is None, result.error
        results[compiled] = (result, executor)
    return results


@pytest.mark.slow
def test_graph_compiled_records_what_interpreted_does(runs):
    (plain, _), (fast, _) = runs[False], runs[True]
    for name in OUTPUTS:
        times, values = plain.signal(name)
        fast_times, fast_values = fast.signal(name)
        np.testing.assert_array_equal(times, fast_times, err_msg=name)
        np.testing.assert_array_equal(values, fast_values, err_msg=name)     # NaN = NaN
        np.testing.assert_array_equal(plain.stamps(name), fast.stamps(name), err_msg=name)
    limited = plain.blocks["limit"].summary()
    assert limited == fast.blocks["limit"].summary()
    assert limited["limited_ticks"] > 0 and limited["stale_ticks"] > 0   # age inf at first
    assert plain.blocks["detection"].summary() == fast.blocks["detection"].summary()
    counts = plain.signal("detection.count")[1]
    assert counts.max() >= 2 and (plain.signal("offset.offset")[1] != 0.0).any()


@pytest.mark.slow
@pytest.mark.skipif(not jit.COMPILED, reason="numba is not available")
def test_graph_report_lists_the_blocks_as_compiled(runs):
    _, executor = runs[True]
    compiled = {name for domain in executor.compiled.values() for name in domain.compiled}
    assert set(BLOCKS) <= compiled, {n: r for d in executor.compiled.values()
                                     for n, r in d.python.items()}
    assert executor.compiled["control"].python["obstacles"] == "a transition"


# ---- transition_laser_data's tick ------------------------------------------------------------

@examples
@given(NEAR, NEAR, NEAR, st.one_of(finite(0.0, 0.01), SPECIAL), STAMPS, vectors(3), vectors(3),
       vectors(ROW * 4), st.integers(0, 4), st.booleans(), st.booleans(), st.booleans(),
       st.integers(0, 4), st.integers(0, 5))
def test_carry_obstacles(vx, vy, w, dt, t, pose, motion, rows, n, tangent, place, record,
                         slot, filled):
    """With the ring of 5 past poses at any slot and filling (`record_pose` with it)."""
    same_paths(carry_obstacles, vx, vy, w, dt, t, pose, motion, rows, n, tangent, place,
               record, [0.0] * 8, [7] * 5, [0.5] * 15, [slot, filled])


@pytest.mark.parametrize("tangent", [True, False], ids=["tangent", "point"])
def test_carry_obstacles_moves_a_point_ahead_by_the_robots_step(tangent):
    """(4-7, 4-8) by hand: 0.1 s at 1 m/s forward brings the obstacle at (1, 0) to (0.9, 0)
    (its tangent line x = 1 too); a quarter turn (w dt = pi/2) turns it to (0, -0.9)."""
    rows = [1.0, 0.0, 1.0, 0.0, 1.0]                    # p, n, p . n
    for fn in (carry_obstacles, carry_obstacles.compiled):
        pose, motion, out, rows_ = (np.array(v) for v in ([0.0] * 3, [0.0] * 3, [0.0] * 2, rows))
        ring = (np.zeros(3, dtype=np.int64), np.zeros(9), np.zeros(2, dtype=np.int64))
        fn(1.0, 0.0, 0.0, 0.1, 5, pose, motion, rows_, 1, tangent, True, True, out, *ring)
        assert list(out) == pytest.approx([0.9, 0.0], abs=1e-15)
        assert list(pose) == pytest.approx([0.1, 0.0, 0.0])
        assert ring[0].tolist() == [5, 0, 0] and ring[2].tolist() == [1, 1]
        assert ring[1][:3].tolist() == pytest.approx([0.1, 0.0, 0.0])
        fn(0.0, 0.0, math.pi / 2, 1.0, 6, pose, motion, rows_, 1, tangent, True, True, out, *ring)
        assert list(out) == pytest.approx([0.0, -0.9], abs=1e-15)
        assert list(pose) == pytest.approx([0.1, 0.0, math.pi / 2])
        assert ring[0].tolist() == [5, 6, 0] and ring[2].tolist() == [2, 2]
