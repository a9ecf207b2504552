"""inverse_jacobi (2-16 ... 2-21), local_to_global (2-15), global_to_local (2-4), odometry.

Expected values are computed in the tests from the thesis's equations as printed, not from
`blockflow.blocks.omnimobot.caster`.
"""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockflow.blocks.omnimobot import robot as omnimobot
from blockflow.block import make

R, D = omnimobot.WHEEL_RADIUS, omnimobot.ECCENTRICITY
L = omnimobot.AXIS_RADIUS
AXES = omnimobot.AXIS_POSITIONS
QUADRANT_ANGLES = [(0.4, 2.2, -2.0), (-1.1, 3.0, 1.3), (2.9, -0.3, -2.7), (-2.4, 1.6, 0.1)]


def inverse_2_21(p, phi_gl, lx, ly):
    """(2-21) as printed in the thesis: rows omega_wheel, omega_steer of one caster."""
    a = p + phi_gl
    return np.array([
        [math.cos(a) / R, math.sin(a) / R, (-ly * math.cos(p) + lx * math.sin(p)) / R],
        [math.sin(a) / D, -math.cos(a) / D, (-ly * math.sin(p) - lx * math.cos(p)) / D]])


def expected_qd(twist, phi_lr, phi_gl=0.0, exact=False):
    wheel, steer = [], []
    for (lx, ly), p in zip(AXES, phi_lr):
        om, st = inverse_2_21(p, phi_gl, lx, ly) @ np.asarray(twist)
        wheel.append(om)
        steer.append(st - twist[2] if exact else st)   # digest: exact = -^R v_y/d - w
    return np.array(wheel + steer)


def run_inverse(twist, phi_lr, phi_gl=None, **params):
    inputs = {"twist": twist, "phi_lr": phi_lr}
    if phi_gl is not None:
        inputs["phi_gl"] = phi_gl
    block, ins = make("inverse_jacobi", params, **inputs)
    ins["twist"].timestamp, ins["phi_lr"].timestamp = 5_000, 7_000
    block.step(7_000)
    return block, ins


# ---- inverse_jacobi ---------------------------------------------------------------------------

def test_inverse_translation_hand_computed():
    # twist (1, 0, 0), phi_LR = (0, pi/2, pi): ^R v = (cos p, -sin p)
    block, _ = run_inverse([1.0, 0.0, 0.0], [0.0, math.pi / 2, math.pi])
    # wheel 1: ^R v = (1, 0) -> 1/R = 20, steer 0; wheel 2: (0, -1) -> 0, -(-1)/d;
    # wheel 3: (-1, 0) -> -20, 0  (2-1, 2-2)
    assert block.qd.value == pytest.approx([20.0, 0.0, -20.0, 0.0, 1 / D, 0.0], abs=1e-12)
    assert block.qd.timestamp == 7_000


def test_inverse_rotation_hand_computed_both_forms():
    # pure rotation w = 1 about P: axis 1 at (l, 0) moves with (0, l); at phi_LR = pi/2
    # ^R v = (l, 0): wheel 1 rolls at l/R, steering (2-2) 0, exact form -w = -1.
    thesis, _ = run_inverse([0.0, 0.0, 1.0], [math.pi / 2, 0.0, 0.0])
    exact, _ = run_inverse([0.0, 0.0, 1.0], [math.pi / 2, 0.0, 0.0], steer_form="exact")
    assert thesis.qd.value[0] == pytest.approx(L / R, rel=1e-12)
    assert thesis.qd.value[3] == pytest.approx(0.0, abs=1e-12)
    assert exact.qd.value[3] == pytest.approx(-1.0, abs=1e-12)
    # axis 2 at l(-1/2, sqrt3/2) moves with w x l = l(-sqrt3/2, -1/2); phi_LR = 0: ^R v = that
    assert thesis.qd.value[1] == pytest.approx(-L * math.sqrt(3) / 2 / R, rel=1e-12)
    assert thesis.qd.value[4] == pytest.approx(L * 0.5 / D, rel=1e-12)
    assert exact.qd.value[4] == pytest.approx(L * 0.5 / D - 1.0, rel=1e-12)


@pytest.mark.parametrize("phi_lr", QUADRANT_ANGLES)
@pytest.mark.parametrize("twist", [(0.7, -0.3, 1.2), (-0.5, -0.8, -1.9), (0.0, 0.9, 0.4)])
@pytest.mark.parametrize("steer_form", ["thesis", "exact"])
def test_inverse_local_matches_2_21(phi_lr, twist, steer_form):
    block, _ = run_inverse(list(twist), list(phi_lr), steer_form=steer_form)
    assert block.qd.value == pytest.approx(expected_qd(twist, phi_lr, 0.0, steer_form == "exact"),
                                           abs=1e-12)


@pytest.mark.parametrize("phi_gl", [0.6, 2.5, -2.2, -0.9])        # four quadrants
@pytest.mark.parametrize("phi_lr", QUADRANT_ANGLES[:2])
def test_inverse_global_matches_2_21_with_phi_gl(phi_gl, phi_lr):
    twist = (0.4, -0.9, -0.7)
    block, ins = make("inverse_jacobi", {"frame": "global"}, twist=list(twist),
                      phi_lr=list(phi_lr), phi_gl=phi_gl)
    ins["twist"].timestamp, ins["phi_lr"].timestamp, ins["phi_gl"].timestamp = 10, 20, 30
    block.step(30)
    assert block.qd.value == pytest.approx(expected_qd(twist, phi_lr, phi_gl), abs=1e-12)
    assert block.qd.timestamp == 30            # the newest input, phi_gl included
    # the local frame ignores phi_gl and its timestamp
    local, lins = make("inverse_jacobi", {}, twist=list(twist), phi_lr=list(phi_lr), phi_gl=phi_gl)
    lins["twist"].timestamp, lins["phi_lr"].timestamp, lins["phi_gl"].timestamp = 10, 20, 30
    local.step(30)
    assert local.qd.value == pytest.approx(expected_qd(twist, phi_lr, 0.0), abs=1e-12)
    assert local.qd.timestamp == 20


def test_exact_form_satisfies_contact_point_kinematics():
    """Finite differences of the contact point's path (no Jacobian involved).

    Contact point of caster i in {G}: C = P + R(phi_GL) (l_i + d e(phi_LR_i)). Rolling without
    slip: dC/dt points along the wheel, R(phi_GL + phi_LR) (1, 0), with speed R omega_wheel.
    The exact form satisfies this; the thesis form (2-2) misses the lateral part by d w.
    """
    twist, phi0 = np.array([0.6, -0.4, 1.5]), np.array([0.3, 2.4, -1.9])
    exact = expected_qd(twist, phi0, exact=True)
    thesis = expected_qd(twist, phi0)
    block, _ = run_inverse(list(twist), list(phi0), steer_form="exact")
    assert block.qd.value == pytest.approx(exact, abs=1e-12)
    h = 1e-5
    v, w = twist[:2], twist[2]

    def contact(t, i, steer_rate):
        pos = v * t + 0.5 * w * np.array([-v[1], v[0]]) * t * t      # P(t), central diff exact
        heading = w * t
        p = phi0[i] + steer_rate * t
        local = np.array(AXES[i]) + D * np.array([math.cos(p), math.sin(p)])
        c, s = math.cos(heading), math.sin(heading)
        return pos + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])

    for i in range(3):
        for rates, lateral_expected in ((exact, 0.0), (thesis, D * w)):
            vel = (contact(h, i, rates[3 + i]) - contact(-h, i, rates[3 + i])) / (2 * h)
            along = np.array([math.cos(phi0[i]), math.sin(phi0[i])])
            across = np.array([-along[1], along[0]])
            assert vel @ along == pytest.approx(R * rates[i], abs=1e-7)
            assert abs(vel @ across) == pytest.approx(abs(lateral_expected), abs=1e-7)


def test_inverse_bad_params_are_clear():
    with pytest.raises(ValidationError, match="one line"):
        make("inverse_jacobi", {"axis_positions": [[0, 0], [1, 1], [2, 2]]})
    with pytest.raises(ValidationError, match="steer_form"):
        make("inverse_jacobi", {"steer_form": "approx"})
    with pytest.raises(ValidationError, match="wheel_radius"):
        make("inverse_jacobi", {"wheel_radius": 0.0})
    with pytest.raises(ValidationError, match="wheel_radus"):
        make("inverse_jacobi", {"wheel_radus": 0.05})


# ---- frames -----------------------------------------------------------------------------------

@pytest.mark.parametrize("phi, expected", [
    (math.pi / 4, (math.sqrt(0.5) * (1 - 2), math.sqrt(0.5) * (1 + 2))),       # quadrant I
    (3 * math.pi / 4, (math.sqrt(0.5) * (-1 - 2), math.sqrt(0.5) * (1 - 2))),  # II
    (-3 * math.pi / 4, (math.sqrt(0.5) * (-1 + 2), math.sqrt(0.5) * (-1 - 2))),  # III
    (-math.pi / 4, (math.sqrt(0.5) * (1 + 2), math.sqrt(0.5) * (-1 + 2))),     # IV
])
def test_local_to_global_2_15(phi, expected):
    # (2-15): G v = [[c, -s], [s, c]] (1, 2); c, s = +-sqrt(1/2)
    block, ins = make("local_to_global", {}, twist=[1.0, 2.0, -0.7], phi_gl=phi)
    ins["twist"].timestamp, ins["phi_gl"].timestamp = 40, 25
    block.step(40)
    assert block.out.value == pytest.approx([*expected, -0.7], abs=1e-12)
    assert block.out.timestamp == 40
    back, bins = make("global_to_local", {}, twist=block.out.value.copy(), phi_gl=phi)
    bins["twist"].timestamp, bins["phi_gl"].timestamp = 40, 45
    back.step(45)
    assert back.out.value == pytest.approx([1.0, 2.0, -0.7], abs=1e-12)
    assert back.out.timestamp == 45


def test_global_to_local_2_4_hand_computed():
    # (2-4) at phi = 2.0: L v = [[c, s], [-s, c]] (0.3, -0.8)
    c, s = math.cos(2.0), math.sin(2.0)
    block, _ = make("global_to_local", {}, twist=[0.3, -0.8, 0.25], phi_gl=2.0)
    block.step(0)
    assert block.out.value == pytest.approx([c * 0.3 - s * 0.8, -s * 0.3 - c * 0.8, 0.25])


# ---- odometry ---------------------------------------------------------------------------------

MS = 1_000_000


def odometry(twist, **params):
    block, ins = make("odometry", params, twist=twist)
    return block, ins["twist"]


def feed(block, signal, twist, ts):
    signal.value[:] = twist
    signal.timestamp = ts
    block.step(ts)


def test_odometry_straight_line_and_timestamps():
    block, sig = odometry([1.0, 0.5, 0.0])
    feed(block, sig, [1.0, 0.5, 0.0], 0)            # first sample: starts the clock
    assert block.pose.value == pytest.approx([0, 0, 0])
    for k in range(1, 1001):
        feed(block, sig, [1.0, 0.5, 0.0], k * MS)
        if k == 1:                                  # feedthrough: tick 1 already moved
            assert block.pose.value == pytest.approx([1e-3, 0.5e-3, 0.0])
    assert block.pose.value == pytest.approx([1.0, 0.5, 0.0], abs=1e-12)
    assert block.pose.timestamp == block.phi_gl.timestamp == block.twist_g.timestamp == 1000 * MS


@pytest.mark.parametrize("heading", [0.7, 2.4, -2.0, -0.8])    # four quadrants
def test_odometry_translation_is_rotated_by_the_heading_2_15(heading):
    # 0.5 s of (1, 0.5, 0) in {L} from (1, 2, heading): (1, 2) + 0.5 R(heading) (1, 0.5)
    block, sig = odometry([1.0, 0.5, 0.0], initial_pose=(1.0, 2.0, heading))
    for k in range(501):
        feed(block, sig, [1.0, 0.5, 0.0], k * MS)
    c, s = math.cos(heading), math.sin(heading)
    assert block.pose.value == pytest.approx(
        [1.0 + 0.5 * (c * 1.0 - s * 0.5), 2.0 + 0.5 * (s * 1.0 + c * 0.5), heading], abs=1e-12)
    assert block.twist_g.value == pytest.approx([c - 0.5 * s, s + 0.5 * c, 0.0], abs=1e-12)


def test_odometry_circle_is_exact_arc():
    # vx = 1 m/s, w = 1 rad/s in {L}: a circle of radius 1 about (0, 1). After pi s: (0, 2, pi),
    # with any step size, because each step integrates the arc exactly.
    for dt_ms in (1, 7, 100):
        block, sig = odometry([1.0, 0.0, 1.0])
        steps = round(math.pi / (dt_ms * 1e-3))     # 3142, 449 and 31 steps
        dt = math.pi / steps
        for k in range(steps + 1):
            feed(block, sig, [1.0, 0.0, 1.0], round(k * dt * 1e9))
        x, y, phi = block.pose.value
        assert (x, y, phi) == pytest.approx((0.0, 2.0, math.pi), abs=1e-8)
        # heading pi: (1, 0, 1) in {L} is (-1, 0, 1) in {G} (2-15)
        assert block.twist_g.value == pytest.approx([-1.0, 0.0, 1.0], abs=1e-8)
        assert block.phi_gl.value == pytest.approx(math.pi, abs=1e-8)


def test_odometry_slow_turn_uses_the_small_angle_series_exactly():
    # w dt = 5e-5 per step (below the series threshold): x = sin(w t)/w, y = (1 - cos(w t))/w
    w = 0.05
    block, sig = odometry([1.0, 0.0, w])
    for k in range(2001):
        feed(block, sig, [1.0, 0.0, w], k * MS)
    assert block.pose.value == pytest.approx(
        [math.sin(w * 2) / w, (1 - math.cos(w * 2)) / w, w * 2], abs=1e-11)


@pytest.mark.slow
def test_odometry_time_varying_twist_against_fine_euler():
    def twist_at(t):
        return np.array([0.5 + 0.3 * math.sin(2 * t), -0.2 * math.cos(3 * t), 1.5 * math.sin(t)])

    block, sig = odometry([0.0, 0.0, 0.0], initial_pose=(1.0, -2.0, 0.5))
    for k in range(2001):                            # 2 s at 1 kHz; sample = mean over interval
        t1 = k * 1e-3
        sample = np.mean([twist_at(t1 - 1e-3 + (j + 0.5) * 1e-5) for j in range(100)], axis=0)
        feed(block, sig, sample, k * MS)
    x, y, phi = 1.0, -2.0, 0.5                       # reference: Euler with 10 µs steps
    for j in range(200_000):
        vx, vy, w = twist_at((j + 0.5) * 1e-5)
        x += (math.cos(phi) * vx - math.sin(phi) * vy) * 1e-5
        y += (math.sin(phi) * vx + math.cos(phi) * vy) * 1e-5
        phi += w * 1e-5
    assert block.pose.value == pytest.approx([x, y, phi], abs=2e-5)


def test_odometry_repeated_timestamp_adds_nothing_and_backwards_is_an_error():
    block, sig = odometry([1.0, 0.0, 0.0])
    feed(block, sig, [1.0, 0.0, 0.0], 0)
    feed(block, sig, [1.0, 0.0, 0.0], 10 * MS)
    feed(block, sig, [1.0, 0.0, 0.0], 10 * MS)     # not a new sample
    assert block.pose.value[0] == pytest.approx(0.01)
    with pytest.raises(ValueError, match="'twist' timestamp went backwards"):
        feed(block, sig, [1.0, 0.0, 0.0], 5 * MS)


def test_odometry_actions_reset_set_pose_and_wrap():
    block, sig = odometry([0.0, 0.0, 2.0], initial_pose=(0.5, 0.0, 3.0), wrap=True)
    assert set(block.actions()) >= {"reset", "set_pose"}
    assert block.pose.value == pytest.approx([0.5, 0.0, 3.0])
    feed(block, sig, [0.0, 0.0, 2.0], 0)
    feed(block, sig, [0.0, 0.0, 2.0], 100 * MS)    # 3.0 + 0.2 > pi: wrapped
    assert block.pose.value[2] == pytest.approx(3.2 - 2 * math.pi)
    block.set_pose(2.0, 3.0, 0.0)
    feed(block, sig, [1.0, 0.0, 0.0], 200 * MS)    # integration continues from the set pose
    assert block.pose.value == pytest.approx([2.1, 3.0, 0.0])
    block.set_pose(0.0, 0.0, 0.5)
    block.set_pose(1.0, -1.0, None)                # phi None: the heading stays 0.5
    assert block.pose.value == pytest.approx([1.0, -1.0, 0.5])
    block.set_pose(2.1, 3.0, 0.0)
    block.reset()
    assert block.pose.value == pytest.approx([0.5, 0.0, 3.0])
    feed(block, sig, [1.0, 0.0, 0.0], 300 * MS)    # after reset the first sample only starts
    assert block.pose.value == pytest.approx([0.5, 0.0, 3.0])


# ---- the blocks in a graph ------------------------------------------------------------------

IDEAL_GRAPH = """
blockflow: 1
name: kinematics-ideal-joints
description: inverse Jacobi -> ideal joints (steering rates integrated) -> direct Jacobi -> odometry
params:
  kin: {steer_form: thesis, method: thesis}
domains:
  control: {period: 1ms}
blocks:
  command: {type: constant, params: {value: [0.5, 0.2, 1.0]}}
  inverse:
    type: inverse_jacobi
    params: {steer_form: "${kin.steer_form}"}
    inputs: {twist: command.y, phi_lr: steering.y}
  rates: {type: demux, params: {sizes: [3, 3]}, inputs: {u: inverse.qd}}
  steering:
    type: integrator
    params: {initial: [0.3, 2.0, -1.5]}
    inputs: {u: rates.y1}
  direct:
    type: direct_jacobi
    params: {steer_form: "${kin.steer_form}", method: "${kin.method}"}
    inputs: {qd: inverse.qd, phi_lr: steering.y}
  odometry: {type: odometry, inputs: {twist: direct.twist}}
"""


@pytest.mark.parametrize("steer_form, method", [("thesis", "thesis"), ("exact", "lstsq"),
                                                ("thesis", "mean")])
def test_graph_inverse_ideal_joints_direct_odometry(tmp_path, steer_form, method):
    from blockflow.run import simulate

    path = tmp_path / "ideal.yaml"
    path.write_text(IDEAL_GRAPH)
    result = simulate(str(path), duration=2.0, record=["direct.twist", "direct.slip",
                                                       "odometry.pose", "steering.y"],
                      overrides={"kin.steer_form": steer_form, "kin.method": method})
    assert result.error is None
    _, twist = result.signal("direct.twist")
    _, slip = result.signal("direct.slip")
    times, pose = result.signal("odometry.pose")
    _, steering = result.signal("steering.y")
    assert np.abs(twist - [0.5, 0.2, 1.0]).max() < 1e-9      # every tick, while wheels turn
    assert not slip.any()
    assert np.ptp(steering, axis=0).min() > 0.1              # the steering angles did move
    # constant twist (0.5, 0.2, 1.0) in {L} from t = 0: the exact arc, (2-15) integrated
    t, vx, vy, w = times[-1], 0.5, 0.2, 1.0
    x = (vx * math.sin(w * t) - vy * (1 - math.cos(w * t))) / w
    y = (vx * (1 - math.cos(w * t)) + vy * math.sin(w * t)) / w
    assert pose[-1] == pytest.approx([x, y, w * t], abs=1e-9)
    assert result.stamps("odometry.pose")[-1] == round(t * 1e9)
