"""Registry: YAML type name → Block class.

Library blocks register with `@register("name")`; every module under `blockflow.blocks`,
`blockflow.io` and `blockflow.sim` is imported on first lookup. Third-party packages add blocks through the entry
point group `blockflow.blocks` (`name = "package.module:BlockClass"`, or a module whose
import registers its blocks).
"""

from __future__ import annotations

import importlib
import pkgutil
from importlib.metadata import entry_points
from typing import TYPE_CHECKING

if TYPE_CHECKING:                  # block.py imports this module (for `make`), not the reverse
    from .block import Block

_REGISTRY: dict[str, type[Block]] = {}
_loaded = False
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
    for entry in entry_points(group="blockflow.blocks"):
        loaded = entry.load()
        if isinstance(loaded, type) and hasattr(loaded, "ports") and entry.name not in _REGISTRY:
            register(entry.name)(loaded)


def get(type_name: str) -> type[Block] | None:
    _load_all()
    return _REGISTRY.get(type_name)


def all_types() -> dict[str, type[Block]]:
    _load_all()
    return dict(sorted(_REGISTRY.items()))
