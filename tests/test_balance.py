"""Closed-loop balancing (issue 4, "Done when") with an ideal velocity-tracking base.

The loop: pendulum_plant → hall_sensor_sim → hall_calibration → pendulum_control (with
trajectory) → base → back into the plant's `accel`. Until the robot plant and drive control
land, the base is a first-order lag that follows the velocity command (time constant 5 ms,
about the drive cascade's velocity loop, kv = 2 D w0 = 500 1/s at 1 kHz, m-file) and its
acceleration drives the rod. Odometry is the base's true position.

Two configurations: THESIS, the m-file's control as it stands (no derivative filter) on the
quantised but noiseless board, and SIM, the one graphs/sim.yaml uses: the board with 0.5
count noise and the PDs' differences low-passed with 5 ms. The thesis's unfiltered
derivative chain turns one count (0.00175 rad) into a tip-rate step of 0.57 m/s, hence a
~0.4 m/s velocity kick; without a filter any noise makes the rod wobble by several 0.01 rad
(test_unfiltered_derivatives_amplify_noise).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from blockflow import registry
from blockflow.block import instantiate
from blockflow.run import simulate
from blockflow.signal import Signal

THESIS = {}
SIM = {"hall_sensor_sim": {"noise": 0.5, "seed": 1}, "pendulum_control": {"derivative_tau": 0.005}}

DT = 0.001
DT_NS = 1_000_000
FIRST_GUESS = {"tip": {"f0": 1, "kp": 1.0, "kd": 1.4},          # (2-64)
               "angle": {"f0": 1, "kp": 100.0, "kd": 14.0}}     # (2-63)

# 0.5 m/s segments in x and y, each with 0.2 s ramps (tip reference acceleration 2.5 m/s^2)
SQUARE = {"vx": {"times": [1, 1.2, 2.8, 3, 7, 7.2, 8.8, 9],
                 "values": [0, 0.5, 0.5, 0, 0, -0.5, -0.5, 0]},
          "vy": {"times": [3, 3.2, 4.8, 5, 9, 9.2, 10.8, 11],
                 "values": [0, 0.5, 0.5, 0, 0, -0.5, -0.5, 0]}}


class BalanceLoop:
    """The rod blocks wired as in graphs/sim.yaml, around an ideal base (Python)."""

    def __init__(self, plant=None, control=None, hall=None, calibration=None, trajectory=None,
                 tau=0.005, base=SIM):
        def block(type_name, params, **inputs):
            merged = {**base.get(type_name, {}), **(params or {})}
            return instantiate(registry.get(type_name), type_name, merged, inputs, DT)

        self.base_pos = Signal("base.pos", (2,))
        self.base_acc = Signal("base.accel", (2,))
        self.v = np.zeros(2)
        self.base_vel = Signal("base.vel", (2,), self.v)     # the same array as self.v
        self.plant = block("pendulum_plant", plant, accel=self.base_acc)
        self.hall = block("hall_sensor_sim", hall, phi=self.plant.phi_sensed,
                          present=self.plant.present)
        self.calib = block("hall_calibration", calibration, counts=self.hall.counts)
        self.traj = block("trajectory", trajectory)
        self.control = block("pendulum_control", control, base_pos=self.base_pos,
                             base_vel=self.base_vel, phi=self.calib.phi, tip_ref=self.traj.tip_ref,
                             w=self.traj.w_ref, enable=self.calib.rod_present)
        self.tau = tau

    def run(self, seconds):
        n = int(round(seconds / DT))
        rec = {k: np.empty((n, 2)) for k in ("phi", "phi_meas", "tip", "tip_ref", "base",
                                             "command")}
        rec["present"], rec["fallen"] = np.empty(n), np.empty(n)
        x = self.base_pos.value
        for k in range(n):
            t = k * DT_NS
            self.base_pos.timestamp = t
            for b in (self.plant, self.hall, self.calib, self.traj, self.control):
                b.step(t)
            cmd = self.control.velocity.value
            a = (cmd - self.v) / self.tau                       # the ideal base
            self.base_acc.value[:] = a
            self.base_acc.timestamp = t
            rec["phi"][k] = self.plant.phi.value
            rec["phi_meas"][k] = self.calib.phi.value
            rec["tip"][k] = x + self.plant.tip.value            # true tip in {G} (2-60)
            rec["tip_ref"][k] = self.traj.tip_ref.value
            rec["base"][k] = x
            rec["command"][k] = cmd
            rec["present"][k] = self.calib.rod_present.value
            rec["fallen"][k] = self.plant.fallen.value
            self.plant.update(t)
            x += self.v * DT + 0.5 * a * DT * DT
            self.v += a * DT
        rec["t"] = np.arange(n) * DT
        return rec


def rms_tip_error(rec):
    return math.sqrt(np.mean(np.sum((rec["tip"] - rec["tip_ref"]) ** 2, axis=1)))


def last_time_above(rec, limit):
    """The last time |phi| (true, either axis) was at or above `limit`; -1 if never."""
    above = np.nonzero(np.max(np.abs(rec["phi"]), axis=1) >= limit)[0]
    return rec["t"][above[-1]] if len(above) else -1.0


@pytest.fixture(scope="module", params=["thesis", "sim"])
def rest_best(request):
    base = {"thesis": THESIS, "sim": SIM}[request.param]
    return BalanceLoop(plant={"disturbance": {}}, base=base).run(20.0)


def test_at_rest_the_rod_stays_up_20s(rest_best):
    assert rest_best["fallen"].max() == 0.0
    assert np.max(np.abs(rest_best["phi"][:4900])) < 0.01         # calm before the push


def test_disturbance_recovered_within_2s(rest_best):
    # the 0.1 rad pulse from 5 s to 5.24 s (3.2); |phi| < 0.01 rad again before 7 s, for good
    assert np.max(np.abs(rest_best["phi"][5000:5400])) > 0.05     # the push did tilt it
    recovered = last_time_above(rest_best, 0.01)
    assert 5.0 < recovered < 7.0
    assert np.max(np.abs(rest_best["phi_meas"][7000:])) < 0.01 + 0.0035


def test_excursion_under_half_a_metre(rest_best):
    assert np.max(np.linalg.norm(rest_best["base"], axis=1)) < 0.5
    assert np.max(np.linalg.norm(rest_best["base"][-1000:], axis=1)) < 0.01   # back home


@pytest.mark.slow
def test_state_disturbance_also_recovered():
    rec = BalanceLoop(plant={"disturbance": {"mode": "state", "angle": [0.0, 0.1]}}).run(10.0)
    assert rec["fallen"].max() == 0.0
    assert 5.0 < last_time_above(rec, 0.01) < 7.0


@pytest.mark.slow
def test_unfiltered_derivatives_amplify_noise():
    hall = {"noise": 1.0, "seed": 7}
    raw = BalanceLoop(hall=hall, control={"derivative_tau": 0.0}).run(8.0)
    filtered = BalanceLoop(hall=hall).run(8.0)
    assert raw["fallen"].max() == 0.0 and filtered["fallen"].max() == 0.0
    assert np.max(np.abs(raw["phi"][2000:])) > 0.02               # wobbles, still up
    assert np.max(np.abs(filtered["phi"][2000:])) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("limit", [None, 1.0])      # 1 m/s: the robot's limit (2.5.2.3)
def test_driving_the_tip_along_half_metre_per_second_segments(limit):
    rec = BalanceLoop(trajectory=SQUARE, control={"derivative_tau": 0.005,
                                                  "velocity_limit": limit}).run(14.0)
    assert rec["fallen"].max() == 0.0
    err = np.linalg.norm(rec["tip"] - rec["tip_ref"], axis=1)
    # With the inner loop ideal the tip error obeys e'' + kd e' + kp e = r'' (2-35); a ramp
    # corner of r'' = 2.5 m/s^2 drives it at most to r'' / kp = 2.5 / 33.06 = 0.076 m, so
    # 0.1 m leaves a quarter for the angle loop and the base's lag.
    assert err.max() < 0.1
    assert err[-1000:].max() < 0.005                           # settled at the end
    assert rec["tip"][-1] == pytest.approx([0.0, 0.0], abs=0.005)


@pytest.mark.slow
def test_first_guess_gains_balance_but_track_worse():
    best = BalanceLoop(plant={"disturbance": {}}, trajectory=SQUARE).run(16.0)
    sluggish = BalanceLoop(plant={"disturbance": {}}, trajectory=SQUARE,
                           control=FIRST_GUESS).run(16.0)
    assert best["fallen"].max() == 0.0 and sluggish["fallen"].max() == 0.0
    assert np.max(np.abs(sluggish["phi"][-2000:])) < 0.01       # it does balance (3.2.1)
    rms_best, rms_sluggish = rms_tip_error(best), rms_tip_error(sluggish)
    assert rms_sluggish > 3 * rms_best, (rms_best, rms_sluggish)   # clearly worse (Fig. 44/45)


def test_rod_removed_the_command_goes_to_zero():
    rec = BalanceLoop(plant={"disturbance": {}, "removed_at": 6.0}).run(8.0)
    k = 6000
    assert rec["present"][:k].min() == 1.0 and rec["present"][k:].max() == 0.0
    assert np.any(rec["command"][k - 100:k] != 0)               # it was balancing
    assert np.all(rec["command"][k:] == 0.0)                    # from the same tick on


def test_without_control_the_rod_falls_and_says_so():
    rec = BalanceLoop(plant={"phi0": [0.01, 0.0]}, calibration={"presence_sum": 1e9}).run(3.0)
    assert rec["present"].max() == 0.0                           # control disabled
    assert rec["fallen"][-1] == 1.0
    assert np.all(rec["command"] == 0.0)


@pytest.mark.slow
def test_same_seed_same_run_bit_for_bit():
    def run(seed):
        return BalanceLoop(plant={"disturbance": {}}, hall={"seed": seed},
                           trajectory=SQUARE).run(6.0)
    a, b, c = run(3), run(3), run(4)
    for key in ("phi", "tip", "command"):
        assert np.array_equal(a[key], b[key])
    assert not np.array_equal(a["command"], c["command"])


# ---- the same loop as a graph file, through the loader, validator and executor ----------
CONTROL_FILE = Path(__file__).resolve().parents[1] / "graphs" / "control" / "pendulum_control.yaml"

IDEAL_BASE_GRAPH = """
blockflow: 1
name: balance-ideal-base
params:
  pendulum: {tip: {f0: 0.91514, D: 1.0}, angle: {f0: 3.18310, D: 1.0, kd_divisor: 20}}
domains: {control: {period: 1ms}}
blocks:
  rod: {type: pendulum_plant, params: {disturbance: {}}, inputs: {accel: base_acc.y}}
  board:
    type: hall_sensor_sim
    params: {noise: 0.5, seed: 1}
    inputs: {phi: rod.phi_sensed, present: rod.present}
  path: {type: trajectory}
  pendulum:
    type: subsystem
    file: CONTROL_FILE
    params: {tip: "${pendulum.tip}", angle: "${pendulum.angle}", derivative_tau: 5ms}
    inputs: {counts: board.counts, base_pos: base_pose.y, base_vel: base_vel.y,
             tip_ref: path.tip_ref, w: path.w_ref}
  # the ideal base: a = (command - v) / 5 ms
  base_err: {type: sum, params: {signs: "+-"}, inputs: {u0: pendulum.velocity, u1: base_vel.y}}
  base_acc: {type: gain, params: {k: 200.0}, inputs: {u: base_err.y}}
  base_vel: {type: integrator, params: {initial: [0.0, 0.0]}, inputs: {u: base_acc.y}}
  base_pos: {type: integrator, params: {initial: [0.0, 0.0]}, inputs: {u: base_vel.y}}
  heading: {type: constant, params: {value: 0.0}}       # the ideal base does not turn
  base_pose: {type: mux, params: {sizes: [2, 1]}, inputs: {u0: base_pos.y, u1: heading.y}}
"""


@pytest.fixture(scope="module")
def graph_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("graphs") / "balance.yaml"
    path.write_text(IDEAL_BASE_GRAPH.replace("CONTROL_FILE", str(CONTROL_FILE)))
    return str(path)


@pytest.fixture(scope="module")
def graph_run(graph_file):
    """The graph file as it is, 10 s (the tap at 5 s): shared by the two tests below."""
    result = simulate(graph_file, duration=10.0,
                      record=["rod.phi", "rod.fallen", "base_pos.y", "pendulum.control.twist",
                              "pendulum.control.tip", "path.tip_ref"])
    assert result.error is None
    return result


def test_the_graph_file_balances_and_recovers(graph_run):
    result = graph_run
    t, phi = result.signal("rod.phi")
    _, base = result.signal("base_pos.y")
    assert result.signal("rod.fallen")[1].max() == 0.0
    assert np.max(np.abs(phi[5000:5400])) > 0.05
    rec = {"t": t, "phi": phi}
    assert 5.0 < last_time_above(rec, 0.01) < 7.0
    assert np.max(np.linalg.norm(base, axis=1)) < 0.5


@pytest.mark.slow
def test_the_graph_file_first_guess_gains_track_worse(graph_file, graph_run):
    def rms(r):
        assert r.error is None and r.signal("rod.fallen")[1].max() == 0.0
        tip, ref = r.signal("pendulum.control.tip")[1], r.signal("path.tip_ref")[1]
        return math.sqrt(np.mean(np.sum((tip - ref) ** 2, axis=1)))

    best = rms(graph_run)
    # (2-63, 2-64): 0.159 Hz / 1.59 Hz with D = 0.7, no kd divisor
    sluggish = rms(simulate(graph_file, duration=10.0,
                            overrides={"pendulum.tip": {"f0": 0.159, "D": 0.7},
                                       "pendulum.angle": {"f0": 1.59, "D": 0.7}},
                            record=["pendulum.control.tip", "path.tip_ref", "rod.fallen"]))
    assert sluggish > 3 * best, (best, sluggish)
