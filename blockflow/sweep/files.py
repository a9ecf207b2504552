"""A graph's files as text, so that a worker needs no shared file system.

`graph_files` collects, through the loader, every file a graph names: the top file, its
subsystem files (nested), its safety levels file (and the ones it `extends:`) and the data
files its blocks' params name (worlds): {path relative to their common folder: text}. On a worker `materialize` writes
them once per process into a folder named by their digest (the same files: the same
folder, kept in the temporary folder for the next sweep of the same files), so
`${file_dir}`, `file:` and `safety:` resolve there as they did at home. A path written
absolute in a file stays absolute (it must exist on the worker too); a varied value naming
another file is not carried.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from dataclasses import dataclass


@dataclass(frozen=True)
class GraphFiles:
    top: str
    """The graph file, relative to the common folder."""
    texts: dict[str, str]
    digest: str
    """sha256 of the names and texts: a worker's folder for them."""


def graph_files(path: str) -> GraphFiles:
    """Every file the graph at `path` names (see the module), read as text."""
    from ..load import load
    from ..safety.spec import extends_chain

    loaded = load(path)
    paths = []

    def scopes(scope):
        paths.append(scope.doc.path)
        for child in scope.subsystems.values():
            scopes(child)

    scopes(loaded.scope)
    if loaded.safety_path:
        paths.extend(extends_chain(loaded.safety_path))
    for block in loaded.blocks.values():
        paths.extend(_data_files(block.spec.params))
    paths = list(dict.fromkeys(os.path.abspath(p) for p in paths))
    root = os.path.commonpath([os.path.dirname(p) for p in paths])
    texts = {}
    for name in paths:
        with open(name, encoding="utf-8") as handle:
            texts[os.path.relpath(name, root)] = handle.read()
    digest = hashlib.sha256(repr(sorted(texts.items())).encode()).hexdigest()
    return GraphFiles(os.path.relpath(os.path.abspath(path), root), texts, digest)


def _data_files(value) -> list[str]:
    """The strings in a block's params (nested) that name an existing file."""
    if isinstance(value, dict):
        return [f for v in value.values() for f in _data_files(v)]
    if isinstance(value, (list, tuple)):
        return [f for v in value for f in _data_files(v)]
    if isinstance(value, str) and os.path.isfile(value):
        return [value]
    return []


_FOLDERS: dict[str, str] = {}     # digest → folder, in this (worker) process


def materialize(files: GraphFiles) -> str:
    """The folder holding `files` on this machine (written once; safe when several worker
    processes do it at once: each writes its own folder and renames it into place)."""
    folder = _FOLDERS.get(files.digest)
    if folder is not None and os.path.isdir(folder):
        return folder
    folder = os.path.join(tempfile.gettempdir(), f"blockflow-sweep-{files.digest[:16]}")
    if not os.path.isdir(folder):
        staging = tempfile.mkdtemp(prefix=".blockflow-sweep-")
        for name, text in files.texts.items():
            target = os.path.join(staging, name)
            os.makedirs(os.path.dirname(target), exist_ok=True)
            with open(target, "w", encoding="utf-8") as handle:
                handle.write(text)
        try:
            os.rename(staging, folder)
        except OSError:                  # another process was first: theirs is the same
            shutil.rmtree(staging, ignore_errors=True)
    _FOLDERS[files.digest] = folder
    return folder
