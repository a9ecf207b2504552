"""The scenario's figures on a whole run (graphs/balance.yaml: the balancing loop on an
ideal base, the tap at 1 s, the tip driving from 4 s) against hand checks on the recorded
signals (issue 14): recovery only after a real excursion, tip error per phase."""

import math

import numpy as np
import pytest

from blockflow.run import simulate
from blockflow.sim.scenario import METRICS, metric_kinds, metrics

from pathlib import Path

GRAPH = str(Path(__file__).resolve().parents[1] / "graphs" / "balance.yaml")
RECORD = ["scenario.tip_error", "rod.phi"]
TAP, EXCURSION, THRESHOLD, HOLD = 1.0, 0.05, 0.01, 1.0      # the graph's and the defaults
PHASES = {"rest": (0.0, 1.0), "tap": (1.0, 4.0), "square": (4.0, math.inf)}


@pytest.fixture(scope="module")
def tapped():
    result = simulate(GRAPH, record=RECORD)
    assert result.error is None
    return result


def test_recovery_matches_the_recorded_rod(tapped):
    t, phi = tapped.signal("rod.phi")
    tilt = np.abs(phi).max(axis=1)
    after = t >= TAP - 1e-9
    first_excursion = np.nonzero(after & (tilt >= EXCURSION))[0][0]
    # the first calm stretch of HOLD s after the excursion, by hand: walk the ticks
    since = None
    for k in range(first_excursion + 1, len(t)):
        if tilt[k] >= THRESHOLD:
            since = None
        elif since is None:
            since = k
        elif t[k] - t[since] >= HOLD - 1e-9:
            break
    m = metrics(tapped.blocks)
    assert m["scenario.recovery"] == "recovered"
    assert m["scenario.recovery_time_s"] == pytest.approx(t[since] - TAP, abs=1e-9)
    assert 0.5 < m["scenario.recovery_time_s"] < 2.0
    assert m["scenario.peak_phi_after_disturbance_rad"] == pytest.approx(tilt[after].max())
    assert m["scenario.max_phi_fraction"] == pytest.approx(tilt.max() / 0.5)
    assert m["scenario.rod"] == "stayed up" and math.isnan(m["scenario.time_to_fall_s"])


def test_tip_error_per_phase_matches_the_recorded_error(tapped):
    t, error = tapped.signal("scenario.tip_error")
    m = metrics(tapped.blocks)
    for phase, (start, end) in PHASES.items():
        inside = (t >= start - 1e-9) & (t < end - 1e-9)
        assert m[f"scenario.rms_tip_error_{phase}_m"] == pytest.approx(
            math.sqrt(np.mean(error[inside] ** 2)), rel=1e-9), phase
        assert m[f"scenario.max_tip_error_{phase}_m"] == pytest.approx(error[inside].max())
    assert m["scenario.rms_tip_error_m"] == pytest.approx(math.sqrt(np.mean(error ** 2)))
    # at rest the error is the noise floor; the tap and the drive are what make it
    assert m["scenario.rms_tip_error_rest_m"] < 0.1 * m["scenario.rms_tip_error_square_m"]


def test_every_metric_is_declared_with_its_unit(tapped):
    m = tapped.blocks["scenario"].metrics()
    for name, value in m.items():
        key = name
        for phase in PHASES:
            key = key.replace(f"_{phase}_", "_PHASE_")
        assert key in METRICS, name
        unit = METRICS[key][0]
        assert isinstance(value, str) == (unit == ""), name
        if unit not in ("", "1"):
            assert name.endswith(f"_{unit}"), name
    # their names and kinds are known before the run (a sweep's columns)
    assert {n: type(v) for n, v in metrics(tapped.blocks).items()} == metric_kinds(tapped.blocks)
    # the run summary reads the same dict (and adds the sentence)
    summary = tapped.blocks["scenario"].summary()
    assert {k: v for k, v in summary.items() if k != "disturbance"} == m


def test_with_the_tap_disabled_there_is_no_excursion_to_recover_from():
    # the tap scheduled but of zero size: main said "recovered ... 0.000 s later"
    result = simulate(GRAPH, 3.0, {"disturbance.angle": [0.0, 0.0]})
    m = metrics(result.blocks)
    assert m["scenario.recovery"] == "no excursion"
    assert math.isnan(m["scenario.recovery_time_s"])
    assert m["scenario.peak_phi_after_disturbance_rad"] < EXCURSION
    assert "NO EXCURSION" in result.blocks["scenario"].summary()["disturbance"]
    # no disturbance at all: said so, not recovered
    result = simulate(GRAPH, 2.0, {"disturbance": None})
    assert metrics(result.blocks)["scenario.recovery"] == "no disturbance"


def test_a_run_that_ends_within_hold_of_the_tap_has_not_judged_the_recovery():
    # 0.2 s after the tap the rod is tilted past the excursion but cannot have been calm
    # for HOLD: not "NOT recovered"
    result = simulate(GRAPH, TAP + 0.2)
    m = metrics(result.blocks)
    assert m["scenario.peak_phi_after_disturbance_rad"] > EXCURSION
    assert m["scenario.recovery"] == "the run ended too soon"
    assert result.blocks["scenario"].summary()["disturbance"] == (
        "at 1 s, not judged: the run ended 0.200 s later, before |phi| could stay below "
        "0.01 rad for 1 s")
    # 2 s after it, calm for its last 0.751 s: not judged either (NOT recovered before)
    result = simulate(GRAPH, TAP + 2.0)
    assert metrics(result.blocks)["scenario.recovery"] == "the run ended too soon"
    assert result.blocks["scenario"].summary()["disturbance"] == (
        "at 1 s, not judged: the run ended 2.000 s later, |phi| below 0.01 rad for its last "
        "0.751 s, less than 1 s")


def test_the_figures_count_from_the_first_tick():
    """On the wall clock a tick's t is the monotonic clock's (78,000 s after boot here): the
    scenario's start, phases and figures count from its first tick, as on the simulated
    clock, where it is 0."""
    from blockflow.block import make
    boot, ms = 78_000 * 10**9, 10**6
    b, _ = make("scenario", {"start": 1.0, "phases": {"rest": 1.0, "drive": 2.0}},
                tip_ref=[0.1, 0.0], pose=[0.0, 0.0, 0.0], rod_tip=[0.0, 0.0], phi=[0.0, 0.0])
    for k in range(3000):
        b.step(boot + k * ms)
    figures = b.metrics()
    assert figures["start_s"] == 1.0 and figures["duration_s"] == pytest.approx(1.999)
    assert figures["max_tip_error_rest_m"] == pytest.approx(0.1)
    assert figures["max_tip_error_drive_m"] == pytest.approx(0.1)
