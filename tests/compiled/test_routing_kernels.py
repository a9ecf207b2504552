"""mux, demux, switch: their kernels' Python path = compiled path on any floats, and each
block in a graph run compiled as interpreted (values and stamps)."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from blockflow.blocks.core.routing import choose, demux_1, demux_2, demux_3, demux_parts, \
    mux_1, mux_2, mux_3, mux_parts, switch, switch_by_input

from .kernel_check import FLOATS, STAMPS, examples, same_paths, vectors
from .two_runs import assert_compiled, needs_numba, two_runs



def ends(parts):
    at = [0]
    for size in parts:
        at.append(at[-1] + size)
    return at


@examples
@given(st.integers(0, 3), st.lists(st.integers(2, 3), max_size=4), st.data())
def test_mux(scalars, vector_sizes, data):
    kernel = {0: mux_parts, 1: mux_1, 2: mux_2, 3: mux_3}[scalars]
    if scalars == 0 and not vector_sizes:
        vector_sizes = [2]
    at, starts = places(data, scalars, vector_sizes)
    values = [data.draw(FLOATS) for _ in range(scalars)]
    inputs = values + [np.array(data.draw(vectors(size))) for size in vector_sizes]
    y = np.zeros(scalars + sum(vector_sizes))
    if scalars:
        same_paths(kernel, y, at, starts, *inputs)
    else:
        same_paths(kernel, y, starts, *inputs)


def places(data, scalars, vector_sizes):
    """(the scalars' indices, the vectors' starts) in a drawn layout ([0]: none)."""
    order = data.draw(st.permutations(range(scalars + len(vector_sizes))))
    parts = [1] * scalars + vector_sizes
    begins = ends([parts[i] for i in order])
    at_of = {i: begins[k] for k, i in enumerate(order)}
    return ([at_of[i] for i in range(scalars)] or [0],
            [at_of[i] for i in range(scalars, len(parts))] or [0])


@examples
@given(st.integers(0, 3), st.lists(st.integers(2, 3), max_size=4), st.data())
def test_demux(scalars, vector_sizes, data):
    kernel = {0: demux_parts, 1: demux_1, 2: demux_2, 3: demux_3}[scalars]
    if scalars == 0 and not vector_sizes:
        vector_sizes = [2]
    n = scalars + sum(vector_sizes)
    u = np.array(data.draw(vectors(n)))
    at, starts = places(data, scalars, vector_sizes)
    outputs = [np.zeros(size) for size in vector_sizes]
    if scalars:
        same_paths(kernel, u, at, starts, *outputs)
    else:
        same_paths(kernel, u, starts, *outputs)


def inputs_of(data, n, element):
    values = [data.draw(element) for _ in range(n)]
    return [x for value in values for x in (value, data.draw(STAMPS))]


@examples
@given(st.integers(1, 6), st.data())
def test_switch(n, data):
    current = [data.draw(st.integers(0, n - 1))]
    same_paths(switch, current, *inputs_of(data, n, FLOATS))


@examples
@given(st.integers(1, 6), st.data())
def test_switch_on_vectors(n, data):
    current = [data.draw(st.integers(0, n - 1))]
    arrays = st.lists(FLOATS, min_size=3, max_size=3).map(np.array)
    same_paths(switch, current, *inputs_of(data, n, arrays))


@examples
@given(st.integers(1, 6), FLOATS, STAMPS, st.data())
def test_switch_by_input(n, index, index_stamp, data):
    current = [data.draw(st.integers(0, n - 1))]
    same_paths(switch_by_input, current, float(n - 1), index, index_stamp,
               *inputs_of(data, n, FLOATS))


@examples
@given(st.integers(1, 6), FLOATS, STAMPS, st.data())
def test_switch_by_input_on_vectors(n, index, index_stamp, data):
    current = [data.draw(st.integers(0, n - 1))]
    arrays = st.lists(FLOATS, min_size=2, max_size=2).map(np.array)
    same_paths(switch_by_input, current, float(n - 1), index, index_stamp,
               *inputs_of(data, n, arrays))


@examples
@given(st.integers(0, 5), FLOATS)
def test_choose(last, index):
    current = [0]
    same_paths(choose, current, float(last), index)


GRAPH = """\
wave: {type: sine, params: {amplitude: 2.0, frequency: 7.0}}
other: {type: sine, params: {amplitude: 1.0, frequency: 3.0, offset: 0.5}}
pair: {type: constant, params: {value: [5, 6]}}
stack: {type: mux, params: {sizes: [1, 2, 1]}, inputs: {u0: wave.y, u1: pair.y, u2: other.y}}
split: {type: demux, params: {sizes: [2, 1, 1]}, inputs: {u: stack.y}}
halves: {type: demux, params: {sizes: [2, 2]}, inputs: {u: stack.y}}
scalars: {type: demux, params: {sizes: [1, 1, 1, 1]}, inputs: {u: stack.y}}
many: {type: mux, params: {sizes: [1, 1, 1, 1, 2]},
       inputs: {u0: scalars.y3, u1: scalars.y2, u2: scalars.y1, u3: wave.y, u4: split.y0}}
pick: {type: switch, params: {n: 3, selected: 1}, inputs: {u0: wave.y, u1: other.y, u2: wave.y}}
pick_vector: {type: switch, params: {n: 2}, inputs: {u0: halves.y0, u1: halves.y1}}
by_wave: {type: switch, params: {n: 2, by_input: true},
          inputs: {u0: wave.y, u1: other.y, index: wave.y}}
by_wave_vector: {type: switch, params: {n: 2, by_input: true},
                 inputs: {u0: split.y0, u1: halves.y1, index: other.y}}
"""


def select(name, index):
    def action(graph):
        graph.blocks[name].select(index)
    return action


@needs_numba
def test_the_blocks_run_compiled_as_interpreted(tmp_path):
    # the select action between ticks, as a safety entry action would call it (the compiled
    # domain shares the block's `_current` memory: no sync needed)
    actions = {50_000_000: select("pick", 2), 120_000_000: select("pick_vector", 1)}
    runs = two_runs(tmp_path, GRAPH, actions=actions)
    (_, picked), (_, wave), (_, other) = (runs.interpreted.signal(n)
                                          for n in ("pick.y", "wave.y", "other.y"))
    assert picked[40] == other[40] and picked[60] == wave[60]
    assert_compiled(runs, "stack", "split", "halves", "pick", "pick_vector", "by_wave",
                    "by_wave_vector")
    assert not {"scalars", "many"} & runs.compiled     # 4 scalars: more than one kernel call takes
