"""A NaN or an infinity in a signal (blockflow/finite.py): found in the tick it appears,
named with block, port and time in the summary, a non-zero exit; with a safety system it is
a fault (the emergency level) and the run goes on."""

import collections
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from blockflow.cli import main
from blockflow import finite
from blockflow.finite import NonFiniteSignal
from blockflow.graph import build_file
from blockflow.run import Executor

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "safety"))
import safety_blocks  # noqa: E402,F401  (the test-only blocks of faults.yaml)

UNSTABLE = """\
blockflow: 1
domains:
  control: {period: 1ms}
blocks:
  x: {type: integrator, inputs: {u: k.y}, params: {initial: 1.0}}
  k: {type: gain, params: {k: 10000.0}, inputs: {u: x.y}}
  v: {type: integrator, params: {initial: [1.0, 2.0]}, inputs: {u: w.y}}
  w: {type: gain, params: {k: 1.0}, inputs: {u: v.y}}
"""


def test_an_unstable_loop_ends_the_run_with_block_port_and_time(tmp_path, capsys):
    path = tmp_path / "unstable.yaml"
    path.write_text(UNSTABLE)
    assert main(["run", str(path), "--duration", "1s"]) == 2
    out, err = capsys.readouterr()
    # x_{n+1} = x_n + 10⁴ x_n dt = 11 x_n: y = 10⁴ x passes 1.8e308 at tick 294 (t = 293 ms)
    assert "warnings:\n  block 'k' output 'y' is not finite (inf) at t = 0.293 s" in out
    assert "error: the run stopped: no safety system handles NonFiniteSignal" in err
    assert "Traceback" not in err


def test_the_run_keeps_what_it_recorded_and_names_the_first_tick(tmp_path):
    path = tmp_path / "unstable.yaml"
    path.write_text(UNSTABLE)
    executor = Executor(build_file(str(path)))
    recorder = executor.record("k.y")
    result = executor.run(1.0)
    assert isinstance(result.error, NonFiniteSignal) and result.failed_block == "k"
    [found] = result.nonfinite
    assert (found.block, found.port, found.t_ns) == ("k", "y", 293_000_000)
    assert math.isfinite(recorder.values[-2]) and recorder.values[-1] == math.inf


def test_a_nan_in_a_vector_is_found(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(UNSTABLE.replace("k: 10000.0", "k: -1.0"))
    graph = build_file(str(path))
    executor = Executor(graph)

    def poison(domain, t):            # after the tick at 40 ms: seen in the next one
        if t == 40_000_000:
            graph.blocks["v"]._state[1] = np.nan
    executor.on_tick.append(poison)
    result = executor.run(0.1)
    # the arrays are checked in tick 0 and every ARRAY_EVERY ticks: 41 ms is found at 48 ms
    assert finite.ARRAY_EVERY == 8
    assert [(f.block, f.port, f.t_ns) for f in result.nonfinite] == [("v", "y", 48_000_000),
                                                                      ("w", "y", 48_000_000)]
    assert result.nonfinite[0].value == "nan in 2 values"


def test_a_stable_run_reports_nothing(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(UNSTABLE.replace("k: 10000.0", "k: -1.0").replace("k: 1.0}", "k: -1.0}"))
    result = Executor(build_file(str(path))).run(1.0)
    assert result.error is None and result.nonfinite == []


def poisoned_faults_graph(tmp_path):
    """tests/safety/graphs/faults.yaml with one more output of `pwm` that nothing reads,
    and the listener that makes it [nan, 2.0] after tick 100 (so in tick 101 on)."""
    text = (HERE / "safety" / "graphs" / "faults.yaml").read_text()
    text = text.replace("safety: ../levels/small.yaml",
                        f"safety: {HERE / 'safety' / 'levels' / 'small.yaml'}")
    text = text.replace("b: [0, 0, 0, 0, 0, 0]}", "b: [0, 0, 0, 0, 0, 0], c: [1.0, 2.0]}")
    path = tmp_path / "faults.yaml"
    path.write_text(text)
    graph = build_file(str(path))

    def poison(domain, t):
        if t == 100 * 5_000_000:
            graph.blocks["pwm"].set("c", [np.nan, 2.0])
    return graph, poison


def test_with_a_safety_system_a_nan_is_a_fault_and_the_run_goes_on(tmp_path):
    graph, poison = poisoned_faults_graph(tmp_path)
    executor = Executor(graph)
    level = executor.record("safety.level")
    executor.on_tick.append(poison)
    result = executor.run(1.0)
    assert result.error is None and result.stats["control"]["ticks"] == 201
    # found at tick 104 (the arrays are checked every 8th tick: 0, 8, ..., 104)
    assert [(f.block, f.port, f.t_ns) for f in result.nonfinite] == [("pwm", "c", 104 * 5_000_000)]
    assert graph.safety.faulted and graph.safety.level_name == "Emergency"
    [change] = graph.safety.log
    assert change.origin == "fault: block 'pwm' output 'c' is not finite (nan in 2 values) at t = 0.52 s"
    assert level.values[104] == 300 and level.values[105] == 100


def test_a_nan_that_comes_back_is_found_again(tmp_path):
    # NaN from tick 101, finite again from 131, NaN again from 171: found at 104 (the arrays
    # every 8th tick) and within 8 ticks of 171 (looked at again every 8 ticks, back in the
    # check once finite); not in between, in Emergency, where its fault led
    graph, poison = poisoned_faults_graph(tmp_path)
    pwm = graph.blocks["pwm"]

    def nan_twice(domain, t):
        poison(domain, t)
        if t == 130 * 5_000_000:
            pwm.set("c", [1.0, 2.0])
        elif t == 170 * 5_000_000:
            pwm.set("c", [np.nan, 2.0])
    executor = Executor(graph)
    executor.on_tick.append(nan_twice)
    result = executor.run(1.0)
    ticks = [f.t_ns // 5_000_000 for f in result.nonfinite if (f.block, f.port) == ("pwm", "c")]
    assert len(ticks) == 2 and ticks[0] == 104 and 171 <= ticks[1] <= 178, ticks


@pytest.mark.parametrize("log_full", [False, True])
def test_a_level_entered_while_a_nan_stays_faults_again(tmp_path, log_full):
    # NaN from tick 101 for good: found at 104, the fault leads to Emergency; Resume at tick
    # 150 enters Running with the NaN still there: found again, Emergency again. Also when
    # the log of level changes (a ring) is full, as after a long run (its length stays)
    graph, poison = poisoned_faults_graph(tmp_path)
    if log_full:                     # (the ring's length stays 1 from the start)
        graph.safety.log = collections.deque(["an older change"], maxlen=1)
    executor = Executor(graph)
    executor.on_tick.append(poison)
    executor.on_tick.append(lambda domain, t: t == 150 * 5_000_000
                            and graph.safety.raise_event("Resume"))
    result = executor.run(1.0)
    ticks = [f.t_ns // 5_000_000 for f in result.nonfinite]
    assert len(ticks) == 2 and ticks[0] == 104 and 151 <= ticks[1] <= 160, ticks
    assert graph.safety.changes == 3 and graph.safety.level_name == "Emergency"
    if not log_full:
        assert [c.target for c in graph.safety.log] == ["Emergency (100)", "Running (300)",
                                                        "Emergency (100)"]


def test_a_compiled_domain_without_a_kernel_block_checks_its_output(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\ndomains: {control: {period: 1ms, compile: true}}\n"
                    "blocks:\n  s: {type: safety_test_signals, params: {values: {a: 1.0}}}\n")
    graph = build_file(str(path))
    executor = Executor(graph)
    executor.on_tick.append(lambda domain, t: t == 5_000_000 and graph.blocks["s"].set("a", np.inf))
    result = executor.run(0.01)
    assert isinstance(result.error, NonFiniteSignal)
    assert [(f.block, f.port, f.t_ns) for f in result.nonfinite] == [("s", "a", 6_000_000)]


def test_a_recording_counts_the_rows_where_an_output_that_must_be_finite_is_not(tmp_path):
    """The same poisoned run recorded to a file: `pwm.c` is NaN from tick 101 on (the
    summary warns with the rows and the first time); outputs declared finite=False are not
    counted (tests/test_record.py: graphs/sim.yaml's laser.ranges)."""
    graph, poison = poisoned_faults_graph(tmp_path)
    executor = Executor(graph)
    executor.record("pwm.c")
    executor.record_to(str(tmp_path / "rec.mcap"), flush=0.01)
    executor.on_tick.append(poison)
    result = executor.run(1.0)
    assert result.error is None
    rows, first = result.recording.report()["nonfinite"]["pwm.c"]
    assert (rows, first) == (100, 0.505)            # ticks 101 ... 200, at 5 ms
