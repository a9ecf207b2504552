"""An output given a value of another shape than it declares (blockflow/finite.py,
blockflow/signal.py): blamed on the block that wrote it, with its output, the declared shape
and what it got, not on the block downstream that fails reading it; the run ends as for any
block's error (with a safety system: its fault, and the run goes on). Nothing of it per tick
on the normal path."""

import sys
from pathlib import Path

import numpy as np
import pytest

from blockflow import finite
from blockflow.block import Block, BlockParams, Input, Output
from blockflow.cli import main
from blockflow.graph import build_file
from blockflow.registry import register
from blockflow.run import Executor
from blockflow.signal import OutputShapeError, misshapen

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "safety"))
import safety_blocks  # noqa: E402,F401  (the test-only blocks of faults.yaml)


@register("shape_test_writer")
class Writer(Block):
    """Writes its output right until tick `from_tick`, then `bad` in every tick: a list, a
    numpy array of 2 (in a scalar) or of size + 1 (in a vector), a float (in a vector)."""

    class Params(BlockParams):
        size: int = 0                  # 0: a scalar output
        bad: str = "list"
        from_tick: int = 0

    u = Input((), default=0.0)
    y = Output(lambda p: () if p.size == 0 else (p.size,))

    def setup(self):
        self.ticks = 0

    def step(self, t):
        if self.ticks >= self.p.from_tick:
            n = max(self.p.size, 1) + 1
            self.y.value = {"list": [1.0] * n, "array": np.ones(n), "float": 1.0}[self.p.bad]
        elif self.p.size:
            self.y.value[...] = 1.0
        else:
            self.y.value = 1.0
        self.ticks += 1


def graph_file(tmp_path, blocks: str, period: str = "1ms", extra: str = "") -> str:
    path = tmp_path / "g.yaml"
    path.write_text(f"blockflow: 1\nname: shapes\ndomains: {{control: {{period: {period}}}}}\n"
                    f"{extra}blocks:\n{blocks}")
    return str(path)


def run(path: str, duration: float = 0.1, compile=None):
    return Executor(build_file(path), compile).run(duration)


# the reviewer's graphs: the culprit named, not the block reading it, nor silence -------------

CHAIN = """\
  s: {type: step}
  b: {type: shape_test_writer, params: {bad: BAD}, inputs: {u: s.y}}
  g: {type: gain, params: {k: 2.0}, inputs: {u: b.y}}
  i: {type: integrator, inputs: {u: g.y}}
"""


@pytest.mark.parametrize("compile", [None, True])
def test_an_array_in_a_scalar_is_the_writers_error_not_the_integrators(tmp_path, compile):
    # b writes np.ones(2) into its scalar y; g passes the array on; i fails on it
    result = run(graph_file(tmp_path, CHAIN.replace("BAD", "array")), compile=compile)
    assert isinstance(result.error, OutputShapeError) and result.failed_block == "b"
    assert (result.error.block, result.error.port, result.error.expected) == ("b", "y", ())
    assert str(result.error).startswith(
        "output 'b.y' is declared a scalar, got a numpy array of shape (2,) (block ")
    assert result.stats["control"]["ticks"] == 0      # the first tick ended the run


def test_a_list_in_a_scalar_is_the_writers_error_not_the_gains(tmp_path, capsys):
    path = graph_file(tmp_path, CHAIN.replace("BAD", "list"))
    assert main(["run", path, "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert ("error: block 'b' raised OutputShapeError: output 'b.y' is declared a scalar, got "
            "a list of 2 items (block 'g', reading it, raised TypeError: can't multiply "
            "sequence by non-int of type 'float') (at 0 s)") in err
    assert "block 'g' raised" not in err and "Traceback" not in err


def test_an_array_read_through_another_block_names_the_first(tmp_path, capsys):
    path = graph_file(tmp_path, CHAIN.replace("BAD", "array"))
    assert main(["run", path, "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert ("error: block 'b' raised OutputShapeError: output 'b.y' is declared a scalar, got "
            "a numpy array of shape (2,) (block 'i', reading it through 'g.y', raised "
            "ValueError: ") in err


def test_a_wrong_shape_nothing_reads_is_found_and_ends_the_run(tmp_path, capsys):
    path = graph_file(tmp_path, "  s: {type: step}\n"
                                "  b: {type: shape_test_writer, inputs: {u: s.y}}\n")
    assert main(["run", path, "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert ("error: block 'b' raised OutputShapeError: output 'b.y' is declared a scalar, got "
            "a list of 2 items (at 0 s)") in err


def test_a_wrong_shape_that_comes_later_is_found_in_its_tick(tmp_path):
    path = graph_file(tmp_path, "  b: {type: shape_test_writer, params: {from_tick: 30}}\n"
                                "  s: {type: step}\n"
                                "  x: {type: integrator, inputs: {u: s.y}}\n")
    result = run(path)
    assert isinstance(result.error, OutputShapeError) and result.failed_block == "b"
    assert result.stats["control"]["ticks"] == 30 and result.simulated == pytest.approx(0.030)


def test_a_wrong_shape_only_recorded_is_the_writers_not_the_recorders(tmp_path):
    # the recorder, no block, fails on it first in the tick: the writer is named still
    path = graph_file(tmp_path, "  s: {type: step}\n"
                                "  b: {type: shape_test_writer, inputs: {u: s.y}}\n")
    executor = Executor(build_file(path))
    executor.record_to(str(tmp_path / "run.mcap"))
    executor.record("b.y")
    result = executor.run(0.1)
    assert isinstance(result.error, OutputShapeError) and result.failed_block == "b"
    assert str(result.error) == (
        "output 'b.y' is declared a scalar, got a list of 2 items (a call that is no block's, "
        "reading it, raised ValueMisfit: record b.y: 2 values, not the 1 of its port's shape ())")


# vector outputs -------------------------------------------------------------------------------

@pytest.mark.parametrize("bad, got", [("array", "a numpy array of shape (4,)"),
                                      ("float", "float 1.0")])
def test_a_vector_given_another_array_or_a_scalar_later(tmp_path, bad, got):
    # nothing reads it: found by the arrays' check (every 8th tick) within 8 ticks
    path = graph_file(tmp_path, "  v: {type: shape_test_writer, params: "
                                f"{{size: 3, bad: {bad}, from_tick: 20}}}}\n")
    result = run(path)
    assert isinstance(result.error, OutputShapeError) and result.failed_block == "v"
    assert str(result.error) == f"output 'v.y' is declared shape (3,), got {got}"
    assert 0.020 <= result.simulated < 0.028


def test_a_vector_given_a_list_from_the_start(tmp_path):
    path = graph_file(tmp_path, "  v: {type: shape_test_writer, params: {size: 3}}\n")
    result = run(path)
    assert result.failed_block == "v"
    assert str(result.error) == "output 'v.y' is declared shape (3,), got a list of 4 items"


def test_a_vector_of_another_size_read_by_a_gain_is_the_writers(tmp_path):
    path = graph_file(tmp_path, "  v: {type: shape_test_writer, params: "
                                "{size: 3, bad: array, from_tick: 20}}\n"
                                "  g: {type: gain, params: {k: 2.0}, inputs: {u: v.y}}\n"
                                "  i: {type: integrator, params: {initial: [0, 0, 0]}, "
                                "inputs: {u: g.y}}\n")
    result = run(path)
    assert result.failed_block == "v" and result.simulated == pytest.approx(0.020)
    assert str(result.error).startswith(
        "output 'v.y' is declared shape (3,), got a numpy array of shape (4,)")


# as any block's error -------------------------------------------------------------------------

def test_a_readers_own_error_is_still_its_own(tmp_path):
    path = graph_file(tmp_path, "  s: {type: step}\n"
                                "  t: {type: safety_test_raiser, params: {at_tick: 3}}\n")
    result = run(path)
    assert result.failed_block == "t" and not isinstance(result.error, OutputShapeError)


def faults_graph(tmp_path, writer: str):
    """tests/safety/graphs/faults.yaml (a safety system) with one more block."""
    text = (HERE / "safety" / "graphs" / "faults.yaml").read_text()
    text = text.replace("safety: ../levels/small.yaml",
                        f"safety: {HERE / 'safety' / 'levels' / 'small.yaml'}")
    path = tmp_path / "faults.yaml"
    path.write_text(text + writer)
    return build_file(str(path))


@pytest.mark.parametrize("read", [False, True])
def test_with_a_safety_system_it_is_the_writers_fault_once_and_the_run_goes_on(tmp_path, read):
    graph = faults_graph(tmp_path, "  bad: {type: shape_test_writer, params: {from_tick: 100}}\n"
                         + ("  k: {type: gain, params: {k: 2.0}, inputs: {u: bad.y}}\n"
                            if read else ""))
    executor = Executor(graph)
    level = executor.record("safety.level")
    result = executor.run(1.0)
    assert result.error is None and result.stats["control"]["ticks"] == 201
    safety = graph.safety
    # read: k's error in that tick is bad's; its later ones a warning, once
    assert safety.level_name == "Emergency" and safety.fault_counts["error"] == 1
    assert safety.first_fault.startswith(
        "error: exception in block 'bad' (domain 'control'): OutputShapeError: output "
        "'bad.y' is declared a scalar, got a list of 2 items")
    assert level.values[100] == 300 and level.values[101] == 100


def test_a_level_entered_while_it_stays_wrong_faults_again(tmp_path):
    graph = faults_graph(tmp_path, "  bad: {type: shape_test_writer, params: {from_tick: 100}}\n")
    executor = Executor(graph)
    executor.on_tick.append(lambda domain, t: t == 150 * 5_000_000
                            and graph.safety.raise_event("Resume"))
    result = executor.run(1.0)
    assert result.error is None and graph.safety.fault_counts["error"] == 2
    assert [c.target for c in graph.safety.log] == ["Emergency (100)", "Running (300)",
                                                    "Emergency (100)"]


@register("shape_test_own_bug")
class OwnBug(Block):
    """Reads u (and does nothing with it); raises its own error from tick `from_tick`."""

    class Params(BlockParams):
        from_tick: int = 150

    u = Input(())
    y = Output(())

    def setup(self):
        self.ticks = 0

    def step(self, t):
        self.ticks += 1
        if self.ticks > self.p.from_tick:
            raise ZeroDivisionError("own bug")
        self.y.value = 1.0


def test_a_readers_error_after_its_writers_was_said_is_said_once_not_dropped(tmp_path, capsys):
    """bad's list is said once (its fault); r, which reads bad.y, then raises its own error:
    said once as a warning, neither a fault every tick nor dropped without a word (it was
    dropped as "bad's, said already")."""
    graph = faults_graph(tmp_path, "  bad: {type: shape_test_writer, params: {from_tick: 100}}\n"
                         "  r: {type: shape_test_own_bug, inputs: {u: bad.y}}\n")
    reasons, report = [], graph.safety.report
    graph.safety.report = lambda cause, reason: (reasons.append(reason), report(cause, reason))
    result = Executor(graph).run(1.0)
    assert result.error is None
    assert len(reasons) == 1 and "block 'bad'" in reasons[0] and "OutputShapeError" in reasons[0]
    err = capsys.readouterr().err
    assert err.count("warning: block 'r' raised ZeroDivisionError: own bug, reading 'bad.y' of "
                     "the wrong shape (said above)") == 1


@register("shape_test_any")
class AnyShape(Block):
    """An output of no declared shape (Output(None)) holding a 3-vector."""

    y = Output(None)

    def setup(self):
        self.y.value = np.zeros(3)

    def step(self, t):
        self.y.value = np.ones(3)


@register("shape_test_any_number")
class AnyNumber(Block):
    """An output of no declared shape (Output(None)) holding a number."""

    y = Output(None)

    def step(self, t):
        self.y.value = 1.5


def test_an_output_like_one_of_no_declared_shape_is_not_checked(tmp_path, capsys):
    """A gain (Output(like=u)) fed by an Output(None) 3-vector: no shape is declared, none is
    checked ('g.y is declared a scalar, got a numpy array of shape (3,)' ended a good run)."""
    path = graph_file(tmp_path, "  a: {type: shape_test_any}\n"
                                "  g: {type: gain, params: {k: 2.0}, inputs: {u: a.y}}\n")
    result = run(path, 0.05)
    assert result.error is None and result.stats["control"]["ticks"] == 51
    assert result.graph.blocks["g"].y.value.tolist() == [2.0, 2.0, 2.0]


def test_a_figure_of_an_output_of_no_declared_shape_does_not_stop_a_recorded_run(tmp_path,
                                                                                 capsys):
    """run -o records the figures' signals too, but not one the recorder cannot take (an
    Output(None) one): the run ended with 'record a.y: 3 values, not the 1 of its port's
    shape ()'."""
    path = graph_file(tmp_path, "  s: {type: step}\n  a: {type: shape_test_any}\n"
                                "  n: {type: shape_test_any_number}\n",
                      extra="record: [s.y]\nplots: {f: {groups: [{signals: [a.y, n.y]}]}}\n")
    rec = tmp_path / "r.mcap"
    assert main(["run", path, "--duration", "0.05", "-o", str(rec)]) == 0
    assert f"warning: {rec}: not recorded for the figures: a.y, n.y (no port declares their " \
           f"shape; --record them if they hold numbers)" in capsys.readouterr().err
    from blockflow.record import read
    assert list(read(str(rec)).frames["control"].columns) == ["t", "s.y"]
    assert main(["run", path, "--duration", "0.05", "-o", str(rec), "--record", "n.y"]) == 0
    assert list(read(str(rec)).frames["control"].columns) == ["t", "s.y", "n.y"]
    assert "not recorded for the figures: a.y (no port" in capsys.readouterr().err


# nothing per tick on the normal path ----------------------------------------------------------

@pytest.mark.parametrize("compile", [None, True])
def test_a_good_run_looks_at_the_outputs_one_by_one_only_in_its_first_tick(
        tmp_path, monkeypatch, compile):
    found = []
    one_by_one = finite.DomainCheck._find
    monkeypatch.setattr(finite.DomainCheck, "_find",
                        lambda self, t: (found.append(t), one_by_one(self, t)))
    path = graph_file(tmp_path, CHAIN.replace("shape_test_writer, params: {bad: BAD}",
                                              "gain") + "  v: {type: shape_test_writer, "
                                                        "params: {size: 3, from_tick: 1000}}\n")
    result = run(path, compile=compile)
    assert result.error is None and result.stats["control"]["ticks"] == 101
    assert found == [0]


def test_misshapen_says_what_a_value_is():
    assert misshapen(1.0, ()) is None and misshapen(np.float64(1.0), ()) is None
    assert misshapen(3, ()) is None and misshapen(np.array(1.0), ()) is None
    assert misshapen(np.zeros(3), (3,)) is None
    assert misshapen([1.0, 2.0], ()) == "a list of 2 items"
    assert misshapen(np.zeros((3, 1)), (3,)) == "a numpy array of shape (3, 1)"
    assert misshapen(None, (3,)) == "NoneType None"


@register("shape_test_twice")
class WrongTwice(Block):
    """A list in its scalar in ticks 100-119 and 150-169, a number else."""

    y = Output(())

    def setup(self):
        self.ticks = 0

    def step(self, t):
        wrong = 100 <= self.ticks < 120 or 150 <= self.ticks < 170
        self.y.value = [1.0, 2.0] if wrong else 1.0
        self.ticks += 1


def test_each_time_an_output_turns_wrong_its_readers_errors_are_said_again(tmp_path, capsys):
    graph = faults_graph(tmp_path, "  bad: {type: shape_test_twice}\n"
                         "  k: {type: gain, params: {k: 2.0}, inputs: {u: bad.y}}\n")
    executor = Executor(graph)
    executor.on_tick.append(lambda domain, t: t == 130 * 5_000_000
                            and graph.safety.raise_event("Resume"))
    assert executor.run(1.0).error is None
    assert graph.safety.fault_counts["error"] == 2                  # bad's, twice
    assert capsys.readouterr().err.count("warning: block 'k' raised TypeError") == 2


@register("shape_test_late_vector")
class LateVector(Block):
    """Output(None): a number, a 3-vector from tick 150."""

    y = Output(None)

    def setup(self):
        self.ticks = 0

    def step(self, t):
        self.y.value = np.ones(3) if self.ticks >= 150 else 1.0
        self.ticks += 1


def test_a_recorders_own_error_is_not_put_down_to_another_outputs_wrong_shape(tmp_path):
    """bad's list is said; then the recording of v.y fails on its own (a 3-vector in what it
    took for a number): counted as its own, not masked as bad's (a call of no block's names
    no input)."""
    graph = faults_graph(tmp_path, "  bad: {type: shape_test_writer, params: {from_tick: 100}}\n"
                         "  v: {type: shape_test_late_vector}\n")
    executor = Executor(graph)
    executor.record("v.y", 2)
    assert executor.run(1.0).error is None
    assert graph.safety.fault_counts["error"] > 1


def test_recording_the_wrong_output_itself_is_its_writers_fault_once(tmp_path, capsys):
    """The recording of bad.y fails on bad's list every tick: bad's fault once and one warning
    (after a call of no block's was made never masked, 101 faults)."""
    graph = faults_graph(tmp_path, "  bad: {type: shape_test_writer, params: {from_tick: 100}}\n")
    executor = Executor(graph)
    executor.record("bad.y")
    assert executor.run(1.0).error is None
    assert graph.safety.fault_counts["error"] == 1
    assert capsys.readouterr().err.count("warning: a call that is no block's raised "
                                         "ValueMisfit: record bad.y: 2 values") == 1


def test_a_figures_signal_recorded_under_its_subsystems_name_is_no_warning(tmp_path, capsys):
    (tmp_path / "inner.yaml").write_text("blockflow: 1\noutputs: {out: n.y}\nblocks:\n"
                                         "  n: {type: shape_test_any_number}\n")
    path = graph_file(tmp_path, "  sub: {type: subsystem, file: inner.yaml}\n",
                      extra="record: [sub.out]\nplots: {f: {groups: [{signals: [sub.n.y]}]}}\n")
    assert main(["run", path, "--duration", "0.02", "-o", str(tmp_path / "r.mcap")]) == 0
    assert "not recorded" not in capsys.readouterr().err


def test_a_recording_goes_on_past_a_value_of_the_wrong_size(tmp_path):
    """bad.y's list from tick 100: its writer's fault once, and the recording keeps every row
    (bad.y NaN in them, the other signals as they were); it stopped at tick 100 without a
    word once the recorder's error was masked."""
    graph = faults_graph(tmp_path, "  bad: {type: shape_test_writer, params: {from_tick: 100}}\n"
                         "  ok: {type: constant, params: {value: 2.5}}\n")
    executor = Executor(graph)
    bad, ok = executor.record("bad.y"), executor.record("ok.y")
    assert executor.run(1.0).error is None
    assert graph.safety.fault_counts["error"] == 1
    assert len(ok.values) == len(bad.values) == 201
    assert (ok.values == 2.5).all() and np.isnan(bad.values[100:]).all()
    assert (bad.values[:100] == 1.0).all()
