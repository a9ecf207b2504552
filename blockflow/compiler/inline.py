"""A one-expression kernel written into the interpreted call that runs it.

The interpreted path calls a block's kernel every tick (`contract.python_call`); for a
kernel whose body is one `return EXPRESSION` (a gain, a sum of two, a constant's map) the
call itself costs as much as the maths. `inlined` gives the expression with each parameter
replaced by the argument's own expression (`k * u` → `self._k * s_u.value`) and the names it
reads from the kernel's module, so that the generated step evaluates the same operations on
the same values, in the same order, without the call: the same numbers, bit for bit. The
equation still exists once, in the kernel. Anything else (statements, default or variable
arguments, comprehensions, lambdas, a name the step itself uses) is left to the call.
"""

from __future__ import annotations

import ast
import builtins
import copy
import functools
import inspect
import textwrap

_SCOPES = (ast.Lambda, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp,
           ast.NamedExpr, ast.Yield, ast.YieldFrom, ast.Await)
"""Expressions with a scope or an effect of their own: not inlined."""


def inlined(fn, args: list[str], taken: set[str]) -> tuple[str, dict] | None:
    """(the expression of `fn(*args)` with the arguments in place, {name: value} of the
    other names it reads), or None when `fn` is not one `return` of an expression over its
    parameters, or reads a name in `taken` (the generated step's own). Made once per kernel
    and arguments (the blocks of one type give the same: 20,000 gains, one parse)."""
    return _inlined(fn, tuple(args), frozenset(taken))


@functools.lru_cache(maxsize=None)
def _inlined(fn, args: tuple, taken: frozenset):
    body = _expression(fn)
    if body is None:
        return None
    params = list(inspect.signature(fn).parameters)
    if len(params) != len(args):
        return None
    replacements = {name: ast.parse(arg, mode="eval").body for name, arg in zip(params, args)}
    free: dict = {}
    for node in ast.walk(body):
        if isinstance(node, _SCOPES):
            return None
        if isinstance(node, ast.Name) and node.id not in replacements:
            if node.id in taken:
                return None
            if node.id in fn.__globals__:
                free[node.id] = fn.__globals__[node.id]
            elif hasattr(builtins, node.id):
                free[node.id] = getattr(builtins, node.id)
            else:
                return None

    class Substitute(ast.NodeTransformer):
        def visit_Name(self, node):
            found = replacements.get(node.id)
            return node if found is None else ast.copy_location(copy.deepcopy(found), node)

    return f"({ast.unparse(Substitute().visit(body))})", free


def _expression(fn):
    """The expression of `fn`'s one `return` (after its docstring), or None."""
    if getattr(fn, "__closure__", None) or getattr(fn, "__defaults__", None) \
            or getattr(fn, "__kwdefaults__", None):
        return None
    try:
        source = textwrap.dedent(inspect.getsource(fn))
        tree = ast.parse(source)
    except (OSError, TypeError, SyntaxError):
        return None
    if len(tree.body) != 1 or not isinstance(tree.body[0], ast.FunctionDef):
        return None
    definition = tree.body[0]
    arguments = definition.args
    if arguments.vararg or arguments.kwarg or arguments.kwonlyargs or arguments.posonlyargs:
        return None
    statements = definition.body
    if statements and isinstance(statements[0], ast.Expr) \
            and isinstance(statements[0].value, ast.Constant) \
            and isinstance(statements[0].value.value, str):
        statements = statements[1:]                     # the docstring
    if len(statements) != 1 or not isinstance(statements[0], ast.Return) \
            or statements[0].value is None:
        return None
    return statements[0].value
