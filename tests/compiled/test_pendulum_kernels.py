"""pendulum_control's kernels (blockflow/blocks/omnimobot/pendulum.py): each stage and the
whole tick, Python path = compiled path on any floats (an infinite angle included: nan on
both), and the block in a small graph records the same compiled as interpreted."""

from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.omnimobot.pendulum import (K_FIELDS, S_SIZE, angular_acceleration,
                                                 axis_cascade, base_acceleration,
                                                 desired_angle, low_passed_difference, pd,
                                                 pendulum_step, tip_position)

from .kernel_check import FLOATS, STAMPS, examples, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

pytestmark = needs_numba
"""Without numba `fn.compiled` is `fn` on numpy arrays (x / 0.0: nan, no exception): nothing
to compare."""

FLAG = st.sampled_from([0.0, 1.0])
WINDOWED = K_FIELDS.index("windowed")


def constants():
    """K_FIELDS: any floats, `windowed` 0.0 or 1.0."""
    return st.tuples(vectors(len(K_FIELDS)), FLAG).map(
        lambda kw: kw[0][:WINDOWED] + [kw[1]] + kw[0][WINDOWED + 1:])


def state():
    """One axis's S_FIELDS: any floats, `started` 0.0 or 1.0."""
    return st.tuples(FLAG, vectors(S_SIZE - 1)).map(lambda s: [s[0]] + s[1])


@examples
@given(FLOATS, FLOATS, FLOATS, FLOATS, FLOATS, FLOATS, FLOATS)
def test_angular_acceleration(phi, phi_d, a_base, d, r2, f_b, g):
    same_paths(angular_acceleration, phi, phi_d, a_base, d, r2, f_b, g)


@examples
@given(FLOATS, FLOATS, FLOATS, FLOATS, FLOATS, FLOATS, FLOATS)
def test_base_acceleration(phi, phi_dd, phi_d, d, r2, f_b, g):
    same_paths(base_acceleration, phi, phi_dd, phi_d, d, r2, f_b, g)


@examples
@given(FLOATS, FLOATS)
def test_desired_angle(tip_acceleration, g):
    same_paths(desired_angle, tip_acceleration, g)


@examples
@given(FLOATS, FLOATS, FLOATS)
def test_tip_position(base, phi, l):
    same_paths(tip_position, base, phi, l)


@examples
@given(FLOATS, FLOATS, FLOATS, st.booleans(), FLOATS, FLOATS)
def test_low_passed_difference(derivative, error, previous, started, alpha, dt):
    same_paths(low_passed_difference, derivative, error, previous, started, alpha, dt)


@examples
@given(FLOATS, FLOATS, FLOATS, FLOATS)
def test_pd(kp, kd, error, derivative):
    same_paths(pd, kp, kd, error, derivative)


@examples
@given(constants(), state(), FLOATS, FLOATS, FLOATS, FLOATS)
def test_axis_cascade(k, s, base, phi, tip_ref, measured_v):
    same_paths(axis_cascade, k, s, base, phi, tip_ref, measured_v)


@examples
@given(constants(), st.lists(state(), min_size=2, max_size=2), st.sampled_from([2, 3]), vectors(3), vectors(2), vectors(2),
       FLOATS, vectors(2), FLOATS, st.lists(STAMPS, min_size=6, max_size=6))
def test_pendulum_step(k, s, pose, base_pos, phi, tip_ref, w, base_vel, enable, stamps):
    same_paths(pendulum_step, k, s, base_pos[:pose], phi, tip_ref, w, base_vel, enable,
               *stamps, [0.0] * 2, [0.0] * 3, [0.0] * 2, [0.0] * 2, [0.0] * 2)


PENDULUM = """
    blockflow: 1
    domains: {control: {period: 2.5ms}}
    blocks:
      pose: {type: noise, params: {shape: 3, std: 0.01, seed: 6}}
      phi: {type: noise, params: {shape: 2, std: 0.02, seed: 7}}
      tip_ref: {type: noise, params: {shape: 2, std: 0.005, seed: 8}}
      base_vel: {type: noise, params: {shape: 2, std: 0.05, seed: 9}}
      w: {type: sine, params: {amplitude: 0.5, frequency: 1.0}}
      enable: {type: pulse, params: {period: 0.2, duty: 0.7, delay: 0.01}}
      windowed:
        type: pendulum_control
        params: {derivative_tau: 5ms, velocity_window: 0.1, velocity_limit: 0.5}
        inputs: {base_pos: pose.y, phi: phi.y, tip_ref: tip_ref.y, w: w.y,
                 base_vel: base_vel.y, enable: enable.y}
      plain:
        type: pendulum_control
        inputs: {base_pos: pose.y, phi: phi.y, tip_ref: tip_ref.y, enable: enable.y}
      scalar_vel:                # no window: base_vel unread, of any shape
        type: pendulum_control
        inputs: {base_pos: pose.y, phi: phi.y, tip_ref: tip_ref.y, base_vel: w.y}
"""


def test_pendulum_graph_compiled_records_as_interpreted(tmp_path):
    retune = {"windowed.tip.f0": 1.2, "windowed.velocity_window": 0.05, "plain.angle.D": 0.8}
    runs = two_runs(tmp_path, PENDULUM, whole_graph=True, seconds=1.0, tune=retune)
    assert_compiled(runs, "windowed", "plain", "scalar_vel")
