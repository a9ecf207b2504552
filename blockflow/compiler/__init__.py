"""Compiled domains: a domain's tick as machine code, its blocks still written once in Python.

- `jit`: the `@kernel` decorator (plain Python that numba compiles, the `[fast]` extra);
- `contract`: how a block declares its kernels (`Kernel(fn, "args -> outputs")`) and the
  interpreted call made from that declaration;
- `memory`: the one array a compiled domain's signals, stamps, params and state live in;
- `domain`: the compiler: the call list → compiled segments and the Python calls between.
- `machine`: generated source → machine code (numba's cache, a module's functions compiled
  side by side in worker processes).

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
    return compile_domains(graph, [(domain, calls)])[domain.name]


def compile_domains(graph, domains: list) -> dict:
    """Domain name → its `CompiledDomain`, for (domain, call list) pairs: every domain's
    segments planned first, those not in the cache yet compiled side by side
    (`machine.compile_side_by_side`), then each domain bound to its memory."""
    from .machine import compile_side_by_side
    notice = threading.Timer(SLOW_COMPILE_S, print, args=(
        f"compiling domain{'s' if len(domains) > 1 else ''} "
        f"{', '.join(repr(d.name) for d, _ in domains)} to machine code "
        f"(numba): the first time on this machine takes about a minute; later runs load it "
        f"from the cache ({jit.cache_root()}) ...",), kwargs={"file": sys.stderr, "flush": True})
    notice.daemon = True
    notice.start()
    try:
        planned = {domain.name: _plan(graph, domain, calls) for domain, calls in domains}
        functions = [f for p in planned.values() for f in p.functions]
        if functions:
            fresh = {(m.__name__, n) for m, n in compile_side_by_side(jit.load_numba(), functions)}
            for plan in planned.values():
                if plan.compiler is not None:
                    plan.compiler.fresh = any((m.__name__, n) in fresh for m, n in plan.functions)
        return {name: plan.finish() for name, plan in planned.items()}
    finally:
        notice.cancel()


def _plan(graph, domain, calls: list):
    global _warned
    from .domain import CompiledDomain, Planned, plan_domain
    if not jit.COMPILED:
        if not _warned:
            _warned = True
            print("warning: compile: numba is not installed (pip install -e '.[fast]') or "
                  "BLOCKFLOW_NO_NUMBA is set; the domains run interpreted", file=sys.stderr)
        result = CompiledDomain(domain.name, list(calls))
        result.python = {b.name: "numba is not available" for b in domain.order}
        return Planned(result)
    policies = {}
    for block in domain.order:
        try:
            _, outputs = type(block).ports(block.p)
        except Exception:
            continue
        policies[block.name] = {spec.name: stamps.policy(type(block), spec) for spec in outputs}
    return plan_domain(domain, calls, graph, policies)
