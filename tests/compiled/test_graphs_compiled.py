"""Every graph under graphs/ records the same compiled as interpreted (issue 16).

Bit for bit: the kernels run the same floating-point operations in the same order on both
paths (numba without fastmath), so every output and every timestamp must be equal. (Where
a kernel's compiled maths may round differently its own differential test in tests/compiled/
states the tolerance; a graph comparison still holds them within 1e-12.) graphs/sim.yaml is
compared with the session's interpreted run of every output (`sim_everything`, the
reference run's); graphs/omnimobot.yaml needs the robot: its control domain is compiled
(not run) and must compile its kernel blocks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from blockflow.compiler import compile_calls
from blockflow.compiler.jit import COMPILED
from blockflow.graph import build_file
from blockflow.run import Executor
from tests.data.make_sim_reference import record_everything

ROOT = Path(__file__).resolve().parents[2]
SIM = str(ROOT / "graphs" / "sim.yaml")
RUNNABLE = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "graphs").rglob("*.yaml")
                  if p.parent.name not in ("control", "worlds", "sweeps")
                  and p.name not in ("sim.yaml", "omnimobot.yaml"))

pytestmark = pytest.mark.skipif(not COMPILED, reason="numba is not installed")


def everything(path: str, compile: bool, seconds: float | None = None):
    result = record_everything(str(ROOT / path), duration=seconds, compile=compile)
    assert result.error is None, result.error
    return result


def assert_same(compiled, interpreted, tolerance: float = 0.0):
    assert sorted(compiled.recorders) == sorted(interpreted.recorders)
    differ = []
    for name in interpreted.recorders:
        a, b = compiled.recorders[name], interpreted.recorders[name]
        values_a, values_b = a.values[:a.count], b.values[:b.count]
        np.testing.assert_array_equal(a.stamps[:a.count], b.stamps[:b.count], err_msg=name)
        if not np.array_equal(values_a, values_b, equal_nan=True):
            differ.append(name)
            np.testing.assert_allclose(values_a, values_b, rtol=0, atol=1e-12, err_msg=name)
    assert not differ, f"outputs that differ (within 1e-12): {differ}"


@pytest.mark.slow
@pytest.mark.parametrize("path", RUNNABLE + [pytest.param(
    "graphs/sim.yaml", marks=pytest.mark.session_run("sim_everything"))])
def test_a_graph_records_the_same_compiled_and_interpreted(path, request):
    if path == "graphs/sim.yaml":          # the session's interpreted run, the whole file
        interpreted = request.getfixturevalue("sim_everything")
        compiled = everything(path, True)
    else:
        graph = build_file(str(ROOT / path))
        seconds = min(graph.loaded.spec.run.duration or 2.0, 3.0)
        compiled, interpreted = everything(path, True, seconds), everything(path, False, seconds)
    assert_same(compiled, interpreted)


def test_the_robot_graphs_control_domain_compiles_its_kernel_blocks():
    graph = build_file(str(ROOT / "graphs" / "omnimobot.yaml"))
    executor = Executor(graph)                  # the tuner's call, as in a run
    domain = graph.domains["control"]
    compiled = compile_calls(graph, domain, list(domain.calls))
    try:
        assert compiled.segments, compiled.report()
        kernels = {b.name for b in domain.order if b.kernels and not type(b).transition}
        assert kernels <= set(compiled.compiled), compiled.report()
    finally:
        compiled.release()
        del executor
