"""What a person sees of a run: the summary (text and --summary json) and the live status."""

import json
import os
import re
import sys
import textwrap
from pathlib import Path

import pytest
from terminal import read_to_end

from blockflow.cli import format_summary, main
from blockflow.graph import build_file
from blockflow.progress import Monitor, wanted
from blockflow.run import Executor, simulate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = str(ROOT / "graphs" / "example.yaml")
MULTIRATE = str(ROOT / "tests" / "graphs" / "multirate.yaml")


def test_summary_json_is_for_scripts(capsys):
    assert main(["run", EXAMPLE, "--duration", "0.2", "--summary", "json"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)               # stdout is the JSON alone
    assert "running" in captured.err
    control = data["domains"]["control"]
    assert control["ticks"] == 201 and control["missed"] == 0 and control["period_s"] == 0.001
    assert "jitter_us" not in control              # the simulated clock has none
    assert data["clock"] == "sim" and data["stopped_by"] is None and data["warnings"] == []
    assert data["blocks"] == {}


def test_summary_json_is_strict_json_with_nan_in_a_blocks_figures(tmp_path, capsys):
    # a figure [nan, nan, nan] (the robot plant's pose after a run went non-finite) was
    # written as NaN, which JSON has not: json.loads took it, a strict reader not
    (tmp_path / "nan_blocks.py").write_text(
        "from blockflow.block import Block, Output\n"
        "from blockflow.registry import register\n\n"
        "@register('summary_of_nan')\n"
        "class SummaryOfNan(Block):\n"
        "    y = Output()\n\n"
        "    def step(self, t):\n"
        "        self.y.value = 1.0\n\n"
        "    def summary(self):\n"
        "        return {'pose': [float('nan')] * 3, 'limits': (float('-inf'), 1.0),\n"
        "                'by_axis': {'x': float('nan')}}\n")
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\nimports: [nan_blocks.py]\ndomains: {control: {period: 1ms}}\n"
        "blocks:\n  n: {type: summary_of_nan}\n")
    assert main(["run", str(tmp_path / "g.yaml"), "--duration", "0.01", "--summary", "json"]) == 0

    def refuse(constant):
        raise ValueError(f"{constant} is no JSON")
    data = json.loads(capsys.readouterr().out, parse_constant=refuse)
    assert data["blocks"]["n"] == {"pose": ["nan", "nan", "nan"], "limits": ["-inf", 1.0],
                                   "by_axis": {"x": "nan"}}


def test_summary_json_says_an_error_before_the_run_as_json_too(tmp_path, capsys):
    # stdout was empty (the error on stderr only): a script reading the JSON got nothing
    missing = tmp_path / "nope.yaml"
    assert main(["run", str(missing), "--summary", "json"]) == 1
    captured = capsys.readouterr()
    said = f"{missing}:1:1: file not found\n{missing}: not started: the graph is invalid"
    assert json.loads(captured.out) == {"error": said, "exit": 1}
    assert captured.err.strip() == said                       # and on stderr, as before
    assert main(["run", EXAMPLE, "--duration", "0.01", "--record", "nosuch.y", "-o",
                 str(tmp_path / "r.mcap"), "--summary", "json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["exit"] == 1 and "--record nosuch.y" in data["error"]


def test_summary_json_says_a_bad_argument_as_json_and_keeps_a_terminal_a_terminal(capsys):
    # argparse's error left stdout empty; the tee of stderr said it was no terminal (the
    # progress bar went)
    from blockflow.cli import _Both

    assert main(["run", EXAMPLE, "--duration", "abc", "--summary", "json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["exit"] == 1 and "argument --duration" in data["error"]
    with open(os.devnull, "w") as quiet, open("/dev/ptmx", "w") as terminal:
        assert not _Both(quiet).isatty() and _Both(terminal).isatty()
        assert _Both(quiet).encoding == quiet.encoding and _Both(quiet).writable()
        assert _Both(quiet).buffer is quiet.buffer            # a block writing bytes to stderr


def test_summary_json_as_argparse_reads_it_and_with_the_message_of_a_bad_set(capsys):
    # `--summ json` (an abbreviation argparse takes) got no JSON on an early failure; a bad
    # --set's message (the code of its SystemExit) was lost, on stderr too
    assert main(["run", "nope.yaml", "--summ", "json"]) == 1
    assert json.loads(capsys.readouterr().out)["exit"] == 1
    assert main(["run", EXAMPLE, "--set", "foo", "--summary", "json"]) == 1
    captured = capsys.readouterr()
    said = "blockflow: --set expects PATH=VALUE, got 'foo'"
    assert json.loads(captured.out) == {"error": said, "exit": 1} and said in captured.err
    assert main(["run", "nope.yaml", "--summary", "json", "--summary", "text"]) == 1
    assert capsys.readouterr().out == ""                         # the last one counts


def test_the_text_summary_is_a_table_with_units_and_no_jitter_on_the_simulated_clock():
    text = format_summary(simulate(MULTIRATE, 0.5))
    lines = text.splitlines()
    assert lines[0].startswith("ran 0.5 s simulated in ")
    header = next(line for line in lines if line.startswith("domain"))
    assert "run p50/p99/max [µs]" in header and "missed" in header and "jitter" not in text
    rows = {line.split()[0]: line for line in lines if line.split()[0] in ("control", "laser")}
    assert rows["control"].split()[1:3] == ["501", "1"] and rows["laser"].split()[2:4] == ["170", "ms"]
    # right-aligned columns: the rows end where the header ends
    assert len(rows["control"]) == len(rows["laser"]) == len(header)


def test_the_set_up_is_said_apart_and_the_real_time_factor_is_of_the_ticks(tmp_path):
    """The time before the first tick (compiled domains loaded or compiled, blocks started:
    here a block that takes 0.3 s to start) is said apart from the ticks' wall time, and the
    real-time factor is of the ticks (a cached compiled run of graphs/sim.yaml said 18.8x
    for 0.4 s of loading and 0.8 s of ticks: 28x)."""
    sys.path.insert(0, str(ROOT / "tests"))
    import failing_block  # noqa: F401  (registers 'slow_start')

    from blockflow.summary import summary_data

    graph = tmp_path / "slow.yaml"
    graph.write_text(textwrap.dedent("""
        blockflow: 1
        domains: {control: {period: 1ms}}
        blocks:
          one: {type: constant, params: {value: 1.0}}
          slow: {type: slow_start, params: {seconds: 0.3}, inputs: {u: one.y}}
    """))
    result = simulate(str(graph), 0.5)
    assert result.setup_time >= 0.3 and result.ticking_time < 0.25
    assert result.ticking_time == result.wall_time - result.setup_time > 0
    ticks = result.ticking_time
    assert format_summary(result).splitlines()[0] == (
        f"ran 0.5 s simulated in {ticks:.2f} s of ticks ({0.5 / ticks:.1f}x real time) "
        f"after {result.setup_time:.2f} s of set-up")
    data = summary_data(result)
    assert data["setup_time_s"] == result.setup_time and data["wall_time_s"] == result.wall_time
    quick = simulate(EXAMPLE, 0.2)                   # said as before: its wall time
    assert quick.setup_time < 0.1 and format_summary(quick).splitlines()[0] == (
        f"ran 0.2 s simulated in {quick.wall_time:.2f} s wall time "
        f"({0.2 / quick.wall_time:.1f}x real time)")


def test_block_figures_are_rounded():
    import numpy as np

    from blockflow.summary import _fmt

    assert _fmt(np.array([0.013081234567, -0.0111298765, 1.23456789])) == "[0.01308, -0.01113, 1.235]"
    assert _fmt(2 / 3) == "0.6667" and _fmt("on") == "on" and _fmt(3) == "3"


def test_a_failed_recording_and_drops_are_warnings():
    from blockflow.summary import warnings

    result = simulate(MULTIRATE, 0.01)
    report = {"dropped": 12, "error": OSError(27, "File too large"), "lost": 40,
              "nonfinite": {"a.y": [3, 0.25]}}
    found = warnings(result, report)
    assert any("12 rows dropped" in w for w in found)
    assert any("recording failed" in w and "40 rows not written" in w for w in found)
    assert "non-finite values: a.y in 3 rows, first at 0.2500 s" in found


def test_no_status_when_piped():
    read, write = os.pipe()
    with os.fdopen(write, "w") as pipe:
        assert not wanted(pipe)
    os.close(read)


@pytest.mark.wall
def test_the_live_status_on_a_terminal(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    master, slave = os.openpty()
    terminal = os.fdopen(slave, "w")
    assert wanted(terminal)
    executor = Executor(build_file(MULTIRATE))
    monitor = Monitor(executor, 1.2, "wall", terminal).start()
    executor.run(1.2, "wall")
    monitor.stop()
    terminal.close()
    shown = read_to_end(master)
    text = shown.decode()
    assert re.search(r"control \d+/s p99 \d+ µs overruns \d+ missed \d+ \| laser", text), text
