"""collision_detection, safety_velocity_desired and the {L}/{G} <-> {S'} frames (thesis 4.4.1),
against values computed by hand from (4-3)..(4-12)."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockflow.block import make

STEPS = np.arange(44, 726)
ANGLES = (STEPS - 384) * 2 * math.pi / 1024          # URG-04LX: step 384 is straight ahead
P_OS = 0.2075                                        # (4-6)


def wall_scan(normal_deg: float, distance: float) -> np.ndarray:
    """Ranges from the scanner to the line {p : p . n = distance} in {S}; NaN where no hit."""
    c = np.cos(ANGLES - math.radians(normal_deg))
    with np.errstate(divide="ignore"):
        ranges = np.where(c > 1e-6, distance / c, np.nan)
    return np.where(ranges < 5.6, ranges, np.nan)    # URG-04LX range 5.6 m


def polar(deg, s):
    return [s * math.cos(math.radians(deg)), s * math.sin(math.radians(deg))]


def pulled(points, tolerance=0.01):
    """Reported points: `tolerance` nearer to the centre along their rays."""
    points = np.asarray(points, dtype=float)
    dist = np.hypot(points[:, 0], points[:, 1])
    return points * ((dist - tolerance) / dist)[:, None]


def sparse_scan(points_deg_range):
    """A scan with echoes only at the given (angle in degrees, range) pairs, in {S}."""
    ranges = np.full(ANGLES.shape, np.nan)
    angles = ANGLES.copy()
    for k, (deg, rng) in enumerate(points_deg_range):
        angles[k] = math.radians(deg)
        ranges[k] = rng
    return ranges, angles


def scan_of(points_s_prime):
    """A sparse scan in {S} that sees the given points of {S'}: p_S = p_S' - P_OS (4-6)."""
    return sparse_scan([(math.degrees(math.atan2(y, x - P_OS)), math.hypot(x - P_OS, y))
                        for x, y in points_s_prime])


def detect(ranges, angles=ANGLES, t=5_000, **params):
    block, inputs = make("collision_detection", params, ranges=ranges, angles=angles)
    inputs["ranges"].timestamp = t
    inputs["angles"].timestamp = t - 10
    block.step(t + 1000)
    n = int(block.count.value)
    assert block.obstacles.timestamp == t and block.count.timestamp == t
    assert np.isnan(block.obstacles.value[n:]).all()
    return block.obstacles.value[:n].copy(), block


# ---- collision_detection ---------------------------------------------------------------

def test_single_wall_ahead_gives_its_foot_point_in_S_prime():
    # wall x_S = 0.5 m: the nearest point is the ray at 0 (step 384), (0.5, 0) in {S};
    # every other wall point lies on its tangent x = 0.5 (4-3: m_t = -1/tan(0) -> vertical),
    # so none is in front of it. (4-6): (0.5, 0) + (0.2075, 0) = (0.7075, 0), reported 10 mm
    # (the tolerance) nearer: (0.6975, 0).
    points, _ = detect(wall_scan(0.0, 0.5))
    np.testing.assert_allclose(points, [[0.6975, 0.0]], atol=1e-12)
    points, _ = detect(wall_scan(0.0, 0.5), tangent_tolerance=0.002)
    np.testing.assert_allclose(points, [[0.7055, 0.0]], atol=1e-12)


def test_wall_at_45_degrees():
    # line p . n = 0.4 in {S}, n at 45 deg. In {S'} it is p . n = 0.4 + 0.2075 cos 45 = 0.546725
    # with the foot (0.386594, 0.386594). The rays near the foot are all within 10 mm of it;
    # the middle one of that run is taken, so the point is the foot up to the 0.35 deg ray
    # spacing (~3 mm at 0.55 m), and all other wall points lie on its tangent: one point,
    # reported 10 mm nearer: 0.536725 from the centre, at 45 deg (+- one ray).
    points, _ = detect(wall_scan(45.0, 0.4))
    assert points.shape == (1, 2)
    assert np.hypot(*points[0]) == pytest.approx(0.546725 - 0.01, abs=1e-4)
    assert math.degrees(math.atan2(points[0, 1], points[0, 0])) == pytest.approx(45.0, abs=0.35)
    # the plain nearest ray (step 384 + 185 = 65.039 deg in {S}, range 0.4 / cos 20.039 deg =
    # 0.425780, (0.387178, 0.386007) in {S'}) is also within a ray of the foot
    alpha = 185 * 2 * math.pi / 1024
    rng = 0.4 / math.cos(alpha - math.pi / 4)
    nearest = pulled([[rng * math.cos(alpha) + P_OS, rng * math.sin(alpha)]])
    np.testing.assert_allclose(points, nearest, atol=0.004)


def test_a_wall_ahead_in_millimetres_gives_its_foot_not_a_side_ray():
    # the URG reports whole millimetres: within +-2.5 deg of the foot of a wall 0.5 m ahead
    # the ranges round to the same 500 mm (0.5 / cos 2.5 deg = 0.50048). The first of those
    # ties (the plain argmin) would be 2.5 deg off to the side; the middle of the run is the foot.
    ranges = np.round(wall_scan(0.0, 0.5) * 1000) / 1000
    ties = np.flatnonzero(ranges == 0.5)
    assert len(ties) > 10 and ties[0] < 384 - 44 < ties[-1]
    points, _ = detect(ranges)
    np.testing.assert_allclose(points, [[0.6975, 0.0]], atol=1e-12)


def test_tangent_test_with_the_slopes_of_the_thesis():
    # in {S'} (where the test runs). Nearest point: 10 deg, 0.5 m:
    # x_d = 0.492404, y_d = 0.086824, m_t = -1/tan(10 deg) = -5.671282 (4-3),
    # q_t = -m_t x_d + y_d = 2.879385 (4-4).
    # 30 deg, 0.6 m: m_d = 0.577350, x_s = q_t / (m_d - m_t) = 0.460802 (4-5) < x = 0.519615:
    #   behind the tangent, not important.
    # -40 deg, 0.7 m: m_d = -0.839100, x_s = 0.595865 > x = 0.536231: in front, important.
    x_d, y_d = 0.5 * math.cos(math.radians(10)), 0.5 * math.sin(math.radians(10))
    m_t = -1 / math.tan(math.radians(10))
    q_t = -m_t * x_d + y_d
    assert q_t == pytest.approx(2.879385, abs=1e-6)
    for deg, rng, important in ((30, 0.6, False), (-40, 0.7, True)):
        x_s = q_t / (math.tan(math.radians(deg)) - m_t)
        assert (abs(x_s) > abs(rng * math.cos(math.radians(deg)))) is important
    behind, near, front = polar(30, 0.6), polar(10, 0.5), polar(-40, 0.7)
    points, _ = detect(*scan_of([behind, near, front]), tangent_tolerance=0.0)
    np.testing.assert_allclose(points, [near, front], atol=1e-12)


def test_the_test_runs_about_the_robot_centre():
    # p = (0, 0.5) and q = (-0.15, 0.51) in {S}. Tested in {S} (the thesis's order) p would be
    # nearest (0.5 < 0.5317) and q . u_p = 0.51 > 0.5: q dropped. In {S'}: q' = (0.0575, 0.51),
    # |q'| = 0.51323 < |p'| = |(0.2075, 0.5)| = 0.54135: q' is nearest, and p' . u_q' = 0.52010
    # is not in front of 0.51323 - 0.01: only q', the point nearest to the centre, is kept.
    from blockflow.blocks.omnimobot.avoidance import select_important
    assert select_important(np.array([[0.0, 0.5], [-0.15, 0.51]]), 1.0, 0.01) == [0]
    points, _ = detect(*scan_of([(P_OS, 0.5), (-0.15 + P_OS, 0.51)]))
    np.testing.assert_allclose(points, pulled([[-0.15 + P_OS, 0.51]]), atol=1e-12)


def test_danger_zone_no_echo_and_max_obstacles():
    # danger zone 1.5 m about the centre: (1.49, 0) is kept, (0, 1.51) is not (though in front
    # of the first's tangent); with danger_radius 1.6 both are. NaN ranges (error codes) and
    # points nearer than 20 mm (none here) are ignored.
    ranges, angles = scan_of([(1.49, 0.0), (0.0, 1.51)])
    ranges[2] = math.nan
    points, _ = detect(ranges, angles)
    np.testing.assert_allclose(points, [[1.48, 0.0]], atol=1e-12)
    points, _ = detect(ranges, angles, danger_radius=1.6)
    np.testing.assert_allclose(points, [[1.48, 0.0], [0.0, 1.50]], atol=1e-12)
    # five posts all in front of each other's tangents, max_obstacles 3: the nearest three.
    posts = [polar(-90, 0.55), polar(-45, 0.6), polar(0, 0.45), polar(45, 0.5), polar(90, 0.65)]
    points, block = detect(*scan_of(posts), max_obstacles=3)
    np.testing.assert_allclose(points, pulled([posts[2], posts[3], posts[0]]), atol=1e-12)
    assert block.summary()["dropped_obstacles"] == 2


def test_mismatched_scan_inputs_are_an_error():
    with pytest.raises(ValueError, match="'ranges'.*'angles'"):
        make("collision_detection", {}, ranges=np.zeros(10), angles=np.zeros(11))


# ---- safety_velocity_desired -----------------------------------------------------------

def limit_velocity(command, obstacles, t=(300, 200, 100), age=0.0, **params):
    rows = np.full((8, 2), np.nan)
    if obstacles:
        rows[:len(obstacles)] = obstacles
    block, inputs = make("safety_velocity_desired", params, command=np.array(command, float),
                         obstacles=rows, count=float(len(obstacles)), age=age)
    for name, stamp in zip(("command", "obstacles", "count"), t):
        inputs[name].timestamp = stamp
    block.step(10_000)
    assert block.velocity.timestamp == max(t) and block.nearest.timestamp == max(t)
    return block.velocity.value.copy(), block


def test_radial_limit_laws():
    block, _ = make("safety_velocity_desired", {}, command=np.zeros(2), obstacles=np.zeros((1, 2)))
    # (4-9): v = V_max s / (R - r) - V_max r / (R - r) = 2 * 0.7 / 0.6 - 2 * 0.4 / 0.6 = 1.0
    np.testing.assert_allclose(block.radial_limit([0.3, 0.4, 0.7, 1.0]), [0, 0, 1.0, 2.0])
    braking, _ = make("safety_velocity_desired", {"law": "braking"}, command=np.zeros(2),
                      obstacles=np.zeros((1, 2)))
    # (4-10): v = sqrt(2 a_max (s - r)) = sqrt(8 * 0.3) = 1.549193
    np.testing.assert_allclose(braking.radial_limit([0.3, 0.7]), [0.0, math.sqrt(2.4)])


def test_single_wall_ahead_limits_the_speed_towards_it():
    # obstacle straight ahead at s = 0.7: limit 1.0 m/s (4-9); command 1.5 m/s -> 1.0 m/s,
    # a rotation rate passes through unchanged.
    v, block = limit_velocity([1.5, 0.0, 0.3], [[0.7, 0.0]])
    np.testing.assert_allclose(v, [1.0, 0.0, 0.3])
    assert block.nearest.value == pytest.approx(0.7)
    # at s = r the radial part goes to 0; moving away is not limited
    v, _ = limit_velocity([1.5, 0.2], [[0.4, 0.0]])
    np.testing.assert_allclose(v, [0.0, 0.2], atol=1e-15)
    v, _ = limit_velocity([-1.5, 0.2], [[0.4, 0.0]], blind_speed=None)
    np.testing.assert_allclose(v, [-1.5, 0.2])


def test_wall_at_45_degrees_keeps_the_tangential_part():
    # wall point at 45 deg, s = 0.546725 (the wall of test_wall_at_45_degrees in {S'});
    # command (1, 0): radial part cos 45 = 0.707107, limit 2 (0.546725 - 0.4) / 0.6 = 0.489083,
    # v = (1, 0) - (0.707107 - 0.489083) n = (0.845833, -0.154167): the robot slides along.
    s = 0.4 + P_OS * math.cos(math.pi / 4)
    v, _ = limit_velocity([1.0, 0.0], [polar(45, s)])
    np.testing.assert_allclose(v, [0.845833, -0.154167], atol=1e-6)
    # braking law: limit sqrt(8 * 0.146725) = 1.083430 > 0.707107: not limited
    v, _ = limit_velocity([1.0, 0.0], [polar(45, s)], law="braking")
    np.testing.assert_allclose(v, [1.0, 0.0])


def test_two_obstacles_as_in_fig_64_in_order_of_angle_to_the_command():
    # A at 20 deg, s = 0.55 (limit 0.5); B at -60 deg, s = 0.5 (limit 1/3); command (1, 0).
    # A first (smaller angle): radial 0.939693 -> v1 = (1, 0) - 0.439693 u_A = (0.586824, -0.150384)
    # then B: radial 0.586824 * 0.5 + 0.150384 * 0.866025 = 0.423646 > 1/3
    #   -> v2 = v1 - 0.090315 u_B = (0.541667, -0.072169); A's radial 0.484317 <= 0.5 still.
    v, block = limit_velocity([1.0, 0.0], [polar(-60, 0.5), polar(20, 0.55)])
    np.testing.assert_allclose(v, [0.541667, -0.072169], atol=1e-6)
    assert block.nearest.value == pytest.approx(0.5)
    # (taking B first would give (0.530687, 0.003852): the order is what the thesis says.)


def test_blocked_way_stops_and_repeated_passes_keep_every_limit():
    # a corner: obstacles at +-30 deg, both at s = r: any motion forward is blocked. One pass
    # leaves (-0.125, -0.216506) (moves away from A, along B); every radial part <= 0 then.
    v, _ = limit_velocity([1.0, 0.0], [polar(30, 0.4), polar(-30, 0.4)], blind_speed=None)
    np.testing.assert_allclose(v, [-0.125, -0.216506], atol=1e-6)
    # with the unseen back side (-x of {S'}) closed too, that is a standstill
    v, _ = limit_velocity([1.0, 0.0], [polar(30, 0.4), polar(-30, 0.4)])
    np.testing.assert_allclose(v, [0.0, 0.0], atol=1e-9)
    # obstacles all round at s = r: nothing is allowed but standing still
    ring = [polar(a, 0.4) for a in range(0, 360, 45)]
    v, _ = limit_velocity([0.7, 0.4], ring)
    np.testing.assert_allclose(v, [0.0, 0.0], atol=1e-9)
    # random cases: the result never exceeds any radial limit
    rng = np.random.default_rng(1)
    for _ in range(200):
        obstacles = [polar(a, s) for a, s in zip(rng.uniform(-180, 180, 5),
                                                  rng.uniform(0.3, 1.0, 5))]
        command = rng.uniform(-2, 2, 2)
        v, block = limit_velocity(command, obstacles)
        s = np.hypot(*np.array(obstacles).T)
        radial = (np.array(obstacles) / s[:, None]) @ v
        assert (radial <= block.radial_limit(s) + 1e-9).all()


def test_an_obstacle_at_the_centre_stops_the_translation():
    v, block = limit_velocity([0.5, 0.2, 0.3], [[0.0, 0.0], [0.9, 0.0]])
    np.testing.assert_allclose(v, [0.0, 0.0, 0.3])
    assert block.nearest.value == 0.0


def test_no_obstacles_passes_the_command():
    v, block = limit_velocity([0.3, -0.2], [])
    np.testing.assert_allclose(v, [0.3, -0.2])
    assert block.nearest.value == math.inf


def test_no_driving_into_the_unseen_back_side():
    # blind_speed 0 (default): the part of the command towards -x of {S'} is removed, the
    # rest stays: (-0.5, 0.3) -> (0, 0.3); blind_speed 0.2: (-0.2, 0.3); None: unchanged
    v, _ = limit_velocity([-0.5, 0.3, 0.1], [])
    np.testing.assert_allclose(v, [0.0, 0.3, 0.1])
    v, _ = limit_velocity([-0.5, 0.3], [], blind_speed=0.2)
    np.testing.assert_allclose(v, [-0.2, 0.3])
    v, _ = limit_velocity([-0.5, 0.3], [], blind_speed=None)
    np.testing.assert_allclose(v, [-0.5, 0.3])
    # forward is free
    v, _ = limit_velocity([0.5, -0.3], [])
    np.testing.assert_allclose(v, [0.5, -0.3])


def test_stale_obstacle_data_stops_the_translation():
    # age 0.6 s > max_age 0.5 s (the scanner fell silent): translation 0, rotation passes
    v, block = limit_velocity([0.5, 0.2, 0.3], [], age=0.6)
    np.testing.assert_allclose(v, [0.0, 0.0, 0.3])
    v, _ = limit_velocity([0.5, 0.2, 0.3], [], age=0.4)
    np.testing.assert_allclose(v, [0.5, 0.2, 0.3])
    v, _ = limit_velocity([0.5, 0.2], [], age=math.inf, max_age="1s")
    np.testing.assert_allclose(v, [0.0, 0.0])
    assert block.summary()["stale_ticks"] == 1


def test_bad_params_and_shapes_are_errors():
    with pytest.raises(ValidationError, match="danger_radius"):
        make("safety_velocity_desired", {"min_distance": 1.0, "danger_radius": 0.9},
             command=np.zeros(2), obstacles=np.zeros((1, 2)))
    with pytest.raises(ValueError, match="'command'"):
        make("safety_velocity_desired", {}, command=np.zeros(4), obstacles=np.zeros((1, 2)))
    with pytest.raises(ValueError, match="'obstacles'"):
        make("safety_velocity_desired", {}, command=np.zeros(2), obstacles=np.zeros(4))


# ---- frames (4-11), (4-12) -------------------------------------------------------------

def test_local_to_scanner_frame_4_11():
    # phi_LS = pi: [[cos pi, sin pi], [-sin pi, cos pi]] (1, 2) = (-1, -2); w passes through
    block, inputs = make("to_scanner_frame", {}, u=np.array([1.0, 2.0, 0.5]))
    inputs["u"].timestamp = 77
    block.step(100)
    np.testing.assert_allclose(block.y.value, [-1.0, -2.0, 0.5], atol=1e-15)
    assert block.y.timestamp == 77


def test_global_to_scanner_frame_4_12_and_back():
    # phi = phi_LS + phi_GL = 180 + 30 = 210 deg: c = -0.866025, s = -0.5;
    # (c*1 + s*2, -s*1 + c*2) = (-1.866025, -1.232051)
    block, inputs = make("to_scanner_frame", {"frame": "G"}, u=np.array([1.0, 2.0]),
                         pose=np.array([3.0, 4.0, math.radians(30)]))
    inputs["u"].timestamp, inputs["pose"].timestamp = 50, 60
    block.step(100)
    np.testing.assert_allclose(block.y.value, [-1.866025, -1.232051], atol=1e-6)
    assert block.y.timestamp == 60
    back, inputs = make("from_scanner_frame", {"frame": "G"}, u=block.y.value,
                        pose=np.array([3.0, 4.0, math.radians(30)]))
    back.step(100)
    np.testing.assert_allclose(back.y.value, [1.0, 2.0], atol=1e-12)
    with pytest.raises(ValueError, match="'u'"):
        make("to_scanner_frame", {}, u=np.zeros(4))
