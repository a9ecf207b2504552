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
from typing import TYPE_CHECKING

if TYPE_CHECKING:                  # block.py imports this module (for `make`), not the reverse
    from .block import Block

_REGISTRY: dict[str, type[Block]] = {}
_loaded = False
_index: dict[str, str] | None = None
LIBRARY_PACKAGES = ("blockflow.blocks", "blockflow.io", "blockflow.sim")


def register(type_name: str):
    """Class decorator: make a Block class available as `type: type_name` in YAML."""

    def decorate(cls: type[Block]) -> type[Block]:
        existing = _REGISTRY.get(type_name)
        if existing is not None and existing is not cls and \
                f"{existing.__module__}.{existing.__qualname__}" != f"{cls.__module__}.{cls.__qualname__}":
            raise ValueError(f"block type {type_name!r} registered twice: "
                             f"{existing.__module__}.{existing.__qualname__} and "
                             f"{cls.__module__}.{cls.__qualname__}")
        cls.type_name = type_name
        _REGISTRY[type_name] = cls
        return cls

    return decorate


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
