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
import time

from .. import stamps
from . import jit

_warned = False


def _interpreted(domain, calls: list, why: str):
    """The domain as it is, every block in Python for `why`."""
    from .domain import CompiledDomain
    result = CompiledDomain(domain.name, list(calls))
    result.python = {b.name: why for b in domain.order}
    return result


def compile_calls(graph, domain, calls: list):
    """The domain's `CompiledDomain` for this call list (interpreted, with one warning,
    when numba is missing or switched off)."""
    return compile_domains(graph, [(domain, calls)])[domain.name]


def compile_domains(graph, domains: list, stopped=None) -> dict:
    """Domain name → its `CompiledDomain`, for (domain, call list) pairs: every domain's
    segments planned first, those not in the cache yet compiled side by side
    (`machine.compile_side_by_side`; said on stderr, as it takes a while), then each domain
    loaded and bound to its memory. `stopped()` true (a Ctrl-C while they compile): the
    domains as they are, interpreted (the functions a worker is compiling are finished for
    the next run; no other is begun)."""
    from . import machine
    planned = {domain.name: _plan(graph, domain, calls) for domain, calls in domains}
    todo = machine.missing([f for plan in planned.values() for f in plan.functions])
    if todo:
        lacking = [name for name, plan in planned.items()
                   if any(f in todo for f in plan.functions)]
        print(f"compiling domain{'s' if len(lacking) > 1 else ''} "
              f"{', '.join(repr(name) for name in lacking)} to machine code (numba): the "
              f"first time on this machine takes half a minute or more; later runs load it from the "
              f"cache ({jit.cache_root()}) ...", file=sys.stderr, flush=True)
        started = time.perf_counter()
        compiled = machine.compile_side_by_side(jit.load_numba(), todo, stopped)
        seconds = time.perf_counter() - started
        if stopped is not None and stopped():
            return {domain.name: _interpreted(domain, calls, "the run was stopped while it "
                                                              "compiled")
                    for domain, calls in domains}
        for plan in planned.values():
            if plan.compiler is not None and any(f in todo for f in plan.functions):
                plan.compiler.fresh = any(f in compiled for f in plan.functions)
                plan.compiler.shared_seconds = seconds
    return {name: plan.finish() for name, plan in planned.items()}


def _plan(graph, domain, calls: list):
    global _warned
    from .domain import Planned, plan_domain
    if not jit.COMPILED:
        if not _warned:
            _warned = True
            print("warning: compile: numba is not installed (pip install -e '.[fast]') or "
                  "BLOCKFLOW_NO_NUMBA is set; the domains run interpreted", file=sys.stderr)
        return Planned(_interpreted(domain, calls, "numba is not available"))
    policies = {}
    for block in domain.order:
        try:
            _, outputs = type(block).ports(block.p)
        except Exception:
            continue
        policies[block.name] = {spec.name: stamps.policy(type(block), spec) for spec in outputs}
    return plan_domain(domain, calls, graph, policies)
