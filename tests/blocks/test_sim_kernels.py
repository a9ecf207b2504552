"""The simulation kernels (blockflow/sim: `rates`, `rk4`, `advance`, ...) by themselves.

Two kinds of test:
- the Python path against values worked out independently of the kernels: (2-59) by hand,
  the RK4 amplification polynomial of a linear system, the rod's energy, the robot's energy
  balance dT/dt = motor power - contact dissipation (the constraint forces do no work), the
  generalised momentum an impact keeps, the contact constraints' joint rates (2-1, 2-2
  exact form) written out with numpy, and the RK4 of the linear motions of sliding
  wheels. These never skip.
- the compiled path (numba, the `[fast]` extra) against the Python path on random states,
  inputs, constants and step sizes (hypothesis). They skip when numba is not installed or
  BLOCKFLOW_NO_NUMBA=1 switches it off.

Tolerance rule for "equal to within 1e-12": per component |a - b| <= 1e-12 * max(1, |a|),
i.e. relative for values above 1 and absolute below (numba without fastmath keeps each
operation and its order, so in practice the two agree bit for bit).

The block-level behaviour (free motion keeps rolling and conserves energy, motor step
response, slip windows, the rod falling like the linearised rod, ...) is in
test_robot_plant.py and test_pendulum.py; not repeated here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blockflow.blocks.omnimobot import robot
from blockflow.blocks.omnimobot.pendulum import angular_acceleration
from blockflow.compiler import jit as kernels
from blockflow.sim import pendulum_plant as rod
from blockflow.sim import robot_plant as plant
from blockflow.compiler.jit import constants, floats, to_vector

TOL = 1e-12
FAST = settings(deadline=None, max_examples=50)

# ---- the numbers ---------------------------------------------------------------------------
R, D = robot.WHEEL_RADIUS, robot.ECCENTRICITY
KM, RA = robot.MOTOR_KM, robot.MOTOR_RESISTANCE
GEARS = robot.GEAR_RATIOS
J_DRIVE, J_STEER = plant.DRIVE_JOINT_INERTIA, plant.STEER_JOINT_INERTIA
MASS, YAW = plant.ROBOT_MASS, 2.4
ROD_K = robot.ROD_D / (robot.ROD_J / robot.ROD_M + robot.ROD_D ** 2)     # (2-58): 4.79896 1/m


def robot_constants(sliding=(False,) * 3, ratio=(0.0,) * 3, slip_damping=0.0,
                    friction=(0.0,) * 6) -> plant.Constants:
    per_volt = tuple(g * KM / RA for g in GEARS)
    damping = tuple(g * g * KM * KM / RA for g in GEARS)
    return plant.Constants(
        axis_x=tuple(a[0] for a in robot.AXIS_POSITIONS),
        axis_y=tuple(a[1] for a in robot.AXIS_POSITIONS),
        eccentricity=D, radius=tuple(R * (1.0 - s) for s in ratio), nominal_radius=R,
        sliding=tuple(sliding), slip_damping=slip_damping, mass=MASS, yaw_inertia=YAW,
        drive_inertia=(J_DRIVE,) * 3, steer_inertia=(J_STEER,) * 3,
        drive_torque_per_volt=per_volt[:3], steer_torque_per_volt=per_volt[3:],
        drive_emf_damping=damping[:3], steer_emf_damping=damping[3:],
        drive_friction=tuple(friction[:3]), steer_friction=tuple(friction[3:]))


def py(fn, *args):
    """`fn`'s Python path on Python vectors and constants (whatever the installation)."""
    return fn(*(list(a) if isinstance(a, (list, np.ndarray)) else
                constants(a, compiled=False) if isinstance(a, tuple) and hasattr(a, "_fields")
                else a for a in args))


def jit(fn, *args):
    """`fn.compiled` on the compiled path's vectors and constants."""
    return fn.compiled(*(to_vector(a, compiled=True) if isinstance(a, (list, np.ndarray)) else
                         constants(a, compiled=True) if isinstance(a, tuple) and
                         hasattr(a, "_fields") else a for a in args))


def assert_close(a, b, tol=TOL):
    a, b = np.asarray(floats(a), float), np.asarray(floats(b), float)
    assert a.shape == b.shape
    bad = np.abs(a - b) > tol * np.maximum(1.0, np.abs(a))
    assert not bad.any(), f"components {np.flatnonzero(bad)}: {a[bad]} vs {b[bad]}"


# ---- strategies ----------------------------------------------------------------------------
def floats_in(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def vectors(*ranges):
    return st.tuples(*(floats_in(lo, hi) for lo, hi in ranges)).map(list)


robot_states = vectors(*([(-10, 10)] * 2 + [(-4, 4)]            # pose
                         + [(-2, 2)] * 2 + [(-4, 4)]            # twist
                         + [(-7, 7)] * 3 + [(-100, 100)] * 3    # steering, wheel angles
                         + [(-60, 60)] * 6))                    # their rates
robot_inputs = st.tuples(vectors(*[(-24, 24)] * 6), st.sampled_from([0.0, 1.0])).map(
    lambda v: v[0] + [v[1]])
robot_contacts = st.builds(
    robot_constants,
    sliding=st.tuples(*[st.booleans()] * 3),
    ratio=st.tuples(*[st.one_of(st.just(0.0), floats_in(-0.5, 0.5))] * 3),
    slip_damping=st.one_of(st.just(0.0), floats_in(0.0, 200.0)),
    friction=st.tuples(*[floats_in(0.0, 0.05)] * 6))
rod_states = vectors((-1.5, 1.5), (-20, 20), (-1.5, 1.5), (-20, 20))
rod_inputs = vectors((-20, 20), (-20, 20))
rod_constants = st.builds(rod.Constants, k=floats_in(0.5, 20.0), f_b=floats_in(0.0, 2.0),
                          g=floats_in(9.0, 10.0))
step_sizes = floats_in(1e-5, 2e-3)
step_counts = st.integers(1, 8)


# ---- independent hand formulas for the robot --------------------------------------------------
def hand_joint_rates(x, c):
    """(psid, phid) of each wheel under its contact constraints: e . v_C = radius psid and
    e_perp . v_C = 0 with v_C = v_A + d (w + phid) e_perp, v_A = v + w x R(theta) l."""
    theta, v, w = x[2], np.array(x[3:5]), x[5]
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    out = []
    for i in range(3):
        r = rot @ np.array([c.axis_x[i], c.axis_y[i]])
        v_a = v + w * np.array([-r[1], r[0]])
        a = theta + x[6 + i]
        e, e_perp = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
        out.append((e @ v_a / c.radius[i], -(e_perp @ v_a) / c.eccentricity - w))
    return out


def joint_rates(x, c):
    """The six joint rates (wheels 0..2, steering 0..2): constrained for the rolling wheels,
    the state's own for the sliding ones."""
    rolling = hand_joint_rates(x, c)
    wheel = [x[15 + i] if c.sliding[i] else rolling[i][0] for i in range(3)]
    steer = [x[12 + i] if c.sliding[i] else rolling[i][1] for i in range(3)]
    return wheel + steer


def kinetic_energy(x, c):
    q = joint_rates(x, c)
    return (0.5 * c.mass * (x[3] ** 2 + x[4] ** 2) + 0.5 * c.yaw_inertia * x[5] ** 2
            + sum(0.5 * j * qd ** 2 for j, qd in zip(c.drive_inertia + c.steer_inertia, q)))


def input_power(x, u, c):
    """Motor power on the joints minus what the sliding contacts dissipate (F = -b v_slip)."""
    q = joint_rates(x, c)
    per_volt = c.drive_torque_per_volt + c.steer_torque_per_volt
    emf = c.drive_emf_damping + c.steer_emf_damping
    friction = c.drive_friction + c.steer_friction
    power = sum((u[6] * (k * uj - e * qd) - b * qd) * qd
                for k, e, b, uj, qd in zip(per_volt, emf, friction, u[:6], q))
    theta, w = x[2], x[5]
    for i in range(3):
        if c.sliding[i]:
            lx, ly = c.axis_x[i], c.axis_y[i]
            r = np.array([math.cos(theta) * lx - math.sin(theta) * ly,
                          math.sin(theta) * lx + math.cos(theta) * ly])
            a = theta + x[6 + i]
            e, e_perp = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
            v_contact = (np.array(x[3:5]) + w * np.array([-r[1], r[0]])
                         + c.eccentricity * (w + x[12 + i]) * e_perp)
            v_slip = v_contact - c.nominal_radius * x[15 + i] * e
            power -= c.slip_damping * (v_slip @ v_slip)
    return power


def generalised_momentum(x, c, q):
    """S^T M qdot for the twist's coordinates with joint rates q: the body's momentum plus
    each rolling wheel's joint momenta through its constraint rows (columns of S: the joint
    rates of the unit twists)."""
    p = np.array([c.mass * x[3], c.mass * x[4], c.yaw_inertia * x[5]])
    inertia = c.drive_inertia + c.steer_inertia
    for k in range(3):
        unit = list(x)
        unit[3:6] = [1.0 if j == k else 0.0 for j in range(3)]
        rows = hand_joint_rates(unit, c)
        for i in range(3):
            if not c.sliding[i]:
                p[k] += rows[i][0] * inertia[i] * q[i] + rows[i][1] * inertia[3 + i] * q[3 + i]
    return p


# ---- the rod: Python path against hand values ---------------------------------------------------
def test_rod_rates_are_259_by_hand():
    # phi_dd = d (-a cos phi + g sin phi) / (r^2 + d^2) - f_b phi_d     (2-59)
    # x: phi 0.1, a 2:  4.79896 * (-2 * 0.995004 + 9.81 * 0.0998334) = -4.85004
    # y: phi -0.2, a 0: 4.79896 * 9.81 * sin(-0.2) = -9.35292; with f_b 0.3 and phi_d 0.5:
    #    0.15 less
    c = rod.Constants(k=ROD_K, f_b=0.0, g=9.81)
    out = py(rod.rates, [0.1, 1.5, -0.2, 0.5], [2.0, 0.0], c)
    assert out[rod.PHI_X] == 1.5 and out[rod.PHI_Y] == 0.5
    assert out[rod.RATE_X] == pytest.approx(-4.85004, abs=2e-5)
    assert out[rod.RATE_Y] == pytest.approx(-9.35292, abs=2e-5)
    out = py(rod.rates, [0.1, 1.5, -0.2, 0.5], [2.0, 0.0], c._replace(f_b=0.3))
    assert out[rod.RATE_X] == pytest.approx(-4.85004 - 0.45, abs=2e-5)
    assert out[rod.RATE_Y] == pytest.approx(-9.35292 - 0.15, abs=2e-5)


@FAST
@given(phi=floats_in(-1.5, 1.5), phi_d=floats_in(-20, 20), a=floats_in(-20, 20),
       d=floats_in(0.01, 0.5), r2=floats_in(1e-4, 0.1), f_b=floats_in(0.0, 2.0))
def test_rod_acceleration_is_angular_acceleration(phi, phi_d, a, d, r2, f_b):
    """The kernel's (2-59) with k resolved at build time against the rod control's own
    (2-59); relative to the size of its terms (they may cancel)."""
    k = d / (r2 + d * d)
    scale = k * (abs(a) + 9.81) + f_b * abs(phi_d)
    assert abs(rod.rod_acceleration(phi, phi_d, a, k, f_b, 9.81)
               - angular_acceleration(phi, phi_d, a, d, r2, f_b)) <= TOL * max(1.0, scale)


@FAST
@given(x=rod_states, f_b=floats_in(0.0, 5.0), h=step_sizes, steps=step_counts)
def test_rod_advance_is_rk4_of_the_linear_rod(x, f_b, h, steps):
    """k = 0 leaves phi_dd = -f_b phi_d, linear: one RK4 step multiplies phi_d by
    P(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (z = -f_b h) and adds h phi_d (1 + z/2 + z^2/6
    + z^3/24) to phi (A^n = [[0, (-f_b)^(n-1)], [0, (-f_b)^n]])."""
    z = -f_b * h
    grow, carry = 1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24, h * (1 + z / 2 + z * z / 6 + z ** 3 / 24)
    want = list(x)
    for _ in range(steps):
        for phi, rate in ((rod.PHI_X, rod.RATE_X), (rod.PHI_Y, rod.RATE_Y)):
            want[phi] += carry * want[rate]
            want[rate] *= grow
    got = py(rod.advance, x, [3.0, -2.0], rod.Constants(k=0.0, f_b=f_b, g=9.81), h, steps)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_rod_advance_keeps_the_energy_of_the_free_rod():
    """No friction, base still: E = phi_d^2 / 2 + k g cos phi is constant; RK4 at 1 ms
    keeps it over 2 s of a swing through 1 rad (error O(h^4))."""
    c = rod.Constants(k=ROD_K, f_b=0.0, g=9.81)

    def energy(x, axis):
        phi, rate = x[2 * axis], x[2 * axis + 1]
        return 0.5 * rate * rate + c.k * c.g * math.cos(phi)

    x = [math.pi - 1.0, 0.0, math.pi - 0.3, 2.0]            # hanging, swinging (cos < 0)
    start = [energy(x, 0), energy(x, 1)]
    x = py(rod.advance, x, [0.0, 0.0], c, 1e-3, 2000)
    assert x[0] != math.pi - 1.0
    assert [energy(x, 0), energy(x, 1)] == pytest.approx(start, rel=1e-9)


# ---- the robot: Python path against hand values -------------------------------------------------
def test_robot_rates_driving_straight_from_rest():
    """At rest, wheels straight (phi_LR = 0, phi_GL = 0), the same voltage on the three
    drives: only vx accelerates, by 3 tau / R over m + 3 J_w / R^2 (the rows' y and w parts
    cancel over the symmetric axes), tau = i_g km U / R_a; joint rates and bias 0."""
    u = [6.0, 6.0, 6.0, 0.0, 0.0, 0.0, 1.0]
    out = py(plant.rates, [0.0] * plant.STATE_SIZE, u, robot_constants())
    tau = GEARS[0] * KM * 6.0 / RA
    assert out[plant.VX] == pytest.approx(3 * tau / R / (MASS + 3 * J_DRIVE / R ** 2), rel=1e-12)
    assert out[plant.VY] == pytest.approx(0.0, abs=1e-12)
    assert out[plant.W] == pytest.approx(0.0, abs=1e-12)
    assert out[:3] == [0.0] * 3 and out[6:] == [0.0] * 12


def test_robot_rates_of_a_frictionless_sliding_wheel():
    """All three contacts sliding without contact force: the body coasts (no acceleration),
    each joint accelerates by its own motor torque over its inertia."""
    x = [0.0] * plant.STATE_SIZE
    x[3:6] = [0.4, -0.2, 0.3]
    x[12:18] = [1.0, -2.0, 0.5, 10.0, 0.0, -5.0]
    u = [6.0, -3.0, 0.0, 2.0, 0.0, -1.0, 1.0]
    c = robot_constants(sliding=(True,) * 3, friction=(0.01,) * 6)
    out = py(plant.rates, x, u, c)
    assert out[:3] == x[3:6] and out[3:6] == [0.0] * 3
    assert out[6:12] == x[12:18]
    q, per_volt = x[15:18] + x[12:15], c.drive_torque_per_volt + c.steer_torque_per_volt
    emf = c.drive_emf_damping + c.steer_emf_damping
    want = [(k * uj - e * qd - 0.01 * qd) / j for k, e, uj, qd, j in
            zip(per_volt, emf, u, q, c.drive_inertia + c.steer_inertia)]
    assert out[15:18] + out[12:15] == pytest.approx(want, rel=1e-12)


@FAST
@given(x=robot_states, u=robot_inputs, c=robot_contacts)
def test_robot_rates_balance_the_energy(x, u, c):
    """dT/dt along the rates (central difference) = motor power - sliding contact
    dissipation: the contact constraints do no work (Kane). T counts each rolling wheel's
    joints at their constrained rates (hand_joint_rates), a sliding wheel's at its own."""
    x_dot = np.array(py(plant.rates, x, u, c))
    eps = 1e-6 / max(1.0, np.abs(x_dot).max())
    xs = np.array(x)
    dt_energy = (kinetic_energy(list(xs + eps * x_dot), c)
                 - kinetic_energy(list(xs - eps * x_dot), c)) / (2 * eps)
    power = input_power(x, u, c)
    scale = 1.0 + kinetic_energy(x, c) + abs(power)
    assert dt_energy == pytest.approx(power, abs=1e-6 * scale)


@FAST
@given(x=robot_states, u=robot_inputs, friction=st.tuples(*[floats_in(0.0, 0.05)] * 6),
       h=step_sizes, steps=step_counts)
def test_robot_advance_of_three_sliding_wheels_is_rk4_of_linear_motions(x, u, friction, h,
                                                                        steps):
    """All contacts sliding, no contact force: the body coasts (pose += h V per step, the
    twist kept) and each joint is the linear qdd = lam qd + f (motor: lam = -(power
    emf + b) / J, f = power k u / J). RK4 is exact in the coasting and, for the joints, with
    e = qd - qd* (qd* = -f / lam) and z = lam h, multiplies e by P(z) = 1 + z + z^2/2 + z^3/6
    + z^4/24 and adds h qd* + h e (1 + z/2 + z^2/6 + z^3/24) to the angle."""
    c = robot_constants(sliding=(True,) * 3, friction=friction)
    want = list(x)
    per_volt = c.drive_torque_per_volt + c.steer_torque_per_volt
    emf = c.drive_emf_damping + c.steer_emf_damping
    for j, (angle, rate) in enumerate([(9 + i, 15 + i) for i in range(3)]
                                      + [(6 + i, 12 + i) for i in range(3)]):
        inertia = (c.drive_inertia + c.steer_inertia)[j]
        lam = -(u[6] * emf[j] + friction[j]) / inertia
        f = u[6] * per_volt[j] * u[j] / inertia
        z = lam * h
        grow, carry = 1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24, 1 + z / 2 + z * z / 6 + z ** 3 / 24
        steady = -f / lam if lam else 0.0
        for _ in range(steps):
            e = want[rate] - steady
            if lam:
                want[angle] += h * steady + h * carry * e
                want[rate] = steady + grow * e
            else:                   # power off, no friction: the joint coasts too
                want[angle] += h * want[rate]
    for _ in range(steps):
        for k in range(3):
            want[k] += h * want[3 + k]
    got = py(plant.advance, x, u, c, h, steps)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)


@FAST
@given(x=robot_states, c=robot_contacts)
def test_project_rates_sets_the_rolling_wheels_to_the_constraints(x, c):
    got = list(x)
    plant.project_rates(got, constants(c, compiled=False))
    want = list(x)
    for i, (psid, phid) in enumerate(hand_joint_rates(x, c)):
        if not c.sliding[i]:
            want[15 + i], want[12 + i] = psid, phid
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@FAST
@given(x=robot_states, c=robot_contacts)
def test_impact_keeps_the_generalised_momentum(x, c):
    """The new twist carries the momentum S^T M qdot of the old joint rates under the new
    constraints (sliding wheels' joints untouched); the kinetic energy can only drop."""
    before = list(x)
    energy_before = (0.5 * c.mass * (x[3] ** 2 + x[4] ** 2) + 0.5 * c.yaw_inertia * x[5] ** 2
                     + sum(0.5 * j * q * q for j, q in
                           zip(c.drive_inertia + c.steer_inertia, x[15:18] + x[12:15])))
    after = list(x)
    plant.impact(after, constants(c, compiled=False))
    np.testing.assert_allclose(generalised_momentum(after, c, after[15:18] + after[12:15]),
                               generalised_momentum(before, c, before[15:18] + before[12:15]),
                               rtol=1e-10, atol=1e-10)
    assert after[:3] == before[:3] and after[6:12] == before[6:12]
    for i in range(3):
        if c.sliding[i]:
            assert (after[15 + i], after[12 + i]) == (before[15 + i], before[12 + i])
    assert kinetic_energy(after, c) <= energy_before * (1 + 1e-12) + 1e-12


# ---- compiled path == Python path ---------------------------------------------------------------
def needs_compiled():
    pytest.importorskip("numba", reason="numba not installed (pip install -e '.[fast]'): "
                        "only the Python path of the kernels exists")
    if not kernels.COMPILED:
        pytest.skip("BLOCKFLOW_NO_NUMBA is set: the kernels run in Python only")


@FAST
@given(x=rod_states, u=rod_inputs, c=rod_constants, h=step_sizes, steps=step_counts)
def test_rod_compiled_equals_python(x, u, c, h, steps):
    needs_compiled()
    assert_close(jit(rod.rates, x, u, c), py(rod.rates, x, u, c))
    assert_close(jit(rod.advance, x, u, c, h, steps), py(rod.advance, x, u, c, h, steps))


@FAST
@given(x=robot_states, u=robot_inputs, c=robot_contacts, h=step_sizes, steps=step_counts)
def test_robot_compiled_equals_python(x, u, c, h, steps):
    """Rolling and sliding wheels (any mix), slip ratios, contact damping, power on/off."""
    needs_compiled()
    assert_close(jit(plant.rates, x, u, c), py(plant.rates, x, u, c))
    assert_close(jit(plant.advance, x, u, c, h, steps), py(plant.advance, x, u, c, h, steps))
    for fn in (plant.project_rates, plant.impact):          # in place
        compiled, python = to_vector(x, compiled=True), list(x)
        fn.compiled(compiled, constants(c, compiled=True))
        fn(python, constants(c, compiled=False))
        assert_close(compiled, python)
