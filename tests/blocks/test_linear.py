"""transfer_function, discrete_transfer_function, state_space, highpass, second-order lowpass.

Each block's response to a step, an impulse and a random input equals `scipy.signal.dlsim`
on the same discretised system to 1e-12 (|a − b| <= 1e-12 · max(1, |b|)), for zoh and tustin,
SISO and a 2 × 2 MIMO state space; the filters against their analytic gains; bad params
refused; the kernel compiled (numba) against its Python path.
scipy.signal (~2 s to import) is imported in the tests that use it: every xdist worker
imports every test file to collect it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockflow.block import make
from blockflow.blocks.core.linear import discrete_ss, discrete_tf, lti_step
from blockflow.compiler.jit import COMPILED

DT = 0.01
N = 60
TOL = 1e-12
RNG = np.random.default_rng(7)
INPUTS = {"step": np.ones(N), "impulse": np.r_[1.0, np.zeros(N - 1)],
          "random": RNG.normal(size=N)}


def close(actual, expected):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    assert actual.shape == expected.shape
    assert np.all(np.abs(actual - expected) <= TOL * np.maximum(1.0, np.abs(expected))), \
        np.max(np.abs(actual - expected))


def respond(block, inputs, u):
    """The block's outputs for the input sequence u (rows: ticks)."""
    out = []
    for k, value in enumerate(u):
        inputs["u"].value = value if np.ndim(value) == 0 else np.asarray(value, float)
        block.step(k)
        out.append(np.copy(block.y.value))
    return np.array(out)


# ---- SISO transfer functions ----------------------------------------------------------

MOTOR = ([0.01], [0.005, 0.06, 0.1001, 0.0])      # K / (s ((J s + b)(L s + R) + K²))
SECOND = ([2.0, 1.0], [1.0, 3.0, 2.0])             # (2 s + 1) / (s² + 3 s + 2)


@pytest.mark.parametrize("method", ["zoh", "tustin"])
@pytest.mark.parametrize("system", [MOTOR, SECOND], ids=["motor", "second"])
@pytest.mark.parametrize("kind", sorted(INPUTS))
def test_transfer_function_equals_dlsim(method, system, kind):
    from scipy import signal
    num, den = system
    block, inputs = make("transfer_function", {"num": num, "den": den, "method": method}, dt=DT)
    u = INPUTS[kind]
    ad, bd, cd, dd, _ = signal.cont2discrete(signal.tf2ss(num, den), DT,
                                             method="bilinear" if method == "tustin" else "zoh")
    _, expected, _ = signal.dlsim((ad, bd, cd, dd, DT), u)
    close(respond(block, inputs, u), expected[:, 0])


def test_transfer_function_is_the_continuous_system_sampled():
    """zoh is exact for a piecewise-constant input: the step response of 1/(s + 1) at the
    samples is 1 − exp(−k dt) (one tick late: y_k reads the state before u_k acts)."""
    block, inputs = make("transfer_function", {"num": [1], "den": [1, 1]}, dt=DT)
    y = respond(block, inputs, np.ones(N))
    k = np.arange(N)
    close(y, 1.0 - np.exp(-k * DT))


def test_tustin_prewarp_is_exact_at_its_frequency():
    """|G(e^{jωdt})| of tustin prewarped at f equals |G(jω)| at f: 1/(s+1) at 20 Hz, dt 10 ms."""
    from scipy import signal
    f = 20.0
    a, b, c, d = discrete_tf([1.0], [1.0, 1.0], DT, "tustin", f)
    num, den = signal.ss2tf(a, b, c, d)
    _, h = signal.freqz(num[0], den, worN=[2 * math.pi * f * DT])
    assert abs(abs(h[0]) - 1.0 / abs(1j * 2 * math.pi * f + 1.0)) < 1e-12


@pytest.mark.parametrize("kind", sorted(INPUTS))
def test_discrete_transfer_function_equals_dlsim(kind):
    from scipy import signal
    num, den = [0.5, 0.2], [1.0, -1.2, 0.35]
    block, inputs = make("discrete_transfer_function", {"num": num, "den": den})
    _, expected = signal.dlsim((num, den, 1.0), INPUTS[kind])
    close(respond(block, inputs, INPUTS[kind]), expected[:, 0])


def test_discrete_transfer_function_by_hand():
    """1 / (z − 0.5): y_k = 0.5 y_{k−1} + u_{k−1}."""
    block, inputs = make("discrete_transfer_function", {"num": [1], "den": [1, -0.5]})
    assert respond(block, inputs, [1.0, 0.0, 0.0, 2.0, 0.0]).tolist() == \
        [0.0, 1.0, 0.5, 0.25, 2.125]


def test_transfer_function_on_a_vector_filters_each_element():
    block, inputs = make("transfer_function", {"num": [1], "den": [1, 1]}, dt=DT, u=[0, 0, 0])
    u = RNG.normal(size=(N, 3))
    y = respond(block, inputs, u)
    for i in range(3):
        single, single_in = make("transfer_function", {"num": [1], "den": [1, 1]}, dt=DT)
        assert y[:, i].tolist() == respond(single, single_in, u[:, i]).tolist()
    block.reset()
    assert np.all(block.state == 0.0)


# ---- MIMO state space -----------------------------------------------------------------

A = [[0.0, 1.0], [-2.0, -0.5]]
B = [[0.0, 1.0], [1.0, 0.5]]
C = [[1.0, 0.0], [0.3, 1.0]]
D = [[0.0, 0.1], [0.2, 0.0]]
MIMO_INPUTS = {"step": np.ones((N, 2)), "impulse": np.r_[[[1.0, -1.0]], np.zeros((N - 1, 2))],
               "random": RNG.normal(size=(N, 2))}


@pytest.mark.parametrize("method", ["zoh", "tustin"])
@pytest.mark.parametrize("kind", sorted(MIMO_INPUTS))
def test_state_space_mimo_equals_dlsim(method, kind):
    from scipy import signal
    x0 = [0.5, -0.25]
    block, inputs = make("state_space", {"A": A, "B": B, "C": C, "D": D, "method": method,
                                         "x0": x0}, dt=DT)
    assert block.u.shape == (2,) and block.y.shape == (2,)
    system = discrete_ss(np.array(A), np.array(B), np.array(C), np.array(D), DT, method)
    _, expected, _ = signal.dlsim((*system, DT), MIMO_INPUTS[kind], x0=x0)
    close(respond(block, inputs, MIMO_INPUTS[kind]), expected)


@pytest.mark.parametrize("kind", sorted(MIMO_INPUTS))
def test_discrete_state_space_equals_dlsim(kind):
    from scipy import signal
    a = [[0.9, 0.1], [-0.2, 0.7]]
    block, inputs = make("state_space", {"A": a, "B": B, "C": C, "D": D, "discrete": True})
    _, expected, _ = signal.dlsim((np.array(a), np.array(B), np.array(C), np.array(D), 1.0),
                                  MIMO_INPUTS[kind])
    close(respond(block, inputs, MIMO_INPUTS[kind]), expected)
    block.reset()
    assert block.state.tolist() == [0.0, 0.0]


def test_state_space_scalar_ports_and_initial_state():
    """x_{k+1} = 0.5 x_k + u_k, y = 2 x_k, x_0 = 4: 8, 4+2=6 …"""
    block, inputs = make("state_space", {"A": [[0.5]], "B": [[1]], "C": [[2]], "discrete": True,
                                         "x0": [4.0]})
    assert block.u.shape == () and block.y.shape == ()
    assert respond(block, inputs, [1.0, 0.0, 0.0]).tolist() == [8.0, 6.0, 3.0]


# ---- filters by corner frequency --------------------------------------------------------

def gain_at(block, inputs, f, dt):
    """The steady-state amplitude of the block's response to a unit sine of f Hz."""
    k = np.arange(4000)
    y = respond(block, inputs, np.sin(2 * math.pi * f * k * dt))
    return np.max(np.abs(y[-1000:]))


@pytest.mark.parametrize("kind, order, expected", [
    ("highpass", 1, math.sqrt(0.5)), ("highpass", 2, 1 / (2 * 0.5)),
    ("lowpass", 2, 1 / (2 * 0.5))])
def test_filter_gain_at_the_corner_is_the_analogue_one(kind, order, expected):
    """Tustin prewarped at the corner: |H| at f_c is the prototype's, 1/√2 or 1/(2ζ)."""
    params = {"cutoff": 5.0, "order": order}
    if order == 2:
        params["damping"] = 0.5
    block, inputs = make(kind, params, dt=0.001)
    # the sine's sampled peaks fall within 1e-4 of its amplitude at 200 samples a period
    assert abs(gain_at(block, inputs, 5.0, 0.001) - expected) < 2e-4


def test_highpass_blocks_a_constant_and_lowpass_2_passes_it():
    high, high_in = make("highpass", {"cutoff": 2.0, "order": 2}, dt=0.001)
    low, low_in = make("lowpass", {"cutoff": 2.0, "order": 2, "initial": 3.0}, dt=0.001)
    assert abs(respond(high, high_in, np.full(5000, 3.0))[-1]) < 1e-9
    # settled at initial: a constant input equal to it gives it back at once
    close(respond(low, low_in, np.full(5, 3.0)), np.full(5, 3.0))
    close(respond(low, low_in, np.full(5000, 1.0))[-1], 1.0)


def test_first_order_lowpass_is_unchanged():
    block, inputs = make("lowpass", {"alpha": 0.25})
    assert respond(block, inputs, [1.0, 1.0, 1.0]).tolist() == [0.25, 0.4375, 0.578125]


@pytest.mark.parametrize("type_name, params, message", [
    ("transfer_function", {"num": [1, 0, 0], "den": [1, 1]}, "not proper"),
    ("transfer_function", {"num": [0, 0], "den": [1, 1]}, "non-zero coefficient"),
    ("transfer_function", {"num": [1], "den": [1, 1], "method": "zoh", "prewarp": 3},
     "prewarp applies to tustin"),
    ("transfer_function", {"num": [1], "den": [1, 1], "method": "rk4"}, "zoh"),
    ("state_space", {"A": [[1, 0]], "B": [[1]], "C": [[1]]}, "A must be square"),
    ("state_space", {"A": [[1]], "B": [[1], [2]], "C": [[1]]}, "B must have n = 1 rows"),
    ("state_space", {"A": [[1]], "B": [[1]], "C": [[1]], "D": [[1, 2]]}, "D must be p × m"),
    ("state_space", {"A": [[1]], "B": [[1]], "C": [[1]], "x0": [1, 2]}, "x0 has 2 values"),
    ("state_space", {"A": [[1]], "B": [[1]], "C": [[1]], "discrete": True, "method": "tustin"},
     "not discretised"),
    ("highpass", {"cutoff": 5, "damping": 0.0, "order": 2}, "greater than 0"),
    ("highpass", {"cutoff": 5, "damping": 0.5}, "order 2 only"),
    ("lowpass", {"alpha": 0.5, "order": 2}, "not alpha"),
    ("lowpass", {"cutoff": 5, "damping": -1, "order": 2}, "greater than 0"),
])
def test_bad_params_are_refused(type_name, params, message):
    with pytest.raises(ValidationError, match=message):
        make(type_name, params)


def test_a_corner_above_nyquist_is_refused_at_build():
    with pytest.raises(ValueError, match="Nyquist"):
        make("highpass", {"cutoff": 600.0}, dt=0.001)


def test_the_kernel_compiled_equals_its_python_path():
    if not COMPILED:
        pytest.skip("numba not installed or BLOCKFLOW_NO_NUMBA=1")
    compiled = lti_step.compiled
    rng = np.random.default_rng(3)
    for n, m, p in [(1, 1, 1), (3, 1, 1), (2, 2, 2), (4, 3, 2)]:
        a, b, c, d = (rng.normal(size=s) for s in (n * n, n * m, p * n, p * m))
        x, u = rng.normal(size=n), rng.normal(size=m)
        x_py, y_py = x.tolist(), [0.0] * p
        lti_step(a.tolist(), b.tolist(), c.tolist(), d.tolist(), x_py, u.tolist(), y_py)
        y = np.zeros(p)
        compiled(a, b, c, d, x, u, y)
        assert y.tolist() == y_py and x.tolist() == x_py
