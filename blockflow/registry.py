"""Registry: YAML type name → Block class.

Library blocks register with `@register("name")`. A lookup imports only the module that
defines the type: an index of the `@register("...")` lines of every module under
`blockflow.blocks`, `blockflow.io` and `blockflow.sim`, read from their source text once, says
which (so a graph does not pay for the drivers and emulators it does not use). A type not in
the index, and `all_types()`, import every library module and the entry points: third-party
packages add blocks through the entry point group `blockflow.blocks`
(`name = "package.module:BlockClass"`, or a module whose import registers its blocks).
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import re
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:                  # block.py imports this module (for `make`), not the reverse
    from .block import Block

_REGISTRY: dict[str, type[Block]] = {}
_loaded = False
_index: dict[str, str] | None = None
LIBRARY_PACKAGES = ("blockflow.blocks", "blockflow.io", "blockflow.sim")


class Clash(ValueError):
    """A type name that another class has registered already."""


def register(type_name: str):
    """Class decorator: make a Block class available as `type: type_name` in YAML. A name
    the library has (imported or not yet) or another class has is refused (`Clash`)."""

    def decorate(cls: type[Block]) -> type[Block]:
        existing = _REGISTRY.get(type_name)
        if existing is None and not in_library(cls) and type_name in library_index():
            importlib.import_module(library_index()[type_name])    # the library's comes first
            existing = _REGISTRY.get(type_name)
        if existing is not None and existing is not cls and _dotted(existing) != _dotted(cls):
            raise Clash(f"block type '{type_name}' is already {_whose(existing)}; give "
                        f"yours another name")
        cls.type_name = type_name
        _REGISTRY[type_name] = cls
        return cls

    return decorate


def in_library(cls) -> bool:
    """Is `cls` one of blockflow's own (not a graph's `imports:` file's, not a package's)?"""
    return getattr(cls, "__module__", "").split(".")[0] == "blockflow"


def _dotted(cls) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _whose(cls) -> str:
    """Who registered `cls`, as a person knows it: blockflow's, or the file or module."""
    if in_library(cls):
        return f"blockflow's ({_dotted(cls)})"
    from .imports import PACKAGE, _shown     # (imports.py imports this module)
    module = sys.modules.get(cls.__module__)
    file = getattr(module, "__file__", None)
    if cls.__module__.startswith(PACKAGE + ".") and file:     # a graph's `imports:` file
        return f"registered by {_shown(file)} ({cls.__qualname__})"
    return f"registered by {_dotted(cls)}"


def _load_all() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for package_name in LIBRARY_PACKAGES:
        package = importlib.import_module(package_name)
        for info in pkgutil.walk_packages(package.__path__, package_name + "."):
            importlib.import_module(info.name)
    from importlib.metadata import entry_points

    for entry in entry_points(group="blockflow.blocks"):
        loaded = entry.load()
        if isinstance(loaded, type) and hasattr(loaded, "ports") and entry.name not in _REGISTRY:
            register(entry.name)(loaded)


_REGISTER_LINE = re.compile(r'^@register\(\s*["\']([^"\']+)["\']\s*\)', re.MULTILINE)


def library_index() -> dict[str, str]:
    """Type name → the library module whose source registers it (read, not imported)."""
    global _index
    if _index is None:
        _index = {}
        for package_name in LIBRARY_PACKAGES:
            for folder in importlib.import_module(package_name).__path__:
                for root, dirs, files in os.walk(folder):
                    dirs[:] = sorted(d for d in dirs if not d.startswith(("_", ".")))
                    for file in sorted(files):
                        if not file.endswith(".py"):
                            continue
                        relative = os.path.relpath(os.path.join(root, file[:-3]), folder)
                        module = ".".join([package_name, *relative.split(os.sep)])
                        if module.endswith(".__init__"):
                            module = module[:-len(".__init__")]
                        with open(os.path.join(root, file), encoding="utf-8") as handle:
                            for name in _REGISTER_LINE.findall(handle.read()):
                                _index.setdefault(name, module)
    return _index


def get(type_name: str) -> type[Block] | None:
    cls = _REGISTRY.get(type_name)
    if cls is None and not _loaded:
        module = library_index().get(type_name)
        if module is not None:
            importlib.import_module(module)
            cls = _REGISTRY.get(type_name)
        if cls is None:
            _load_all()
            cls = _REGISTRY.get(type_name)
    return cls


def all_types() -> dict[str, type[Block]]:
    _load_all()
    return dict(sorted(_REGISTRY.items()))
