"""pendulum_plant and pendulum_control: each stage against hand-computed values.

Rod (m-file): d = 0.08, J = 0.00038, m = 0.037, l = 0.324, g = 9.81
  r^2 = J / m = 0.0102703 m^2,  r^2 + d^2 = 0.0166703 m^2
  k = d / (r^2 + d^2) = 4.79896 1/m,  (r^2 + d^2) / d = 0.208378 m
"""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockflow.block import make
from blockflow.blocks.omnimobot.pendulum import (Gains, angular_acceleration, base_acceleration,
                                       desired_angle, pd_gains, tip_position)

D, R2, L, G = 0.08, 0.00038 / 0.037, 0.324, 9.81
MS = 1_000_000  # 1 ms in ns


def plant(params=None, **inputs):
    return make("pendulum_plant", params, **{"accel": [0.0, 0.0], **inputs})


def control(params=None, **inputs):
    return make("pendulum_control", params, **{"base_pos": [0.0, 0.0], **inputs})


# ---- stages ------------------------------------------------------------------------------
@pytest.mark.parametrize("phi, a, expected", [
    (0.0, 1.0, -4.79896),            # 4.79896 * (-1 * 1 + 0)
    (0.0, -1.0, 4.79896),            # negative base acceleration tilts the rod forward
    (0.1, 2.0, -4.85004),            # 4.79896 * (-2 * 0.995004 + 9.81 * 0.0998334)
    (0.1, -2.0, 14.24991),           # 4.79896 * (+2 * 0.995004 + 0.979366)
    (-0.2, 0.0, -9.35292),           # 4.79896 * 9.81 * sin(-0.2) = 4.79896 * -1.948946
])
def test_angular_acceleration_259(phi, a, expected):
    assert angular_acceleration(phi, 0.0, a, D, R2) == pytest.approx(expected, abs=2e-5)


def test_angular_acceleration_friction_259():
    # - f_b * phi_d: 0.5 * 2 = 1 less than without friction
    assert angular_acceleration(0.0, 2.0, 1.0, D, R2, f_b=0.5) == pytest.approx(-5.79896, abs=2e-5)


@pytest.mark.parametrize("phi, phi_dd, expected", [
    (0.1, -40.0, 9.36127),           # (0.979366 + 40 * 0.208378) / 0.995004
    (0.0, 10.0, -2.08378),           # -10 * 0.208378
    (-0.1, 40.0, -9.36127),          # odd symmetry
    (0.2, 0.0, 1.98859),             # tan(0.2) * 9.81 = 0.202710 * 9.81: the angle that holds still
])
def test_base_acceleration_solves_259(phi, phi_dd, expected):
    a = base_acceleration(phi, phi_dd, 0.0, D, R2)
    assert a == pytest.approx(expected, abs=2e-5)
    assert angular_acceleration(phi, 0.0, a, D, R2) == pytest.approx(phi_dd, abs=1e-9)


def test_base_acceleration_with_friction_inverts_259():
    a = base_acceleration(0.05, 3.0, -0.7, D, R2, f_b=0.2)
    assert angular_acceleration(0.05, -0.7, a, D, R2, f_b=0.2) == pytest.approx(3.0, abs=1e-12)


def test_desired_angle_261():
    assert desired_angle(9.81) == pytest.approx(math.pi / 4)
    assert desired_angle(-1.0) == pytest.approx(-0.101586, abs=1e-6)   # atan(-0.101937)
    assert desired_angle(0.0) == 0.0


def test_tip_position_260():
    assert tip_position(1.0, 0.2, L) == pytest.approx(1.064369, abs=1e-6)   # 1 + 0.324 sin 0.2
    assert tip_position(-0.5, -0.1, L) == pytest.approx(-0.532346, abs=1e-6)


def test_gains_of_the_mfile_and_the_first_guess():
    # m-file: fTip0 = 23 / (4 pi 1 2) = 0.9151 Hz, w = 5.75: kp = 33.0625, kd = 2 * 5.75 = 11.5
    assert pd_gains(23 / (8 * math.pi), 1.0) == pytest.approx((33.0625, 11.5))
    # fAngle0 = 80 / (8 pi), w = 20: kp = 400, kd = 2 * 20 / 20 = 2
    assert pd_gains(80 / (8 * math.pi), 1.0, 20.0) == pytest.approx((400.0, 2.0))
    # (2-64): f0 = 0.159 Hz, D = 0.7: w = 0.999, kp ~ 1, kd ~ 1.4
    kp, kd = pd_gains(0.159, 0.7)
    assert kp == pytest.approx(1.0, abs=0.003) and kd == pytest.approx(1.4, abs=0.002)
    assert Gains(f0=0.159, kp=1.0, kd=1.4).resolve() == (1.0, 1.4)


# ---- pendulum_plant ------------------------------------------------------------------
@pytest.mark.slow
def test_plant_one_tick_against_259():
    b, i = plant({"phi0": [0.1, -0.2]}, accel=[2.0, 0.0])
    b.step(0)
    assert b.phi.value.tolist() == [0.1, -0.2]
    b.update(0)
    b.step(MS)
    # x: phi_dd = -4.85004 (above): phi = 0.1 + 0.5 * -4.85004 * 1e-6, phi_d = -4.85004e-3
    assert b.phi.value[0] == pytest.approx(0.1 - 2.42502e-6, abs=1e-10)
    assert b.phi_d.value[0] == pytest.approx(-4.85004e-3, rel=1e-4)
    # y: phi_dd = -9.35292 (above)
    assert b.phi_d.value[1] == pytest.approx(-9.35292e-3, rel=1e-4)
    assert b.tip.value[0] == pytest.approx(L * math.sin(b.phi.value[0]))
    assert all(s.timestamp == MS for s in b.output_signals)


def test_plant_falls_like_the_linearised_rod():
    # accel 0, small angle: phi = phi0 cosh(sqrt(g k) t), sqrt(9.81 * 4.79896) = 6.86133 1/s
    b, _ = plant({"phi0": [0.001, 0.0]})
    for k in range(300):
        b.step(k * MS)
        b.update(k * MS)
    b.step(300 * MS)
    assert b.phi.value[0] == pytest.approx(0.001 * math.cosh(6.86133 * 0.3), rel=1e-3)
    assert b.phi.value[1] == 0.0


def test_plant_holds_the_angle_of_a_steady_acceleration():
    # phi = atan(a / g) is an equilibrium of (2-59): -a cos + g sin = 0
    phi0 = math.atan(2.0 / 9.81)
    b, _ = plant({"phi0": [phi0, -phi0]}, accel=[2.0, -2.0])
    for k in range(500):
        b.step(k * MS)
        b.update(k * MS)
    b.step(500 * MS)
    assert b.phi.value == pytest.approx([phi0, -phi0], abs=1e-9)


def test_plant_falls_and_latches():
    b, _ = plant({"phi0": [0.0, -0.05], "fall_limit": 0.4})
    fell = None
    for k in range(3000):
        b.step(k * MS)
        if b.fallen.value == 1.0 and fell is None:
            fell = k
        b.update(k * MS)
    assert fell is not None
    # |phi_y| = 0.05 cosh(6.861 t) reaches 0.4 at about t = acosh(8) / 6.861 = 0.402 s
    assert 0.38 < fell / 1000 < 0.45
    assert b.summary()["fallen"] and b.summary()["fallen at [s]"] == pytest.approx(fell / 1000)
    assert abs(b.phi.value[1]) == pytest.approx(0.4) and b.phi_d.value[1] == 0.0
    b.reset()
    b.step(0)
    assert b.fallen.value == 0.0 and b.phi.value[1] == -0.05


def test_plant_measured_disturbance_only_in_the_sensed_angle():
    b, _ = plant({"disturbance": {}})   # the thesis's: 0.1 rad, 5 s, 0.24 s
    seen = {}
    b.step(0)                           # the first tick: the times count from it
    for ms in (4999, 5000, 5239, 5240):
        b.step(ms * MS)
        seen[ms] = (b.phi.value[0], b.phi_sensed.value[0])
    assert seen[4999] == (0.0, 0.0)
    assert seen[5000] == (0.0, 0.1) and seen[5239] == (0.0, 0.1)
    assert seen[5240] == (0.0, 0.0)


def test_plant_state_disturbance_moves_the_rod():
    b, _ = plant({"disturbance": {"start": 0.002, "duration": "3ms",
                                                   "angle": [0.0, -0.1], "mode": "state"}})
    phis = []
    for k in range(8):
        b.step(k * MS)
        phis.append(b.phi.value[1])
        assert b.phi_sensed.value[1] == b.phi.value[1]
        b.update(k * MS)
    assert phis[:2] == [0.0, 0.0]
    assert phis[2] == -0.1
    assert phis[4] < -0.1                     # it falls further while pushed (2-59)
    assert phis[5] > -0.001 and phis[5] < 0   # taken back, with what it gained meanwhile


def test_plant_rod_removed():
    b, _ = plant({"phi0": [0.01, 0.0], "removed_at": "10ms"})
    for k in range(12):
        b.step(k * MS)
        assert b.present.value == (1.0 if k < 10 else 0.0)
        b.update(k * MS)
    assert b.phi.value.tolist() == [0.0, 0.0] and b.fallen.value == 0.0


def test_plant_rejects_bad_params():
    with pytest.raises(ValidationError, match="fall_limit"):
        plant({"fall_limit": 2.0})
    with pytest.raises(ValidationError, match="mode"):
        plant({"disturbance": {"mode": "sideways"}})


# ---- pendulum_control ----------------------------------------------------------------
def test_control_first_tick_by_hand():
    # base 0, phi 0, tip_ref (0.1, -0.05); first tick: the differences are 0.
    # x: tip acc = 33.0625 * 0.1 = 3.30625 → phi_ref = atan(3.30625 / 9.81) = 0.325073 (2-61)
    #    phi_dd = 400 * 0.325073 = 130.029 → a = -130.029 * 0.208378 = -27.0952 (2-59)
    #    velocity = a * 1 ms = -0.0270952
    b, i = control(tip_ref=[0.1, -0.05])
    for name in ("base_pos", "phi", "tip_ref"):
        i[name].timestamp = 5 * MS
    i["enable"].timestamp = 3 * MS
    b.step(5 * MS)
    assert b.phi_ref.value[0] == pytest.approx(0.325073, abs=1e-6)
    assert b.accel.value[0] == pytest.approx(-27.0952, abs=1e-3)
    assert b.velocity.value[0] == pytest.approx(-0.0270952, abs=1e-6)
    # y: tip acc = -1.653125 → phi_ref = atan(-0.168514) = -0.166946,
    #    a = 400 * 0.166946 * 0.208378
    assert b.phi_ref.value[1] == pytest.approx(-0.166946, abs=1e-6)
    assert b.accel.value[1] == pytest.approx(13.9152, abs=1e-3)
    assert all(s.timestamp == 5 * MS for s in b.output_signals)


def test_control_second_tick_derivatives_and_tilted_rod():
    # gains given directly: tip kp 1, kd 1.4; angle kp 100, kd 14 (2-63, 2-64)
    params = {"tip": {"f0": 1, "kp": 1.0, "kd": 1.4}, "angle": {"f0": 1, "kp": 100, "kd": 14}}
    b, i = control(params, tip_ref=[0.0, 0.0], phi=[0.0, 0.0])
    b.step(0)
    assert b.velocity.value.tolist() == [0.0, 0.0]
    i["phi"].value = np.array([0.01, 0.0])
    i["phi"].timestamp = MS
    b.step(MS)
    # x: tip = 0.324 sin 0.01 = 0.00323995; e = -0.00323995, de = -3.23995 1/s
    #    tip acc = -0.00323995 - 1.4 * 3.23995 = -4.53916 → phi_ref = atan(-0.462708) = -0.433371
    #    e_phi = -0.443371, de_phi = -443.371 → phi_dd = -44.3371 - 6207.20 = -6251.54
    #    a = (9.81 sin 0.01 + 6251.54 * 0.208378) / cos 0.01 = (0.0980984 + 1302.68) / 0.99995
    assert b.tip.value[0] == pytest.approx(0.00323995, abs=1e-8)
    assert b.phi_ref.value[0] == pytest.approx(-0.433371, abs=1e-5)
    assert b.accel.value[0] == pytest.approx(1302.85, rel=1e-4)
    assert b.velocity.value[0] == pytest.approx(1.30285, rel=1e-4)
    assert b.velocity.timestamp == MS


def test_control_enable_zero_stops_and_resets():
    b, i = control(tip_ref=[0.1, 0.1])
    for k in range(5):
        b.step(k * MS)
    assert np.all(b.velocity.value != 0)
    i["enable"].value = 0.0
    b.step(5 * MS)
    assert b.velocity.value.tolist() == [0.0, 0.0] and b.accel.value.tolist() == [0.0, 0.0]
    i["enable"].value = 1.0
    b.step(6 * MS)
    # restarted: identical to a fresh block's first tick
    fresh, _ = control(tip_ref=[0.1, 0.1])
    fresh.step(0)
    assert b.velocity.value.tolist() == fresh.velocity.value.tolist()


def test_control_velocity_limit():
    b, _ = control({"velocity_limit": 0.05}, tip_ref=[1.0, -1.0])
    for k in range(20):
        b.step(k * MS)
    assert b.velocity.value.tolist() == [-0.05, 0.05]


def test_control_velocity_window_keeps_the_command_near_the_measured_velocity():
    # first tick as in test_control_first_tick_by_hand: x wants -0.0270952 m/s, y +0.0139152;
    # with the base measured at (0.2, 0.0) and a window of 0.01 m/s both are clamped to
    # measured ± 0.01: x to 0.19 (above its wish), y to 0.01; the twist follows.
    b, i = control({"velocity_window": 0.01}, tip_ref=[0.1, -0.05], base_vel=[0.2, 0.0, 0.3])
    for name in ("base_pos", "phi", "tip_ref"):
        i[name].timestamp = 5 * MS
    i["base_vel"].timestamp = 6 * MS
    b.step(5 * MS)
    assert b.velocity.value.tolist() == pytest.approx([0.19, 0.01])
    assert b.twist.value[:2].tolist() == pytest.approx([0.19, 0.01])
    assert all(s.timestamp == 6 * MS for s in b.output_signals)     # base_vel is the newest
    # without the window base_vel is not used (and need not be planar)
    b, _ = control(tip_ref=[0.1, -0.05], base_vel=0.0)
    b.step(0)
    assert b.velocity.value[0] == pytest.approx(-0.0270952, abs=1e-6)
    with pytest.raises(ValueError, match="base_vel"):
        control({"velocity_window": 0.1}, base_vel=0.0)


def test_control_derivative_filter():
    # tau = 9 ms at dt = 1 ms: alpha = 0.1, the first difference enters with a tenth
    params = {"tip": {"f0": 1, "kp": 0.0, "kd": 1.0}, "angle": {"f0": 1, "kp": 0.0, "kd": 0.0},
              "derivative_tau": "9ms"}
    b, i = control(params)
    b.step(0)
    i["tip_ref"].value = np.array([0.001, 0.0])
    b.step(MS)
    # de = 0.1 * (0.001 / 0.001) = 0.1 → tip acc 0.1 → phi_ref = atan(0.1 / 9.81)
    assert b.phi_ref.value[0] == pytest.approx(math.atan(0.1 / 9.81))


def test_control_rejects_bad_gains():
    with pytest.raises(ValidationError, match="f0"):
        control({"tip": {"f0": -1}})
    with pytest.raises(ValidationError, match="extra|kpp"):
        control({"angle": {"f0": 1, "kpp": 3}})


# ---- ports for wiring to the robot plant and odometry --------------------------------
def test_plant_takes_the_robot_plants_three_element_acceleration():
    two, _ = plant({"phi0": [0.1, -0.2]}, accel=[2.0, 0.0])
    three, _ = plant({"phi0": [0.1, -0.2]}, accel=[2.0, 0.0, 5.0])    # (ax, ay, w_dot)
    for b in (two, three):
        b.step(0)
        b.update(0)
        b.step(MS)
    assert three.phi_d.value.tolist() == two.phi_d.value.tolist()


def test_planar_inputs_of_a_wrong_shape_are_named():
    with pytest.raises(ValueError, match=r"block 'block' \(pendulum_plant\): input 'accel' "
                                         r"must have shape \(2,\) or \(3,\), got \(4,\)"):
        plant(accel=[0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="input 'base_pos' must have shape .* got scalar"):
        control(base_pos=0.0)


def test_control_takes_a_pose_and_passes_the_rotation_rate_on():
    b, i = control(base_pos=[0.2, -0.1, 1.3], phi=[0.0, 0.0], tip_ref=[0.2, -0.1], w=0.5)
    i["w"].timestamp = 2 * MS
    b.step(2 * MS)
    # tip = base: no error, no command; x, y of the pose are the base position (2-60)
    assert b.tip.value.tolist() == [0.2, -0.1]
    assert b.twist.value.tolist() == [0.0, 0.0, 0.5] and b.twist.timestamp == 2 * MS
    i["tip_ref"].value = np.array([0.3, -0.1])
    b.step(3 * MS)
    assert b.twist.value.tolist() == [*b.velocity.value.tolist(), 0.5]
    assert b.twist.value[0] < 0                                      # first away (3.2.2)
    i["enable"].value = 0.0
    b.step(4 * MS)
    assert b.twist.value.tolist() == [0.0, 0.0, 0.0]


def test_plant_rod_placed_later():
    b, _ = plant({"phi0": [0.02, 0.0], "placed_at": "5ms", "removed_at": "9ms"})
    seen = []
    for k in range(11):
        b.step(k * MS)
        seen.append((b.present.value, b.phi.value[0]))
        b.update(k * MS)
    assert seen[4] == (0.0, 0.0)
    assert seen[5] == (1.0, 0.02)                # put on at phi0, held until then
    assert seen[8][0] == 1.0 and seen[8][1] > 0.02
    assert seen[9] == (0.0, 0.0) and seen[10] == (0.0, 0.0)
    with pytest.raises(ValueError, match="removed_at .* must come after placed_at"):
        plant({"placed_at": 2.0, "removed_at": 1.0})


def test_plant_counts_its_times_from_its_first_tick():
    """On the wall clock a tick's t is the monotonic clock's (78,000 s after boot here): the
    rod is put on `placed_at` after the first tick, taken away `removed_at` after it, and
    falls at a time counted from it, as on the simulated clock, where the first tick is 0."""
    boot = 78_000 * 10**9
    b, _ = plant({"phi0": [0.02, 0.0], "placed_at": "5ms", "removed_at": "900ms",
                  "fall_limit": 0.4})
    seen = []
    for k in range(800):
        b.step(boot + k * MS)
        seen.append(b.present.value)
        b.update(boot + k * MS)
    assert seen[:5] == [0.0] * 5 and seen[5:] == [1.0] * 795
    # |phi_x| = 0.02 cosh(6.861 t) from 5 ms reaches 0.4 at about 5 ms + acosh(20) / 6.861
    assert b.summary()["fallen at [s]"] == pytest.approx(0.005 + math.acosh(20) / 6.861,
                                                          abs=0.01)
