"""The linear systems' kernels: Python path = compiled path (hypothesis, any matrices, states
and inputs), and small graphs of transfer_function, discrete_transfer_function, state_space
and highpass in every port shape run compiled and interpreted with equal outputs."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.core import linear

from .kernel_check import FLOATS, examples, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

SIZES = st.integers(1, 3)


@st.composite
def systems(draw, m=None, p=None, lanes=1):
    """(a, b, c, d, x) flat lists for n states, m inputs, p outputs, x a row per lane."""
    n = draw(SIZES)
    m = draw(SIZES) if m is None else m
    p = draw(SIZES) if p is None else p
    a, b, c, d = (draw(vectors(size)) for size in (n * n, n * m, p * n, p * m))
    x = [draw(vectors(n)) for _ in range(lanes)]
    return a, b, c, d, x, m, p


@examples
@given(systems(), st.data())
def test_lti_step(system, data):
    a, b, c, d, x, m, p = system
    same_paths(linear.lti_step, a, b, c, d, x[0], data.draw(vectors(m)), [0.0] * p)


@examples
@given(systems(m=1, p=1), FLOATS)
def test_lti_siso_and_scalar(system, u):
    a, b, c, d, x, _, _ = system
    same_paths(linear.lti_siso, a, b, c, d, x[0], u)
    same_paths(linear.lti_scalar, a, b, c, d, x, u)
    expected_x = list(x[0])
    y = [0.0]
    linear.lti_step(a, b, c, d, expected_x, [u], y)
    got_x = list(x[0])                      # the SISO kernel is lti_step's maths, bit for bit
    assert linear.lti_siso(a, b, c, d, got_x, u) == y[0] or np.isnan(y[0])
    np.testing.assert_array_equal(got_x, expected_x)


@examples
@given(systems(m=1, p=1, lanes=4), vectors(4))
def test_lti_lanes(system, u):
    a, b, c, d, x, _, _ = system
    same_paths(linear.lti_lanes, a, b, c, d, x, np.array(u).reshape(2, 2), np.zeros((2, 2)))


@examples
@given(systems(), st.data())
def test_lti_vector_kernels(system, data):
    a, b, c, d, x, m, p = system
    u = np.array(data.draw(vectors(m)))
    same_paths(linear.lti_vector, a, b, c, d, x, u, np.zeros(p))
    a1, b1, c1, d1 = a, b, c[:len(x[0])], d[:m]                      # p = 1
    same_paths(linear.lti_to_scalar, a1, b1, c1, d1, x, u, [0.0])
    n = len(x[0])
    u1 = data.draw(FLOATS)                                           # m = 1
    same_paths(linear.lti_from_scalar, a, b[::m][:n], c, d[::m][:p], x, u1, [0.0], np.zeros(p))


@needs_numba
def test_linear_blocks_run_compiled_as_interpreted(tmp_path):
    runs = two_runs(tmp_path, """
        u: {type: sine, params: {frequency: 5.0, amplitude: 2.0}}
        u3: {type: step, params: {time: 0.01, before: [0, 1, 2], after: [1, -1, 0.5]}}
        u2: {type: step, params: {time: 0.02, before: [0, 0], after: [1, -2]}}
        tf: {type: transfer_function, params: {num: [1.0, 2.0], den: [1.0, 3.0, 2.0]},
             inputs: {u: u.y}}
        tf_tustin: {type: transfer_function, params: {num: [10.0], den: [1.0, 10.0],
                    method: tustin, prewarp: 5.0}, inputs: {u: u.y}}
        tf_lanes: {type: transfer_function, params: {num: [1.0], den: [0.1, 1.0]},
                   inputs: {u: u3.y}}
        dtf: {type: discrete_transfer_function, params: {num: [1.0], den: [1.0, -0.5]},
              inputs: {u: u.y}}
        ss_mimo: {type: state_space, params: {A: [[0, 1], [-4, -0.5]], B: [[0, 0], [1, 0.5]],
                  C: [[1, 0], [0, 1], [1, 1]], x0: [0.2, 0.0]}, inputs: {u: u2.y}}
        ss_miso: {type: state_space, params: {A: [[0.9]], B: [[0.1, 0.2]], C: [[1.0]],
                  D: [[0.0, 1.0]], discrete: true}, inputs: {u: u2.y}}
        ss_simo: {type: state_space, params: {A: [[-1.0]], B: [[1.0]], C: [[1.0], [2.0]],
                  method: foh}, inputs: {u: u.y}}
        hp: {type: highpass, params: {order: 2, cutoff: 20.0}, inputs: {u: u.y}}
        hp_lanes: {type: highpass, params: {cutoff: 10.0}, inputs: {u: u3.y}}
        static: {type: transfer_function, params: {num: [2.0], den: [4.0]}, inputs: {u: u.y}}
    """, seconds=0.1, resets=("tf", "tf_lanes", "ss_mimo", "hp"), reset_at=0.05)
    assert_compiled(runs, "tf", "tf_tustin", "tf_lanes", "dtf", "ss_mimo", "ss_miso",
                    "ss_simo", "hp", "hp_lanes", "static")
