"""The kinematics kernels (caster maths and the blocks' ticks): Python path = compiled path.

Every kernel of blockflow/blocks/omnimobot/caster.py and kinematics.py on any floats (nan,
±inf, -0.0, subnormals, and plain values of the robot's size, where the branches of the
slip checks and motion states are taken), bit for bit: numba without fastmath keeps each
operation and its order. The per-caster helpers get their pairs as tuples in Python and as
(3, 2) arrays compiled (the blocks' kernels pass them tuples of pairs: covered by the block
kernels' tests). Then each block in a small graph, run interpreted and compiled.
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.omnimobot import caster as km
from blockflow.blocks.omnimobot import kinematics as kin
from blockflow.blocks.omnimobot import robot

from .kernel_check import FLOATS, STAMPS, examples, finite, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

REAL = st.one_of(FLOATS, finite(-3.0, 3.0))
"""Any float, or one of the robot's size (where the slip and state branches are taken)."""
PAIR = st.tuples(REAL, REAL)
PAIRS = st.tuples(PAIR, PAIR, PAIR)
AXES = st.one_of(st.just(robot.AXIS_POSITIONS), PAIRS)
POSITIVE = st.one_of(FLOATS, finite(1e-3, 1.0))
zeros = [0.0, 0.0, 0.0]


def links(axes):
    return km.motion_links(axes)


# ---- caster.py ------------------------------------------------------------------------------

@examples
@given(REAL, REAL, REAL, REAL)
def test_frames(vx, vy, w, phi):
    same_paths(km.local_to_global, vx, vy, w, phi)
    same_paths(km.global_to_local, vx, vy, w, phi)


@examples
@given(REAL, REAL, REAL, vectors(3, REAL), AXES, POSITIVE, POSITIVE, st.booleans())
def test_inverse_jacobi(vx, vy, w, phi_lr, axes, radius, eccentricity, exact):
    same_paths(km.inverse_jacobi, vx, vy, w, phi_lr, axes, radius, eccentricity, exact,
               [0.0] * 6)


@examples
@given(vectors(3, REAL), vectors(6, REAL), POSITIVE, POSITIVE, AXES)
def test_wheel_velocities_and_points(phi_lr, qd, radius, eccentricity, axes):
    directions = same_paths(km.wheel_directions, phi_lr)
    u = same_paths(km.wheel_velocities, qd, directions, radius, eccentricity)
    same_paths(km.contact_points, directions, axes, eccentricity)
    same_paths(km.fastest, u)
    same_paths(km.centroid, u)


@examples
@given(PAIRS, PAIRS)
def test_pair_fits(u, q):
    same_paths(km.pole_rotation, u[0], u[1], q[0], q[1])
    same_paths(km.pair_twist, u[0], u[2], q[0], q[2])
    same_paths(km.fit_twist, u, q)
    same_paths(km.link_projection, u, q, 1, 2)


@examples
@given(st.booleans(), st.booleans(), st.booleans(), PAIRS, PAIRS)
def test_slip_flags_and_twist_without(bad12, bad13, bad23, u, q):
    slip = same_paths(km.slipped_from_links, bad12, bad13, bad23)
    same_paths(km.twist_without, slip, u, q)


@examples
@given(REAL, REAL, REAL, REAL, REAL, REAL)
def test_rebuilt_velocity(n1x, n1y, s1, n2x, n2y, s2):
    same_paths(km.rebuilt_velocity, n1x, n1y, s1, n2x, n2y, s2)


@examples
@given(PAIRS, PAIRS, POSITIVE)
def test_direct_methods(u, q, tolerance):
    same_paths(km.thesis_twist, u, q, tolerance)
    same_paths(km.lstsq_twist, u, q, tolerance)
    same_paths(km.mean_twist, u, q)


@examples
@given(REAL, REAL, REAL, AXES, POSITIVE)
def test_motion_state(vx, vy, w, axes, zero_tolerance):
    frames, radius = links(axes)
    same_paths(km.motion_state, vx, vy, w, frames, radius, zero_tolerance)


@examples
@given(REAL, REAL, REAL, REAL, REAL, REAL, st.one_of(FLOATS, finite(0.0, 0.1)))
def test_pose_increment(x, y, phi, vx, vy, w, dt):
    same_paths(km.pose_increment, x, y, phi, vx, vy, w, dt)


# ---- the blocks' ticks ----------------------------------------------------------------------

@examples
@given(st.booleans(), st.booleans(), AXES, POSITIVE, POSITIVE, vectors(3, REAL),
       vectors(3, REAL), REAL, STAMPS, STAMPS, STAMPS)
def test_inverse_jacobi_tick(frame_global, exact, axes, radius, eccentricity, twist, phi_lr,
                             phi_gl, s1, s2, s3):
    same_paths(kin.inverse_jacobi, frame_global, exact, axes, radius, eccentricity, twist,
               phi_lr, phi_gl, s1, s2, s3, [0.0] * 6)


@examples
@given(st.sampled_from([kin.THESIS, kin.LSTSQ, kin.MEAN]), st.booleans(), AXES, POSITIVE,
       POSITIVE, POSITIVE, POSITIVE, POSITIVE, vectors(6, REAL), vectors(3, REAL))
def test_direct_jacobi_tick(method, exact, axes, radius, eccentricity, tolerance, relative,
                            zero_tolerance, qd, phi_lr):
    frames, axis_radius = links(axes)
    fn = kin.direct_jacobi_exact if exact else kin.direct_jacobi
    same_paths(fn, method, axes, radius, eccentricity, tolerance, relative, frames,
               axis_radius, zero_tolerance, qd, phi_lr, list(zeros), list(zeros))


@examples
@given(vectors(3, REAL), REAL)
def test_local_global_ticks(twist, phi):
    same_paths(kin.local_to_global, twist, phi, list(zeros))
    same_paths(kin.global_to_local, twist, phi, list(zeros))


@examples
@given(st.booleans(), vectors(3, REAL), STAMPS, st.integers(0, 1), vectors(3, REAL), STAMPS)
def test_odometry_tick(wrap, pose, last, started, twist, stamp):
    """Also a stamp before the last one: both paths raise ValueError."""
    same_paths(kin.odometry, wrap, pose, [last, started], twist, stamp, list(zeros),
               list(zeros))


# ---- the blocks in a graph ------------------------------------------------------------------

SOURCES = """
twist: {type: noise, params: {seed: 1, std: 0.5, shape: 3}}
angles: {type: noise, params: {seed: 2, std: 2.0, shape: 3}}
heading: {type: noise, params: {seed: 3, std: 3.0}}
rates: {type: noise, params: {seed: 4, std: 4.0, shape: 6}}
"""


@needs_numba
@pytest.mark.parametrize("frame", ["local", "global"])
@pytest.mark.parametrize("form", ["thesis", "exact"])
def test_inverse_jacobi_graph(tmp_path, frame, form):
    runs = two_runs(tmp_path, SOURCES + f"""
block: {{type: inverse_jacobi, params: {{frame: {frame}, steer_form: {form}}},
        inputs: {{twist: twist.y, phi_lr: angles.y, phi_gl: heading.y}}}}
""", record=["block.qd"])
    assert_compiled(runs, "block")


@needs_numba
@pytest.mark.parametrize("method, form", [("thesis", "thesis"), ("thesis", "exact"),
                                          ("lstsq", "thesis"), ("lstsq", "exact"),
                                          ("mean", "thesis")])
def test_direct_jacobi_graph(tmp_path, method, form):
    runs = two_runs(tmp_path, SOURCES + f"""
block: {{type: direct_jacobi, params: {{method: {method}, steer_form: {form}}},
        inputs: {{qd: rates.y, phi_lr: angles.y}}}}
""", record=["block.twist", "block.slip", "block.state"])
    assert_compiled(runs, "block")
    if method != "mean":                 # noise slips: the slip branches were taken
        assert runs.interpreted.signal("block.slip")[1].any()


@needs_numba
def test_frames_graph(tmp_path):
    runs = two_runs(tmp_path, SOURCES + """
to_g: {type: local_to_global, inputs: {twist: twist.y, phi_gl: heading.y}}
to_l: {type: global_to_local, inputs: {twist: to_g.out, phi_gl: heading.y}}
""", record=["to_g.out", "to_l.out"])
    assert_compiled(runs, "to_g", "to_l")


@needs_numba
@pytest.mark.parametrize("wrap", [False, True])
def test_odometry_graph(tmp_path, wrap):
    runs = two_runs(tmp_path, SOURCES + f"""
block: {{type: odometry, params: {{wrap: {str(wrap).lower()}, initial_pose: [1.0, -2.0, 3.0]}},
        inputs: {{twist: twist.y}}}}
""", record=["block.pose", "block.phi_gl", "block.twist_g"], seconds=1.0)
    assert_compiled(runs, "block")
    assert runs.interpreted.signal("block.pose")[1][-1].tolist() != [1.0, -2.0, 3.0]


@needs_numba
def test_odometry_actions_during_a_compiled_run(tmp_path):
    """set_pose and reset change the pose and the clock in place: the compiled run sees them."""
    ms = 1_000_000
    runs = two_runs(tmp_path, SOURCES + """
block: {type: odometry, inputs: {twist: twist.y}}
""", record=["block.pose", "block.phi_gl"], seconds=0.5,
        actions={200 * ms: lambda g: g.blocks["block"].set_pose(0.5, 0.25, None),
                 400 * ms: lambda g: g.blocks["block"].reset()})
    assert_compiled(runs, "block")
    _, pose = runs.interpreted.signal("block.pose")
    assert pose[401].tolist() == [0.0, 0.0, 0.0] != pose[400].tolist()   # after the tick at 400 ms
    assert pose[201, :2].tolist() == pytest.approx([0.5, 0.25], abs=0.01)    # 1 ms after
