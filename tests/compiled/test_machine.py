"""Generated source → machine code (blockflow/compiler/machine.py): the functions a run lacks
are compiled by worker processes side by side, then load; a worker works only with the
caller's blockflow; a first compile says so, a cached start does not."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from blockflow.compiler.jit import COMPILED

REPO = Path(__file__).resolve().parents[2]
needs_numba = pytest.mark.skipif(not COMPILED, reason="numba is not installed")
two_cores = pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="one core: no workers")

SCRIPT = r"""
import json
from blockflow.compiler import jit
from blockflow.compiler.machine import compile_side_by_side, machine_code, missing, segment_signature
import numpy as np
numba = jit.load_numba()
source = "def segment0(m, t):\n    m[0] = t\n\n\ndef segment1(m, t):\n    m[1] = 2.0 * t\n"
module = jit.generated_module("domain", source)
functions = [(module, "segment0"), (module, "segment1")]
lacking = [name for _, name in missing(functions + functions)]
compiled = [name for _, name in compile_side_by_side(numba, missing(functions))]
loaded = [machine_code(numba, module, name, segment_signature(numba))[1] for _, name in functions]
m = np.zeros(2)
for _, name in functions:
    machine_code(numba, module, name, segment_signature(numba))[0](m, 3)
print(json.dumps({"lacking": lacking, "compiled": compiled, "loaded": loaded, "m": m.tolist(),
                  "again": [n for _, n in missing(functions)], "file": module.__file__}))
"""


def _python(code: str, cache: Path, **env) -> subprocess.CompletedProcess:
    env = dict(os.environ, BLOCKFLOW_CACHE=str(cache), **env)
    env.pop("NUMBA_CACHE_DIR", None)
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300)


@needs_numba
@two_cores
def test_functions_not_cached_are_compiled_by_workers_side_by_side_then_load(tmp_path):
    done = _python(SCRIPT, tmp_path)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["lacking"] == ["segment0", "segment1"]           # once each
    assert out["compiled"] == ["segment0", "segment1"]          # by two workers
    assert out["loaded"] == [True, True]        # this process found both in the cache they wrote
    assert out["m"] == [3.0, 6.0]
    assert out["again"] == []                                   # nothing lacking any more


WORKER = [sys.executable, "-P", "-m", "blockflow.compiler.machine"]


def _worker_env(cache: Path, package: str) -> dict:
    env = dict(os.environ, BLOCKFLOW_CACHE=str(cache), BLOCKFLOW_PACKAGE=package,
               NUMBA_CACHE_DIR=str(cache / "numba"))
    return env


@needs_numba
def test_a_worker_refuses_another_blockflow_than_its_callers(tmp_path):
    generated = tmp_path / "generated"
    generated.mkdir()
    path = generated / "domain_0123456789abcdef.py"
    path.write_text("def segment0(m, t):\n    m[0] = t\n")
    done = subprocess.run(WORKER, cwd=REPO, env=_worker_env(tmp_path, "/elsewhere/blockflow"),
                          input=json.dumps([str(path), "segment0"]) + "\n",
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and done.stdout == ""
    assert not list(tmp_path.rglob("compiled/*/*"))            # no marker: the caller compiles


@needs_numba
def test_a_worker_compiles_function_after_function_and_answers_each(tmp_path):
    """One worker process, handed three functions and one again: it answers each on its own
    line (a failed compile is said and the next compiles); what the module printed when it was
    imported goes to stderr, not among the answers."""
    generated = tmp_path / "generated"
    generated.mkdir()
    path = generated / "domain_0123456789abcdef.py"
    path.write_text("print('noise')\n\n\ndef segment0(m, t):\n    m[0] = t\n\n\n"
                    "def segment1(m, t):\n    m[0] = undefined_name\n\n\n"
                    "def segment2(m, t):\n    m[1] = 2.0 * t\n")
    lines = "".join(json.dumps([str(path), name]) + "\n"
                    for name in ("segment0", "segment1", "segment2", "segment0"))
    package = str(REPO / "blockflow")
    done = subprocess.run(WORKER, cwd=REPO, env=_worker_env(tmp_path, package), input=lines,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n") == ["0", "2", "0", "10", ""]   # compiled, failed, compiled, found
    markers = sorted(p.name.split(".")[1] for p in tmp_path.rglob("compiled/*/*"))
    assert markers == ["segment0", "segment2"]


GRAPH = """
blockflow: 1
domains: {control: {period: 1ms, compile: true}}
blocks:
  source: {type: constant, params: {value: 2.0}}
  twice: {type: gain, params: {k: 2.0}, inputs: {u: source.y}}
"""


@needs_numba
def test_a_first_compile_says_so_and_a_cached_start_says_nothing(tmp_path):
    graph = tmp_path / "g.yaml"
    graph.write_text(GRAPH)
    run = ("import sys\nfrom blockflow.cli import main\n"
           f"sys.exit(main(['run', {str(graph)!r}, '--duration', '0.01']))")
    first, second = _python(run, tmp_path / "cache"), _python(run, tmp_path / "cache")
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert first.stderr.count("compiling domain 'control' to machine code (numba)") == 1
    assert "compiling" not in second.stderr
    assert "(compiled in" in first.stdout and "(from the cache in" in second.stdout


KERNEL_FILE = """
from blockflow.block import Block, Input, Output
from blockflow.compiler.contract import Kernel
from blockflow.compiler.jit import kernel
from blockflow.registry import register


@kernel
def mul(k, u):
    return k * u {extra}


@register("{name}")
class MyGain(Block):
    u = Input(())
    y = Output(())

    def setup(self):
        self._k = 1.5
        self.kernels = {{"step": Kernel(mul, "_k, u -> y")}}
"""


@needs_numba
def test_a_graphs_own_kernels_compile_as_the_caller_imported_them(tmp_path):
    """A worker process would import modules by name from its own working directory: a
    graph's kernel module shadowed there compiled other code into the cache (found in
    review). The graph's own kernels are compiled by the caller."""
    graph_dir, elsewhere = tmp_path / "graph", tmp_path / "elsewhere"
    graph_dir.mkdir(), elsewhere.mkdir()
    (graph_dir / "mylib.py").write_text(KERNEL_FILE.format(extra="", name="my_gain_a"))
    (elsewhere / "mylib.py").write_text(KERNEL_FILE.format(extra="+ 1000.0", name="my_gain_a"))
    (graph_dir / "g.yaml").write_text(
        "blockflow: 1\nimports: [mylib]\ndomains: {control: {period: 1ms}}\nblocks:\n"
        "  two: {type: constant, params: {value: 2.0}}\n"
        "  g1: {type: my_gain_a, inputs: {u: two.y}}\n"
        "  cut: {type: noise, params: {std: 0.0}}\n"        # a Python block: two segments
        "  g2: {type: my_gain_a, inputs: {u: g1.y}}\n"
        "  g3: {type: gain, params: {k: -2.0}, inputs: {u: g2.y}}\n")
    run = ("import json, sys\nfrom blockflow.run import simulate\n"
           f"print(json.dumps([simulate({str(graph_dir / 'g.yaml')!r}, 0.003, record=['g3.y'], "
           "compile=c).signal('g3.y')[1][-1] for c in (False, True, True)]))")
    env = dict(os.environ, BLOCKFLOW_CACHE=str(tmp_path / "cache"), PYTHONPATH=str(REPO))
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", run], cwd=elsewhere, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == [-9.0, -9.0, -9.0]


def test_the_workers_take_the_longest_compile_first():
    """`largest_first` orders a module's functions by the bytecode they and the kernels they
    call hold: a segment calling the robot plant's kernel, then one calling a gain, then one
    of a single statement, whatever their order in the module."""
    from blockflow.compiler import jit
    from blockflow.compiler.machine import largest_first
    source = ("from blockflow.sim.robot_plant import robot_update as _k0\n"
              "from blockflow.blocks.core.math import gain_elementwise as _k1\n\n\n"
              "def segment0(m, t):\n    m[0] = t\n\n\n"
              "def segment1(m, t):\n    _k1(m, m, m)\n\n\n"
              "def segment2(m, t):\n    _k0(m, m, m, m, m, m, m, m, 0, t, m, m, 0.0, 0.0, 0.0, m,"
              " 0.0, 1)\n")
    module = jit.generated_module("order", source)
    functions = [(module, f"segment{i}") for i in range(3)]
    assert [name for _, name in largest_first(functions)] == ["segment2", "segment1", "segment0"]


STOPPED = r"""
import json
from blockflow.compiler import compile_domains, jit
from blockflow.compiler.machine import compile_side_by_side, missing
from blockflow.graph import build_file
numba = jit.load_numba()
source = "def segment0(m, t):\n    m[0] = t\n\n\ndef segment1(m, t):\n    m[1] = 2.0 * t\n"
module = jit.generated_module("domain", source)
functions = [(module, "segment0"), (module, "segment1")]
handed = compile_side_by_side(numba, missing(functions), stopped=lambda: True)
graph = build_file(GRAPH)
(domain,) = graph.domains.values()
result = compile_domains(graph, [(domain, list(domain.calls))], stopped=lambda: True)["control"]
print(json.dumps({"handed": handed, "lacking": [n for _, n in missing(functions)],
                  "compiled": result.compiled, "python": sorted(set(result.python.values()))}))
"""


@needs_numba
def test_a_stop_while_the_domains_compile_hands_out_nothing_more_and_runs_them_interpreted(
        tmp_path):
    """A Ctrl-C during a first compile (the CLI's signal handler asks the executor to stop):
    no function is handed out any more and the domains come back interpreted, at once; the
    functions left stay uncompiled (it compiled all of them, ~30 s, before the stop)."""
    graph = tmp_path / "g.yaml"
    graph.write_text(GRAPH)
    done = _python(STOPPED.replace("GRAPH)", f"{str(graph)!r})"), tmp_path / "cache")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out == {"handed": [], "lacking": ["segment0", "segment1"], "compiled": [],
                   "python": ["the run was stopped while it compiled"]}
