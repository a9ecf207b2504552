"""Compiled domains: a domain's tick as machine code, its blocks still written once in Python.

- `jit`: the `@kernel` decorator (plain Python that numba compiles, the `[fast]` extra);
- `contract`: how a block declares its kernels (`Kernel(fn, "args -> outputs")`) and the
  interpreted call made from that declaration;
- `memory`: the one array a compiled domain's signals, stamps, params and state live in;
- `domain`: the compiler: the call list → compiled segments and the Python calls between.

A domain says `compile: true` (or `blockflow run --compile`); without numba it runs
interpreted, with one warning.
"""

from __future__ import annotations

import sys
import threading

from .. import stamps
from . import jit

_warned = False

SLOW_COMPILE_S = 1.0
"""A domain that takes longer than this to compile (or load) says so on stderr, once: the
first compile of a graph's structure on a machine takes about a minute, and a run that
prints nothing for that long looks hung."""


def compile_calls(graph, domain, calls: list):
    """The domain's `CompiledDomain` for this call list (interpreted, with one warning,
    when numba is missing or switched off)."""
    global _warned
    from .domain import CompiledDomain, compile_domain
    if not jit.COMPILED:
        if not _warned:
            _warned = True
            print("warning: compile: numba is not installed (pip install -e '.[fast]') or "
                  "BLOCKFLOW_NO_NUMBA is set; the domains run interpreted", file=sys.stderr)
        result = CompiledDomain(domain.name, list(calls))
        result.python = {b.name: "numba is not available" for b in domain.order}
        return result
    policies = {}
    for block in domain.order:
        try:
            _, outputs = type(block).ports(block.p)
        except Exception:
            continue
        policies[block.name] = {spec.name: stamps.policy(type(block), spec) for spec in outputs}
    notice = threading.Timer(SLOW_COMPILE_S, print, args=(
        f"compiling domain '{domain.name}' to machine code (numba): the first time on this "
        f"machine takes about a minute; later runs load it from the cache "
        f"({jit.cache_root()}) ...",), kwargs={"file": sys.stderr, "flush": True})
    notice.daemon = True
    notice.start()
    try:
        return compile_domain(domain, calls, graph, policies)
    finally:
        notice.cancel()
