"""scenario: the true tip (2-60) and the run's figures, against hand-computed values."""

import math

import numpy as np
import pytest

from blockflow.block import make

MS = 1_000_000


def scenario(params=None, **inputs):
    defaults = {"tip_ref": [0.0, 0.0], "pose": [0.0, 0.0, 0.0], "rod_tip": [0.0, 0.0],
                "phi": [0.0, 0.0]}
    return make("scenario", params, **{**defaults, **inputs})


def test_tip_and_error_by_hand():
    # tip = base (1, 2) + l sin(phi) (0.1, -0.2) = (1.1, 1.8);  error = |(1.4, 2.2) - tip|
    #     = hypot(0.3, 0.4) = 0.5 m
    b, i = scenario(tip_ref=[1.4, 2.2], pose=[1.0, 2.0, 0.3], rod_tip=[0.1, -0.2])
    i["pose"].timestamp, i["rod_tip"].timestamp, i["tip_ref"].timestamp = 4 * MS, 5 * MS, 3 * MS
    b.step(5 * MS)
    assert b.tip.value.tolist() == pytest.approx([1.1, 1.8])
    assert b.tip_error.value == pytest.approx(0.5)
    assert b.tip.timestamp == b.tip_error.timestamp == 5 * MS      # the newest input's


def test_figures_max_rms_excursion_and_phi():
    b, i = scenario()
    errors = [0.3, 0.0, 0.4]                   # tip errors along x: rms = sqrt(0.25 / 3)
    bases = [(1.0, 1.0), (4.0, 5.0), (1.0, 2.0)]   # start (1, 1): excursions 0, 5, 1
    tilts = [(0.01, -0.02), (0.0, 0.0), (-0.005, 0.0)]
    for k, (e, base, phi) in enumerate(zip(errors, bases, tilts)):
        i["pose"].value = np.array([*base, 0.0])
        i["tip_ref"].value = np.array([base[0] + e, base[1]])
        i["phi"].value = np.array(phi)
        b.step(k * MS)
    s = b.metrics()
    assert s["duration_s"] == pytest.approx(0.002)
    assert s["max_tip_error_m"] == pytest.approx(0.4)
    assert s["rms_tip_error_m"] == pytest.approx(math.sqrt(0.25 / 3))
    assert s["max_excursion_m"] == pytest.approx(5.0)
    assert s["max_phi_rad"] == pytest.approx(0.02)
    assert s["max_phi_fraction"] == pytest.approx(0.02 / 0.5)      # the default fall angle
    assert s["rms_phi_rad"] == pytest.approx(math.sqrt((0.02 ** 2 + 0.005 ** 2) / 3))
    assert s["rod"] == "stayed up" and math.isnan(s["time_to_fall_s"])
    assert s["recovery"] == "no disturbance" and math.isnan(s["disturbance_s"])
    assert s["start_s"] == 0.0 and b.summary() == s      # no disturbance: no sentence


def run_tilts(b, i, tilts, fallen_at=None):
    for k, phi in enumerate(tilts):
        i["phi"].value = np.array([phi, 0.0])
        i["fallen"].value = 1.0 if fallen_at is not None and k >= fallen_at else 0.0
        b.step(k * MS)


def test_recovery_is_the_start_of_the_first_calm_stretch_after_the_disturbance():
    # disturbance at 2 ms; hold 3 ms; |phi| >= 0.01 at 1 ms (before: ignored), 3 and 5 ms;
    # calm from 6 ms through 9 ms (>= 3 ms) → recovered at 6 ms, 4 ms after the push;
    # the tilt at 11 ms comes after the recovery and does not undo it
    b, i = scenario({"disturbance": {"start": "2ms", "duration": "1ms"}, "hold": "3ms",
                     "excursion": 0.02})
    run_tilts(b, i, [0, 0.02, 0, 0.02, 0, 0.01, 0, 0, 0, 0, 0, 0.05])
    assert b.recovery_time == pytest.approx(0.004)
    m = b.metrics()
    assert m["recovery"] == "recovered" and m["recovery_time_s"] == pytest.approx(0.004)
    assert m["peak_phi_after_disturbance_rad"] == pytest.approx(0.05)
    assert b.summary()["disturbance"] == ("at 0.002 s, recovered (|phi| < 0.01 rad for "
                                          "0.003 s) at 0.006 s, 0.004 s later")


def test_not_recovered_when_the_calm_stretch_is_too_short_or_the_rod_fell():
    b, i = scenario({"disturbance": {"start": "0s"}, "hold": "5ms", "excursion": 0.02})
    run_tilts(b, i, [0.02, 0, 0, 0, 0.02, 0, 0, 0.02])        # calm for 3 ms, then 2 ms only
    assert b.recovery_time is None
    assert b.summary()["disturbance"] == "at 0 s, NOT recovered"
    assert b.metrics()["recovery"] == "not recovered"
    assert math.isnan(b.metrics()["recovery_time_s"])
    # ended while calm for less than hold: not judged (it might yet have recovered)
    b, i = scenario({"disturbance": {"start": "0s"}, "hold": "5ms", "excursion": 0.02})
    run_tilts(b, i, [0.02, 0, 0, 0, 0.02, 0, 0])
    assert b.metrics()["recovery"] == "the run ended too soon"
    assert b.summary()["disturbance"] == ("at 0 s, not judged: the run ended 0.006 s later, "
                                          "|phi| below 0.01 rad for its last 0.001 s, less "
                                          "than 0.005 s")
    b, i = scenario({"disturbance": {"start": "0s"}, "hold": "2ms", "start": "0s"})
    run_tilts(b, i, [0.02, 0.5, 0, 0, 0, 0], fallen_at=1)      # a fallen rod lies still
    assert b.recovery_time is None
    m = b.metrics()
    assert m["rod"] == "fell" and m["time_to_fall_s"] == pytest.approx(0.001)
    assert m["recovery"] == "not recovered" and m["max_phi_fraction"] == pytest.approx(1.0)


def test_no_excursion_is_not_a_recovery():
    # the disturbance at 2 ms never tilts the rod to `excursion` (0.05 rad): calm for far
    # longer than `hold`, yet nothing was recovered (main said "recovered, 0.000 s later")
    b, i = scenario({"disturbance": {"start": "2ms"}, "hold": "2ms"})
    run_tilts(b, i, [0, 0, 0.049, 0, 0, 0, 0, 0, 0])
    m = b.metrics()
    assert m["recovery"] == "no excursion" and math.isnan(m["recovery_time_s"])
    assert b.recovery_time is None
    assert m["peak_phi_after_disturbance_rad"] == pytest.approx(0.049)
    assert b.summary()["disturbance"].startswith("at 0.002 s, NO EXCURSION")
    # the same with the excursion: the calm stretch counts from after it (at 3 ms)
    b, i = scenario({"disturbance": {"start": "2ms"}, "hold": "2ms"})
    run_tilts(b, i, [0, 0, 0.05, 0, 0, 0, 0, 0, 0])
    assert b.metrics()["recovery"] == "recovered" and b.recovery_time == pytest.approx(0.001)


def test_figures_per_phase_by_hand():
    # start 1 ms; phases rest from 1 ms, tap from 3 ms, square from 4 ms (to the end);
    # tip errors (along x) 9 (before the start: not counted), 0.1, 0.2 | 0.4 | 0.3, 0.0
    b, i = scenario({"start": "1ms", "phases": {"rest": "1ms", "tap": "3ms", "square": "4ms"}})
    for k, e in enumerate([9.0, 0.1, 0.2, 0.4, 0.3, 0.0]):
        i["tip_ref"].value = np.array([e, 0.0])
        b.step(k * MS)
    m = b.metrics()
    assert m["max_tip_error_rest_m"] == pytest.approx(0.2)
    assert m["rms_tip_error_rest_m"] == pytest.approx(math.sqrt((0.01 + 0.04) / 2))
    assert m["max_tip_error_tap_m"] == m["rms_tip_error_tap_m"] == pytest.approx(0.4)
    assert m["rms_tip_error_square_m"] == pytest.approx(math.sqrt(0.09 / 2))
    assert m["rms_tip_error_m"] == pytest.approx(math.sqrt((0.01 + 0.04 + 0.16 + 0.09) / 5))
    # a phase the run does not reach: nan, not 0
    b, i = scenario({"phases": {"rest": "0s", "square": "10s"}})
    b.step(0)
    assert math.isnan(b.metrics()["rms_tip_error_square_m"])


def test_metrics_of_a_run_are_keyed_by_block():
    from blockflow.sim.scenario import metrics
    b, i = scenario()
    b.step(0)
    assert metrics({"score": b, "other": object()}) == {
        f"score.{name}": value for name, value in b.metrics().items()}


def test_a_disturbance_after_the_run_is_said_so():
    b, i = scenario({"disturbance": {"start": "5s"}})
    run_tilts(b, i, [0.0, 0.02, 0.0])
    assert b.summary()["disturbance"] == "at 5 s, after the end of the run"
    assert math.isnan(b.metrics()["peak_phi_after_disturbance_rad"])


def test_with_start_figures_count_from_it_in_the_controllers_frame():
    # start 2 ms: the ticks at 0, 1 ms are not counted; at 2 ms origin := base (1, 2), and
    # a := true heading 0.5 − controller heading 0.2 = 0.3 rad (the controller's axes turned
    # by 0.3 in the plant's). At 3 ms: base (1 + cos 0.3, 2 + sin 0.3), i.e. 1 m along the
    # controller's x; rod tip (l sin phi) (−0.1 sin 0.3, 0.1 cos 0.3): 0.1 m along its y.
    # So tip = (1, 0.1) in its {G}; error to tip_ref (1, 0.4): 0.3 m.
    b, i = scenario({"start": "2ms"}, heading=0.0)
    for k, (pose, heading) in enumerate([((9.0, 9.0, 0.0), 0.0), ((9.0, 9.0, 0.0), 0.0),
                                         ((1.0, 2.0, 0.5), 0.2)]):
        i["pose"].value, i["heading"].value = np.array(pose), heading
        i["tip_ref"].value = np.array([5.0, 5.0])
        b.step(k * MS)
    assert b.tip.value.tolist() == pytest.approx([0.0, 0.0])
    c, s = math.cos(0.3), math.sin(0.3)
    i["pose"].value = np.array([1.0 + c, 2.0 + s, 0.9])
    i["rod_tip"].value = np.array([-0.1 * s, 0.1 * c])
    i["heading"].value = 0.7                       # later headings do not matter
    i["tip_ref"].value = np.array([1.0, 0.4])
    b.step(3 * MS)
    assert b.tip.value.tolist() == pytest.approx([1.0, 0.1])
    assert b.tip_error.value == pytest.approx(0.3)
    s = b.metrics()
    assert s["start_s"] == pytest.approx(0.002)
    assert s["duration_s"] == pytest.approx(0.001)          # from 2 ms to 3 ms
    assert s["max_tip_error_m"] == pytest.approx(7.071, abs=1e-3)   # |(5, 5)| at 2 ms
    assert s["max_excursion_m"] == pytest.approx(1.0)


def test_bad_params_are_named():
    with pytest.raises(ValueError, match="threshold"):
        scenario({"threshold": 0.0})
    with pytest.raises(ValueError, match="hold"):
        scenario({"hold": -1})
    with pytest.raises(ValueError, match="order of their starts"):
        scenario({"phases": {"tap": "5s", "rest": "0s"}})
