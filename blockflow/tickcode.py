"""The tick as generated code.

`straight_line(calls)`: a domain's tick, its calls one line each (a Python loop over the list
costs ~15 ns a call more). A call with a `body` runs in place: `in_place(...)` makes such
calls from a few statements (a compiled segment's copies and entry point, the tune boundary,
the compiled finite check: one Python call less a tick each).
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Callable

TICK_FILE = "<blockflow tick>"


def straight_line(calls: list) -> Callable[[int], None]:
    """`for call in calls: call(t)` as straight-line code, one line per call; a call with a
    `body` (its statements and their names: an interpreted kernel of one expression,
    `compiler.contract.python_call`; the calls `in_place` makes) runs in place, its names
    renamed apart. `tick.line_calls[line]`: the index of the call on that line (a failing
    call is found from the traceback's line number)."""
    lines, namespace, line_calls = [], {}, [None, None]
    for i, call in enumerate(calls):
        body = getattr(call, "body", None)
        if body is None:
            namespace[f"c{i}"] = call
            lines.append(f"c{i}(t)")
        else:
            statements, names = body
            local = tuple(sorted({*names, "r"}))
            for statement in statements:
                lines.append(_renamed(statement, local).replace(_PREFIX, f"c{i}_"))
            namespace.update((f"c{i}_{name}", value) for name, value in names.items())
        line_calls += [i] * (len(lines) - len(line_calls) + 2)
    source = (f"def tick(t, {''.join(f'{n}={n}, ' for n in namespace)}):\n"
              + ("".join(f"    {line}\n" for line in lines) or "    pass\n"))
    exec(compile(source, TICK_FILE, "exec"), namespace)
    tick = namespace["tick"]
    tick.calls = list(calls)
    tick.line_calls = line_calls
    return tick


_PREFIX = "__call__"


@functools.lru_cache(maxsize=None)
def _renamed(statement: str, names: tuple) -> str:
    """`statement` with each of `names` prefixed by `_PREFIX` (parsed once per statement
    and names: the blocks of one type give the same; the prefix then becomes the call's)."""
    return ast.unparse(_Renamed({name: _PREFIX + name for name in names}).visit(ast.parse(statement)))


class _Renamed(ast.NodeTransformer):
    """Names renamed by a table (the rest, `t` among them, kept)."""

    def __init__(self, table: dict[str, str]):
        self.table = table

    def visit_Name(self, node: ast.Name) -> ast.Name:
        return ast.copy_location(ast.Name(self.table.get(node.id, node.id), node.ctx), node)


def in_place(name: str, statements: list[str], names: dict,
             filename: str = "<blockflow call>") -> Callable[[int], None]:
    """A call of a domain's list made of `statements` over `names` and the tick time `t`:
    the function that runs them (its qualname `name`), with the same statements as its
    `body`, which `straight_line` runs in place of the call. One source for both."""
    source = (f"def call(t, {''.join(f'{n}={n}, ' for n in names)}):\n"
              + "".join(f"    {statement}\n" for statement in statements))
    namespace = dict(names)
    exec(compile(source, filename, "exec"), namespace)
    call = namespace["call"]
    call.__qualname__ = name
    call.body = (list(statements), dict(names))
    return call
