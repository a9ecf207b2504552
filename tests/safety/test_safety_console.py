"""What a person sees and types: the table, the dot graph, operator commands, the socket,
`blockflow run` / `blockflow safety`, the summary."""

import io
import re
import socket
from pathlib import Path

import numpy as np
import pytest

import safety_blocks  # noqa: F401
from safety_rig import LEVELS, transitions
from blockflow.cli import main
from blockflow.graph import build_file
from blockflow.safety import channel, format_dot, format_table, load_levels

FAULTS = str(Path(__file__).parent / "graphs" / "faults.yaml")
OMNIMOBOT = load_levels(str(LEVELS))


def cells(table: str, level: str) -> list[str]:
    line = next(l for l in table.splitlines() if re.match(rf"^\d+\s+{level}\s", l))
    return line.split()


def test_table_has_a_row_per_level_with_every_input_and_output():
    table = format_table(OMNIMOBOT)
    header = next(l for l in table.splitlines() if l.startswith("Nr"))
    assert header.split()[:2] == ["Nr", "Level"]
    n = len(OMNIMOBOT.inputs)
    assert header.split()[2:2 + n] == list(OMNIMOBOT.inputs)
    assert header.split()[3 + n:3 + n + len(OMNIMOBOT.outputs)] == list(OMNIMOBOT.outputs)
    # Ready: e-stop checked true, approval checked false; watchdog toggles, motors off
    row = cells(table, "Ready")
    assert row[:11] == ["410", "Ready", "G=1", "-", "C=0", "-", "-", "-", "-", "-", "-"]
    assert row[11:17] == ["|", "~", "0", "0", "0", "1"]
    assert " ".join(row[18:]) == "Approval (approval, operator) -> Drive_joystick"
    # Homing_Rad2: its sensor checked; the duty left to the graph
    row = cells(table, "Homing_Rad2")
    assert row[2:11] == ["G=1", "-", "-", "-", "C=0", "-", "-", "-", "-"]
    assert row[12:15] == ["~", "L", "L"]
    assert "Homing_failed (after 40 s) -> LowEmergency" in table
    for name, level in OMNIMOBOT.levels.items():
        assert cells(table, name)[0] == str(level.number)
    # every transition is listed once, on the level's row or its continuation lines
    rows = table.split("inputs: C=1")[0]
    assert rows.count(" -> ") == 1 + len(transitions(OMNIMOBOT))   # and the header's


def test_dot_has_a_node_per_level_and_an_edge_per_transition():
    dot = format_dot(OMNIMOBOT)
    assert dot.startswith("digraph safety {") and dot.rstrip().endswith("}")
    nodes = re.findall(r'^  "(\w+)" \[label="(\d+) \w+"', dot, re.M)
    assert {n: int(k) for n, k in nodes} == {n: l.number for n, l in OMNIMOBOT.levels.items()}
    edges = re.findall(r'^  "(\w+)" -> "(\w+)" \[label="(\w+)[^"]*"(.*)\];$', dot, re.M)
    assert sorted((s, e, t) for s, t, e, _ in edges) == sorted(transitions(OMNIMOBOT))
    assert all("color=red" in rest for _, _, e, rest in edges if e == "Fault")
    assert any("style=dashed" in rest for _, _, e, rest in edges if e == "Start_homing")


def test_blockflow_safety_command(capsys):
    assert main(["safety", str(LEVELS)]) == 0
    assert "410  Ready" in capsys.readouterr().out
    assert main(["safety", str(LEVELS), "--format", "dot"]) == 0
    assert capsys.readouterr().out.startswith("digraph safety {")


def test_operator_commands():
    safety = build_file(FAULTS).safety
    assert safety.operator_command("") == ""
    assert safety.operator_command("level").startswith("level Running (300) since 0.000 s")
    assert "Resume (not accepted in Running)" in safety.operator_command("help")
    assert safety.operator_command("resume") == \
        "refused: Resume is not accepted in Running (300) (operator events it accepts: none)"
    assert "cannot be raised by the operator" in safety.operator_command("Break")
    assert safety.operator_command("Resum") == \
        "unknown command 'Resum' (did you mean 'Resume'?); type help"
    safety.step(0)
    assert len(safety.ignored) == 1                # refused: logged once, not queued
    assert safety.operator_command("log") == "no level changes yet"
    # an error says it is one; an unknown word is unknown, with words after it or not
    assert not safety.operator_command("level").error and safety.operator_command("Break").error
    for line in ("Resum", "Resum now", "tune get pd.kp"):
        answer = safety.operator_command(line)
        assert answer.error and answer.startswith(f"unknown command '{line.split()[0]}'"), answer
    answer = safety.operator_command("Resume now")
    assert answer.error and answer == "refused: 'Resume' takes no arguments (got 'now'); type help"


def test_an_event_the_level_does_not_accept_is_refused_and_exits_1(tmp_path, capsys):
    """It replied "Resume queued: Resume (not accepted in Running)", exit 0, and the event
    was queued to be ignored: a refusal, exit 1, nothing queued, logged as ignored by the
    next tick (at its time, in its thread). Accepted, it exits 0."""
    safety = build_file(FAULTS).safety
    path = str(tmp_path / "safety.sock")
    server = channel.serve(safety, path)
    try:
        assert channel.main([path, "Resume"]) == 1
        assert capsys.readouterr().out == ("refused: Resume is not accepted in Running (300) "
                                           "(operator events it accepts: none)\n")
        safety.step(5_000_000)
        (ignored,) = safety.ignored                      # as an event ignored at the tick
        assert (ignored.t, ignored.event, ignored.origin, ignored.reason) == (
            0.005, "Resume", "operator", "the level does not accept it")
        assert safety.level_name == "Running"           # nothing queued
        safety.step(10_000_000)
        assert len(safety.ignored) == 1
        safety.fault("test")
        safety.step(15_000_000)
        assert safety.level_name == "Emergency"
        assert channel.main([path, "Resume"]) == 0
        assert capsys.readouterr().out == "Resume queued: Resume (Emergency -> Running)\n"
        safety.step(20_000_000)
        assert safety.level_name == "Running"
    finally:
        server.close()


def test_events_not_queued_are_all_counted_and_logged_by_the_tick():
    """A flood of refused operator events (or of events beyond the queue's 64) is logged as
    ignored by the next tick, at its time; beyond 64 between two ticks only counted, never
    lost from the count (a bounded queue of them dropped the oldest, uncounted)."""
    safety = build_file(FAULTS).safety
    for _ in range(100):
        assert safety.operator_command("Resume").error
    assert safety.ignored_count == 0                    # (logged by the tick, not here)
    safety.step(5_000_000)
    assert safety.ignored_count == 100
    assert {(i.t, i.reason) for i in safety.ignored} == {(0.005, "the level does not accept it")}
    for _ in range(70):                                 # accepted, 6 beyond the queue
        safety.raise_event("Break", "script")
    assert safety.ignored_count == 100                  # (the 6: logged by the tick too)
    safety.step(10_000_000)
    assert safety.ignored_count == 100 + 6 + 63         # 63: one change a tick
    assert safety.operator_command("Resume").error      # (Broken does not accept it)
    assert safety.summary()["ignored events"] == 170    # after the last tick: the summary's


def test_the_socket_channel(tmp_path):
    safety = build_file(FAULTS).safety
    path = str(tmp_path / "safety.sock")
    server = channel.serve(safety, path)
    try:
        assert channel.send(path, "level").startswith("level Running (300)")
        assert channel.send(path, "Resume").startswith("refused: Resume is not accepted")
        assert "cannot be raised" in channel.send(path, "Fault")
        safety.fault("test")
        safety.step(0)
        assert safety.level_name == "Emergency"
        assert channel.send(path, "Resume") == "Resume queued: Resume (Emergency -> Running)"
        safety.step(5_000_000)
        assert safety.level_name == "Running"
        assert "Emergency (100) -> Running (300)  on Resume (operator)" in channel.send(path, "log")
        assert channel.main([path, "level"]) == 0
    finally:
        server.close()
    assert not Path(path).exists()
    # a stale socket file from an earlier run is replaced
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(path)
    stale.close()
    server = channel.serve(safety, path)
    try:
        assert channel.send(path, "level").startswith("level Running")
    finally:
        server.close()


def test_the_socket_is_not_served_over_another_file(tmp_path):
    """Any file but a stale socket stays: `--control-socket important.txt` deleted it."""
    safety = build_file(FAULTS).safety
    important = tmp_path / "important.txt"
    important.write_text("keep me\n")
    with pytest.raises(OSError, match="important.txt exists and is not a socket"):
        channel.serve(safety, str(important))
    assert important.read_text() == "keep me\n"
    (tmp_path / "folder").mkdir()
    with pytest.raises(OSError, match="folder exists and is not a socket"):
        channel.serve(safety, str(tmp_path / "folder"))
    missing = str(tmp_path / "nonexist" / "s.sock")
    with pytest.raises(OSError, match=f"^{re.escape(missing)}: cannot serve commands there: "
                                      f"No such file or directory$"):
        channel.serve(safety, missing)


def test_blockflow_run_refuses_a_control_socket_over_a_file(tmp_path, capsys):
    important = tmp_path / "important.txt"
    important.write_text("keep me\n")
    assert main(["run", FAULTS, "--duration", "0.05", "--control-socket", str(important)]) == 1
    out, err = capsys.readouterr()
    assert f"{important} exists and is not a socket" in err
    assert "running" not in out                    # refused before the run says it is on
    assert important.read_text() == "keep me\n"
    missing = tmp_path / "nonexist" / "s.sock"
    assert main(["run", FAULTS, "--duration", "0.05", "--control-socket", str(missing)]) == 1
    assert f"blockflow: {missing}: cannot serve commands there: No such file or directory" \
        in capsys.readouterr().err


def test_a_line_too_long_is_refused_unread_and_the_socket_serves_on(tmp_path):
    safety = build_file(FAULTS).safety
    path = str(tmp_path / "safety.sock")
    server = channel.serve(safety, path)
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as client:
            client.settimeout(10)
            client.connect(path)
            client.sendall(b"x" * 10_000_000 + b"\nlevel\n")
            replies = client.makefile("rb")
            refused = replies.readline()
            assert refused == b"refused: a command line is at most 16 KiB\n"   # no echo
            assert replies.readline().startswith(b"level Running")   # the same connection
        assert channel.send(path, "x" * channel.MAX_LINE).startswith("unknown command")
        assert channel.send(path, "x" * (channel.MAX_LINE + 1)).startswith("refused")
        assert channel.send(path, "level").startswith("level Running")
    finally:
        server.close()


def test_keyboard_lines():
    safety = build_file(FAULTS).safety
    replies = []
    channel.keyboard(safety, io.StringIO("help\n\nlevel\nBreak\n"), replies.append).join(30)
    assert len(replies) == 3 and replies[1].startswith("level Running")


def test_a_command_that_raises_is_the_keyboard_s_reply_and_the_next_line_is_read():
    def command(line):
        if line == "boom":
            raise RuntimeError("the command failed")
        return f"read {line}"

    replies = []
    channel.keyboard(command, io.StringIO("boom\nlevel\n"), replies.append).join(30)
    assert replies == ["error: RuntimeError: the command failed", "read level"]


def test_summary_lists_the_level_changes():
    graph = build_file(FAULTS, {"fail_at": 10})
    calls = graph.domains["control"].calls
    for k in range(12):
        try:
            for call in calls:
                call(k * 5_000_000)
        except RuntimeError:
            graph.safety._on_error(graph.domains["control"], "trouble", RuntimeError("x"))
    summary = graph.safety.summary()
    assert summary["level"] == "Emergency (100)"
    assert "Running (300) -> Emergency (100)  on Fault (fault: exception in block 'trouble'" \
        in summary["level changes"]
    assert summary["faults"].startswith("1 (error 1), first: error: exception in block 'trouble'")
    np.testing.assert_array_equal(graph.safety.gates["duty_a"].value, 0.0)


def test_blockflow_run_shows_the_level_changes(capsys):
    code = main(["run", FAULTS, "--duration", "0.2", "--set", "fail_at=10"])
    out = capsys.readouterr().out
    assert code == 2                  # the run failed: its safety system faulted (README)
    assert "safety: level Running (300)" in out
    # trouble steps after the safety system: its fault takes effect at the next tick
    assert re.search(r"safety:\s+0\.0500 s  Running \(300\) -> Emergency \(100\)  on Fault", out)
    # said once, as it happened; the summary gives the number
    assert "safety:\n  level: Emergency (100)\n  level changes: 1 (said above)\n" in out
    assert out.count("Running (300) -> Emergency (100)") == 1
    assert main(["run", FAULTS, "--duration", "0.02", "--set", "fail_at=1000"]) == 0
    assert "  level: Running (300)\n  level changes: none\n" in capsys.readouterr().out


@pytest.mark.wall
def test_on_the_wall_clock_the_summary_gives_the_level_changes_since_the_start(capsys):
    """The safety system logs its level changes in seconds since the run's start, on the wall
    clock too (where the ticks' times are the monotonic clock's): the summary, json and text,
    shows them as logged, not shifted by the start once more (it gave -78140.14 s)."""
    import json
    assert main(["run", FAULTS, "--duration", "0.3", "--clock", "wall", "--set", "fail_at=10",
                 "--summary", "json"]) == 2                    # it faulted
    data = json.loads(capsys.readouterr().out)
    (change,) = data["level_changes"]
    assert change["to"] == "Emergency (100)" and 0.04 <= change["t"] <= 0.3   # tick 10 of 5 ms
    shown = re.search(r"(-?[\d.]+) s  Running \(300\) -> Emergency",
                      data["blocks"]["safety"]["level changes"])
    assert float(shown.group(1)) == round(change["t"], 4)
