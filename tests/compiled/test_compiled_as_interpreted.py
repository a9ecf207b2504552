"""A compiled run as the same graph interpreted, where they once differed (found in review):
a tick after a kernel raised under a safety system, the finite check of vector outputs, a
Python output that is no number read by a segment, a retune of an int the code holds as a
literal; and the compiled code made again when a file it depends on is edited."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from blockflow.block import Block, BlockParams, Input, Output
from blockflow.compiler.contract import Kernel
from blockflow.compiler.jit import kernel
from blockflow.graph import build_file
from blockflow.registry import register
from blockflow.signal import OutputShapeError
from blockflow.run import Executor

from .two_runs import needs_numba

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))
import failing_block  # noqa: E402,F401  (registers 'reciprocal')

LEVELS = """\
safety: 1
name: err
start: Running
fault: {event: Fault}
outputs:
  lamp: {target: null}
events:
  Fault: {}
levels:
  Running:
    number: 300
    outputs: {lamp: 1}
    events: {Fault: Emergency}
  Emergency:
    number: 100
    outputs: {lamp: 0}
    events: {}
"""


@kernel
def repeat_add(n, u):
    y = 0.0
    for _ in range(n):
        y += u
    return y


@register("review_times")
class Times(Block):
    """y = n u by n additions, n = round(factor): an int its kernel reads (a literal
    compiled) from a float param."""

    class Params(BlockParams):
        factor: float = 2.0
        gain: float = 1.0

    u = Input(())
    y = Output(())
    kernels = {"step": Kernel(repeat_add, "_n, u -> y")}

    def setup(self):
        self._n = int(round(self.p.factor))

    def retune(self, changed):
        self._n = int(round(self.p.factor))


@register("review_glitch")
class Glitch(Block):
    """A Python source whose output is `bad` from its fourth tick on (a device that lost
    its data)."""

    y = Output(())
    bad = None

    def setup(self):
        self.k = 0

    def step(self, t):
        self.k += 1
        self.y.value = 1.0 if self.k < 4 else self.bad


def _graph(tmp_path, blocks: str, safety: bool = False) -> str:
    path = tmp_path / "graph.yaml"
    if safety:
        (tmp_path / "levels.yaml").write_text(LEVELS)
    path.write_text("blockflow: 1\nname: review\n" + ("safety: levels.yaml\n" if safety else "")
                    + "domains:\n  control: {period: 1ms, compile: true}\nblocks:\n"
                    + textwrap.indent(textwrap.dedent(blocks).strip(), "  ") + "\n")
    return str(path)


def _both(path: str, seconds: float, record: list[str], before=None):
    """(executor, result) interpreted, then compiled."""
    runs = []
    for compile in (False, True):
        executor = Executor(build_file(path), compile=compile)
        for name in record:
            executor.record(name)
        if before is not None:
            before(executor)
        runs.append((executor, executor.run(seconds, "sim")))
    return runs


def _same(a, b, names):
    for name in names:
        np.testing.assert_array_equal(a.signal(name)[0], b.signal(name)[0], err_msg=name)
        np.testing.assert_array_equal(a.signal(name)[1], b.signal(name)[1], err_msg=name)
        np.testing.assert_array_equal(a.stamps(name), b.stamps(name), err_msg=name)


@needs_numba
def test_after_a_kernel_raised_under_a_safety_system_the_rest_of_its_segment_ticks(tmp_path):
    """The blocks after the failing kernel still step and update in that tick (the ramp's
    integrator, the clock's stamp), as interpreted: one fault, not one per tick."""
    path = _graph(tmp_path, """
        one: {type: constant, params: {value: 1000.0}}
        ramp: {type: integrator, params: {initial: -3.0}, inputs: {u: one.y}}
        inverse: {type: reciprocal, inputs: {u: ramp.y}}
        after: {type: gain, params: {k: 2.0}, inputs: {u: ramp.y}}
        tau: {type: clock}
        """, safety=True)
    names = ["ramp.y", "inverse.y", "after.y", "tau.y"]
    (slow, interpreted), (fast, compiled) = _both(path, 0.006, names)
    assert fast.compiled["control"].compiled == ["one", "ramp", "inverse", "after", "tau"]
    assert interpreted.error is None and compiled.error is None
    _same(interpreted, compiled, names)
    assert compiled.signal("after.y")[1].tolist() == [-6, -4, -2, 0, 2, 4, 6]
    for executor in (slow, fast):
        safety = executor.graph.safety
        assert safety.fault_count == 1
        assert "exception in block 'inverse'" in safety.summary()["faults"]


@needs_numba
def test_a_vector_output_infinite_between_the_array_checks_is_not_found_either_way(tmp_path):
    """Vector outputs are checked every `finite.ARRAY_EVERY` ticks on both paths: q.y is
    inf at tick 3 only, found by neither; an inf from tick 3 on is found at tick 8 by both."""
    blocks = """
        one: {type: constant, params: {value: 1000.0}}
        ramp: {type: integrator, params: {initial: -3.0}, inputs: {u: one.y}}
        low: {type: saturation, params: {lower: -10.0, upper: UPPER}, inputs: {u: ramp.y}}
        ones: {type: constant, params: {value: 1.0}}
        den: {type: mux, params: {sizes: [1, 1]}, inputs: {u0: low.y, u1: ones.y}}
        num: {type: constant, params: {value: [1.0, 1.0]}}
        q: {type: product, params: {ops: "*/"}, inputs: {u0: num.y, u1: den.y}}
        """
    with np.errstate(divide="ignore"):
        (_, interpreted), (fast, compiled) = _both(
            _graph(tmp_path, blocks.replace("UPPER", "10.0")), 0.02, ["q.y"])
    assert "q" in fast.compiled["control"].compiled
    assert interpreted.error is None and compiled.error is None, compiled.error
    assert compiled.nonfinite == [] and np.isinf(compiled.signal("q.y")[1][3, 0])
    _same(interpreted, compiled, ["q.y"])
    with np.errstate(divide="ignore"):                  # 1/0 from tick 3 on
        (_, interpreted), (_, compiled) = _both(
            _graph(tmp_path, blocks.replace("UPPER", "0.0")), 0.02, ["q.y"])
    for result in (interpreted, compiled):
        assert [(f.block, f.port, f.t_ns) for f in result.nonfinite] == [("q", "y", 8_000_000)]


@needs_numba
@pytest.mark.parametrize("bad", [None, "no data"], ids=["None", "a string"])
def test_a_python_output_that_is_no_number_fails_the_kernel_that_reads_it(tmp_path, bad):
    """The segment's copy-in of it raises (None too, not NaN in the memory); the segment
    then runs in Python, and the block that wrote the value is named (its output is no
    number: OutputShapeError), as interpreted (not the last kernel that ran, in another
    segment, nor the gain that could not take it)."""
    path = _graph(tmp_path, """
        unrelated: {type: sine, params: {frequency: 1.0}}
        src: {type: review_glitch}
        g: {type: gain, params: {k: 2.0}, inputs: {u: src.y}}
        h: {type: gain, params: {k: 2.0}, inputs: {u: unrelated.y}}
        """)
    Glitch.bad = bad
    try:
        (slow, interpreted), (fast, compiled) = _both(path, 0.01, [])
    finally:
        Glitch.bad = None
    assert len(fast.compiled["control"].segments) == 2
    assert type(compiled.error) is type(interpreted.error) is OutputShapeError
    assert str(compiled.error) == str(interpreted.error)
    assert compiled.failed_block == interpreted.failed_block == "src"
    assert fast.failed_ns == slow.failed_ns == 3_000_000
    assert compiled.nonfinite == []


@needs_numba
def test_a_retune_that_changes_an_int_the_compiled_code_holds_is_refused(tmp_path):
    """Interpreted, x.factor 5 makes the block add 5 times; compiled, its `_n` is a literal of
    the code: the retune is refused, said, and changes nothing (not logged as applied while
    the code goes on adding twice). One that keeps `_n` lands on both."""
    path = _graph(tmp_path, """
        c: {type: constant, params: {value: 1.0}}
        x: {type: review_times, inputs: {u: c.y}}
        """)
    replies = []

    def before(executor):
        replies.append((executor.tune({"x.factor": 5.0}, at=0.005),
                        executor.tune({"x.factor": 2.2}, at=0.006)))

    (_, interpreted), (_, compiled) = _both(path, 0.01, ["x.y"], before)
    assert interpreted.signal("x.y")[1].tolist() == [2.0] * 5 + [5.0] + [2.0] * 5
    assert [c[3:] for c in interpreted.tuning] == [(2.0, 5.0), (5.0, 2.2)]
    (refused, kept) = replies[1]
    assert refused.refused == ["x.factor: changes the compiled code (x._n: 2 -> 5, a literal "
                               "there): not retunable while compiled"]
    assert refused.applied == [] and kept.ok
    assert [c[3:] for c in compiled.tuning] == [(2.0, 2.2)]
    assert compiled.signal("x.y")[1].tolist() == [2.0] * 11


@needs_numba
def test_a_retune_refused_while_compiled_is_refused_when_it_is_asked(tmp_path):
    """While the compiled run runs, the change is checked on a trial instance: refused at
    once, nothing queued."""
    path = _graph(tmp_path, """
        c: {type: constant, params: {value: 1.0}}
        x: {type: review_times, inputs: {u: c.y}}
        """)
    executor = Executor(build_file(path), compile=True)
    replies = []

    def at_tick(domain, t):
        if t == 2_000_000:
            replies.append(executor.tune({"x.factor": 3.0}))
            replies.append(executor.tune({"x.gain": 3.0}))

    executor.on_tick.append(at_tick)
    executor.run(0.005, "sim")
    assert not replies[0].pending and "not retunable while compiled" in str(replies[0])
    assert replies[1].ok


def _python(code: str, env: dict, cwd) -> str:
    env = {**{k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}, **env}
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout.strip().splitlines()[-1]


@needs_numba
@pytest.mark.wall
def test_the_cache_revision_covers_the_files_whose_globals_kernels_read(tmp_path):
    """The Hall board's kernel reads ADC_MAX, defined in blocks/omnimobot/robot.py (no
    kernel there): editing it is a new revision, as editing a kernel is; editing the
    runtime is not (a copy of the package: nothing here changes)."""
    tree = tmp_path / "tree"
    shutil.copytree(REPO / "blockflow", tree / "blockflow",
                    ignore=shutil.ignore_patterns("__pycache__"))
    code = "from blockflow.compiler import jit; print(jit.load_numba().config.CACHE_DIR)"
    env = {"PYTHONPATH": str(tree), "BLOCKFLOW_CACHE": str(tmp_path / "cache")}

    def revision():
        return _python(code, env, tmp_path)

    def edit(relative, old, new):
        path = tree / "blockflow" / relative
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new))

    shipped = revision()
    edit("run.py", "SPIN_NS = 200_000", "SPIN_NS = 300_000")
    assert revision() == shipped
    edit("blocks/omnimobot/robot.py", "ADC_MAX = 4095.0", "ADC_MAX = 1000.0")
    assert revision() != shipped


@needs_numba
@pytest.mark.wall
@pytest.mark.slow
def test_a_graphs_own_kernel_edited_compiles_again_when_numba_was_loaded_first(tmp_path):
    """A long-lived process (a notebook, a test session) has numba loaded before it builds
    the graph: its kernel file's edit between two such processes makes new code."""
    folder = tmp_path / "graph"
    folder.mkdir()
    block = textwrap.dedent('''
        from blockflow.block import Block, Input, Output
        from blockflow.compiler.contract import Kernel
        from blockflow.compiler.jit import kernel
        from blockflow.registry import register

        @kernel
        def scale_kernel(u):
            return {K} * u

        @register("review_scale")
        class Scale(Block):
            u = Input(())
            y = Output(())
            kernels = {{"step": Kernel(scale_kernel, "u -> y")}}
        ''')
    (folder / "my_kernels.py").write_text(block.format(K="2.0"))
    (folder / "g.yaml").write_text(
        "blockflow: 1\nimports: [my_kernels.py]\ndomains: {control: {period: 1ms, "
        "compile: true}}\nblocks:\n  c: {type: constant, params: {value: 1.0}}\n"
        "  s: {type: review_scale, inputs: {u: c.y}}\n"
        "  g: {type: gain, params: {k: 1.0}, inputs: {u: s.y}}\n")
    code = textwrap.dedent(f"""
        import json
        from blockflow.compiler import jit
        jit.load_numba()
        from blockflow.run import simulate
        print(json.dumps([simulate({str(folder / 'g.yaml')!r}, 0.002, record=['g.y'],
                                   compile=c).signal('g.y')[1][-1] for c in (False, True)]))
        """)
    env = {"PYTHONPATH": str(REPO), "BLOCKFLOW_CACHE": str(tmp_path / "cache")}
    assert json.loads(_python(code, env, tmp_path)) == [2.0, 2.0]
    (folder / "my_kernels.py").write_text(block.format(K="3.0"))
    assert json.loads(_python(code, env, tmp_path)) == [3.0, 3.0]
