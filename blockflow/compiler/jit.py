"""Kernels: plain Python that numba compiles when it is installed (the `[fast]` extra).

`@kernel` leaves the function as it is (Python, callable from Python) and gives it
`.compiled`: the same function compiled with `numba.njit(cache=True)` (compiled once per
machine and source revision, then loaded from the cache), or the function itself without
numba or with the environment variable `BLOCKFLOW_NO_NUMBA=1`. Compiled kernels call the
other kernels compiled (numba inlines them). numba without fastmath keeps every
floating-point operation and its order, so both paths give the same numbers
(tests/blocks/test_sim_kernels.py holds them equal).

A start from the cache pays for loading machine code only: numba's dispatcher of a kernel
is made when the kernel is first needed (`compiled_form`), and a cache hit is loaded without
numba's typing and lowering registries (`loads_light`); what a compile needs comes before a
process's first compile (`_before_compiling`).

Where the paths differ (keep kernels off these): a math domain error raises in Python
(`math.sqrt(-1.0)`, `math.log(0.0)`: ValueError) and gives NaN (-inf for the log of 0)
compiled, the C library's result (the finite check then finds it in the block's output);
`int(x)` of a float beyond an int64 (or NaN, inf) is a Python int (or raises) in Python, an
undefined int64 compiled; an error's text is numba's ("division by zero" for Python's
"float division by zero").

Kernels keep to what both paths run fast: floats, loops, and
- vectors: lists of floats in Python, float64 arrays compiled (`vector`, `to_vector`,
  `floats` at the boundary; kernels index, slice and slice-assign them);
- constants: one vector of floats (`constants` flattens a named tuple of floats, bools and
  tuples of them, the fields in order), read by index (`c[MASS]`, `c[RADIUS + i]`; the
  module names the indices, `offsets`): a compiled domain passes it as a view of its memory
  like any float array (numba types a named tuple argument in ~2 µs per call, an array in
  ~0.3 µs; a structured array is no attribute a compiled domain can pass).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import re
import shutil
import time
from pathlib import Path

import numpy as np

COMPILED = (os.environ.get("BLOCKFLOW_NO_NUMBA", "") in ("", "0")
            and importlib.util.find_spec("numba") is not None)
"""True when the blocks run the kernels compiled (numba installed and not switched off).
numba itself is imported when a compiled kernel is first called (`.compiled`), not with this
module: importing numba costs ~0.3 s, which a graph without a plant (validate, the control
graphs, most tests) need not pay."""

_numba = None
_pending: dict = {}
"""Kernels without their compiled form yet (in the order defined): each gets it when first
needed (`compiled_form`), all of them before the first compile in a process (a process that
only loads machine code from the cache makes ~150 fewer of numba's dispatchers: ~0.1 s)."""


def _load_numba():
    """Import numba (once), make every kernel so far jitable and give each its `.compiled`."""
    global _numba
    if _numba is None:
        import numba
        from numba.extending import overload

        if not numba.config.CACHE_DIR:
            # numba checks a cached function against its own file only, not the kernels it
            # inlined from other files nor the globals it baked in: a cache per revision of
            # blockflow's files the kernels depend on (`revision_files`: found by their
            # text, the same in every process whatever it imported first) keeps it from
            # going stale; an edit elsewhere (the runtime, the CLI) keeps the cache. (A
            # graph's own kernel files: in the generated source, `outside_digest`.)
            files = revision_files(Path(__file__).resolve().parents[1])
            revision = hashlib.sha1(b"".join(f.read_bytes() for f in files)).hexdigest()
            numba.config.CACHE_DIR = str(use_revision(cache_root(), revision[:12]))

        @overload(vector)
        def _vector_compiled(n):
            return lambda n: np.empty(n)

        for fn, impl in _twins:
            _overload_twin(fn, impl)

        _numba = numba
    return _numba


def compiled_form(fn):
    """`fn.compiled` as numba's dispatcher (numba loaded, the dispatcher made if not yet)."""
    _load_numba()
    if fn in _pending:
        _compile(fn)
    return fn.compiled


def _defines_kernels(path: Path, text: str) -> bool:
    return "@kernel" in text or "compiled_as(" in text or path.name == "jit.py"


_IMPORT = re.compile(r"\n(?:from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)"
                     r"|import[ \t]+([^\n#]*))")
"""A module-level import (at the start of a line: those bind the module's globals; the
text searched from a newline before its first, which is ~8 times faster than `^` and re.M)."""


def _imported(path: Path, text: str, package: str | None = None):
    """(module names, the names imported from them) of the module-level imports in `text`
    (the module at `path`, of `package` for a relative import): `from a.b import c, d` gives
    ("a.b", ["c", "d"]), `import a.b as x` ("a.b", [])."""
    for dots, module, names, plain in _IMPORT.findall("\n" + text):
        if plain:
            for name in plain.split(","):
                yield name.split()[0] if name.split() else "", []
            continue
        if dots:
            if package is None:
                continue
            base = package.split(".")[:len(package.split(".")) - len(dots) + 1]
            module = ".".join(base + ([module] if module else []))
        yield module, [n.split()[0] for n in names.strip("() \t").replace("\n", " ").split(",")
                       if n.split()]


def revision_files(package: Path) -> list[Path]:
    """The files of the package the kernels' machine code depends on: those that define
    kernels and every file they import at module level, and those import, ... (a kernel
    reads their globals: the Hall board's `ADC_MAX` from `blocks/omnimobot/robot.py`;
    numba bakes a global's value into the code)."""
    modules = {}                                    # dotted name → (file, its package, text)
    for path in package.rglob("*.py"):
        parts = path.relative_to(package.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = (path, ".".join(parts[:-1]),
                         path.read_text(encoding="utf-8", errors="replace"))
    todo = [name for name, (path, _, text) in modules.items() if _defines_kernels(path, text)]
    seen = set(todo)
    while todo:
        path, here, text = modules[todo.pop()]
        for module, names in _imported(path, text, here):
            for found in (module, *(f"{module}.{n}" for n in names)):
                if found in modules and found not in seen:
                    seen.add(found)
                    todo.append(found)
    return sorted(modules[name][0] for name in seen)


def outside_digest(module_name: str) -> str | None:
    """For a kernel module outside blockflow (a graph's `imports:` file): a digest of its
    file's text and of the files it imports at module level that are neither blockflow's nor
    installed (the graph's own helpers), transitively; None for blockflow's own (the cache
    revision covers those). The generated source of a segment that calls its kernels
    holds it: an edit makes new code, compiled again."""
    import sys
    import sysconfig
    if module_name.split(".")[0] == "blockflow":
        return None
    installed = tuple(str(Path(p).resolve()) for key in ("stdlib", "platstdlib", "purelib",
                                                         "platlib")
                      if (p := sysconfig.get_paths().get(key)))
    digest, seen, todo = hashlib.sha1(), set(), [module_name]
    while todo:
        module = sys.modules.get(todo.pop())
        path = getattr(module, "__file__", None)
        if path is None or path in seen or str(Path(path).resolve()).startswith(installed):
            continue
        seen.add(path)
        text = Path(path).read_text(encoding="utf-8", errors="replace")
        digest.update(text.encode())
        for imported, names in _imported(Path(path), text, module.__package__ or None):
            if imported.split(".")[0] != "blockflow":
                todo += [imported, *(f"{imported}.{n}" for n in names)]
    return digest.hexdigest()[:16]


KEEP_REVISIONS = 3
"""Caches of other source revisions kept beside the one in use (the most recently used)."""

IN_USE_S = 3600.0
"""A revision's cache used this recently is kept whatever its rank (another process, an
older checkout's, may be loading or writing it)."""


def use_revision(root: Path, revision: str, now: float | None = None) -> Path:
    """The cache folder of this source `revision` (`root/numba-REVISION`), marked used now
    (its modification time). When the folder is new (blockflow upgraded, a kernel edited),
    the caches of old revisions go: all but the `KEEP_REVISIONS` most recently used, unless
    used within `IN_USE_S` (each holds the machine code of every kernel and segment
    compiled with that revision: tens of MB for graphs/sim.yaml, never read again)."""
    folder = root / f"numba-{revision}"
    new = not folder.is_dir()
    now = time.time() if now is None else now
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder, (now, now))
    except OSError:               # a cache one may not write: numba says so when it caches
        return folder
    if new:
        others = []
        for other in root.glob("numba-*"):
            with contextlib.suppress(OSError):
                if other != folder and other.is_dir():
                    others.append((other.stat().st_mtime, other))
        others.sort(reverse=True)
        for used, other in others[KEEP_REVISIONS:]:
            if now - used > IN_USE_S:
                shutil.rmtree(other, ignore_errors=True)
    return folder


def cache_root() -> Path:
    """Where compiled code is cached: `$BLOCKFLOW_CACHE`, else `~/.cache/blockflow` (the
    generated domain modules and numba's machine code for them and for the kernels)."""
    root = os.environ.get("BLOCKFLOW_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "blockflow"


def generated_module(prefix: str, source: str):
    """Generated source as a module in a file of the cache (`cache_root()/generated`, named
    by the source's hash: numba caches a function by its file, so the same code is compiled
    once per machine), imported once per process."""
    import sys
    digest = hashlib.sha1(source.encode()).hexdigest()[:16]
    module = sys.modules.get(f"blockflow_{prefix}_{digest}")
    if module is not None:
        return module
    directory = cache_root() / "generated"
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{prefix}_{digest}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(source)
        tmp.replace(path)
    return generated_module_at(path)


def generated_module_at(path: Path):
    """The generated module in the file `path` (`generated_module`'s), imported once per
    process under its own name (`blockflow_` and the file's)."""
    import sys
    name = f"blockflow_{path.stem}"
    module = sys.modules.get(name)
    if module is not None:
        return module
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def load_numba():
    """numba, loaded (every kernel so far given its compiled form); None without it."""
    return _load_numba() if COMPILED else None


def _import_array_maths_without_blas_check() -> None:
    """Import numba's array maths with its BLAS probe answered "none".

    numba's first compile in a process (and, without `loads_light`, its first load from the
    cache) imports `numba.np.arraymath`, which probes for a BLAS by importing `scipy.linalg`
    when scipy is installed: 0.4-0.9 s of CPU on this machine, more than the rest of numba's
    start. The kernels use no BLAS
    (only `np.correlate`/`np.convolve` would take the BLAS path); a kernel that needs
    one (`np.dot`, `np.linalg`) still gets it, as numba then imports scipy itself."""
    import sys
    name = "scipy.linalg.cython_blas"
    if name in sys.modules or "numba.np.arraymath" in sys.modules:
        return
    sys.modules[name] = None                    # `import scipy.linalg.cython_blas` fails
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        if name in sys.modules and sys.modules[name] is None:
            del sys.modules[name]


def _slice_assignment_errors_unformatted() -> None:
    """Compile a slice assignment from an array (`y[a:b] = u`) with numba's constant error
    message for sizes that differ, not its message with both shapes.

    numba (0.59 on, numba/numba#9972) lowers that check through `raise_with_shape_context`,
    whose CPU overload formats the shapes with f-strings, `str.join` and `str(int)`: the
    first slice assignment compiled in a process then takes ~4 s (those string functions
    compiled), each further one ~0.2 s more than a loop. The first compile of graphs/sim.yaml
    has ~20 of them in every worker process. The message without the shapes is numba's own
    (its "generic" target's); a kernel's sizes are fixed when its domain is built, so the
    error means a bug in the kernel either way."""
    from numba.extending import overload
    from numba.np import arrayobj
    if not hasattr(arrayobj, "raise_with_shape_context"):
        return                                     # another numba: its own check

    def raise_with_shape_context(src_shapes, index_shape):
        raise NotImplementedError

    @overload(raise_with_shape_context)
    def _constant_message(src_shapes, index_shape):
        def impl(src_shapes, index_shape):
            raise ValueError("cannot assign slice from input of different size")
        return impl

    arrayobj.raise_with_shape_context = raise_with_shape_context


def _compile(fn):
    from numba.extending import register_jitable
    _pending.pop(fn, None)
    register_jitable(fn)
    fn.compiled = loads_light(_numba.njit(cache=True)(fn))


_twins: list = []
"""(Python function, its compiled form): `compiled_as`."""


def compiled_as(impl):
    """`@compiled_as(impl)` on a function f: kernels call f in Python and `impl` (plain
    Python that numba compiles, e.g. a `@kernel`) compiled. For a library function whose C
    form rounds otherwise (CPython's `math.hypot` is correctly rounded, the C library's is
    not): the two must agree bit for bit (a test holds them so)."""
    def decorate(fn):
        _twins.append((fn, impl))
        if _numba is not None:
            _overload_twin(fn, impl)
        return fn
    return decorate


def _overload_twin(fn, impl):
    import functools

    from numba.extending import overload
    overload(fn)(functools.wraps(impl)(lambda *args: impl))   # numba reads impl's signature


def kernel(fn):
    """`fn`, made callable from compiled kernels, with `fn.compiled` (see the module doc)."""
    if not COMPILED:
        fn.compiled = fn
    elif _prepared:
        _compile(fn)
    else:
        def load_and_call(*args):
            return compiled_form(fn)(*args)

        fn.compiled = load_and_call
        _pending[fn] = None
    return fn


def loads_light(dispatcher, before_compiling=None):
    """`dispatcher` (with numba's disk cache) loads a cached overload without numba's
    refresh of its typing and lowering registries first: they type and lower new code, and
    loading machine code needs only numba's runtime (0.3-0.4 s of CPU at the start of every
    process that loads a cached kernel). A miss prepares what compiling needs
    (`_before_compiling`, then `before_compiling()`), then numba compiles as always (its
    compiler refreshes them)."""
    cache = dispatcher._cache
    load = getattr(cache, "_load_overload", None)      # (no disk cache: numba's own path;
    guard = getattr(cache, "_guard_against_spurious_io_errors", None)   # another numba: too)
    if load is None or guard is None or "load_overload" in vars(cache):
        return dispatcher
    from numba.core.runtime import rtsys

    def load_overload(sig, target_context):
        rtsys.initialize(target_context)
        with guard():
            found = load(sig, target_context)
        if found is None:
            _before_compiling()
            if before_compiling is not None:
                before_compiling()
        return found

    cache.load_overload = load_overload
    return dispatcher


_prepared = False


def _before_compiling() -> None:
    """What the first compile in a process needs first (a process that only loads from the
    cache never imports numba's array maths): also every kernel jitable, as numba types a
    kernel's calls of the others by their names."""
    global _prepared
    if not _prepared:
        _prepared = True
        _import_array_maths_without_blas_check()
        _slice_assignment_errors_unformatted()
    for fn in list(_pending):
        _compile(fn)


def load_for(fn, *examples):
    """Load (or compile) `fn.compiled`'s machine code for the types of `examples` now, so
    that the first call with such arguments does not (~40 ms a function from the cache:
    a block whose Python tick calls it does this before a wall-clock run's first tick).
    The calls still dispatch on their arguments' types. Returns those types (numba's
    signature); None without numba."""
    numba = load_numba()
    if numba is None:
        return None
    signature = tuple(numba.typeof(a) for a in examples)
    compiled_form(fn).compile(signature)
    return signature


def entry(fn, *args):
    """`fn` compiled for exactly the types of `args` (examples of every later call), called
    through its compiled entry point: no type dispatch (~1 µs for 16 arguments instead of
    numba's ~2.5 µs). For a Python block calling its kernel each tick over arrays it made
    itself (float64 and int64, C-contiguous: the entry point does not check an array's
    type; `HallSensorSim._angles` checks the one it takes from another block); `fn` itself
    without numba."""
    signature = load_for(fn, *args)
    return fn if signature is None else fn.compiled.overloads[signature].entry_point


def entry_at_start(block, name: str, fn, *args):
    """`block.<name>` becomes `entry(fn, *args)`, made when the block starts (its `start`
    calls the returned function) or at its first call, whichever comes first: not at build,
    so `blockflow validate` loads no numba, and not in the first tick of a run, which on a
    wall clock must not wait for it."""
    def make():
        compiled = entry(fn, *args)
        setattr(block, name, compiled)
        return compiled

    def first_call(*call_args):
        return make()(*call_args)

    setattr(block, name, first_call)
    return make


def vector(n: int):
    """A new vector of n floats (unset): a list in Python, a float64 array compiled."""
    return [0.0] * n


def to_vector(values, compiled: bool = COMPILED):
    """`values` (a sequence or array of numbers) as a vector of the (compiled) path."""
    if compiled:
        return np.array(values, dtype=np.float64)
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


def integers(values, compiled: bool = COMPILED):
    """`values` (ints) as a vector of the (compiled) path: a list, or an int64 array."""
    return np.array(values, dtype=np.int64) if compiled else [int(v) for v in values]


def floats(v) -> list:
    """A vector's values as a list of Python floats."""
    return v.tolist() if isinstance(v, np.ndarray) else v


def constants(values, compiled: bool = COMPILED):
    """A named tuple of floats, bools and tuples of them as one vector of floats (the fields
    in order, a tuple's items one after another, a bool as 1.0 or 0.0; `offsets`)."""
    flat = []
    for value in values:
        if isinstance(value, tuple):
            flat.extend(value)
        else:
            flat.append(value)
    return to_vector([float(v) for v in flat], compiled)


def offsets(sizes) -> tuple[int, ...]:
    """The index of each field's first item in `constants`, then the vector's size, for the
    fields' sizes in order (1: a float, n: a tuple of n)."""
    at, out = 0, []
    for size in sizes:
        out.append(at)
        at += size
    return (*out, at)
