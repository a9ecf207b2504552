"""`${...}` expressions over params and numbers (blockflow.expr): values and types; their
errors are tests/bad/expression_*.yaml (checked by test_validation.py)."""

import math

import pytest

from blockflow.errors import ConfigError
from blockflow.graph import build_file

GRAPH = """\
blockflow: 1
params:
  K: 2.0
  tau: 0.5
  f0: 1.5
  rod: {J: 0.00038, m: 0.037}
  n: 3
  rate: 1ms
  gains: {k: 3.0}
domains: {control: {period: "${rate}"}}
blocks:
  c: {type: constant, params: {value: "${K / tau}"}}
  w: {type: gain, params: {k: "${2 * pi * f0}"}, inputs: {u: c.y}}
  r: {type: gain, params: {k: "${sqrt(rod.J / rod.m)}"}, inputs: {u: c.y}}
  i: {type: gain, params: {k: "${n * 2}"}, inputs: {u: c.y}}
  p: {type: gain, params: "${gains}", inputs: {u: c.y}}
"""


def test_expressions_compute_from_params(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(GRAPH)
    graph = build_file(str(path))
    assert graph.blocks["c"].p.value == 4.0
    assert graph.blocks["w"].p.k == 2 * math.pi * 1.5
    assert graph.blocks["r"].p.k == math.sqrt(0.00038 / 0.037)
    assert graph.blocks["i"].p.k == 6
    # a plain ${a.b} keeps its meaning and type: a mapping, a unit string
    assert graph.blocks["p"].p.k == 3.0
    assert graph.domains["control"].period_ns == 1_000_000


def test_an_expression_follows_set(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(GRAPH)
    graph = build_file(str(path), {"tau": "0.25", "rod.m": "0.038"})
    assert graph.blocks["c"].p.value == 8.0
    assert graph.blocks["r"].p.k == math.sqrt(0.00038 / 0.038)


def test_an_expression_on_a_set_value_is_placed_in_the_argument(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(GRAPH)
    with pytest.raises(ConfigError) as error:
        build_file(str(path), {"f0": "fast"})
    assert [str(p) for p in error.value.problems] == [
        f"--set f0=fast:1:4: ${{2 * pi * f0}}: 'f0' is 'fast', not a number (an expression "
        f"computes with numbers only, used at {path}:13:43)"]
    with pytest.raises(ConfigError) as error:
        build_file(str(path), {"f0": "1.0e+308"})
    assert [str(p) for p in error.value.problems] == [
        f"{path}:13:34: ${{2 * pi * f0}} is inf (not finite) with f0 = 1e+308"]
