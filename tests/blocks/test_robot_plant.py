"""robot_plant: exact caster constraints, motor dynamics, counters, homing sensors, slip."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockflow.block import make

R, D_ECC, L_AXIS = 0.05, 0.096505, 0.392598183
AXES = [(L_AXIS, 0.0), (-0.5 * L_AXIS, math.sqrt(3) / 2 * L_AXIS),
        (-0.5 * L_AXIS, -math.sqrt(3) / 2 * L_AXIS)]
KM, RA = 0.0302, 0.299
MS = 1_000_000


def run(block, inp, seconds, t0=0, **values):
    for name, value in values.items():
        if np.ndim(inp[name].value):
            inp[name].value[:] = value
        else:
            inp[name].value = value
    n = int(round(seconds * 1000))
    for k in range(n):
        t = t0 + k * MS
        block.step(t)
        block.update(t)
    block.step(t0 + n * MS)
    return t0 + n * MS


def rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def hand_joint_rates(twist, phi, theta):
    """(2-17 … 2-19): ^R v = R(phi)^T (R(theta)^T v + w × l); (2-1) and the exact (2-2)."""
    v, w = np.array(twist[:2]), twist[2]
    out = np.zeros(6)
    for i, (lx, ly) in enumerate(AXES):
        v_l = rot(theta).T @ v + w * np.array([-ly, lx])       # (2-17)
        v_r = rot(phi[i]).T @ v_l                              # (2-18, 2-19)
        out[i] = v_r[0] / R                                    # (2-1)
        out[3 + i] = -v_r[1] / D_ECC - w                       # (2-2) exact form
    return out


@pytest.mark.parametrize("twist, phi, theta", [
    ((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0),
    ((0.3, -0.7, 0.5), (0.4, 2.2, -2.5), 0.0),                # steering in quadrants 1, 2, 3
    ((-0.6, 0.2, -1.5), (-0.9, 3.0, 1.2), 2.0),               # quadrants 4, 2, 1; phi_GL in 2
    ((0.1, 0.9, 2.0), (-2.0, -0.3, 4.0), -2.5),               # phi_GL in quadrant 3
])
def test_contact_constraints_give_the_exact_inverse_kinematics(twist, phi, theta):
    plant, _ = make("robot_plant")
    np.testing.assert_allclose(plant.contact_joint_rates(twist, phi, theta),
                               hand_joint_rates(twist, phi, theta), rtol=1e-12, atol=1e-12)


def test_contact_rates_hand_values():
    plant, _ = make("robot_plant")
    # vx = 1 m/s, wheels straight: 1 / 0.05 = 20 rad/s, no steering
    np.testing.assert_allclose(plant.contact_joint_rates((1, 0, 0), (0, 0, 0)),
                               [20, 20, 20, 0, 0, 0], atol=1e-12)
    # w = 1 rad/s, wheel 1 at (l, 0), phi = 0: v_A = (0, l) is all lateral:
    # omega_steer = -l / d - w = -0.392598 / 0.096505 - 1 = -5.068164
    rates = plant.contact_joint_rates((0, 0, 1), (0, 0, 0))
    assert rates[0] == pytest.approx(0.0, abs=1e-12)
    assert rates[3] == pytest.approx(-5.068164, abs=1e-6)
    # phi_1 = pi/2: v_A along the wheel: omega_wheel = l / R = 7.85196, omega_steer = -w
    rates = plant.contact_joint_rates((0, 0, 1), (math.pi / 2, 0, 0))
    assert rates[0] == pytest.approx(7.85196, abs=1e-5) and rates[3] == pytest.approx(-1.0)


def test_free_motion_keeps_the_contacts_rolling_and_conserves_energy():
    plant, inp = make("robot_plant", {"initial_twist": [0.5, 0.2, 0.8],
                                      "initial_steering": [0.3, 2.0, -1.0]})
    inp["power"].value = 0.0                     # bridges off: no motor torque
    energy = plant.kinetic_energy()
    points, states = [], []
    for k in range(1500):
        plant.step(k * MS)
        points.append(plant.contact_points())
        states.append(list(plant.state))
        plant.update(k * MS)
    assert plant.kinetic_energy() == pytest.approx(energy, rel=1e-9)   # constraints do no work
    assert np.linalg.norm(plant.state[3:5]) > 0.05                     # still moving
    worst_side, worst_roll = 0.0, 0.0
    for k in range(1, len(points) - 1):
        v_c = (points[k + 1] - points[k - 1]) / 0.002                  # contact point velocity
        s = states[k]
        for i in range(3):
            a = s[2] + s[6 + i]
            e, e_perp = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
            worst_side = max(worst_side, abs(v_c[i] @ e_perp))
            worst_roll = max(worst_roll, abs(v_c[i] @ e - R * s[15 + i]))
    assert worst_side < 1e-4 and worst_roll < 1e-4                     # no slip at the contacts


def test_straight_line_motor_step_response():
    # wheels trailing (phi = pi) for motion in +x; duty_b = 0.5 on the drives: u = -12 V.
    # steady state: omega_m = u / km → psid = -12 / (0.0302 · 18) = -22.075 rad/s,
    # v = -R psid = 1.10375 m/s. Load per wheel J_w + m R^2 / 3 = 0.011962 + 8.9 · 0.05^2
    # = 0.034212 kg m^2 ≈ (2-55); back-EMF damping i^2 km^2 / R_a = 0.98830 Nm s/rad;
    # time constant tau = 0.034212 / 0.98830 = 34.62 ms.
    plant, inp = make("robot_plant", {"initial_steering": [math.pi] * 3})
    t = run(plant, inp, 0.05, duty_b=[0.5, 0.5, 0.5, 0, 0, 0])
    v_ss = R * 12.0 / (KM * 18)
    tau = (0.011962 + 8.9 * R ** 2) / (18 ** 2 * KM ** 2 / RA)
    assert v_ss == pytest.approx(1.10375, abs=1e-5) and tau == pytest.approx(0.03462, abs=1e-5)
    assert plant.twist.value[0] == pytest.approx(v_ss * (1 - math.exp(-0.05 / tau)), rel=1e-4)
    # averaged acceleration over the last tick ≈ v_ss / tau · exp(-t / tau)
    assert plant.accel.value[0] == pytest.approx(v_ss / tau * math.exp(-0.0495 / tau), rel=1e-3)
    assert plant.twist.timestamp == t and plant.counts.timestamp == t
    run(plant, inp, 0.5, t0=t)
    np.testing.assert_allclose(plant.twist.value, [v_ss, 0, 0], atol=1e-6)
    np.testing.assert_allclose(plant.qd.value, [-v_ss / R] * 3 + [0] * 3, atol=1e-6)
    np.testing.assert_allclose(plant.voltage.value, [-12.0] * 3 + [0] * 3)
    np.testing.assert_allclose(plant.current.value[:3], 0.0, atol=1e-4)


def test_pure_rotation_steady_state():
    # phi_i = beta_i + phi0 (beta_i: direction of axis i) with cos(phi0) = -d / l turns the
    # wheels perpendicular to the line P–C: steering rate 0 under rotation; then
    # psid = w · l sin(phi0) / R = 7.6115 w. duty_a = 0.25 → 6 V → psid = 6 / (0.0302 · 18)
    # = 11.038 rad/s → w = 1.4502 rad/s.
    phi0 = math.acos(-D_ECC / L_AXIS)
    steering = [phi0, phi0 + 2 * math.pi / 3, phi0 - 2 * math.pi / 3]
    plant, inp = make("robot_plant", {"initial_steering": steering})
    run(plant, inp, 0.6, duty_a=[0.25] * 3 + [0] * 3)
    w = 6.0 / (KM * 18) / (L_AXIS * math.sin(phi0) / R)
    assert w == pytest.approx(1.4502, abs=1e-4)
    np.testing.assert_allclose(plant.twist.value, [0, 0, w], atol=1e-6)
    np.testing.assert_allclose(plant.phi_lr.value, steering, atol=1e-9)
    assert plant.pose.value[2] == pytest.approx(plant.state[2])


def test_power_off_cuts_the_motors():
    plant, inp = make("robot_plant", {"initial_steering": [math.pi] * 3})
    run(plant, inp, 0.2, duty_a=[0.9] * 6, power=0.0)
    np.testing.assert_allclose(plant.twist.value, 0.0)
    np.testing.assert_allclose(plant.voltage.value, 0.0)
    np.testing.assert_allclose(plant.current.value, 0.0)


def test_encoder_counters_are_quantised_and_wrap():
    plant, inp = make("robot_plant", {"initial_steering": [math.pi, 0.5, -0.5],
                                      "counter_bits": 12})
    run(plant, inp, 0.3, duty_b=[0.5] * 3 + [0] * 3)
    psi = plant.state[9:12]
    raw = [math.floor(p * 18 * 1024 / (2 * math.pi)) for p in psi]
    assert min(raw) < -2048                   # the 12-bit counter has wrapped
    wrapped = [(n + 2048) % 4096 - 2048 for n in raw]
    np.testing.assert_array_equal(plant.counts.value[:3], wrapped)
    # steering counts relative to the (unknown) initial angle
    steer = [math.floor((plant.state[6 + i] - (math.pi, 0.5, -0.5)[i]) * 36.75 * 1024 / (2 * math.pi))
             for i in range(3)]
    np.testing.assert_array_equal(plant.counts.value[3:], [(n + 2048) % 4096 - 2048 for n in steer])


def test_homing_sensors_trip_at_their_angles():
    plant, _ = make("robot_plant", {"initial_steering": [1.776 + 0.005, 2.833 - 0.001,
                                                         5.6997 - 2 * math.pi + 0.01]})
    plant.step(0)
    np.testing.assert_array_equal(plant.homing_sensor.value, [1.0, 0.0, 1.0])
    plant, _ = make("robot_plant", {"initial_steering": [1.776 + 0.03, 2.833 + 4 * math.pi, 0.0]})
    plant.step(0)
    np.testing.assert_array_equal(plant.homing_sensor.value, [0.0, 1.0, 0.0])


def test_slip_window_frees_the_wheel_and_reengages_with_an_impact():
    plant, inp = make("robot_plant", {"initial_steering": [math.pi] * 3,
                                      "slip": [{"wheel": 0, "start": "0ms", "end": "100ms"}]})
    t = run(plant, inp, 0.1, duty_b=[0.5, 0, 0, 0, 0, 0])
    # the sliding wheel spins up against its own inertia only: psid = -22.075 (1 - e^(-t/tau_w)),
    # tau_w = 0.011962 / 0.98830 = 12.10 ms; the robot does not move
    tau_w = 0.011962 / (18 ** 2 * KM ** 2 / RA)
    assert plant.qd.value[0] == pytest.approx(-12 / (KM * 18) * (1 - math.exp(-0.1 / tau_w)), rel=1e-4)
    np.testing.assert_allclose(plant.twist.value, 0.0, atol=1e-12)
    energy, psid = plant.kinetic_energy(), plant.qd.value[0]
    inp["duty_b"].value[:] = 0.0
    inp["power"].value = 0.0
    plant.update(t)                       # window over: constraint back, momentum conserved
    plant.step(t + MS)
    # generalised momentum along x (wheel 0 at phi = pi: d psid / d vx = -1/R) is kept:
    # J_w psid (-1/R) = (m + 3 J_w / R^2) vx
    m_x = 26.7 + 3 * 0.011962 / R ** 2
    assert plant.twist.value[0] == pytest.approx(-0.011962 * psid / R / m_x, rel=1e-9)
    np.testing.assert_allclose(plant.twist.value[1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(plant.qd.value[:3], -plant.twist.value[0] / R, rtol=1e-12)
    assert plant.kinetic_energy() < 0.5 * energy               # inelastic


def test_slip_windows_count_from_the_first_tick():
    """On the wall clock a tick's t is the monotonic clock's (78,000 s after boot here): the
    slip windows count from the plant's first tick, so the same run from there is the same."""
    runs = []
    for t0, slip in ((0, True), (78_000 * 10**9, True), (0, False)):
        windows = [{"wheel": 0, "start": "20ms", "end": "60ms"}] if slip else []
        plant, inp = make("robot_plant", {"initial_steering": [math.pi] * 3, "slip": windows})
        run(plant, inp, 0.1, t0=t0, duty_b=[0.5, 0, 0, 0, 0, 0])
        runs.append((plant.qd.value.tolist(), plant.twist.value.tolist()))
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]          # the window changed the run: it was there


def test_slip_with_contact_damping_drags_the_robot():
    plant, inp = make("robot_plant", {"initial_steering": [math.pi] * 3, "slip_damping": 200.0,
                                      "slip": [{"wheel": 1, "start": 0.0, "end": 1.0}]})
    # only the sliding wheel is driven: its contact force (damping · slip velocity) drags the
    # robot, which moves slower than when the same wheel grips
    run(plant, inp, 0.3, duty_b=[0, 0.5, 0, 0, 0, 0])
    grip, inp2 = make("robot_plant", {"initial_steering": [math.pi] * 3})
    run(grip, inp2, 0.3, duty_b=[0, 0.5, 0, 0, 0, 0])
    assert 0.01 < np.linalg.norm(plant.twist.value[:2]) < 0.8 * np.linalg.norm(grip.twist.value[:2])
    v_contact = plant.contact_joint_rates(plant.twist.value, plant.phi_lr.value,
                                          plant.pose.value[2])[1]
    assert abs(plant.qd.value[1] - v_contact) > 1.0               # it spins: slip


def test_bad_params_are_reported():
    with pytest.raises(ValidationError, match="end .* must be after start"):
        make("robot_plant", {"slip": [{"wheel": 0, "start": 1.0, "end": 0.5}]})
    with pytest.raises(ValidationError, match="initial_steering needs 3 values, got 2"):
        make("robot_plant", {"initial_steering": [0, 0]})
    with pytest.raises(ValidationError, match="axis_positions must be three"):
        make("robot_plant", {"axis_positions": [[0, 0], [1, 1]]})
    with pytest.raises(ValidationError):
        make("robot_plant", {"slip": [{"wheel": 3, "start": 0, "end": 1}]})


def test_inverse_jacobi_exact_form_agrees_with_the_contact_constraints():
    rng = np.random.default_rng(7)
    plant, _ = make("robot_plant")
    ij, inp = make("inverse_jacobi", {"frame": "global", "steer_form": "exact"})
    worst = 0.0
    for _ in range(1000):
        speed, direction = rng.uniform(0, 1), rng.uniform(-math.pi, math.pi)
        twist = np.array([speed * math.cos(direction), speed * math.sin(direction),
                          rng.uniform(-2, 2)])
        phi, theta = rng.uniform(-math.pi, math.pi, 3), rng.uniform(-math.pi, math.pi)
        inp["twist"].value[:] = twist
        inp["phi_lr"].value[:] = phi
        inp["phi_gl"].value = theta
        ij.step(0)
        worst = max(worst, np.abs(ij.qd.value - plant.contact_joint_rates(twist, phi, theta)).max())
    assert worst < 1e-9


def test_longitudinal_slip_ratio_changes_the_rolling_constraint():
    # wheel 0 spins with slip s = 0.2: e · v_C = (1 - s) R psid, so psid_0 = psid_1 / 0.8
    plant, inp = make("robot_plant", {"initial_steering": [math.pi] * 3,
                                      "slip": [{"wheel": 0, "start": 0.1, "end": 0.3,
                                                "ratio": 0.2}]})
    t = run(plant, inp, 0.2, duty_b=[0.5, 0.5, 0.5, 0, 0, 0])
    vx = plant.twist.value[0]
    assert vx > 0.5
    np.testing.assert_allclose(plant.qd.value[:3], [-vx / (0.8 * R), -vx / R, -vx / R], rtol=1e-9)
    run(plant, inp, 0.2, t0=t)                       # window over: rolling again
    vx = plant.twist.value[0]
    np.testing.assert_allclose(plant.qd.value[:3], [-vx / R] * 3, rtol=1e-9)
