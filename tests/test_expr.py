"""blockflow.expr: the whitelist holds, and what it lets through computes as Python does."""

import math

import pytest
from hypothesis import given, strategies as st

from blockflow.expr import ExpressionError, parse


@pytest.mark.parametrize("text, values, expected", [
    ("K / tau", {"K": 2.0, "tau": 0.5}, 4.0),
    ("2 * pi * f0", {"f0": 1.5}, 2 * math.pi * 1.5),
    ("sqrt(J / m)", {"J": 8.0, "m": 2.0}, 2.0),
    ("pd.kd * 2 + pd.kp", {"pd.kd": 3, "pd.kp": 1}, 7),
    ("-x ** 2", {"x": 3}, -9),
    ("2 ** 10", {}, 1024),
    ("u if u > 0 else 0", {"u": -2.5}, 0),
    ("max(a, b, 3) - min(a, b)", {"a": 1, "b": 5}, 4),
    ("atan2(1, 1) * 4", {}, math.pi),
    ("not a or b", {"a": True, "b": False}, False),
    ("e", {}, math.e),
    ("e", {"e": 3.0}, 3.0),                     # a value of that name wins over the constant
    ("  7 // 2 % 3 ", {}, 0),
])
def test_values(text, values, expected):
    assert parse(text)(values) == expected


def test_names_in_order_and_once():
    expression = parse("a * b.c + a")
    assert expression.names == ("a", "b.c")
    assert expression.evaluate(2, 3) == 8


@pytest.mark.parametrize("text, column, words", [
    ("x.__class__", 1, "the name"),             # a dotted name is a path; _-names are refused
    ("(1).real", 1, "attribute access"),
    ("x[0]", 1, "indexing"),
    ("'abc'", 1, "a string"),
    ("__import__('os')", 1, "calling '__import__'"),
    ("open('f')", 1, "calling 'open'"),
    ("lambda: 1", 1, "lambda"),
    ("[i for i in x]", 1, "comprehension"),
    ("1 + max(a, key=b)", 12, "keyword argument"),
    ("a + (b := 2)", 6, "assignment"),
    ("1 + * 2", 5, "not an expression"),
    ("", 1, "empty"),
    ("f(x)(y)", 1, "calling 'f(x)'"),
    ("x + sqrt", 5, "the name 'sqrt'"),
    ("None", 1, "None"),
])
def test_refused_with_column(text, column, words):
    with pytest.raises(ExpressionError) as caught:
        parse(text)
    assert words in caught.value.message
    assert caught.value.column == column


@pytest.mark.parametrize("text, words", [
    ("9 ** 9 ** 9", "overflows"),
    ("1 / x", "division by zero"),
    ("sqrt(-1)", "math domain error"),
    ("y + 1", "'y' is not defined"),
])
def test_arithmetic_errors_are_expression_errors(text, words):
    with pytest.raises(ExpressionError, match=words):
        parse(text)({"x": 0})


@pytest.mark.parametrize("text, words", [
    ("9 ** 9 ** 9 ** 9", "overflows"), ("1 / 0", "division by zero"),
    ("sqrt(-1)", "math domain error")])
def test_a_constant_formula_is_evaluated_when_it_is_read(text, words):
    # (its error came when the run started: "could not start: OverflowError")
    with pytest.raises(ExpressionError, match=words):
        parse(text)
    assert parse("2 ** 10").evaluate() == 1024


def test_long_and_deep_texts_are_refused_quickly():
    with pytest.raises(ExpressionError, match="longer than"):
        parse("1+" * 600 + "1")
    with pytest.raises(ExpressionError, match="nested too deeply|not an expression"):
        parse("(" * 400 + "1" + ")" * 400)


@given(st.floats(allow_nan=False, allow_infinity=False, width=32),
       st.floats(min_value=0.5, max_value=1e6, width=32))
def test_matches_python(a, b):
    assert parse("(a - b) * b / (1 + abs(a)) + a % b")({"a": a, "b": b}) == \
        (a - b) * b / (1 + abs(a)) + a % b
