"""Safe arithmetic expressions: `${K / tau}` in a graph file, the `expression` block's formula.

The text is parsed by Python's own parser (`ast`) and accepted only if every node is on a
short whitelist: numbers, names (a dotted name such as `pd.kd` is one name: a parameter's
path, never attribute access), `+ - * / // % **`, comparisons, `and`/`or`/`not`,
`a if cond else b`, and calls of the functions in `FUNCTIONS` with positional arguments.
Everything else (attributes of values, subscripts, strings, lambdas, comprehensions, keyword
arguments, any other call) is refused with the column where it is written. A checked tree is
compiled once into a plain Python function of its names, so evaluating it costs what the
arithmetic costs (the `expression` block calls it every tick), and `source` is the same
formula as Python text for a compiled kernel.

Names resolve to the caller's values first; `pi` and `e` are constants when no value of that
name is given. `**` of two integers stays exact only for small exponents; otherwise it is
floating point, so `9**9**9` overflows at once instead of taking the machine.

A library does this (simpleeval, asteval), but both interpret the tree on every call and
neither hands back the formula as source; the whitelist below is the whole of the safety
argument, short enough to read.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from typing import Callable, Mapping

MAX_LENGTH = 1000
"""Longest expression text accepted (a formula, not a program)."""

FUNCTIONS: dict[str, Callable] = {
    "abs": abs, "min": min, "max": max, "round": round,
    "sqrt": math.sqrt, "exp": math.exp, "log": math.log, "log10": math.log10,
    "sin": math.sin, "cos": math.cos, "tan": math.tan,
    "asin": math.asin, "acos": math.acos, "atan": math.atan, "atan2": math.atan2,
    "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh,
    "hypot": math.hypot, "floor": math.floor, "ceil": math.ceil,
    "radians": math.radians, "degrees": math.degrees,
}
CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}

_OPERATORS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.FloorDiv, ast.Mod, ast.Pow,
              ast.UAdd, ast.USub, ast.Not, ast.And, ast.Or,
              ast.Eq, ast.NotEq, ast.Lt, ast.LtE, ast.Gt, ast.GtE)
_WHAT = {ast.Attribute: "attribute access", ast.Subscript: "indexing", ast.Lambda: "lambda",
         ast.ListComp: "a comprehension", ast.GeneratorExp: "a comprehension",
         ast.Starred: "unpacking", ast.NamedExpr: "assignment", ast.JoinedStr: "a string",
         ast.List: "a list", ast.Tuple: "a tuple", ast.Dict: "a mapping", ast.Set: "a set"}


class ExpressionError(ValueError):
    """What is wrong with an expression, and at which column (1-based) of its text."""

    def __init__(self, message: str, column: int = 1):
        super().__init__(message)
        self.message, self.column = message, column


@dataclass(frozen=True)
class Expression:
    """A checked expression: `names` in the order `function` takes them."""

    text: str
    names: tuple[str, ...]
    source: str                    # the formula over the arguments `names` renamed to _0, _1, …
    function: Callable[..., object]

    def __call__(self, values: Mapping[str, object] | None = None):
        """Evaluate with `values` by name; a missing name is an ExpressionError."""
        values = values or {}
        args = []
        for name in self.names:
            if name in values:
                args.append(values[name])
            elif name in CONSTANTS:
                args.append(CONSTANTS[name])
            else:
                raise ExpressionError(f"'{name}' is not defined", self._column(name))
        return self.evaluate(*args)

    def evaluate(self, *args):
        """Evaluate with the values of `names`, in order; arithmetic errors as ExpressionError."""
        try:
            return self.function(*args)
        except ZeroDivisionError:
            raise ExpressionError(f"division by zero in '{self.text}'") from None
        except OverflowError:
            raise ExpressionError(f"'{self.text}' overflows") from None
        except (ValueError, TypeError) as error:
            raise ExpressionError(f"'{self.text}': {error}") from None

    def _column(self, name: str) -> int:
        return self.text.find(name.split(".")[0]) + 1 or 1


def parse(text: str) -> Expression:
    """Check `text` against the whitelist and compile it; ExpressionError if refused."""
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    if not text.strip():
        raise ExpressionError("empty expression")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise ExpressionError(f"not an expression: {error.msg}", error.offset or 1) from None
    except (RecursionError, MemoryError):
        raise ExpressionError("expression nested too deeply") from None
    offset = len(text) - len(text.lstrip())
    names: list[str] = []
    try:
        body = _Check(names, offset).visit(tree.body)
    except RecursionError:
        raise ExpressionError("expression nested too deeply") from None
    arguments = [f"_{i}" for i in range(len(names))]
    source = ast.unparse(body)
    code = compile(f"lambda {', '.join(arguments)}: {source}", "<expression>", "eval")
    function = eval(code, {"__builtins__": {}, "_pow": _pow, **FUNCTIONS})
    expression = Expression(text, tuple(names), source, function)
    if not names:                # a constant: its value (or its overflow) is known now
        expression.evaluate()
    return expression


def _pow(base, exponent):
    """`**`: exact for small integer powers, else floating point (raises on overflow)."""
    if isinstance(base, int) and isinstance(exponent, int) and 0 <= exponent <= 64:
        return base ** exponent
    return math.pow(base, exponent)


class _Check(ast.NodeTransformer):
    """Refuse what is not whitelisted; rename names to arguments; `**` to `_pow`."""

    def __init__(self, names: list[str], offset: int):
        self.names, self.offset = names, offset

    def refuse(self, node: ast.AST, what: str):
        raise ExpressionError(f"{what} is not allowed in an expression",
                              getattr(node, "col_offset", 0) + self.offset + 1)

    def generic_visit(self, node):
        if isinstance(node, _OPERATORS):
            return node
        if isinstance(node, (ast.BinOp, ast.UnaryOp, ast.BoolOp, ast.Compare, ast.IfExp)):
            return super().generic_visit(node)
        what = _WHAT.get(type(node), f"'{type(node).__name__}'")
        self.refuse(node, what)

    def visit_Constant(self, node: ast.Constant):
        if type(node.value) not in (int, float, bool):
            self.refuse(node, "a string" if isinstance(node.value, str) else repr(node.value))
        return node

    def visit_Name(self, node: ast.Name):
        return self._argument(node.id, node)

    def visit_Attribute(self, node: ast.Attribute):
        parts, inner = [node.attr], node.value
        while isinstance(inner, ast.Attribute):
            parts.append(inner.attr)
            inner = inner.value
        if not isinstance(inner, ast.Name):
            self.refuse(node, "attribute access")
        return self._argument(".".join([inner.id, *reversed(parts)]), node)

    def visit_BinOp(self, node: ast.BinOp):
        node = self.generic_visit(node)
        if isinstance(node.op, ast.Pow):
            return ast.copy_location(
                ast.Call(ast.Name("_pow", ast.Load()), [node.left, node.right], []), node)
        return node

    def visit_Call(self, node: ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            known = ", ".join(sorted(FUNCTIONS))
            self.refuse(node, f"calling {name!r} (functions: {known})")
        if node.keywords:
            self.refuse(node.keywords[0], "a keyword argument")
        node.args = [self.visit(arg) for arg in node.args]
        return node

    def _argument(self, name: str, node: ast.AST) -> ast.Name:
        if name in FUNCTIONS or any(part.startswith("_") for part in name.split(".")):
            self.refuse(node, f"the name '{name}'")
        if name not in self.names:
            self.names.append(name)
        return ast.copy_location(ast.Name(f"_{self.names.index(name)}", ast.Load()), node)
