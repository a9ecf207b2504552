"""direct_jacobi: the algorithm of 2.2.1 (`thesis`), least squares (`lstsq`), Simulink (`mean`).

Joint rates are made with (2-21) as printed in the thesis (helper below), so the round trip
does not rely on the block's own inverse.
"""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockflow.blocks.omnimobot import caster as km
from blockflow.blocks.omnimobot import robot as omnimobot
from blockflow.block import make

R, D = omnimobot.WHEEL_RADIUS, omnimobot.ECCENTRICITY
L = omnimobot.AXIS_RADIUS
AXES = np.array(omnimobot.AXIS_POSITIONS)
QUADRANT_ANGLES = [(0.4, 2.2, -2.0), (-1.1, 3.0, 1.3), (2.9, -0.3, -2.7), (-2.4, 1.6, 0.1)]
METHODS_FORMS = [("thesis", "thesis"), ("lstsq", "thesis"), ("mean", "thesis"),
                 ("thesis", "exact"), ("lstsq", "exact")]


def joint_rates(twist, phi_lr, exact=False, axes=AXES):
    """(2-21) with phi_GL = 0, rows (omega_wheel, omega_steer); exact: steering row minus w."""
    vx, vy, w = twist
    wheel, steer = [], []
    for (lx, ly), p in zip(axes, phi_lr):
        c, s = math.cos(p), math.sin(p)
        wheel.append((c * vx + s * vy + (-ly * c + lx * s) * w) / R)
        steer.append((s * vx - c * vy + (-ly * s - lx * c) * w) / D - (w if exact else 0.0))
    return np.array(wheel + steer)


def rates_for_velocity_change(du, p):
    """Joint-rate change that moves wheel velocity by du in {L}: invert (2-5), (2-1), (2-2)."""
    c, s = math.cos(p), math.sin(p)
    rx, ry = c * du[0] + s * du[1], -s * du[0] + c * du[1]
    return rx / R, -ry / D


def direct(qd, phi_lr, ts=(3_000, 4_000), **params):
    block, ins = make("direct_jacobi", params, qd=list(qd), phi_lr=list(phi_lr))
    ins["qd"].timestamp, ins["phi_lr"].timestamp = ts
    block.step(max(ts))
    return block


def scaled_error(est, truth):
    """|twist error| with w scaled by the axis radius (m/s), relative to the same of the truth."""
    d = np.asarray(est) - np.asarray(truth)
    return math.hypot(d[0], d[1], d[2] * L) / math.hypot(truth[0], truth[1], truth[2] * L)


# ---- steps 1-2 ------------------------------------------------------------------------------

def test_wheel_velocities_2_1_2_2_2_5_hand_computed():
    # wheel 1, phi 0: (R * 4, -d * 2) = (0.2, -2d); wheel 2, phi pi/2: ^R v = (R, 0) rotated
    # by +90 deg -> (0, R); wheel 3, phi -3pi/4: ^R v = (0, -d * -1) = (0, d) rotated -> (d/sqrt2, -d/sqrt2)
    directions = km.wheel_directions([0.0, math.pi / 2, -3 * math.pi / 4])
    u = km.wheel_velocities([4.0, 1.0, 0.0, 2.0, 0.0, -1.0], directions, R, D)
    assert u[0] == pytest.approx((0.2, -2 * D))
    assert u[1] == pytest.approx((0.0, R), abs=1e-15)
    assert u[2] == pytest.approx((D * math.sqrt(0.5), -D * math.sqrt(0.5)))


def test_outputs_and_timestamp():
    block = direct(joint_rates((0.3, 0.2, 0.1), (0.1, 0.2, 0.3)), (0.1, 0.2, 0.3), ts=(9_000, 4_000))
    assert block.twist.value == pytest.approx([0.3, 0.2, 0.1], abs=1e-12)
    assert block.slip.value.tolist() == [0.0, 0.0, 0.0]
    assert block.state.value == 8.0
    assert block.twist.timestamp == block.slip.timestamp == block.state.timestamp == 9_000


# ---- round trip -------------------------------------------------------------------------------

def random_twists(rng, n):
    r = np.sqrt(rng.uniform(0, 1, n))                 # |v| <= 1 m/s, uniform in the disc
    a = rng.uniform(-math.pi, math.pi, n)
    return np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(-2, 2, n)])


@pytest.mark.parametrize("method, form", METHODS_FORMS)
def test_round_trip_1000_random_twists(method, form):
    rng = np.random.default_rng(1)
    twists = random_twists(rng, 1000)
    angles = rng.uniform(-math.pi, math.pi, (1000, 3))
    block, ins = make("direct_jacobi", {"method": method, "steer_form": form})
    worst = 0.0
    for twist, phi in zip(twists, angles):
        ins["qd"].value[:] = joint_rates(twist, phi, exact=form == "exact")
        ins["phi_lr"].value[:] = phi
        block.step(0)
        worst = max(worst, float(np.max(np.abs(block.twist.value - twist))))
        assert not block.slip.value.any()
    assert worst < 1e-9


def test_mean_is_exact_only_for_the_thesis_form_on_centred_axes():
    """What the Simulink form recovers, derived by hand.

    Fed with the exact no-slip steering rates (psi_exact = psi_thesis - w), `mean` (which
    reads them with (2-2)) sees u_i = v_axis_i + d w J e_i, so it returns
    v + d w mean(J e_i) and w (1 + d mean(l_i . e_i) / l^2): biased by the caster offset.
    On axes not centred on P it is wrong even for the thesis form; thesis and lstsq are not.
    """
    twist, phi = np.array([0.5, -0.3, 1.2]), np.array([0.7, -2.1, 2.8])
    e = np.column_stack([np.cos(phi), np.sin(phi)])
    block = direct(joint_rates(twist, phi, exact=True), phi, method="mean")
    w = twist[2]
    expected_v = twist[:2] + D * w * np.mean(np.column_stack([-e[:, 1], e[:, 0]]), axis=0)
    expected_w = w * (1 + D * np.mean(np.sum(AXES * e, axis=1)) / L ** 2)
    assert block.twist.value == pytest.approx([*expected_v, expected_w], abs=1e-12)
    assert scaled_error(block.twist.value, twist) > 0.03   # the bias is real: 4.3 % here

    shifted = AXES + np.array([0.1, 0.05])
    qd = joint_rates(twist, phi, axes=shifted)
    params = {"axis_positions": shifted.tolist()}
    assert np.max(np.abs(direct(qd, phi, method="mean", **params).twist.value - twist)) > 1e-3
    for method in ("thesis", "lstsq"):
        assert direct(qd, phi, method=method, **params).twist.value == \
            pytest.approx(twist, abs=1e-12)


def test_exact_form_refuses_axes_too_close_for_the_eccentricity():
    with pytest.raises(ValueError, match="contact points can become collinear"):
        direct(np.zeros(6), np.zeros(3), steer_form="exact",
               axis_positions=[[0, 0], [0.1, 0], [0, 0.1]])


def test_mean_with_exact_form_is_refused():
    with pytest.raises(ValueError, match="'mean' is the Simulink S-function"):
        direct(np.zeros(6), np.zeros(3), method="mean", steer_form="exact")
    with pytest.raises(ValidationError, match="method"):
        direct(np.zeros(6), np.zeros(3), method="median")


def test_lstsq_is_least_squares_over_the_six_rows_of_2_21():
    """Noisy rates, no rejection: compare with numpy's lstsq on the stacked rows of (2-21)."""
    rng = np.random.default_rng(2)
    for form in ("thesis", "exact"):
        for _ in range(20):
            twist = random_twists(rng, 1)[0]
            phi = rng.uniform(-math.pi, math.pi, 3)
            qd = joint_rates(twist, phi, form == "exact") + rng.normal(0, 0.05, 6)
            rows, rhs = [], []
            for i, ((lx, ly), p) in enumerate(zip(AXES, phi)):
                c, s = math.cos(p), math.sin(p)           # rows scaled by R and d: velocities
                rows.append([c, s, -ly * c + lx * s])
                rows.append([s, -c, -ly * s - lx * c - (D if form == "exact" else 0.0)])
                rhs += [R * qd[i], D * qd[3 + i]]
            expected = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
            block = direct(qd, phi, method="lstsq", steer_form=form, residual_threshold=10.0)
            assert block.twist.value == pytest.approx(expected, abs=1e-12)


# ---- the eight motion states ------------------------------------------------------------------

def perp(v):
    return np.array([-v[1], v[0]])


LINK_OPPOSITE = {0: (1, 2), 1: (0, 2), 2: (0, 1)}      # wheel -> the link not touching it


def state_twist(state):
    """A twist that is motion state `state` of 2.2.1 for the OmniMoBot."""
    if state == 1:
        return np.zeros(3)
    if state in (2, 3, 4):                              # translation orthogonal to a link
        a, b = LINK_OPPOSITE[state - 2]
        link = AXES[b] - AXES[a]
        return np.array([*(0.6 * perp(link) / np.linalg.norm(link)), 0.0])
    if state in (5, 6, 7):                              # rotation about steering axis i
        w, (lx, ly) = 1.3, AXES[state - 5]
        return np.array([w * ly, -w * lx, w])           # v = w x (P - l_i)
    return np.array([0.4, -0.7, 0.9])


@pytest.mark.parametrize("state", range(1, 9))
@pytest.mark.parametrize("method, form", METHODS_FORMS)
@pytest.mark.parametrize("phi", QUADRANT_ANGLES)
def test_each_motion_state_gives_the_right_twist(state, method, form, phi):
    twist = state_twist(state)
    block = direct(joint_rates(twist, phi, form == "exact"), phi, method=method, steer_form=form)
    assert np.all(np.isfinite(block.twist.value))
    assert block.twist.value == pytest.approx(twist, abs=1e-12)
    assert block.state.value == state
    assert not block.slip.value.any()


def thesis_projection(link, u):
    """(2-6): v_l = (l . v / |l|^2) l."""
    return (link @ u) / (link @ link) * link


@pytest.mark.parametrize("phi", QUADRANT_ANGLES)
def test_states_2_to_7_match_the_thesis_special_formulas(phi):
    """Where (2-9) divides by zero the thesis uses special formulas; the block agrees."""
    for state in range(2, 8):
        qd = joint_rates(state_twist(state), phi)
        u = [np.array([math.cos(p) * R * qd[i] + math.sin(p) * D * qd[3 + i],
                       math.sin(p) * R * qd[i] - math.cos(p) * D * qd[3 + i]])
             for i, p in enumerate(phi)]                 # (2-1, 2-2, 2-5) by hand
        if state <= 4:
            i = state - 2                                # wheel opposite the orthogonal link
            j, k = LINK_OPPOSITE[i]
            # (2-8): a = v1 x z, b = -(v2 x z) for wheel j's two links; (2-9) denominator
            v1 = thesis_projection(AXES[i] - AXES[j], u[j])
            v2 = thesis_projection(AXES[k] - AXES[j], u[j])
            a, b = np.array([v1[1], -v1[0]]), np.array([-v2[1], v2[0]])
            assert abs(a[0] * b[1] - a[1] * b[0]) < 1e-15   # the zero (2-9) would divide by
            expected = [*u[i], 0.0]                     # v_res = ^L v_GR_i, no rotation
        else:
            i = state - 5                               # rotation about axis i
            j, k = LINK_OPPOSITE[i]
            v_res = 2 / 3 * thesis_projection(AXES[k] - AXES[j], u[j])          # (2-12)
            pole_to_p = -AXES[i]        # (2-13), ^L l_1 read as the vector from the pole to P
            w = (pole_to_p[0] * v_res[1] - pole_to_p[1] * v_res[0]) / (pole_to_p @ pole_to_p)
            expected = [*v_res, w]
        for method in ("thesis", "lstsq", "mean"):
            block = direct(qd, phi, method=method)
            assert block.twist.value == pytest.approx(expected, abs=1e-12)
            assert block.state.value == state


def test_rotation_about_a_point_on_a_link_is_state_8_not_2():
    """One zero projection does not imply translation: rotate about the middle of l_23."""
    pole = (AXES[1] + AXES[2]) / 2
    w = 0.8
    twist = np.array([w * pole[1], -w * pole[0], w])
    phi = QUADRANT_ANGLES[1]
    for method in ("thesis", "lstsq", "mean"):
        block = direct(joint_rates(twist, phi), phi, method=method)
        assert block.twist.value == pytest.approx(twist, abs=1e-12)
        assert block.state.value == 8


def test_standstill_below_zero_tolerance_is_exactly_zero():
    rng = np.random.default_rng(3)
    qd = rng.normal(0, 1e-7, 6)                         # about 1e-8 m/s at the wheels
    block = direct(qd, QUADRANT_ANGLES[0], zero_tolerance=1e-6)
    assert block.state.value == 1
    assert block.twist.value.tolist() == [0.0, 0.0, 0.0]


# ---- slip -----------------------------------------------------------------------------------

def test_slip_of_wheel_1_hand_example():
    twist, phi = np.array([0.8, 0.1, 0.5]), np.array([0.3, -1.0, 2.0])
    qd = joint_rates(twist, phi)
    qd[0] *= 1.5                                        # wheel 1 spins 50 % too fast
    for method in ("thesis", "lstsq"):
        block = direct(qd, phi, method=method)
        assert block.slip.value.tolist() == [1.0, 0.0, 0.0]
        assert block.twist.value == pytest.approx(twist, abs=1e-12)
    mean = direct(qd, phi, method="mean")               # no detection, and it is thrown off
    assert not mean.slip.value.any()
    assert scaled_error(mean.twist.value, twist) > 0.05


@pytest.mark.parametrize("form", ["thesis", "exact"])
def test_random_slip_on_one_wheel_is_flagged_and_two_wheels_give_the_twist(form):
    """300 cases: random twist (|v|, |w| l >= 0.2 m/s), angles, wheel, corruption; noise.

    Corruption: wheel rate times 1.2 ... 2 plus a steering rate error of +-(0.5 ... 3) rad/s.
    Noise on all six rates: 1 mm/s at the wheel. A slip can only be attributed when it shows
    on both links of its wheel (2.2.1); cases where one link sees less than 3x the tolerance
    are drawn again (they are the subject of the next test).
    """
    rng = np.random.default_rng(4)
    exact = form == "exact"
    tol = 0.01
    done, redrawn, worst = 0, 0, 0.0
    while done < 300:
        twist = random_twists(rng, 1)[0]
        if math.hypot(twist[0], twist[1], twist[2] * L) < 0.2:
            continue
        phi = rng.uniform(-math.pi, math.pi, 3)
        k = int(rng.integers(3))
        clean = joint_rates(twist, phi, exact)
        qd = clean.copy()
        qd[k] *= rng.uniform(1.2, 2.0)
        qd[3 + k] += rng.choice([-1, 1]) * rng.uniform(0.5, 3.0)
        # the slip velocity at wheel k in {L}, and its size along wheel k's two links
        c, s = math.cos(phi[k]), math.sin(phi[k])
        rx, ry = R * (qd[k] - clean[k]), -D * (qd[3 + k] - clean[3 + k])
        du = np.array([c * rx - s * ry, s * rx + c * ry])
        points = AXES + (D * np.column_stack([np.cos(phi), np.sin(phi)]) if exact else 0.0)
        seen = [abs((points[m] - points[k]) @ du) / np.linalg.norm(points[m] - points[k])
                for m in range(3) if m != k]
        if min(seen) < 3 * tol:
            redrawn += 1
            continue
        qd += rng.normal(0, 1e-3, 6) / np.array([R] * 3 + [D] * 3)
        expected_slip = [1.0 if m == k else 0.0 for m in range(3)]
        for method in ("thesis", "lstsq"):
            block = direct(qd, phi, method=method, steer_form=form, coupling_tolerance=tol,
                           residual_threshold=tol, relative_tolerance=0.0)
            assert block.slip.value.tolist() == expected_slip, (method, k)
            error = scaled_error(block.twist.value, twist)
            assert error < 0.02, (method, error)
            worst = max(worst, error)
        done += 1
    print(f"{form}: worst error {worst:.4f}, {redrawn} of {done + redrawn} cases redrawn")
    assert redrawn < done / 4


def test_pair_twist_pole_2_11_and_averaged_link_projection_2_6():
    # wheels at (-0.5, 1) and (0.5, 1) in {L}: link along x, length 1. Velocities (0.1, 0.2) and (0.3, 0.7):
    # w = (l x (u2 - u1)) / |l|^2 = 0.5 (2-11); the link components 0.1 and 0.3 disagree and
    # are averaged to 0.2 (2-6); the pole (wheel 1) moves with (0.2, 0.2); P - pole = (0.5, -1):
    # v = pole velocity + w x (P - pole) = (0.2 + 0.5, 0.2 + 0.25).
    assert km.pair_twist((0.1, 0.2), (0.3, 0.7), (-0.5, 1.0), (0.5, 1.0)) == \
        pytest.approx((0.7, 0.45, 0.5))


def test_slip_that_shows_on_one_link_only_is_flagged_on_both_ends_by_thesis():
    """Wheel 1 slips perpendicular to l_12: only l_13 disagrees. A slip of wheel 3
    perpendicular to l_23 looks the same, so `thesis` flags wheels 1 and 3; `lstsq` names
    one of them."""
    twist, phi = np.array([0.5, 0.4, -0.6]), np.array([1.0, 2.5, -0.5])
    qd = joint_rates(twist, phi)
    link = AXES[1] - AXES[0]
    d_omega, d_psi = rates_for_velocity_change(0.2 * perp(link) / np.linalg.norm(link), phi[0])
    qd[0] += d_omega
    qd[3] += d_psi
    thesis = direct(qd, phi, method="thesis")
    assert thesis.slip.value.tolist() == [1.0, 0.0, 1.0]
    # it reports the mean of the two readings: "wheel 1 slipped" (pair 2, 3: the truth) and
    # "wheel 3 slipped" (pair 1, 2 with pole 1, (2-11)): there the slip s = 0.2 m/s along
    # J l_12 / |l_12| turns w by -0.2 / |l_12| and moves the pole by s, so
    # v changes by s - dw J l_1.
    dw = -0.2 / np.linalg.norm(link)
    dv = 0.2 * perp(link) / np.linalg.norm(link) - dw * perp(AXES[0])
    assert thesis.twist.value == pytest.approx(twist + 0.5 * np.array([*dv, dw]), abs=1e-12)
    lstsq = direct(qd, phi, method="lstsq")
    assert lstsq.slip.value.tolist() in ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])


def test_two_slipping_wheels_flag_all_three():
    """Wheels 1 and 2 slip so that all three links disagree. (Two slips can also mimic one
    slip of the third wheel, when their effects on the link between them cancel: then no
    method can tell; this case is chosen to avoid that.)"""
    twist, phi = np.array([0.5, 0.4, -0.6]), np.array([1.0, 2.5, -0.5])
    clean = joint_rates(twist, phi)
    qd = clean.copy()
    qd[0] *= 1.6
    qd[1] += 6.0                                        # 0.3 m/s
    du = []
    for i in range(3):
        c, s = math.cos(phi[i]), math.sin(phi[i])
        rx, ry = R * (qd[i] - clean[i]), -D * (qd[3 + i] - clean[3 + i])
        du.append(np.array([c * rx - s * ry, s * rx + c * ry]))
    for a, b in ((0, 1), (0, 2), (1, 2)):
        link = AXES[b] - AXES[a]
        assert abs(link @ (du[b] - du[a])) / np.linalg.norm(link) > 0.1   # > 3x tolerance
    for method in ("thesis", "lstsq"):
        block = direct(qd, phi, method=method)
        assert block.slip.value.tolist() == [1.0, 1.0, 1.0]
        assert np.all(np.isfinite(block.twist.value))


def test_relative_tolerance_absorbs_a_model_error():
    """Wheels 2 % larger than modelled, at 1 m/s: within the default relative tolerance."""
    twist, phi = np.array([0.9, -0.4, 0.5]), np.array([0.2, 1.9, -2.6])
    qd = joint_rates(twist, phi)
    qd[:3] /= 1.02
    qd[1] /= 1.01                                       # and wheel 2 another 1 %
    for method in ("thesis", "lstsq"):
        assert not direct(qd, phi, method=method).slip.value.any()
        assert direct(qd, phi, method=method, relative_tolerance=0.0,
                      coupling_tolerance=0.002, residual_threshold=0.002).slip.value.any()
