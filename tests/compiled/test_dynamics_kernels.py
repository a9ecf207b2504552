"""integrator, unit delay, differentiator, lowpass, PD, rate limiter: their kernels' Python
path = compiled path on any floats and stamps, and each block in a graph run compiled as
interpreted (values and stamps; a reset action between ticks)."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.core.dynamics import delay, delay_array, held, held_array, integrate, \
    integrate_array, lowpass, lowpass_array, pd, pd_array, rate, rate_array, rate_limit, \
    rate_limit_array

from .kernel_check import FLOATS, STAMPS, examples, finite, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs

stamp_state = st.tuples(STAMPS, st.integers(0, 1)).map(list)
ordered = st.tuples(FLOATS, FLOATS).filter(lambda p: not (p[0] > p[1]))


def arrays(n=3, elements=FLOATS):
    return vectors(n, elements).map(np.array)


@examples
@given(FLOATS, stamp_state, STAMPS)
def test_held(x, stamp, t):
    same_paths(held, [x], stamp, t)


@examples
@given(arrays(), stamp_state, STAMPS)
def test_held_array(x, stamp, t):
    same_paths(held_array, x, stamp, t, np.zeros(3))


@examples
@given(FLOATS, stamp_state, FLOATS, ordered, FLOATS, FLOATS, STAMPS, FLOATS, STAMPS)
def test_integrate(x, stamp, initial, limits, dt, u, u_stamp, hold, hold_stamp):
    same_paths(integrate, [x], stamp, initial, *limits, dt, u, u_stamp, hold, hold_stamp)


@examples
@given(arrays(), stamp_state, arrays(), st.lists(ordered, min_size=3, max_size=3),
       finite(0.0, 1.0), st.booleans(), arrays(), STAMPS, FLOATS, STAMPS)
def test_integrate_array(x, stamp, initial, limits, dt, limited, u, u_stamp, hold, hold_stamp):
    lower, upper = [p[0] for p in limits], [p[1] for p in limits]
    with np.errstate(all="ignore"):
        same_paths(integrate_array, x, stamp, initial, lower, upper, np.full(3, dt), limited,
                   np.zeros(3), u, u_stamp, hold, hold_stamp)


@examples
@given(FLOATS, stamp_state, FLOATS, STAMPS)
def test_delay(x, stamp, u, u_stamp):
    same_paths(delay, [x], stamp, u, u_stamp)


@examples
@given(arrays(), stamp_state, arrays(), STAMPS)
def test_delay_array(x, stamp, u, u_stamp):
    same_paths(delay_array, x, stamp, u, u_stamp)


@examples
@given(FLOATS, stamp_state, FLOATS, STAMPS)
def test_rate(last, stamp, x, x_stamp):
    same_paths(rate, [last], stamp, x, x_stamp)


@examples
@given(arrays(), stamp_state, arrays(), STAMPS)
def test_rate_array(last, stamp, x, x_stamp):
    with np.errstate(all="ignore"):
        same_paths(rate_array, last, stamp, x, x_stamp, np.zeros(3))


@examples
@given(FLOATS, FLOATS, FLOATS)
def test_lowpass(alpha, u, y):
    same_paths(lowpass, alpha, u, y)


@examples
@given(arrays(), arrays(), arrays())
def test_lowpass_array(alpha, u, y):
    with np.errstate(all="ignore"):
        same_paths(lowpass_array, alpha, np.zeros(3), u, y)


@examples
@given(FLOATS, FLOATS, st.booleans(), FLOATS, stamp_state, FLOATS, STAMPS, FLOATS, STAMPS)
def test_pd(kp, kd, on_measurement, last, stamp, ref, ref_stamp, actual, actual_stamp):
    same_paths(pd, kp, kd, on_measurement, [last], stamp, ref, ref_stamp, actual,
               actual_stamp)


@examples
@given(arrays(), arrays(), st.booleans(), arrays(), stamp_state, arrays(), STAMPS, arrays(),
       STAMPS)
def test_pd_array(kp, kd, on_measurement, last, stamp, ref, ref_stamp, actual, actual_stamp):
    scratch = [np.zeros(3) for _ in range(3)]
    with np.errstate(all="ignore"):
        same_paths(pd_array, kp, kd, on_measurement, last, stamp, *scratch, ref, ref_stamp,
                   actual, actual_stamp, np.zeros(3))


@examples
@given(ordered, st.integers(0, 1), FLOATS, FLOATS)
def test_rate_limit(limits, started, u, y):
    least, most = limits
    same_paths(rate_limit, most, least, [started], u, y)


@examples
@given(st.lists(ordered, min_size=3, max_size=3), st.integers(0, 1), arrays(), arrays())
def test_rate_limit_array(limits, started, u, y):
    least, most = [p[0] for p in limits], [p[1] for p in limits]
    with np.errstate(all="ignore"):
        same_paths(rate_limit_array, most, least, [started], np.zeros(3), u, y)


GRAPH = """\
wave: {type: sine, params: {amplitude: 2.0, frequency: 7.0}}
other: {type: sine, params: {amplitude: 1.0, frequency: 3.0, offset: 0.5}}
pair: {type: mux, params: {sizes: [1, 1]}, inputs: {u0: wave.y, u1: other.y}}
slow: {type: transition, domain: slow, inputs: {u: wave.y}}
seen: {type: transition, inputs: {u: slow.y}}
seen_pair: {type: transition, inputs: {u: slow_pair.y}}
slow_pair: {type: transition, domain: slow, inputs: {u: pair.y}}
hold: {type: step, params: {time: 0.1, before: 0.0, after: 1.0}}
integral: {type: integrator, params: {initial: 0.2, lower: -0.2, upper: 0.3},
           inputs: {u: wave.y, reset_in: hold.y}}
integral2: {type: integrator, params: {initial: [0.0, 0.1]}, inputs: {u: pair.y}}
limited2: {type: integrator, params: {initial: [0.0, 0.1], lower: -0.01, upper: [0.02, 0.2]},
           inputs: {u: pair.y}}
delayed: {type: unit_delay, params: {initial: 1.0}, inputs: {u: seen.y}}
delayed2: {type: unit_delay, params: {shape: 2}, inputs: {u: pair.y}}
speed: {type: differentiator, inputs: {u: seen.y}}
speed2: {type: differentiator, inputs: {u: seen_pair.y}}
smooth: {type: lowpass, params: {alpha: 0.1, initial: 0.3}, inputs: {u: wave.y}}
smooth2: {type: lowpass, params: {tau: 0.02}, inputs: {u: pair.y}}
control: {type: pd, params: {kp: 2.0, kd: 0.1}, inputs: {ref: wave.y, actual: seen.y}}
control2: {type: pd, params: {f0: 2.0, D: 0.7, derivative: measurement},
           inputs: {ref: pair.y, actual: seen_pair.y}}
gentle: {type: rate_limiter, params: {rising: 5.0, falling: 20.0}, inputs: {u: seen.y}}
gentle2: {type: rate_limiter, params: {rising: [5.0, 1.0], initial: [0.5, 0.0]},
          inputs: {u: pair.y}}
"""

RESET = ("integral", "integral2", "delayed", "speed", "speed2", "smooth2", "control2",
         "gentle", "gentle2")


def reset_all(graph):
    for name in RESET:
        graph.blocks[name].reset()


@needs_numba
def test_the_blocks_run_compiled_as_interpreted(tmp_path):
    # the resets change the blocks' memory between ticks, as a safety entry action does
    # (the executor syncs after those; here the memory is written in place)
    runs = two_runs(tmp_path, GRAPH, actions={70_000_000: reset_all},
                    domains="slow: {period: 7ms}")
    assert_compiled(runs, "integral", "integral2", "limited2", "delayed", "delayed2", "speed",
                    "speed2", "smooth", "smooth2", "control", "control2", "gentle", "gentle2")
    _, speed = runs.interpreted.signal("speed.y")
    assert 0.0 in speed[1:20] and np.count_nonzero(speed) > 10     # held samples: 0
