"""The domain compiler on small graphs: compiled runs equal interpreted ones (values and
timestamps), segments around Python blocks, retuning without recompiling, the finite check,
a graph run twice, and numba missing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from blockflow.compiler import domain as compiler
from blockflow.compiler.jit import COMPILED
from blockflow.graph import build_file
from blockflow.run import Executor

ROOT = Path(__file__).resolve().parents[2]
CHAIN = ROOT / "graphs" / "bench" / "chain50.yaml"
MIX = Path(__file__).parent / "graphs" / "mix.yaml"

needs_numba = pytest.mark.skipif(not COMPILED, reason="numba is not installed")


def run(path, compile, seconds=0.05, record=None, overrides=None, tune=None):
    graph = build_file(str(path), overrides)
    executor = Executor(graph, compile=compile)
    names = record or [f"{b}.y" for b in graph.blocks]
    for name in names:
        executor.record(name)
    if tune is not None:
        executor.tune(*tune[:1], at=tune[1])
    result = executor.run(seconds, "sim")
    assert result.error is None, result.error
    return executor, result, names


def assert_same_runs(a, b, names):
    for name in names:
        ta, va = a.signal(name)
        tb, vb = b.signal(name)
        np.testing.assert_array_equal(ta, tb, err_msg=name)
        np.testing.assert_array_equal(va, vb, err_msg=name)
        np.testing.assert_array_equal(a.stamps(name), b.stamps(name), err_msg=name)


@needs_numba
def test_chain50_runs_as_one_compiled_segment_with_the_interpreted_values_and_stamps():
    compiled, fast, names = run(CHAIN, True)
    _, slow, _ = run(CHAIN, False)
    assert_same_runs(fast, slow, names)
    domain = compiled.compiled["control"]
    assert len(domain.segments) == 1 and len(domain.compiled) == 51 and not domain.python
    assert fast.signal("g50.y")[1][-1] == pytest.approx(1.0001 ** 50)
    # the finite check only reads the segment's sum (not the check that sums outputs)
    assert compiled.calls["control"][-1].__qualname__ == "finite check (control, compiled)"


@needs_numba
def test_a_python_block_splits_the_domain_and_its_output_is_read_by_the_next_segment():
    compiled, fast, names = run(MIX, None)          # the file says compile: true
    _, slow, _ = run(MIX, False)
    assert_same_runs(fast, slow, names)
    domain = compiled.compiled["control"]
    assert domain.python == {"m": "no kernel"}
    assert len(domain.segments) == 2
    assert set(domain.compiled) == {"v", "ramp", "g1", "ge", "g2"}
    np.testing.assert_array_equal(fast.signal("ge.y")[1][-1], [0.5, -4.0])
    assert "m: no kernel" in domain.report()


@needs_numba
def test_a_retune_lands_at_the_next_tick_without_compiling_again():
    plain, first, _ = run(MIX, True, record=["g2.y"])
    before = compiler.COMPILATIONS
    retuned, tuned, _ = run(MIX, True, record=["g2.y", "ge.y"],
                            tune=({"g1.k": 4.0, "ge.k": [1.0, 1.0]}, 0.02))
    assert compiler.COMPILATIONS == before + 1       # at the start of the run, not at the retune
    assert retuned.compiled["control"].source == plain.compiled["control"].source
    t, y = tuned.signal("g2.y")
    assert set(y[t < 0.02]) == {-6.0} and set(y[t >= 0.02]) == {-16.0}
    t, v = tuned.signal("ge.y")
    np.testing.assert_array_equal(v[t >= 0.02], np.tile([1.0, 4.0], ((t >= 0.02).sum(), 1)))
    assert first.signal("g2.y")[1][-1] == -6.0


@needs_numba
def test_a_non_finite_output_of_a_compiled_block_is_found_and_named():
    graph = build_file(str(MIX), {})
    executor = Executor(graph, compile=True)
    executor.tune({"g1.k": 1e308}, at=0.01)            # 2 · 1e308 overflows to inf
    result = executor.run(0.05, "sim")
    assert result.nonfinite, "the inf was not found"
    found = result.nonfinite[0]
    assert (found.block, found.port) == ("g1", "y")
    assert found.t_ns == 10_000_000
    assert "g1" in str(result.error)


@needs_numba
def test_a_graph_runs_twice_the_same_and_its_call_lists_stay_as_built():
    graph = build_file(str(CHAIN))
    Executor(graph)                          # the graph's tuner puts its call first, once
    calls = list(graph.domains["control"].calls)
    outputs = []
    for compile in (True, False, True):
        executor = Executor(graph, compile=compile)
        executor.record("g50.y")
        result = executor.run(0.01, "sim")
        outputs.append(result.signal("g50.y")[1])
        assert graph.domains["control"].calls == calls
        assert type(graph.signal("g50.y")).__name__ == "Signal"     # plain again after it
        assert executor.tuner.on_change == []       # no hook syncing into a finished run
    np.testing.assert_array_equal(outputs[0], outputs[1])
    np.testing.assert_array_equal(outputs[0], outputs[2])


def test_without_numba_compile_runs_interpreted_with_one_warning(tmp_path):
    env = dict(os.environ, BLOCKFLOW_NO_NUMBA="1", PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-m", "blockflow", "run", str(MIX), "--compile",
                          "--summary", "json"], capture_output=True, text=True, env=env,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stderr.count("numba is not installed") == 1
    assert "0 blocks compiled" in out.stderr


@needs_numba
@pytest.mark.parametrize("compile", [False, True], ids=["interpreted", "compiled"])
def test_a_kernel_that_raises_in_a_compiled_segment_is_named(compile):
    sys.path.insert(0, str(ROOT / "tests"))
    import failing_block  # noqa: F401  (registers 'reciprocal')
    graph = build_file(str(Path(__file__).parent / "graphs" / "divide.yaml"))
    executor = Executor(graph, compile=compile)
    result = executor.run(0.05, "sim")
    assert isinstance(result.error, ZeroDivisionError)
    assert result.failed_block == "inverse"
    assert executor.stats["control"].ticks == 20                 # t = 0 .. 19 ms ran


@needs_numba
def test_a_graph_run_compiled_then_interpreted_writes_into_the_arrays_its_blocks_hold():
    """A buffered vector's own array gets its values back after a compiled run (a Python
    block that holds `self.y.value` writes into the signal its readers see again)."""
    graph = build_file(str(MIX))
    held = graph.signal("ge.y").value
    Executor(graph, compile=True).run(0.01, "sim")
    assert graph.signal("ge.y").value is held
    np.testing.assert_array_equal(held, [0.5, -4.0])


def test_the_stamp_plan_lists_roots_in_the_order_the_domain_meets_them():
    """A compiled domain's source (and so its cache entry) follows the stamp plan: the plan
    must not follow a set's order, which is by the Signals' ids and differs per process."""
    from blockflow import stamps
    from blockflow.signal import Signal
    roots = [Signal(f"r{i}") for i in range(40)]
    order = ["a", "b"]
    outputs = {"a": [(Signal("y"), "newest")], "b": [(Signal("z"), "newest")]}
    inputs = {"a": roots[:20], "b": [outputs["a"][0][0], *roots[20:]]}
    _, calls = stamps.plan(order, outputs, inputs)
    ((_, call),) = calls
    call_roots = [roots_ for roots_, _, _ in call.plan]
    assert [r.name for r in call_roots[0]] == [f"r{i}" for i in range(20)]
    assert [r.name for r in call_roots[1]] == [f"r{i}" for i in range(40)]


def test_a_domain_that_says_compile_false_is_not_compiled_even_with_compile(tmp_path, capsys):
    """`--compile` compiles every domain but one that says `compile: false` (graphs/sim.yaml's
    laser domain: Python devices, nothing its kernels would buy), and says so."""
    from blockflow.cli import main
    path = tmp_path / "two.yaml"
    path.write_text("blockflow: 1\nname: two\n"
                    "domains:\n  fast: {period: 1ms}\n  slow: {period: 10ms, compile: false}\n"
                    "blocks:\n"
                    "  a: {type: constant, domain: fast, params: {value: 1.0}}\n"
                    "  b: {type: gain, domain: fast, params: {k: 2.0}, inputs: {u: a.y}}\n"
                    "  c: {type: constant, domain: slow, params: {value: 3.0}}\n"
                    "  d: {type: gain, domain: slow, params: {k: 2.0}, inputs: {u: c.y}}\n")
    graph = build_file(str(path))
    assert [d.name for d in Executor(graph, compile=True).compiles()] == ["fast"]
    assert Executor(graph).compiles() == [] and Executor(graph, compile=False).compiles() == []
    executor = Executor(graph, compile=True)
    assert executor.run(0.02, "sim").error is None
    assert set(executor.compiled) == {"fast"}
    assert graph.signal("d.y").value == 6.0
    assert main(["run", str(path), "--compile", "--duration", "0.02"]) == 0
    said = capsys.readouterr()
    assert "domain 'slow': not compiled (the graph says compile: false)" in said.out + said.err
