"""The simulated world's kernels (blockflow/sim: robot and pendulum plants, Hall board,
clearance, scenario): Python path = compiled path, kernel by kernel (hypothesis) and block by
block in a small graph run compiled and interpreted.

Every kernel agrees bit for bit (no tolerance): numba without fastmath keeps each operation
and its order; the one library function whose last bit differs (math.hypot: CPython's own
algorithm, numba's the C library's) is the scenario's own `hypot`, held equal to CPython's
here. Inputs: any float (nan, ±inf, -0.0) where the kernel takes it; angles that reach a
sine or cosine are finite or nan, as Python's math.sin(inf) raises where numba's gives nan
(the interpreted block would stop there, the compiled one reports a non-finite output).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from blockflow.compiler import jit
from blockflow.graph import build_file
from blockflow.run import Executor
from blockflow.sim import clearance, hall_board, pendulum_plant as rod, robot_plant as plant
from blockflow.sim import scenario

from .kernel_check import FLOATS, examples, finite, same_paths, vectors

pytestmark = pytest.mark.skipif(not jit.COMPILED, reason="numba not installed or switched off")

# ---- strategies -------------------------------------------------------------------------
ANGLES = st.one_of(finite(-1e3, 1e3), st.just(math.nan), st.just(-0.0))
"""Floats that may reach a sine or cosine (see the module doc)."""
STATE = st.one_of(finite(-50.0, 50.0), st.just(math.nan), st.just(-0.0))
times = st.integers(-10**12, 10**12)
clocks = st.tuples(st.sampled_from([0, 1]), times).map(list)    # [started, first tick's t]


def robot_constants(draw_sliding, radius):
    c = plant.Constants(
        axis_x=(0.39, -0.19, -0.19), axis_y=(0.0, 0.34, -0.34), eccentricity=0.0965,
        radius=radius, nominal_radius=0.05, sliding=draw_sliding, slip_damping=40.0,
        mass=26.7, yaw_inertia=2.4, drive_inertia=(0.012,) * 3, steer_inertia=(0.03,) * 3,
        drive_torque_per_volt=(1.8,) * 3, steer_torque_per_volt=(3.7,) * 3,
        drive_emf_damping=(0.99,) * 3, steer_emf_damping=(4.1,) * 3,
        drive_friction=(0.001,) * 3, steer_friction=(0.002,) * 3)
    return jit.constants(c, compiled=False)


contacts = st.builds(robot_constants, st.tuples(*[st.booleans()] * 3),
                     st.tuples(*[finite(0.03, 0.07)] * 3))


# ---- the robot plant ----------------------------------------------------------------------
@examples
@given(FLOATS, FLOATS, st.sampled_from([(0.0, 0.0), (2.0 ** 31, 2.0 ** 32), (8.0, 16.0),
                                        (2.0 ** 63, 2.0 ** 64)]))
def test_counter(angle, scale, wrap):
    same_paths(plant.counter, angle, scale, *wrap)


def test_counter_is_the_flink_counter_by_hand():
    # floor(q k) wrapped into [-half, half): 2^31 - 1 ticks and one more (wraps to -2^31)
    assert plant.counter(2.0 ** 31 - 0.5, 1.0, 2.0 ** 31, 2.0 ** 32) == 2.0 ** 31 - 1
    assert plant.counter(2.0 ** 31 + 0.5, 1.0, 2.0 ** 31, 2.0 ** 32) == -2.0 ** 31
    assert plant.counter(-0.25, 4.0, 8.0, 16.0) == -1.0 and plant.counter(-9.0, 1.0, 8.0, 16.0) == 7.0
    assert plant.counter(-0.0, 1.0, 0.0, 0.0) == 0.0 and math.copysign(1, plant.counter(-0.0, 1.0, 0.0, 0.0)) == 1


@examples
@given(vectors(plant.STATE_SIZE), vectors(plant.LAST_SIZE), vectors(3), vectors(6),
       st.sampled_from([(0.0, 0.0), (2.0 ** 31, 2.0 ** 32)]), vectors(3), FLOATS)
def test_robot_outputs(x, last, phi0, scale, wrap, sensors, window):
    outputs = [np.zeros(n) for n in (6, 3, 3, 3, 3, 6, 3, 6, 6)]
    same_paths(plant.robot_outputs, x, last, phi0, scale, *wrap, sensors, window, *outputs)


@examples
@given(contacts, st.lists(st.tuples(st.integers(0, 2), times, times,
                                    st.one_of(finite(-0.9, 0.9), st.just(math.nan))),
                          min_size=1, max_size=4), times)
def test_contacts_at(c, windows, t):
    wheel, start, end, ratio = (list(v) for v in zip(*windows))
    nominal = list(c)
    for i in range(3):                                       # the nominal contacts rolling
        nominal[plant.SLIDING + i], nominal[plant.RADIUS + i] = 0.0, 0.05
    same_paths(plant.contacts_at, c, nominal, wheel, start, end, ratio, len(windows), t)


@examples
@given(vectors(plant.STATE_SIZE, STATE), contacts, vectors(6, FLOATS), vectors(6, FLOATS),
       FLOATS, st.sampled_from([0, 2]), st.integers(1, 3), times, st.sampled_from([0, 7]))
def test_robot_update(x, c, duty_a, duty_b, power, windows, substeps, t, first):
    """Any duty cycles and power (nan, inf: clamped or passed), states with nan, slip
    windows that start and end around t (an impact) or none; the first tick at 0 or at
    7 ns (t then counts from it)."""
    nominal = robot_constants((False,) * 3, (0.05,) * 3)
    wheel, start, end, ratio = [0, 2], [t - 5, t], [t + 5, t + 1], [0.2, math.nan]
    same_paths(plant.robot_update, x, c, [0.0] * plant.LAST_SIZE, nominal, wheel, start, end,
               ratio, windows, t, [1, first], duty_a, duty_b, power, 24.0, 1.6, [0.4] * 6,
               0.001, substeps)


# ---- the pendulum plant ---------------------------------------------------------------------
flags = st.tuples(st.sampled_from([0.0, 1.0]), st.sampled_from([0.0, 1.0]),
                  st.sampled_from([0.0, 1.0, 2.0]), FLOATS, FLOATS).map(list)


@examples
@given(times, clocks, vectors(4, ANGLES), flags, vectors(2, ANGLES), times, times,
       st.booleans(), times, times, FLOATS)
def test_rod_outputs(t, clock, s, flags, dist, on, off, state_mode, placed, removed, length):
    outputs = [np.zeros(2) for _ in range(4)]
    same_paths(rod.rod_outputs, t, clock, s, flags, dist, on, off, state_mode, placed,
               removed, length, *outputs)


@examples
@given(times, clocks, vectors(4, ANGLES), flags, vectors(3, finite(-1e3, 1e3)),
       st.tuples(finite(0.0, 20.0), finite(0.0, 2.0), finite(9.0, 10.0)).map(list),
       st.integers(1, 3), st.one_of(finite(0.01, 1.5), st.just(math.nan)))
def test_rod_update(t, clock, s, flags, accel, c, substeps, limit):
    same_paths(rod.rod_update, t, clock, s, flags, accel, c, 0.001, substeps, limit,
               1_000_000)


# ---- the Hall board ---------------------------------------------------------------------------
@examples
@given(FLOATS)
def test_adc(y):
    same_paths(hall_board.adc, y)


@examples
@given(st.one_of(finite(-2.0, 4100.0), st.integers(-2, 4100).map(lambda n: n + 0.5)))
def test_adc_is_round_half_to_even_and_clipped(y):
    c = round(y)
    assert hall_board.adc(y) == (0.0 if c < 0 else min(float(c), 4095.0))


@examples
@given(vectors(2), FLOATS, vectors(4), vectors(2), FLOATS, FLOATS, vectors(4))
def test_hall_counts(phi, present, means, bias, half, magnet, noise):
    same_paths(hall_board.hall_counts, phi, present, means, bias, half, magnet, noise,
               np.zeros(4))


# ---- the clearance ----------------------------------------------------------------------------
segment_tables = st.lists(vectors(4, finite(-10.0, 10.0)), min_size=1, max_size=6)


@examples
@given(segment_tables, FLOATS, FLOATS)
def test_distance_to_segments(segments, x, y):
    same_paths(clearance.distance_to_segments, segments, x, y)


@examples
@given(times, clocks, vectors(3), segment_tables,
       st.tuples(FLOATS, FLOATS, FLOATS, FLOATS, st.sampled_from([0.0, 1.0]), FLOATS, FLOATS,
                 FLOATS).map(list), st.integers(0, 100))
def test_clearance_step(t, clock, pose, segments, s, exact):
    same_paths(clearance.clearance_step, t, clock, pose, segments, s, [exact])


# ---- the scenario -----------------------------------------------------------------------------
def scenario_state(draw):
    f = draw(vectors(12))
    i = draw(st.lists(st.one_of(times, st.just(scenario.NONE)), min_size=8, max_size=8))
    i[scenario.PHASE] = draw(st.integers(-1, 1))
    return f, i


@examples
@given(st.data(), times, vectors(3, ANGLES), ANGLES, vectors(2), vectors(2), vectors(2),
       FLOATS, st.tuples(times, times, times), st.booleans(),
       st.one_of(times, st.just(scenario.NONE)), FLOATS, FLOATS)
def test_scenario_step(data, t, pose, heading, rod_tip, tip_ref, phi, fallen, stamps,
                       relative, disturbance, excursion, threshold):
    f, i = scenario_state(data.draw)
    bounds = sorted(data.draw(st.lists(times, min_size=2, max_size=2))) + [1 << 62]
    tables = ([0, 3], [0.5, 0.1], [0.25, 0.01])
    args = (pose, heading, rod_tip, tip_ref, phi, fallen, *stamps, f, i, *tables, bounds,
            data.draw(times), relative, disturbance, 1_000_000, excursion, threshold,
            np.zeros(2))
    clock = data.draw(clocks)
    same_paths(scenario.scenario_step, t, clock, *args)
    same_paths(scenario.scenario_step_pose, t, clock, args[0], [0.0, 0.0, heading], *args[2:])


# ---- the blocks in a graph: compiled = interpreted ----------------------------------------------
GRAPH = """\
blockflow: 1
domains:
  control: {{period: 1ms, default: true}}
run: {{duration: 0.6s, clock: sim}}
blocks:
  duty_a: {{type: constant, params: {{value: [0.5, 0.6, 0.7, 0.55, 0.5, 0.45]}}}}
  duty_b: {{type: constant, params: {{value: [0.4, 0.3, 0.5, 0.5, 0.6, 0.45]}}}}
  off: {{type: constant, params: {{value: 0.0}}}}
  ref: {{type: constant, params: {{value: [0.01, -0.02]}}}}
  plant:
    type: robot_plant
    params:
      initial_steering: [0.3, 2.0, -1.0]
      slip: [{{wheel: 0, start: 0.1, end: 0.25, ratio: 0.2}}, {{wheel: 1, start: 0.2, end: 0.4}}]
      slip_damping: 30.0
      counter_bits: 12
      substeps: 2
    inputs: {{duty_a: duty_a.y, duty_b: duty_b.y}}
  unpowered:
    type: robot_plant
    inputs: {{duty_a: duty_a.y, duty_b: duty_b.y, power: off.y}}
  rod:
    type: pendulum_plant
    params: {{placed_at: 0.05s, removed_at: 0.5s, fall_limit: 0.3,
              disturbance: {{start: 0.1s, duration: 0.05s, angle: [0.05, -0.02], mode: state}}}}
    inputs: {{accel: plant.accel}}
  measured:
    type: pendulum_plant
    params: {{phi0: [0.01, 0.0], disturbance: {{start: 0.1s, duration: 0.05s}}, substeps: 3}}
    inputs: {{accel: plant.accel}}
  board:
    type: hall_sensor_sim
    inputs: {{phi: measured.phi_sensed, present: measured.present}}
  clearance:
    type: world_clearance
    params: {{world: "{world}"}}
    inputs: {{pose: plant.pose}}
  scenario:
    type: scenario
    params: {{start: 0.05s, phases: {{a: 0s, b: 0.3s}}, hold: 0.05s, excursion: 0.01,
              disturbance: {{start: 0.1s, duration: 0.05s}}}}
    inputs: {{tip_ref: ref.y, pose: plant.pose, rod_tip: rod.tip, phi: rod.phi,
              fallen: rod.fallen, heading: plant.pose}}
  scalar_heading:
    type: scenario
    inputs: {{tip_ref: ref.y, pose: plant.pose, rod_tip: measured.tip, phi: measured.phi}}
"""
BLOCKS = ("plant", "unpowered", "rod", "measured", "board", "clearance", "scenario",
          "scalar_heading")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    directory = tmp_path_factory.mktemp("plants")
    world = directory / "world.yaml"
    world.write_text("segments:\n  - [[0.5, -1.0], [0.5, 1.0]]\n  - [[-1.0, 0.3], [1.0, 0.3]]\n")
    path = directory / "plants.yaml"
    path.write_text(GRAPH.format(world=world))
    out = {}
    for compile in (False, True):
        graph = build_file(str(path))
        executor = Executor(graph, compile=compile)
        names = [s.name for name in BLOCKS for s in graph.blocks[name].output_signals]
        for name in names:
            executor.record(name)
        result = executor.run(0.6, "sim")
        assert result.error is None, result.error
        out[compile] = (executor, result, names, graph)
    return out


def test_the_report_lists_every_block_as_compiled(runs):
    executor = runs[True][0]
    compiled = executor.compiled["control"]
    assert set(BLOCKS) <= set(compiled.compiled), compiled.report()


def test_compiled_and_interpreted_record_the_same(runs):
    (_, plain, names, _), (_, compiled, _, _) = runs[False], runs[True]
    for name in names:
        t0, v0 = plain.signal(name)
        t1, v1 = compiled.signal(name)
        np.testing.assert_array_equal(t0, t1, err_msg=name)
        assert v0.tobytes() == v1.tobytes(), name          # bit for bit, nan and -0.0 too


def test_the_runs_did_what_the_graph_asks(runs):
    """Not a trivial run: the plant drove, slipped and stayed finite, the rod (state
    disturbance) fell, the measured one stood, the clearance computed, the scenario scored."""
    _, result, _, graph = runs[False]
    _, pose = result.signal("plant.pose")
    assert np.isfinite(pose).all() and np.abs(pose[-1, :2]).max() > 1e-3
    assert np.abs(result.signal("unpowered.pose")[1]).max() == 0.0
    _, fallen = result.signal("rod.fallen")
    assert fallen[-1] == 1.0 and fallen[0] == 0.0
    _, present = result.signal("rod.present")
    assert present[0] == 0.0 and present[100] == 1.0 and present[-1] == 0.0
    assert graph.blocks["clearance"].exact > 0 and graph.blocks["clearance"].at is not None
    assert graph.blocks["scenario"].metrics()["rod"] == scenario.FELL


def test_the_figures_are_the_same(runs):
    (_, _, _, plain), (_, _, _, compiled) = runs[False], runs[True]
    for name in BLOCKS:
        a, b = plain.blocks[name].summary(), compiled.blocks[name].summary()
        assert repr(a) == repr(b), name
    for name in ("plant", "unpowered"):
        np.testing.assert_array_equal(plain.blocks[name].state, compiled.blocks[name].state)
