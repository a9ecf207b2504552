"""Closed-loop collision avoidance scenarios (thesis Fig. 66, 67), with the minimum distance
to the world over each run printed (pytest -s) and checked against r = 0.4 m.

The chain is the thesis's (Fig. 69): scan -> collision_detection (laser domain, 170 ms) ->
transition_laser_data -> safety_velocity_desired between the {G} <-> {S'} frames (control
domain). Three levels:
1. blocks stepped by hand here, on a kinematic point robot (pose += v dt) with a ray-cast
   scan measured at one laser tick and delivered at the next (170 ms old on arrival);
2. graphs/avoid_point.yaml through the executor: the same point robot, the emulated URG-04LX
   on a pty through the SCIP client;
3. graphs/avoid.yaml: the simulated OmniMoBot (drive control, robot_plant, odometry).
"""

import math

import numpy as np
import pytest

from blockflow.block import make

World = pytest.importorskip("blockflow.sim.world", reason="the laser branch's world.py").World

DT_NS = 2_500_000                   # control domain 400 Hz
LASER_TICKS = 68                    # 170 ms laser domain
STEPS = np.arange(44, 726)
ANGLES = (STEPS - 384) * 2 * math.pi / 1024
SCANNER_IN_L = (-0.2075, 0.0)       # P_OS = (0.2075, 0) in {S'}, {S'} = {L} turned by pi
R_MIN = 0.4


def distance_to_world(world: World, x, y) -> np.ndarray:
    """Shortest distance from each point (x, y) to any segment of the world."""
    x, y = np.asarray(x, float)[:, None], np.asarray(y, float)[:, None]
    seg = world.segments
    p, e = seg[:, :2], seg[:, 2:] - seg[:, :2]
    s = np.clip(((x - p[:, 0]) * e[:, 0] + (y - p[:, 1]) * e[:, 1]) / (e ** 2).sum(1), 0, 1)
    return np.hypot(p[:, 0] + s * e[:, 0] - x, p[:, 1] + s * e[:, 1] - y).min(axis=1)


def scan(world: World, pose) -> np.ndarray:
    """URG-04LX ranges (NaN: no echo within 20 mm .. 5.6 m) from the robot pose in {G}."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    sx, sy = x + c * SCANNER_IN_L[0] - s * SCANNER_IN_L[1], y + s * SCANNER_IN_L[0] + c * SCANNER_IN_L[1]
    ranges = world.cast(sx, sy, th + math.pi + ANGLES)
    return np.where((ranges >= 0.02) & (ranges <= 5.6), ranges, np.nan)


def run(world: World, pose, command_g, seconds, **safety_params):
    """Simulate; return the poses (N, 3), the limited velocities in {G} (N, 3), the blocks."""
    detect, d_in = make("collision_detection", {}, dt=0.17, ranges=np.full(ANGLES.shape, np.nan),
                        angles=ANGLES)
    trans, t_in = make("transition_laser_data", {"scan_latency": 0.17}, dt=0.0025,
                       detected=np.full((32, 2), np.nan), detected_count=0.0)
    to_s, s_in = make("to_scanner_frame", {"frame": "G"}, u=np.array(command_g, float),
                      pose=np.array(pose, float))
    safety, v_in = make("safety_velocity_desired", safety_params, dt=0.0025, command=np.zeros(3),
                        obstacles=np.full((32, 2), np.nan), count=0.0)
    from_s, g_in = make("from_scanner_frame", {"frame": "G"}, u=np.zeros(3), pose=np.zeros(3))
    # wire as the graph would: each block's inputs are the producers' Signals
    d_in["ranges"].value = np.full(ANGLES.shape, np.nan)
    t_in["detected"], t_in["detected_count"] = detect.obstacles, detect.count
    trans.detected, trans.detected_count = detect.obstacles, detect.count
    safety.command, safety.obstacles, safety.count = to_s.y, trans.obstacles, trans.count
    from_s.u = safety.velocity
    velocity_s = np.zeros(3)                 # actual velocity in {S'} (= last limited command)
    trans.velocity.value = velocity_s

    pose = np.array(pose, float)
    poses, velocities = [], []
    pending = None
    ticks = int(round(seconds / 0.0025))
    for k in range(ticks):
        t = k * DT_NS
        if k % LASER_TICKS == 0:             # laser domain
            if pending is not None:
                d_in["ranges"].value = pending
                d_in["ranges"].timestamp = d_in["angles"].timestamp = t
                detect.step(t)
                trans.write(t)
            pending = scan(world, pose)      # measured now, delivered next laser tick
        s_in["pose"].value = g_in["pose"].value = pose
        s_in["pose"].timestamp = s_in["u"].timestamp = t
        trans.velocity.timestamp = t
        trans.step(t)
        to_s.step(t)
        safety.step(t)
        from_s.step(t)
        v_g = from_s.y.value.copy()
        velocity_s[:] = safety.velocity.value
        poses.append(pose.copy())
        velocities.append(v_g)
        pose += v_g * 0.0025                 # the point robot
    return np.array(poses), np.array(velocities), {"transition": trans, "safety": safety,
                                                   "detection": detect}


def min_distance(world, poses):
    """The minimum over the run of the robot centre's distance to the world."""
    return float(distance_to_world(world, poses[:, 0], poses[:, 1]).min())


BOX = {"center": [3.0, 0.0], "size": [0.5, 0.5]}
BOXES = {
    # a square box, the robot's path 0.35 m off its centre line (it would hit the corner
    # without avoidance: 0.35 < 0.25 + r)
    "square": ({"boxes": [BOX]}, 0.35),
    # the same box turned 45 deg, hit on its face 0.1 m off the centre line
    "diamond": ({"boxes": [{**BOX, "angle": math.pi / 4}]}, 0.1),
}


@pytest.mark.parametrize("law", ["proportional", "braking"])
@pytest.mark.parametrize("box", list(BOXES))
def test_driving_at_a_box_slides_around_it_fig_66(box, law):
    # command 0.8 m/s along x of {G}, never changed; heading pi, so the scanner ({S'} = {L}
    # turned by pi) looks along +x.
    spec, y0 = BOXES[box]
    world = World.from_dict(spec)
    poses, velocities, blocks = run(world, (0.0, y0, math.pi), (0.8, 0.0, 0.0), 9.0, law=law)
    closest = min_distance(world, poses)
    print(f"\nFig. 66 {box} ({law}): minimum distance {closest:.4f} m (r = {R_MIN} m), "
          f"end ({poses[-1, 0]:.2f}, {poses[-1, 1]:.3f}), largest side step "
          f"{poses[:, 1].max() - y0:.3f} m")
    assert closest >= R_MIN
    # it got past the box with the command unchanged, by sliding sideways
    assert poses[-1, 0] > 3.0 + 0.36 + R_MIN
    assert poses[:, 1].max() - y0 > 0.2
    # and back on full speed after passing it
    np.testing.assert_allclose(velocities[-1], [0.8, 0.0, 0.0], atol=1e-9)
    assert blocks["transition"].checksum_mismatches == 0


def test_a_flat_face_square_ahead_stops_the_robot():
    # the box's face straight ahead: the command is all radial, nothing to slide on
    world = World.from_dict({"boxes": [BOX]})
    poses, velocities, _ = run(world, (0.0, 0.15, math.pi), (0.8, 0.0, 0.0), 6.0)
    assert min_distance(world, poses) >= R_MIN
    assert np.hypot(*velocities[-1, :2]) < 1e-3 and poses[-1, 1] == pytest.approx(0.15, abs=0.01)


@pytest.mark.parametrize("law", ["proportional", "braking"])
def test_a_blocked_corridor_stops_the_robot_fig_67(law):
    # corridor 1.2 m wide along x, closed by a wall at x = 3
    world = World.from_dict({"walls": [[[-1.0, 0.6], [3.0, 0.6], [3.0, -0.6], [-1.0, -0.6]]]})
    poses, velocities, _ = run(world, (0.0, 0.05, math.pi), (0.8, 0.0, 0.0), 8.0, law=law)
    closest = min_distance(world, poses)
    print(f"\nFig. 67 ({law}): minimum distance {closest:.4f} m (r = {R_MIN} m), stopped at "
          f"x = {poses[-1, 0]:.4f}, final speed {np.hypot(*velocities[-1, :2]):.2e} m/s")
    assert closest >= R_MIN
    assert np.hypot(*velocities[-1, :2]) < 1e-3
    assert 3.0 - R_MIN - 0.05 < poses[-1, 0] <= 3.0 - R_MIN


# ---- the same through graphs/avoid_point.yaml: executor, two domains, emulated URG on a pty ----

def run_graph(world_file, seconds, graph="graphs/avoid_point.yaml", pose="robot.y",
              velocity="velocity_g.y", clock="sim", **params):
    from blockflow.run import simulate
    overrides = {"world": world_file, **params}
    result = simulate(graph, duration=seconds, overrides=overrides, record=[pose, velocity],
                      clock=clock)
    assert result.error is None, result.error
    _, poses = result.signal(pose)
    _, velocities = result.signal(velocity)
    return result, poses, velocities


@pytest.mark.slow
@pytest.mark.parametrize("law", ["proportional", "braking"])
def test_graph_slides_around_the_box_fig_66(law):
    world_file = "graphs/worlds/fig66_box.yaml"
    world = World.from_file(world_file)
    result, poses, velocities = run_graph(world_file, 14.0, law=law)
    box = World.from_dict({"boxes": [{"center": [3.0, -0.35], "size": [0.5, 0.5]}]})
    closest, closest_box = min_distance(world, poses), min_distance(box, poses)
    print(f"\navoid_point.yaml Fig. 66 ({law}): minimum distance {closest:.4f} m, to the box "
          f"{closest_box:.4f} m (r = {R_MIN} m); side step {poses[:, 1].max():.3f} m; "
          f"stopped at x = {poses[-1, 0]:.3f}")
    assert closest >= R_MIN
    assert poses[:, 1].max() > 0.25 - 0.35 + R_MIN        # went round the box's left side
    # got past it, and once the box is out of the danger zone (R = 1 m) drives at the full
    # command again (remembered tangent lines of the unseen box may deflect it until then)
    past = poses[:, 0] > 3.25 + 1.0
    assert past.any()
    np.testing.assert_allclose(velocities[np.argmax(past)], [0.8, 0.0, 0.0], atol=1e-6)
    # ... and stopped before the end wall at x = 9
    assert 9.0 - R_MIN - 0.05 < poses[-1, 0] <= 9.0 - R_MIN
    assert np.hypot(*velocities[-1, :2]) < 1e-3
    laser, obstacles = result.blocks["laser"], result.blocks["obstacles"]
    assert laser.failures == 0 and laser.scans == 82       # one per 170 ms tick but the first
    assert obstacles.checksum_mismatches == 0


@pytest.mark.slow
def test_graph_stops_in_the_blocked_corridor_fig_67():
    world_file = "graphs/worlds/fig67_corridor.yaml"
    world = World.from_file(world_file)
    result, poses, velocities = run_graph(world_file, 8.0)
    closest = min_distance(world, poses)
    print(f"\navoid_point.yaml Fig. 67: minimum distance {closest:.4f} m (r = {R_MIN} m), stopped "
          f"at x = {poses[-1, 0]:.4f}")
    assert closest >= R_MIN
    assert np.hypot(*velocities[-1, :2]) < 1e-3
    assert 3.0 - R_MIN - 0.05 < poses[-1, 0] <= 3.0 - R_MIN


@pytest.mark.slow
def test_graph_is_deterministic():
    world_file = "graphs/worlds/fig66_box.yaml"
    _, first, _ = run_graph(world_file, 3.0)
    _, second, _ = run_graph(world_file, 3.0)
    np.testing.assert_array_equal(first, second)


@pytest.mark.slow
@pytest.mark.parametrize("world_file, seconds", [("graphs/worlds/fig66_box.yaml", 17.0),
                                                 ("graphs/worlds/fig67_corridor.yaml", 8.0)])
def test_graph_with_the_urg_range_noise(world_file, seconds):
    # 10 mm range noise (the URG-04LX's accuracy, seeded): still never nearer than r, and
    # the wall ahead still stops the forward motion: over the last 2 s the robot moves less
    # than 2 cm towards it (each new noisy scan shifts the estimate a little)
    world = World.from_file(world_file)
    _, poses, velocities = run_graph(world_file, seconds, noise_mm=10)
    closest = min_distance(world, poses)
    end_wall = 9.0 if "box" in world_file else 3.0
    print(f"\navoid_point.yaml {world_file} with 10 mm noise: minimum distance {closest:.4f} m, end "
          f"x = {poses[-1, 0]:.3f}, moved {poses[-1, 0] - poses[-800, 0]:.4f} m in the last 2 s")
    assert closest >= R_MIN
    assert end_wall - R_MIN - 0.1 < poses[-1, 0] < end_wall - R_MIN
    last = poses[-800:, 0]
    assert last.max() - last.min() < 0.02


# ---- graphs/avoid.yaml: the simulated OmniMoBot (drive control, plant, odometry) ----------

ROBOT = dict(graph="graphs/avoid.yaml", pose="plant.pose", velocity="plant.twist")


@pytest.mark.slow
@pytest.mark.parametrize("law", ["proportional", "braking"])
def test_robot_slides_around_the_box_fig_66(law):
    # the plant's true pose, the odometry's estimate in the control loop, wheel dynamics:
    # still never nearer than r, round the box and stopped at the end wall
    world_file = "graphs/worlds/fig66_box.yaml"
    world = World.from_file(world_file)
    result, poses, twists = run_graph(world_file, 14.0, law=law, **ROBOT)
    closest = min_distance(world, poses)
    print(f"\navoid.yaml (robot) Fig. 66 ({law}): minimum distance {closest:.4f} m "
          f"(r = {R_MIN} m), side step {poses[:, 1].max():.3f} m, end x = {poses[-1, 0]:.3f}, "
          f"top speed {np.hypot(twists[:, 0], twists[:, 1]).max():.3f} m/s")
    assert closest >= R_MIN
    assert poses[:, 1].max() > 0.25 - 0.35 + R_MIN
    assert 9.0 - R_MIN - 0.05 < poses[-1, 0] <= 9.0 - R_MIN
    assert np.hypot(*twists[-1, :2]) < 0.01
    assert result.blocks["obstacles"].checksum_mismatches == 0


@pytest.mark.slow
def test_robot_stops_in_the_blocked_corridor_fig_67():
    world_file = "graphs/worlds/fig67_corridor.yaml"
    world = World.from_file(world_file)
    _, poses, twists = run_graph(world_file, 8.0, **ROBOT)
    closest = min_distance(world, poses)
    print(f"\navoid.yaml (robot) Fig. 67: minimum distance {closest:.4f} m (r = {R_MIN} m), "
          f"stopped at x = {poses[-1, 0]:.4f}")
    assert closest >= R_MIN
    assert np.hypot(*twists[-1, :2]) < 1e-3
    assert 3.0 - R_MIN - 0.05 < poses[-1, 0] <= 3.0 - R_MIN


@pytest.mark.wall
@pytest.mark.slow
def test_point_graph_on_the_wall_clock_two_threads():
    # the executor's wall clock: the laser domain and the control domain each in its own
    # thread; transition_laser_data.write runs in the laser thread, step in the control one
    world_file = "graphs/worlds/fig67_corridor.yaml"
    world = World.from_file(world_file)
    result, poses, _ = run_graph(world_file, 3.0, clock="wall")      # 17 laser ticks
    closest = min_distance(world, poses)
    obstacles = result.blocks["obstacles"]
    print(f"\navoid_point.yaml on the wall clock: minimum distance {closest:.4f} m, "
          f"x = {poses[-1, 0]:.3f}, buffers {obstacles.buffers_written} written / "
          f"{obstacles.buffers_used} used, overruns {result.stats['control']['overruns']}")
    assert closest >= R_MIN
    # (the plant steps 2.5 ms per tick it runs: what a busy machine skips, it does not drive)
    ticks, laser_ticks = result.stats["control"]["ticks"], result.stats["laser"]["ticks"]
    assert obstacles.checksum_mismatches == 0 and obstacles.buffers_used >= 0.7 * laser_ticks
    assert poses[-1, 0] > 0.6 * 0.8 * 0.0025 * ticks    # it drove (<= 2.4 m), short of the wall
    assert ticks > 200                                  # of 1200


@pytest.mark.slow
@pytest.mark.parametrize("w", [0.3, 1.0])
@pytest.mark.parametrize("world_file, seconds", [("graphs/worlds/fig66_box.yaml", 20.0),
                                                 ("graphs/worlds/fig67_corridor.yaml", 10.0)])
def test_point_graph_turning_while_driving(world_file, seconds, w):
    # command (0.8 m/s along x of {G}, w rad/s): the scanner's 240 deg field turns with the
    # robot, so walls leave it and come back; unseen obstacles are kept and the unseen back
    # side is not driven into, so the robot still never comes nearer than r
    world = World.from_file(world_file)
    result, poses, _ = run_graph(world_file, seconds, command=[0.8, 0.0, w])
    closest = min_distance(world, poses)
    print(f"\navoid_point.yaml {world_file} turning at {w} rad/s: minimum distance "
          f"{closest:.4f} m, end ({poses[-1, 0]:.2f}, {poses[-1, 1]:.2f}), turned "
          f"{poses[-1, 2] - poses[0, 2]:.1f} rad")
    assert closest >= R_MIN
    assert poses[-1, 2] - poses[0, 2] == pytest.approx(w * seconds, rel=0.01)
    assert poses[-1, 0] > (5.0 if "box" in world_file else 2.0)   # and it got somewhere


@pytest.mark.slow
def test_robot_turning_while_driving_into_the_corridor():
    world_file = "graphs/worlds/fig67_corridor.yaml"
    world = World.from_file(world_file)
    _, poses, _ = run_graph(world_file, 10.0, **{"command.w": [0.0, 0.5]}, **ROBOT)
    closest = min_distance(world, poses)
    print(f"\navoid.yaml (robot) corridor, turning at 0.5 rad/s: minimum distance "
          f"{closest:.4f} m, end ({poses[-1, 0]:.2f}, {poses[-1, 1]:.2f})")
    assert closest >= R_MIN
    assert poses[-1, 2] - poses[0, 2] > 4.0 and poses[-1, 0] > 2.0
