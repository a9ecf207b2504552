"""Generated source → machine code: numba's disk cache, a lock per function, and the
functions a run still lacks compiled side by side in worker processes.

A function is compiled once per machine and source (numba's cache under `jit.cache_root()`)
and its entry point kept once per process. Processes that compile the same function at once
(a sweep's workers, the test suite's) take turns on a lock file beside the module: one
compiles, the others then load its machine code. After a compile or a load a marker is
written in numba's cache folder (named by numba's version and the generated file's
modification time, so that a newer numba or a rewritten file counts as not compiled).

`compile_side_by_side` compiles the functions without a marker in worker processes (`python
-P -m blockflow.compiler.machine`: one per core the process may use, or
`$BLOCKFLOW_COMPILE_WORKERS`), each compiling function after function as the caller hands them
out, the longest first (`largest_first`). A worker that goes on keeps numba's start and the
kernels it compiled for the next function: the first compile of graphs/sim.yaml (`blockflow
run --compile`, an empty cache, four segments) takes 16-18 s of wall time on two cores (a
process per segment: 17.5-19 s; all four in one process: ~25 s). A worker imports the caller's blockflow first (and
refuses to work with another one), runs in a session of its own (a Ctrl-C in the terminal
stops the run and the handing out; the function a worker is compiling is finished, for the
next run to load). It is used only when every kernel the module calls is one of blockflow's: a
graph's own kernel files (`imports:`) have module names a new process cannot import, so the
caller compiles those itself. A function no worker compiled (it failed, or its worker ended)
is left to the caller, which then compiles it and reports any error itself.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import subprocess
import sys
import threading
import types
from collections import deque
from pathlib import Path

from . import jit

_LOADED: dict = {}
"""(module, function) → its machine code's entry point, once per process."""

COMPILED, FOUND, FAILED = 0, 10, 2
"""A worker's answer for a function: it compiled it; another process had (it found the marker
once it held the lock); its compile raised (the caller compiles it and says why)."""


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


def compile_side_by_side(numba, functions: list, stopped=None) -> list:
    """Compile the `functions` ((module, name) pairs, all `missing`) in worker processes.
    Returns those a worker compiled; the rest (a worker found it compiled by another
    process, failed, or none was started: fewer than two functions or cores, or a kernel
    module a new process cannot import) are left to `machine_code` in this process. Once
    `stopped()` is true no function is handed out and it returns at once (the workers
    finish theirs in their own sessions)."""
    workers = min(len(functions), _cores())
    if workers < 2 or not all(_importable(module) for module, _ in functions):
        return []
    package = Path(jit.__file__).resolve().parents[1]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(numba.config.CACHE_DIR),
               BLOCKFLOW_PACKAGE=str(package),
               PYTHONPATH=os.pathsep.join([str(package.parent),
                                           *filter(None, [os.environ.get("PYTHONPATH")])]))
    queue, compiled = deque(largest_first(functions)), set()

    def serve() -> None:
        """One worker, handed the next function whenever it has answered for the last."""
        with subprocess.Popen([sys.executable, "-P", "-m", "blockflow.compiler.machine"],
                              env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True,
                              start_new_session=True) as worker:
            try:
                while True:
                    try:
                        function = queue.popleft()
                    except IndexError:
                        return
                    if stopped is not None and stopped():
                        return
                    module, name = function
                    worker.stdin.write(json.dumps([module.__file__, name]) + "\n")
                    worker.stdin.flush()
                    answer = worker.stdout.readline()
                    if not answer:                  # it refused or died: the caller compiles
                        return
                    if answer.strip() == str(COMPILED):
                        compiled.add(function)
            except OSError:                         # its pipe broke: it died
                return

    threads = [threading.Thread(target=serve, name=f"compile-{k}", daemon=True)
               for k in range(workers)]
    for thread in threads:
        thread.start()
    try:
        for thread in threads:
            while thread.is_alive():
                thread.join(0.1)
                if stopped is not None and stopped():    # (a signal handler said stop)
                    queue.clear()
                    return [function for function in functions if function in compiled]
    except BaseException:            # a Ctrl-C: no more handed out; the workers finish theirs
        queue.clear()
        raise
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


def _worker(lines, answers) -> int:
    """Compile the functions named by `lines` (JSON [generated module's path, name], one a
    line), answering each on `answers` (`COMPILED`, `FOUND`, `FAILED`), each with its lock held
    (taken before numba is loaded: a worker waiting on another process's compile costs
    little). Refuses (1) to work with another blockflow than its caller's."""
    import blockflow
    if str(Path(blockflow.__file__).resolve().parent) != os.environ.get("BLOCKFLOW_PACKAGE"):
        return 1
    for line in lines:
        path, name = json.loads(line)
        try:
            answer = _compile_in_worker(path, name)
        except Exception:
            answer = FAILED
        answers.write(f"{answer}\n")
        answers.flush()
    return 0


def _compile_in_worker(path: str, name: str) -> int:
    with _lock(path, name):
        numba = jit.load_numba()
        if _marker(path, name).exists():
            return FOUND
        module = jit.generated_module_at(Path(path))
        _, hit = _compile(numba, module, name, segment_signature(numba))
    return FOUND if hit else COMPILED


if __name__ == "__main__":
    answers = os.fdopen(os.dup(1), "w")      # the answers' own; what else is printed: stderr
    os.dup2(2, 1)
    sys.exit(_worker(sys.stdin, answers))
