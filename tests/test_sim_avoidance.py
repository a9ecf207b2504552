"""Laser collision avoidance on the full simulated robot (graphs/sim.yaml; issue 6, point 4).

The chain runs as it will on the robot: the emulated URG-04LX (SCIP 2.0 on a pty, through
the real client) at the plant's true pose in the laser domain (170 ms), collision_detection
there, transition_laser_data into the control domain (1 kHz), safety_velocity_desired on the
command inside the control system (graphs/control/avoidance.yaml), with the safety levels
walking the robot up to balancing at T_B = 3 s. While balancing, the command is the tip's
velocity and the distances are the tip setpoint's (commanded_point); without the rod they
are the robot centre's. Figures are the truth: world_clearance, from the plant's pose.

Runs (noise-free scans, so each is repeatable): the file's own 23 s scenario; balancing
into a wall and past a box corner (10 s, 15 s); driving into the wall without the rod
(9 s); the two alternatives the design rejects (8.5 s each): about 75 s simulated,
~20 s here.
"""

import math

import numpy as np
import pytest

from blockflow.block import make
from blockflow.sim.clearance import distance_to_segments
from blockflow.cli import format_summary
from blockflow.graph import build_file
from blockflow.sim.world import World
from blockflow.run import Executor, simulate
from test_sim import GRAPH, ROOT, T_B

R_MIN = 0.4                          # r of safety_velocity_desired
POSE, TWIST, FALLEN, LEVEL = "plant.pose", "plant.twist", "rod.fallen", "safety.level"
TIP_SETPOINT, COMMAND = "control.tip_setpoint.y", "command.y"
OFFSET = "control.avoidance.commanded_point.offset"
RECORD = [POSE, TWIST, FALLEN, LEVEL, TIP_SETPOINT, COMMAND, OFFSET]
SIM_WORLD = ROOT / "graphs" / "worlds" / "sim_world.yaml"
DRIVE_BACK = {"vx": {"times": [4.0, 4.5], "values": [0.0, -0.5]}, "vy": {}, "w": {}}
"""From 4 s (1 s into the balancing) the tip at 0.5 m/s along -x of {G}: at heading 0 the
way the scanner looks (it faces -x of {L})."""
WALL = "walls:\n  - [[-2.0, -3.0], [4.0, -3.0], [4.0, 3.0], [-2.0, 3.0], [-2.0, -3.0]]\n"
"""A room whose wall at x = -2 m crosses the path: with r the robot may come to x = -1.6."""
BOX = ("walls:\n  - [[-6.0, -3.0], [4.0, -3.0], [4.0, 3.0], [-6.0, 3.0], [-6.0, -3.0]]\n"
       "boxes:\n  - {center: [-2.0, 0.35], size: [0.5, 0.5]}\n")
"""Fig. 66 on the path: a 0.5 m box 2 m ahead whose corner (y = 0.1) lies on the path."""


def write_world(tmp_path_factory, name, text):
    path = tmp_path_factory.mktemp("worlds") / f"{name}.yaml"
    path.write_text(text)
    return str(path)


def avoidance(max_velocity=1.0):
    return {"law": "proportional", "min_distance": R_MIN, "max_velocity": max_velocity,
            "blind_speed": None}


def run(world, duration, path=DRIVE_BACK, **overrides):
    result = simulate(GRAPH, duration=duration, record=RECORD,
                      overrides={"path": path, "disturbance": None, "laser.world": world,
                                 **overrides})
    assert result.error is None, result.error
    return result


def clearance(result, world):
    """The true minimum distance of the robot centre to the world, over every tick."""
    segments = World.from_file(world).segments
    _, pose = result.signal(POSE)
    return min(distance_to_segments(segments, x, y) for x, y in pose[:, :2].tolist())


def speed(result):
    _, twist = result.signal(TWIST)
    return np.hypot(twist[:, 0], twist[:, 1])


def fell(result):
    return result.signal(FALLEN)[1].max() > 0.0


# ---- the file's own scenario ----------------------------------------------------------------
@pytest.fixture(scope="module")
def default(sim_everything):
    """23 s: tap, square, turning (the session's run, every output recorded: RECORD too)."""
    return sim_everything


@pytest.mark.slow
def test_default_run_balances_near_the_boxes_and_reports_the_clearance(default):
    assert not fell(default)
    block = default.blocks["clearance"]
    closest = clearance(default, SIM_WORLD)
    assert block.min_distance == pytest.approx(closest, abs=1e-12)     # exact, though lazy
    assert block.exact < 0.5 * 23_001                   # ... and mostly skipped
    assert R_MIN < closest < 1.0                        # inside R = 1 m, outside r
    text = format_summary(default)
    assert f"min distance to obstacles [m]: {closest:.3f} at " in text, text
    assert "r = 0.4 m kept" in text
    # the square passes within R but the radial limit never binds: the path is the
    # scripted one (tests/test_sim.py compares it between runs to 3 mm)
    limit = default.blocks["control.avoidance.limit"]
    assert limit.limited_ticks == 0 and limit.min_nearest < 1.0
    # the scans: one per laser tick but the first, all used, none damaged
    laser, obstacles = default.blocks["laser"], default.blocks["control.avoidance.obstacles"]
    assert laser.failures == 0 and laser.scans == 135   # 23 s / 170 ms: 136 ticks
    assert obstacles.buffers_used == 135 and obstacles.checksum_mismatches == 0


# ---- an obstacle on the path, balancing ---------------------------------------------------------
@pytest.fixture(scope="module")
def wall_world(tmp_path_factory):
    return write_world(tmp_path_factory, "wall", WALL)


@pytest.fixture(scope="module")
def wall(wall_world):
    return run(wall_world, 10.0)


@pytest.mark.slow
def test_balancing_into_a_wall_the_robot_stops_short_of_r(wall, wall_world):
    t, level = wall.signal(LEVEL)
    assert np.all(level[t >= T_B + 0.01] == 440)        # balancing all the way
    assert not fell(wall)
    closest = clearance(wall, wall_world)
    print(f"\nsim.yaml balancing into a wall: minimum distance {closest:.4f} m (r = {R_MIN})")
    assert closest >= R_MIN
    _, pose = wall.signal(POSE)
    assert -2.0 + R_MIN <= pose[-1, 0] < -2.0 + R_MIN + 0.05   # it came up to r ...
    # ... and stopped there: balancing keeps the base wobbling at a few cm/s, but over the
    # last second it moves less than 2.5 cm
    assert np.hypot(*(pose[-1, :2] - pose[-1001, :2])) < 0.025
    # the command is unchanged; it is the tip setpoint that stopped
    _, command = wall.signal(COMMAND)
    _, tip_ref = wall.signal(TIP_SETPOINT)
    assert command[-1, 0] == -0.5
    assert abs(tip_ref[-1, 0] - tip_ref[-100, 0]) < 0.05 * 0.1      # < 0.05 m/s over 0.1 s
    # the distances were the tip setpoint's: the offset is tip_ref - base, in {S'}
    _, offset = wall.signal(OFFSET)
    assert np.abs(offset[t < T_B]).max() == 0.0         # not balancing yet: the centre
    assert np.abs(offset[t > T_B + 1.2]).max() > 0.01   # braking: the base leads the tip


@pytest.fixture(scope="module")
def box_world(tmp_path_factory):
    return write_world(tmp_path_factory, "box", BOX)


@pytest.mark.slow
def test_balancing_past_a_box_corner_it_slides_round_fig_66(box_world):
    result = run(box_world, 15.0)
    assert not fell(result)
    closest = clearance(result, box_world)
    _, pose = result.signal(POSE)
    print(f"\nsim.yaml balancing past a box: minimum distance {closest:.4f} m (r = {R_MIN}), "
          f"side step {pose[:, 1].min():.3f} m, end x = {pose[-1, 0]:.2f}")
    assert closest >= R_MIN
    beside = (pose[:, 0] > -2.25) & (pose[:, 0] < -1.75)          # level with the box
    assert pose[beside, 1].max() <= 0.1 - R_MIN                    # went round its -y side
    assert pose[-1, 0] < -3.0                                      # and on
    assert speed(result)[-1] == pytest.approx(0.5, abs=0.05)      # at the full command again


# ---- without the rod: driving, distances from the robot centre ------------------------------
@pytest.mark.slow
def test_driving_without_the_rod_into_the_wall_stops_short_of_r(wall_world):
    result = run(wall_world, 9.0, rod={"placed_at": "1000s", "removed_at": None})
    t, level = result.signal(LEVEL)
    assert level[-1] == 420                              # Drive_joystick: never balancing
    assert np.all(result.signal(OFFSET)[1] == 0.0)       # the robot centre throughout
    closest = clearance(result, wall_world)
    _, pose = result.signal(POSE)
    assert closest >= R_MIN
    assert pose[-1, 0] < -2.0 + R_MIN + 0.05 and speed(result)[-1] < 0.05


# ---- why the distances are the tip setpoint's, and V_max 1 m/s --------------------------------
@pytest.mark.slow
def test_the_rejected_alternatives(wall_world):
    # (1) the tip's command limited by the base's distance (commanded_point held at the
    # centre) with the thesis's V_max = 2 m/s: braking the rod makes the base lead the
    # tip, nearer to the wall, which brakes harder: the loop rings and the rod falls
    graph = build_file(GRAPH, {"path": DRIVE_BACK, "disturbance": None,
                               "laser.world": wall_world, "avoidance": avoidance(2.0)})
    point = graph.blocks["control.avoidance.commanded_point"]
    for domain in graph.domains.values():
        domain.calls = [call for call in domain.calls if getattr(call, "__self__", None)
                        is not point]
    executor = Executor(graph)
    executor.record(FALLEN)
    centre = executor.run(8.5, "sim")
    assert centre.error is None and fell(centre)
    # (2) from the tip setpoint with V_max = 2 m/s: the rod stays up, but the base, leading
    # the braking tip, runs past r (with 1 m/s it stops short: the test above)
    steep = run(wall_world, 8.5, avoidance=avoidance(2.0))
    assert not fell(steep)
    assert clearance(steep, wall_world) < R_MIN


# ---- the blocks -------------------------------------------------------------------------------
def test_safety_velocity_desired_measures_from_the_offset_point():
    # a wall ahead: its foot (1, 0) in {S'}; r = 0.4, R = 1, V_max = 1: v(s) = (s - 0.4) / 0.6
    # (4-9). From the centre s = 1.0: limit 1.0, the command (0.8, 0.2) passes. From the
    # offset point (0.3, 0.1) the wall's line x = 1 is s = 0.7 away: limit 0.5, so the
    # radial part 0.8 becomes 0.5 and the tangential 0.2 stays
    obstacles = np.array([[1.0, 0.0], [np.nan, np.nan]])
    block, inputs = make("safety_velocity_desired", {"max_velocity": 1.0}, dt=0.001,
                         command=np.array([0.8, 0.2]), obstacles=obstacles, count=1.0)
    block.step(0)
    np.testing.assert_allclose(block.velocity.value, [0.8, 0.2])
    inputs["offset"].value = np.array([0.3, 0.1])
    stamps = {"command": 3, "obstacles": 5, "count": 5, "age": 2, "offset": 7}
    for name, stamp in stamps.items():
        inputs[name].timestamp = stamp
    block.step(10)
    np.testing.assert_allclose(block.velocity.value, [0.5, 0.2], atol=1e-12)
    assert block.velocity.timestamp == 7                 # the offset was the newest input
    # a point beyond the line: no motion towards it at all, along it still
    inputs["offset"].value = np.array([1.2, 0.0])
    block.step(20)
    np.testing.assert_allclose(block.velocity.value, [0.0, 0.2], atol=1e-6)


def test_commanded_point_is_the_tip_setpoint_in_s_prime_4_12():
    # pose (1, 2, phi_GL = 0.5), tip setpoint (1.3, 2.4): d = (0.3, 0.4) in {G}; into {S'}
    # rotate by -(phi_LS + phi_GL) = -(pi + 0.5): x' = c dx + s dy, y' = -s dx + c dy
    block, inputs = make("commanded_point", {}, pose=np.array([1.0, 2.0, 0.5]),
                         point=np.array([1.3, 2.4]), select=1.0)
    inputs["pose"].timestamp, inputs["point"].timestamp, inputs["select"].timestamp = 4, 9, 6
    block.step(10)
    c, s = math.cos(math.pi + 0.5), math.sin(math.pi + 0.5)
    np.testing.assert_allclose(block.offset.value, [c * 0.3 + s * 0.4, -s * 0.3 + c * 0.4])
    assert block.offset.timestamp == 9
    assert np.hypot(*block.offset.value) == pytest.approx(0.5)
    inputs["select"].value = 0.0                         # not balancing: the centre
    block.step(20)
    np.testing.assert_array_equal(block.offset.value, [0.0, 0.0])
    assert block.offset.timestamp == 6


def test_world_clearance_is_exact_and_says_whether_r_was_kept(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text("segments:\n  - [[0.0, 1.0], [2.0, 1.0]]\n  - [[3.0, 0.0], [3.0, 2.0]]\n")
    # hand values: to the segment y = 1 (x in 0..2) and to x = 3 (y in 0..2)
    segments = World.from_file(world).segments
    assert distance_to_segments(segments, 1.0, 0.0) == pytest.approx(1.0)
    assert distance_to_segments(segments, 2.5, 1.0) == pytest.approx(0.5)
    assert distance_to_segments(segments, -0.3, 0.6) == pytest.approx(0.5)   # the end (0, 1)
    block, inputs = make("world_clearance", {"world": str(world)}, pose=np.zeros(3))
    rng = np.random.default_rng(3)
    path = np.cumsum(rng.normal(0.0, 0.01, (3000, 2)), axis=0) + [1.5, 0.2]
    for k, (x, y) in enumerate(path):
        inputs["pose"].value = np.array([x, y, 0.0])
        block.step(k * 1_000_000)
    truth = [distance_to_segments(segments, x, y) for x, y in path]
    assert block.min_distance == pytest.approx(min(truth), abs=1e-12)
    assert block.at[0] == pytest.approx(int(np.argmin(truth)) * 1e-3)
    assert block.exact < len(path)
    kept = "kept" if min(truth) >= 0.4 else "NOT kept"
    assert block.summary()["min distance to obstacles [m]"].endswith(f"r = 0.4 m {kept}")
    # on the wall clock (t: 78,000 s after boot) the time is since the first tick, the same
    late, inputs = make("world_clearance", {"world": str(world)}, pose=np.zeros(3))
    for k, (x, y) in enumerate(path):
        inputs["pose"].value = np.array([x, y, 0.0])
        late.step(78_000 * 10**9 + k * 1_000_000)
    assert late.at == block.at
    with pytest.raises(ValueError, match="world file not found"):
        make("world_clearance", {"world": str(tmp_path / "none.yaml")}, pose=np.zeros(3))


def test_blocks_without_a_domain_run_in_the_default_one(tmp_path):
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\ndomains:\n  fast: {period: 1ms, default: true}\n"
                     "  slow: {period: 10ms}\nblocks:\n  a: {type: constant}\n"
                     "  b: {type: constant, domain: slow}\n")
    built = build_file(str(graph))
    assert built.domain_of["a"] == "fast" and built.domain_of["b"] == "slow"
