"""Generated source → machine code: numba's disk cache, a lock per function, and the
functions a run still lacks compiled side by side in worker processes.

A function is compiled once per machine and source (numba's cache under `jit.cache_root()`)
and its entry point kept once per process. Processes that compile the same function at once
(a sweep's workers, the test suite's) take turns on a lock file beside the module: one
compiles, the others then load its machine code. After a compile or a load a marker is
written in numba's cache folder (named by numba's version and the generated file's
modification time, so that a newer numba or a rewritten file counts as not compiled).

`compile_side_by_side` compiles the functions without a marker in worker processes (`python
-P -m blockflow.compiler.machine FILE NAME`), as many at once as the process may use cores
(or `$BLOCKFLOW_COMPILE_WORKERS`), the longest first (`largest_first`): the first compile of
graphs/sim.yaml (`blockflow run --compile`, an empty cache) takes ~32 s of wall time on two
cores instead of 50-55 s in one. A worker imports the caller's blockflow first (and refuses
to work with another one), runs in a session of its own (a Ctrl-C in the terminal stops the
run, not the compile that the next run will load). It is used only when every kernel the
module calls is one of blockflow's: a graph's own kernel files (`imports:`) have module
names a new process cannot import, so the caller compiles those itself. A worker that fails
leaves its function to the caller, which then compiles it and reports any error itself.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import subprocess
import sys
import types
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from . import jit

_LOADED: dict = {}
"""(module, function) → its machine code's entry point, once per process."""

COMPILED, FOUND = 0, 10
"""A worker's exit status: it compiled its function; another process had (it found the
marker once it held the lock)."""


def segment_signature(numba):
    """A compiled segment's: `(m, t)`, the domain's memory and the tick's time."""
    return numba.types.void(numba.types.float64[::1], numba.types.int64)


def machine_code(numba, module, name: str, signature):
    """(the entry point of `module.name` compiled for `signature`, from numba's disk cache?).
    The entry point is the compiled function's own C wrapper: calling it skips the
    dispatcher's type checks (~0.3 µs a call); `nogil`: a domain's thread lets the others
    run while its segment does."""
    key = (module.__name__, name)
    found = _LOADED.get(key)
    if found is not None:
        return found, True
    with _lock(module.__file__, name):
        entry, hit = _compile(numba, module, name, signature)
    _LOADED[key] = entry
    return entry, hit


def _compile(numba, module, name: str, signature):
    """`machine_code`'s work, its lock held: compile or load, then the marker."""
    dispatcher = jit.loads_light(numba.njit(cache=True, nogil=True)(getattr(module, name)),
                                 getattr(module, "bind", None))
    dispatcher.compile(signature)
    stats = getattr(dispatcher, "stats", None)
    hit = stats is None or bool(stats.cache_hits)
    (overload,) = dispatcher.overloads.values()
    marker = _marker(module.__file__, name)
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.touch()
    return overload.entry_point, hit


def missing(functions: list) -> list:
    """The (module, name) pairs of `functions` neither loaded here nor marked compiled, once
    each."""
    return list(dict.fromkeys(
        (module, name) for module, name in functions
        if (module.__name__, name) not in _LOADED and not _marker(module.__file__, name).exists()))


def compile_side_by_side(numba, functions: list) -> list:
    """Compile the `functions` ((module, name) pairs, all `missing`) in worker processes.
    Returns those a worker compiled; the rest (a worker found it compiled by another
    process, failed, or none was started: fewer than two functions or cores, or a kernel
    module a new process cannot import) are left to `machine_code` in this process."""
    workers = min(len(functions), _cores())
    if workers < 2 or not all(_importable(module) for module, _ in functions):
        return []
    package = Path(jit.__file__).resolve().parents[1]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(numba.config.CACHE_DIR),
               BLOCKFLOW_PACKAGE=str(package),
               PYTHONPATH=os.pathsep.join([str(package.parent),
                                           *filter(None, [os.environ.get("PYTHONPATH")])]))

    def work(function) -> bool:
        module, name = function
        done = subprocess.run(
            [sys.executable, "-P", "-m", "blockflow.compiler.machine", module.__file__, name],
            env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, start_new_session=True, check=False)
        return done.returncode == COMPILED

    order = largest_first(functions)
    with ThreadPoolExecutor(workers) as pool:
        compiled = {function for function, done in zip(order, pool.map(work, order)) if done}
    return [function for function in functions if function in compiled]


def largest_first(functions: list) -> list:
    """The (module, name) pairs, the longest compile first (so that no worker starts a long
    one when the others are nearly done: graphs/sim.yaml's smallest segment last instead of
    first). The guess: the bytecode of the function and of every kernel it calls, once each
    (what numba types and lowers)."""
    def work(function) -> int:
        seen: set = set()

        def size(fn) -> int:
            fn = getattr(fn, "py_func", fn)         # a kernel's dispatcher: its Python function
            if not isinstance(fn, types.FunctionType) or fn in seen:
                return 0
            seen.add(fn)
            return len(fn.__code__.co_code) + sum(size(fn.__globals__.get(name))
                                                  for name in fn.__code__.co_names)

        module, name = function
        return size(getattr(module, name))

    return sorted(functions, key=work, reverse=True)


def _cores() -> int:
    wanted = os.environ.get("BLOCKFLOW_COMPILE_WORKERS", "")
    return int(wanted) if wanted.isdigit() else len(os.sched_getaffinity(0))


def _importable(module) -> bool:
    """Does every kernel `module` (a generated one) calls live in blockflow's own package
    (importable by name in a new process)?"""
    return all(getattr(value, "__module__", "blockflow.").startswith("blockflow.")
               for name, value in vars(module).items() if name.startswith("_k"))


@contextlib.contextmanager
def _lock(path: str, name: str):
    """The function's lock file beside its module, held (one process at a time)."""
    with open(f"{path}.{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _marker(path: str, name: str) -> Path:
    import numba                                    # loaded: the caller has compiled with it
    stamp = int(os.stat(path).st_mtime_ns)
    return (Path(numba.config.CACHE_DIR) / "compiled" / numba.__version__
            / f"{Path(path).stem}.{name}.{stamp}")


def _worker(path: str, name: str) -> int:
    """Compile `name` of the generated module at `path` with its lock held (taken before
    numba is loaded: a worker waiting on another process's compile costs little)."""
    import blockflow
    if str(Path(blockflow.__file__).resolve().parent) != os.environ.get("BLOCKFLOW_PACKAGE"):
        return 1                                  # another blockflow than the caller's
    with _lock(path, name):
        numba = jit.load_numba()
        if _marker(path, name).exists():
            return FOUND
        module = jit.generated_module_at(Path(path))
        _, hit = _compile(numba, module, name, segment_signature(numba))
    return FOUND if hit else COMPILED


if __name__ == "__main__":
    sys.exit(_worker(*sys.argv[1:3]))
