"""Generated source → machine code: numba's disk cache, a lock per function, and the
functions of one module compiled side by side in worker processes.

A function is compiled once per machine and source (numba's cache under `jit.cache_root()`)
and its entry point kept once per process. Processes that compile the same function at once
(a sweep's workers, the test suite's) take turns on a lock file beside the module: one
compiles, the others then load its machine code. A module's functions that are not compiled
yet (`compiled/` markers in numba's cache folder, written after each compile or load) are
compiled in parallel, one worker process per core (`python -m blockflow.compiler.machine
FILE NAME`): the first compile of graphs/sim.yaml's control domain, four segments, takes
~30 s on two cores instead of ~47 s. A worker that fails only leaves its function to the
caller, which compiles it and reports the error itself.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from . import jit

_LOADED: dict = {}
"""(module, function) → its machine code's entry point, once per process."""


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
    with open(f"{module.__file__}.{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        dispatcher = numba.njit(signature, cache=True, nogil=True)(getattr(module, name))
        stats = getattr(dispatcher, "stats", None)
        hit = stats is None or bool(stats.cache_hits)
        (overload,) = dispatcher.overloads.values()
        marker = _marker(numba, module, name)
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
    _LOADED[key] = overload.entry_point
    return overload.entry_point, hit


def compile_side_by_side(numba, functions: list) -> list:
    """Compile the segments `functions` ((module, name) pairs) that are not in the cache
    yet, each in a worker process, as many at once as this process may use cores (none when
    fewer than two are missing: the caller compiles one itself). Returns the missing ones."""
    missing = [(module, name) for module, name in functions
               if (module.__name__, name) not in _LOADED
               and not _marker(numba, module, name).exists()]
    workers = min(len(missing), len(os.sched_getaffinity(0)))
    if workers < 2:
        return missing
    package = str(Path(jit.__file__).resolve().parents[2])
    env = dict(os.environ, NUMBA_CACHE_DIR=str(numba.config.CACHE_DIR),
               PYTHONPATH=os.pathsep.join([package, *filter(None, [os.environ.get("PYTHONPATH")])]))

    def work(function) -> None:
        module, name = function
        subprocess.run([sys.executable, "-m", "blockflow.compiler.machine", module.__file__,
                        name], env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, check=False)

    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(work, missing))
    return missing


def _marker(numba, module, name: str) -> Path:
    return Path(numba.config.CACHE_DIR) / "compiled" / f"{module.__name__}.{name}"


def _worker(path: str, name: str) -> None:
    numba = jit.load_numba()
    module = jit.generated_module_at(Path(path))
    machine_code(numba, module, name, segment_signature(numba))


if __name__ == "__main__":
    _worker(*sys.argv[1:3])
