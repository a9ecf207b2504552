"""A graph's `imports:`: Python modules or files whose `@register` blocks the graph uses.

    imports:
      - my_blocks.py            # a file, relative to the graph file
      - lab.controllers         # a module (the graph's folder is searched first)

Custom blocks without packaging them (packages use the entry point group, see
`blockflow.registry`). Every problem is reported at its `imports:` entry: the module cannot
be imported (the error, with the file and line of a syntax error), registers no block,
registers a class that is not a Block, or a type name that is taken (the library's, another
file's).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
import traceback

from . import registry
from .block import Block, BlockParams
from .errors import Mark, Problem
from .yamlfile import Doc

PACKAGE = "graph_imports"
"""The package name under which imported files are kept in `sys.modules`."""


def import_blocks(entries: list[str], graph_path: str, doc: Doc) -> list[Problem]:
    """Import every entry; the problems, each at its `imports:` entry."""
    problems = []
    folder = os.path.dirname(os.path.abspath(graph_path))
    for i, entry in enumerate(entries):
        mark = doc.mark(("imports", i))
        try:
            module = _import(entry, folder)
        except registry.Clash as error:       # a type name that is taken
            problems.append(Problem(mark, f"imports: '{entry}': {error}{_where(error)}"))
            continue
        except Exception as error:            # whatever the module raises: reported, not a crash
            problems.append(Problem(mark, f"imports: cannot import '{entry}': "
                                          f"{_describe(error)}"))
            continue
        problems += _check(module, entry, mark)
    return problems


def _import(entry: str, folder: str):
    if entry.endswith(".py") or "/" in entry or os.sep in entry:
        path = os.path.normpath(os.path.join(folder, entry))
        if not os.path.isfile(path):
            raise _NotFound(f"file not found: {_shown(path)}")
        digest = hashlib.sha1(path.encode()).hexdigest()[:10]
        name = f"{PACKAGE}.{os.path.splitext(os.path.basename(path))[0]}_{digest}"
        if name in sys.modules:
            return sys.modules[name]
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
        return module
    sys.path.insert(0, folder)
    try:
        return importlib.import_module(entry)
    finally:
        sys.path.remove(folder)


class _NotFound(Exception):
    """An imported file that does not exist."""


def _shown(path: str) -> str:
    """A path as messages show it: relative to the working directory when under it."""
    relative = os.path.relpath(path)
    return path if relative.startswith("..") else relative


def _describe(error: Exception) -> str:
    """The error, with the file and line in the imported code where it was raised."""
    if isinstance(error, _NotFound):
        return str(error)
    if isinstance(error, SyntaxError):
        return f"{error.msg} ({_shown(error.filename)}:{error.lineno}:{error.offset or 1})"
    return f"{type(error).__name__}: {error}{_where(error)}"


def _where(error: Exception) -> str:
    """` (FILE:LINE)`: the innermost line of the imported code in the error's traceback."""
    machinery = os.path.dirname(importlib.__file__)
    frames = [frame for frame in traceback.extract_tb(error.__traceback__)
              if not frame.filename.startswith(("<", machinery))
              and frame.filename not in (__file__, registry.__file__)]
    return f" ({_shown(frames[-1].filename)}:{frames[-1].lineno})" if frames else ""


def _check(module, entry: str, mark: Mark) -> list[Problem]:
    """The module registers at least one block, and only Block subclasses with strict
    BlockParams; a bad class is taken out of the registry again."""
    problems = []
    mine = {name: cls for name, cls in registry._REGISTRY.items()
            if getattr(cls, "__module__", None) == module.__name__}
    if not mine:
        problems.append(Problem(mark, f"imports: '{entry}' registers no block (decorate a "
                                      f"Block subclass with @register(\"name\"))"))
    for name, cls in mine.items():
        what = None
        if not (isinstance(cls, type) and issubclass(cls, Block)):
            what = "is not a Block subclass"
        elif not (isinstance(cls.Params, type) and issubclass(cls.Params, BlockParams)):
            what = "has a Params that is not a BlockParams subclass"
        if what:
            registry._REGISTRY.pop(name)
            problems.append(Problem(mark, f"imports: '{entry}': block type '{name}' "
                                          f"({getattr(cls, '__qualname__', cls)}) {what}"))
    return problems
