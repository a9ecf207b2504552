"""A run's start (blockflow/devices.py, blockflow/run.py): every device is opened before the
first tick and every missing one is listed, with a hint; a run that never started prints no
summary and exits 2; prompts only for a terminal; nothing is allocated by the duration."""

import os
import sys
import tracemalloc
from pathlib import Path

from blockflow.cli import main
from blockflow.graph import build_file
from blockflow.run import Executor

REPO = Path(__file__).resolve().parents[1]


def test_the_robot_graph_without_the_robot_lists_every_missing_device(tmp_path, capsys):
    missing = tmp_path / "none"
    status = main(["run", str(REPO / "graphs" / "omnimobot.yaml"), "--duration", "1s",
                   "--set", f"flink={missing}/flink0", "--set", f"laser.port={missing}/ttyPSC1",
                   "--set", f"joystick.device={missing}/js0"])
    out, err = capsys.readouterr()
    assert status == 2
    lines = err.splitlines()
    assert lines[0] == "blockflow: not started: 3 device(s) or block(s) could not be opened:"
    assert lines[1] == (f"  joystick {missing}/js0 not found: No such file or directory "
                        f"(block 'joystick')")
    assert lines[2] == (f"  fLink device {missing}/flink0 not found: No such file or directory "
                        f"(blocks 'encoders', 'hall_board', 'buttons', 'homing_sensors', "
                        f"'motors', 'lamps')")
    assert lines[3] == f"  laser port {missing}/ttyPSC1 not found (block 'laser')"
    assert lines[4].startswith("hint: without the hardware: start the emulators")
    assert "ran " not in out and "ticks" not in out        # no summary: nothing ran
    assert "type help" not in out                         # stdin is not a terminal here


def test_a_block_of_ones_own_that_cannot_start_gets_no_hint_about_the_robots_devices(
        tmp_path, capsys):
    """The hint (the emulators, graphs/sim.yaml) was said for any block's failed start."""
    (tmp_path / "mine.py").write_text(
        "from blockflow.block import Block, Output\nfrom blockflow.registry import register\n\n\n"
        "@register('opens_a_port')\nclass OpensAPort(Block):\n    y = Output(())\n\n"
        "    def start(self):\n        raise OSError('port /dev/nothing: not there')\n")
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\nimports: [mine.py]\ndomains: {control: {period: 1ms}}\n"
                     "blocks:\n  p: {type: opens_a_port}\n")
    assert main(["run", str(graph), "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "port /dev/nothing: not there (block 'p')" in err
    assert "hint" not in err


def test_the_keyboard_prompt_only_for_a_terminal(monkeypatch, capsys):
    with open(os.devnull) as devnull:
        monkeypatch.setattr(sys, "stdin", devnull)            # not a terminal
        status = main(["run", str(REPO / "graphs" / "sim.yaml"), "--duration", "10ms"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "safety: level Off (100)\n" in out
    assert "type help" not in out


def test_nothing_is_allocated_by_the_duration():
    """Half a year of simulated time with a record: section, stopped after 2,000 ticks."""
    graph = build_file(str(REPO / "graphs" / "example.yaml"))
    executor = Executor(graph)
    for reference in graph.loaded.spec.record:
        executor.record(reference)
    executor.on_tick.append(lambda domain, t: t >= 2_000_000_000 and executor.stop())
    tracemalloc.start()
    try:
        result = executor.run(0.5 * 365 * 86400)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert result.error is None and result.stats["control"]["ticks"] == 2001
    assert peak < 20e6, f"{peak / 1e6:.0f} MB"
