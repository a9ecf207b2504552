"""A reply that is an error says so (blockflow.safety.answer.Answer.error), over the socket
too: `blockflow tune` and `python -m blockflow.safety.channel` exit 1 on it (they exited 0
on "no block in ...", an unknown command, an ignored extra argument)."""

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from blockflow.cli import main
from blockflow.graph import build_file
from blockflow.run import Executor
from blockflow.safety import channel
from blockflow.tune import console
from blockflow.tunefiles import saver

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = str(REPO / "graphs" / "example.yaml")      # no safety system; controller: a pd
LIGHT = str(REPO / "tests" / "graphs" / "tune" / "light.yaml")   # a safety system


@pytest.fixture
def served(tmp_path):
    """A graph's control socket, as `blockflow run --control-socket` serves it (not running:
    a `set` that is accepted waits for its tick)."""
    servers = []

    def serve(path):
        here = tmp_path / f"graph{len(servers)}"       # a copy: `save` may write into it
        here.mkdir()
        for name in (os.path.basename(path), "levels.yaml"):
            if os.path.exists(os.path.join(os.path.dirname(path), name)):
                shutil.copy(os.path.join(os.path.dirname(path), name), here / name)
        graph = build_file(str(here / os.path.basename(path)))
        executor = Executor(graph)
        sock = str(tmp_path / f"{len(servers)}.sock")
        command = console(executor.tuner, graph.safety, saver(graph, executor.tuner))
        servers.append(channel.serve(command, sock))
        return sock, executor
    yield serve
    for server in servers:
        server.close()


ERRORS = {                      # the command → the start of its reply (each exited 0)
    "get": "get expects PATH...",
    "get controller.nosuch": "controller.nosuch: block 'controller' has no param 'nosuch'",
    "get nosuch.x": "nosuch.x: no block in 'nosuch.x'",
    "get controller.f0 nosuch.x": "controller.f0 = 1\nnosuch.x: no block in",
    "log extra": "log takes no arguments (got 'extra')",
    "list controller. extra": "list takes one PREFIX at most",
    "list nosuch": "no tunable params under 'nosuch'",
    "set controller.f0=-1": "refused: controller.f0: Input should be greater than 0",
    "set controller.f0": "set expects PATH=VALUE, got 'controller.f0'",
    "save extra": "save: takes nothing",
}
OK = {
    "get controller.f0 controller.D": "controller.f0 = 1\ncontroller.D = 0.7",
    "list controller.f": "controller.f0 = 1",
    "log": "no changes yet",
    "set controller.D=0.7": "unchanged: controller.D = 0.7",
}


def test_blockflow_tune_exits_1_on_a_reply_that_is_an_error(served, capsys):
    sock, executor = served(EXAMPLE)
    for line, said in ERRORS.items():
        status = main(["tune", sock, *line.split()])
        out = capsys.readouterr().out
        assert (status, out[:len(said)]) == (1, said), line
    for line, said in OK.items():
        status = main(["tune", sock, *line.split()])
        out = capsys.readouterr().out
        assert (status, out[:len(said)]) == (0, said), line
    # a save that leaves values unsaved: kp and kd are not in the file (f0, D given there)
    assert executor.tune({"controller.kp": "5", "controller.kd": "1", "controller.f0": "null",
                          "controller.D": "null"}).pending
    executor.run(0.01)
    assert main(["tune", sock, "save"]) == 1
    assert capsys.readouterr().out.startswith(
        "controller.kp: not saved: not written in a file (a default of the block)")


def test_the_socket_says_an_error_to_a_json_request_and_keeps_plain_lines(served):
    sock, _ = served(EXAMPLE)
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as client:
        client.connect(sock)
        reader = client.makefile("rb")
        client.sendall(b"get controller.f0 controller.D\n")         # socat's, a person's
        assert reader.readline() == b"controller.f0 = 1 | controller.D = 0.7\n"
        client.sendall(json.dumps({"command": "get controller.f0 controller.D"}).encode() + b"\n")
        assert json.loads(reader.readline()) == {
            "reply": "controller.f0 = 1\ncontroller.D = 0.7", "error": False}
        client.sendall(b'{"command": "log extra"}\n')
        assert json.loads(reader.readline())["error"] is True
        client.sendall(b'{"line": "log"}\n')
        assert json.loads(reader.readline()) == {
            "reply": 'refused: a request is one line {"command": LINE}', "error": True}
        # a command of MAX_LINE bytes as JSON (its quotes escaped): read; one more: refused
        long = '"' * channel.MAX_LINE
        client.sendall(json.dumps({"command": long}).encode() + b"\n")
        assert json.loads(reader.readline())["reply"].startswith("unknown command")
        client.sendall(json.dumps({"command": long + "x"}).encode() + b"\n")
        assert json.loads(reader.readline()) == {
            "reply": "refused: a command line is at most 16 KiB", "error": True}


def test_a_partly_applied_set_is_an_error(served, capsys):
    # the level turns Locked between the two domains' landings: one part applied, one
    # refused. The command was not done as asked: exit 1, as a refusal (it exited 0)
    sock, executor = served(str(REPO / "tests" / "graphs" / "tune" / "two_domains.yaml"))
    graph, tuner = executor.graph, executor.tuner
    tune = tuner.tune
    tuner.tune = lambda changes, wait=None, at=None: tune(changes, wait=60.0, at=0.5)
    executor.on_tick.append(lambda d, t: d.name == "control" and t == 490_000_000
                            and graph.safety.operator_command("Lock"))
    status = []
    asked = threading.Thread(target=lambda: status.append(
        main(["tune", sock, "set", "pd.kp=5", "g.k=3"])))
    asked.start()
    while not all(tuner._queues.values()):            # both parts queued
        assert asked.is_alive()
        time.sleep(0.01)
    executor.run(1.0)
    asked.join(60)
    assert status == [1]
    assert capsys.readouterr().out == (
        "partly applied: pd.kp: 2 -> 5 at 0.5000 s; refused: tuning became forbidden (level "
        "Locked (200)) before it landed in domain slow\n")


def test_the_safety_commands_say_an_error(served, capsys):
    sock, _ = served(LIGHT)
    for line, status in {"level": 0, "log": 0, "help": 0, "Lock": 0, "lock": 0, "nosuch": 1,
                         "level extra": 1, "Lock now": 1}.items():
        assert channel.main([sock, *line.split()]) == status, line
    assert capsys.readouterr().out.splitlines()[-1] == \
        "refused: 'Lock' takes no arguments (got 'now'); type help"
    assert channel.send(sock, "nosuch").error and not channel.send(sock, "level").error


def _channel(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "blockflow.safety.channel", *args],
                          env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True,
                          text=True, timeout=60)


def test_the_channel_script_exits_non_zero_on_an_error_and_a_missing_socket(served, tmp_path,
                                                                          capsys):
    missing = str(tmp_path / "nosuch.sock")        # (a FileNotFoundError's traceback)
    done = _channel(missing, "Approval")
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == (f"blockflow.safety.channel: cannot connect to {missing}: No such "
                           f"file or directory\n")
    sock, _ = served(EXAMPLE)                      # no safety system: `level` is unknown
    assert channel.main([sock, "get", "controller.f0"]) == 0
    assert capsys.readouterr().out == "controller.f0 = 1\n"
    assert channel.main([sock, "level"]) == 1
    assert capsys.readouterr().out.startswith("unknown command 'level'")


def test_blockflow_tune_says_it_cannot_connect(tmp_path, capsys):
    missing = str(tmp_path / "nosuch.sock")
    assert main(["tune", missing, "log"]) == 2
    assert capsys.readouterr().err == (
        f"blockflow tune: cannot connect to {missing}: No such file or directory (is "
        f"`blockflow run --control-socket {missing}` running?)\n")
