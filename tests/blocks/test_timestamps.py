"""The timestamp rule for every core block: an output carries the timestamp of the newest
input it was computed from; sources carry the clock time t; blocks that are not feedthrough
(integrator, unit delay) carry the stamp of the inputs their state came from (t before any)."""

from pathlib import Path

import pytest

from blockflow import registry
from blockflow.block import make

MS = 1_000_000
DATA = Path(__file__).resolve().parents[1] / "data"
T = 50 * MS                      # the clock: newer than every input stamp below

# type, params, {input: value}, the inputs the output is computed from (None: a source)
CASES = [
    ("constant", {"value": [1, 2]}, {}, None),
    ("step", {"time": 0.01}, {}, None),
    ("profile", {"times": [0, 1], "values": [[0, 1], [1, 0]]}, {}, None),
    ("gain", {"k": 2}, {"u": 1.0}, ["u"]),
    ("gain", {"k": [[1, 0], [0, 1]]}, {"u": [1, 2]}, ["u"]),
    ("sum", {"signs": "+-+"}, {"u0": 1, "u1": 2, "u2": 3}, ["u0", "u1", "u2"]),
    ("sum", {"signs": "+-"}, {"u0": [1, 2], "u1": [3, 4]}, ["u0", "u1"]),
    ("product", {"ops": "*/*"}, {"u0": 1, "u1": 2, "u2": 3}, ["u0", "u1", "u2"]),
    ("saturation", {"lower": 0, "upper": 1}, {"u": [2, -1]}, ["u"]),
    ("mux", {"sizes": [1, 2, 1]}, {"u0": 1, "u1": [2, 3], "u2": 4}, ["u0", "u1", "u2"]),
    ("demux", {"sizes": [1, 2]}, {"u": [1, 2, 3]}, ["u"]),
    ("switch", {"n": 3, "selected": 2}, {"u0": 1, "u1": 2, "u2": 3}, ["u2"]),
    ("switch", {"n": 3, "by_input": True}, {"u0": 1, "u1": 2, "u2": 3, "index": 1},
     ["u1", "index"]),
    ("differentiator", {}, {"u": [1, 2]}, ["u"]),
    ("lowpass", {"alpha": 0.1}, {"u": 1.0}, ["u"]),
    ("pd", {"kp": 1, "kd": 1}, {"ref": 1.0, "actual": 0.5}, ["ref", "actual"]),
    ("pd", {"kp": 1, "kd": 1, "derivative": "measurement"}, {"ref": 1.0, "actual": 0.5},
     ["ref", "actual"]),
    ("rate_limiter", {"rising": 1}, {"u": [1, 2]}, ["u"]),
    ("integrator", {"initial": [0, 0]}, {"u": [1, 2], "reset_in": 0.0}, ["u", "reset_in"]),
    ("unit_delay", {"initial": 1}, {"u": 2.0}, ["u"]),
    ("lowpass", {"cutoff": 5, "order": 2}, {"u": [1.0, 2.0]}, ["u"]),
    ("transfer_function", {"num": [1], "den": [1, 1]}, {"u": 1.0}, ["u"]),
    ("discrete_transfer_function", {"num": [1], "den": [1, -0.5]}, {"u": [1.0, 2.0]}, ["u"]),
    ("state_space", {"A": [[0, 1], [-1, -1]], "B": [[0, 1], [1, 0]], "C": [[1, 0]]},
     {"u": [1.0, 2.0]}, ["u"]),
    ("highpass", {"cutoff": 5}, {"u": 1.0}, ["u"]),
    ("sine", {"frequency": 1}, {}, None),
    ("ramp", {}, {}, None),
    ("chirp", {"f0": 1, "f1": 2, "duration": 1}, {}, None),
    ("pulse", {"period": 1}, {}, None),
    ("clock", {}, {}, None),
    ("noise", {"std": 1, "shape": 2}, {}, None),
    ("from_file", {"file": str(DATA / "two_signals.csv")}, {}, None),
    ("dead_zone", {"lower": -1, "upper": 1}, {"u": [2.0, 0.0]}, ["u"]),
    ("quantizer", {"interval": 0.5}, {"u": 1.2}, ["u"]),
    ("backlash", {"width": 1}, {"u": 2.0}, ["u"]),
    ("relay", {"on": 1, "off": 0}, {"u": 2.0}, ["u"]),
    ("lookup_table", {"breakpoints": [0, 1], "values": [0, 2]}, {"u": 0.5}, ["u"]),
    ("lookup_table_2d", {"rows": [0, 1], "columns": [0, 1], "table": [[0, 1], [1, 2]]},
     {"u": 0.5, "v": 0.5}, ["u", "v"]),
    ("moving_average", {"window": 3}, {"u": [1.0, 2.0]}, ["u"]),
    ("min", {"n": 3}, {"u0": 1, "u1": 2, "u2": 3}, ["u0", "u1", "u2"]),
    ("max", {}, {"u0": [1, 2], "u1": [3, 0]}, ["u0", "u1"]),
    ("abs", {}, {"u": -1.0}, ["u"]),
    ("expression", {"formula": "a * b + c"}, {"a": 1, "b": 2, "c": 3}, ["a", "b", "c"]),
    ("pid", {"kp": 1, "ki": 1}, {"ref": 1.0, "actual": 0.5, "track": 0.0, "enable": 1.0},
     ["ref", "actual", "track", "enable"]),
]

OWN_MODULES = {"sources", "math", "routing", "dynamics", "linear", "pid", "nonlinear"}


def stamp_inputs(inputs, offset):
    """Distinct stamps, the newest neither the first nor the last input: 7, 13, 11, 5 … ms."""
    pattern = [7, 13, 11, 5, 3]
    for i, signal in enumerate(inputs.values()):
        signal.timestamp = (pattern[i % len(pattern)] + offset) * MS
    return {name: signal.timestamp for name, signal in inputs.items()}


@pytest.mark.parametrize("type_name, params, values, sources", CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_output_timestamp_rule(type_name, params, values, sources):
    block, inputs = make(type_name, params, **values)
    stamps = stamp_inputs(inputs, 0)
    block.step(T)
    if sources is None:
        expected = T
    elif type(block).feedthrough:
        expected = max(stamps[name] for name in sources)
    else:
        expected = T                     # before the first update: the initial state
    for output in block.output_signals:
        assert output.timestamp == expected, output.name
    if block.update is None:
        return
    block.update(T)
    stamp_inputs(inputs, 20)             # newer stamps arrive for the next tick
    block.step(T + MS)
    for output in block.output_signals:  # the state came from the first tick's inputs
        assert output.timestamp == max(stamps[name] for name in sources), output.name


def test_zero_order_hold_keeps_the_held_samples_stamp():
    """Covered here rather than by the rule above: its output is the held sample (stamp
    'self'), taken on the first tick and every `period` after."""
    block, inputs = make("zero_order_hold", {"period": "2ms"}, u=1.0)
    inputs["u"].timestamp = 7 * MS
    block.step(T)
    inputs["u"].timestamp = 9 * MS
    block.step(T + MS)
    assert block.y.timestamp == 7 * MS
    block.step(T + 2 * MS)
    assert block.y.timestamp == 9 * MS


def test_every_core_block_is_covered():
    own = {name for name, cls in registry.all_types().items()
           if cls.__module__.rsplit(".", 1)[-1] in OWN_MODULES}
    assert own == {case[0] for case in CASES} | {"zero_order_hold"}
