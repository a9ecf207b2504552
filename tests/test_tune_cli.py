"""How a person tunes a running graph: `blockflow tune SOCKET ...` from another process
against `blockflow run --control-socket` (wall clock), the same commands at the keyboard,
and `blockflow run --watch` on a copy of a graph."""

import io
import os
import queue
import shutil
import signal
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

REPO = Path(__file__).resolve().parents[1]
LIGHT = REPO / "tests" / "graphs" / "tune"
ENV = {**os.environ, "PYTHONPATH": str(REPO)}
PATIENCE = 60.0             # a deadline for a machine under load, not a timing assertion


def _blockflow(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "blockflow", *map(str, args)], env=ENV,
                          capture_output=True, text=True, timeout=PATIENCE)


def _tune(capsys, *args) -> subprocess.CompletedProcess:
    """`blockflow tune ...` called in this process (the run is the other process): its exit
    code and output, as `_blockflow` gives them without starting an interpreter for each."""
    capsys.readouterr()
    status = main(["tune", *map(str, args)])
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(["blockflow", "tune", *map(str, args)], status, out, err)


class Run:
    """`blockflow run` in a child process; its stdout lines in a queue."""

    def __init__(self, graph, *args):
        self.process = subprocess.Popen(
            [sys.executable, "-m", "blockflow", "run", str(graph), "--clock", "wall",
             "--duration", "600", *map(str, args)],
            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.put(line.rstrip("\n"))

    def wait_for(self, start: str) -> str:
        deadline = time.monotonic() + PATIENCE
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                assert self.process.poll() is None, "\n".join(self.seen)
                continue
            self.seen.append(line)
            if line.startswith(start):
                return line
        raise AssertionError(f"no line starting {start!r}; seen:\n" + "\n".join(self.seen))

    def stop(self):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=PATIENCE)
            except subprocess.TimeoutExpired:
                self.process.kill()


def _wait_for_socket(path: Path):
    deadline = time.monotonic() + PATIENCE
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.05)


@pytest.mark.wall
@pytest.mark.slow
def test_retuned_from_another_process(tmp_path, capsys):
    sock = tmp_path / "control.sock"
    run = Run(LIGHT / "light.yaml", "--control-socket", sock)
    try:
        run.wait_for("running")
        _wait_for_socket(sock)
        done = _blockflow("tune", sock, "set", "pd.kp=5", "limit.upper=0.8")
        assert done.returncode == 0, done.stdout + done.stderr
        assert done.stdout.startswith("pd.kp: 2 -> 5 at ") and "limit.upper: 1 -> 0.8" in done.stdout
        refused = {
            "pd.kp=nan": "refused: pd.kp: Input should be a finite number",
            "pd.derivative=measurement": "refused: pd.derivative: not tunable",
            "plant.initial=3": "refused: plant.initial: block 'plant' (integrator) derives",
        }
        for change, reason in refused.items():
            reply = _tune(capsys, sock, "set", change, "pd.kd=0.7")
            assert reply.returncode == 1 and reply.stdout.startswith(reason), reply.stdout
        # the same socket carries the safety system's commands
        assert channel.send(str(sock), "Lock").startswith("Lock queued")
        deadline = time.monotonic() + PATIENCE
        while not channel.send(str(sock), "level").startswith("level Locked"):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        reply = _tune(capsys, sock, "set", "pd.kp=7")
        assert (reply.returncode, reply.stdout) == (
            1, "refused: tuning is forbidden in safety level Locked (200)\n")
        got = _tune(capsys, sock, "get", "pd.kp", "pd.kd", "limit.upper")
        assert got.stdout == "pd.kp = 5\npd.kd = 0.1\nlimit.upper = 0.8\n"   # nothing else
        log = _tune(capsys, sock, "log").stdout.splitlines()
        assert [line.split("s  ", 1)[1] for line in log] == ["pd.kp: 2 -> 5", "limit.upper: 1 -> 0.8"]
        listed = _tune(capsys, sock, "list", "pd.").stdout
        assert listed == "pd.kp = 5\npd.kd = 0.1\npd.f0 = None\npd.D = None\n"
    finally:
        run.stop()


def test_the_keyboard_takes_the_same_commands():
    graph = build_file(str(LIGHT / "light.yaml"))
    executor = Executor(graph)
    replies = []
    typed = io.StringIO("tune set pd.kp=3\nget pd.kp\nlevel\nlist limit\nhelp\n")
    channel.keyboard(console(executor.tuner, graph.safety), typed, replies.append).join(30)
    assert replies[0] == "queued (applied at the next tick of its domain)"   # not running
    assert replies[1] == "pd.kp = 2"
    assert replies[2].startswith("level Tuning (300)")
    assert replies[3] == "limit.lower = -1\nlimit.upper = 1"
    assert "tune commands: get PATH..., set PATH=VALUE..." in replies[4]
    executor.run(0.02)
    assert graph.blocks["pd"].p.kp == 3.0


def _write(path: Path, text: str):
    """As an editor saves: a new file renamed over the old one."""
    tmp = path.with_suffix(".tmp~")
    tmp.write_text(text)
    os.replace(tmp, path)


@pytest.mark.wall
@pytest.mark.slow
def test_watch_applies_a_gain_edit_and_reports_a_rewire(tmp_path, capsys):
    for name in ("light.yaml", "levels.yaml"):
        shutil.copy(LIGHT / name, tmp_path / name)
    graph = tmp_path / "light.yaml"
    sock = tmp_path / "control.sock"
    run = Run(graph, "--watch", "--control-socket", sock)
    try:
        run.wait_for("watch: 2 files")
        _wait_for_socket(sock)
        text = graph.read_text()
        edited = text.replace("gains: {kp: 2.0, kd: 0.1}", "gains: {kp: 4.0, kd: 0.1}")
        assert edited != text
        _write(graph, edited)
        line = run.wait_for("watch: applied")
        assert "pd.kp: 2 -> 4 at " in line
        assert _tune(capsys, sock, "get", "pd.kp").stdout == "pd.kp = 4\n"
        rewired = edited.replace("inputs: {u: pd.y}", "inputs: {u: setpoint.y}")
        assert rewired != edited
        _write(graph, rewired.replace("kp: 4.0", "kp: 6.0"))
        line = run.wait_for("watch: structural change, not applied")
        assert line.endswith("block 'limit': inputs rewired (u)")
        assert _tune(capsys, sock, "get", "pd.kp").stdout == "pd.kp = 4\n"   # unchanged
        _write(graph, edited.replace("kd: \"${gains.kd}\"}", "kd: \"${gains.kd}\", "
                                                             "derivative: measurement}"))
        line = run.wait_for("watch: structural change, not applied")
        assert line.endswith("pd.derivative: not tunable (a structural param of pd; tunable: "
                             "kp, kd, f0, D)")
        _write(graph, edited.replace("gains: {kp: 4.0", "gains: {kp: [4.0"))
        run.wait_for("watch: the files are invalid; nothing applied:")
        _write(graph, edited.replace("kp: 4.0", "kp: 5.0"))          # valid again
        assert "pd.kp: 4 -> 5 at " in run.wait_for("watch: applied")
    finally:
        run.stop()


@pytest.mark.wall
def test_a_save_right_after_the_watch_is_said_is_seen(tmp_path, monkeypatch):
    # "watch: N files" was said before the watch thread had its file watch: a save made
    # then was never seen. Here the watch starts 0.2 s late (a busy machine)
    import watchfiles.main
    from blockflow.tunefiles import Watcher

    notify = watchfiles.main.RustNotify
    monkeypatch.setattr(watchfiles.main, "RustNotify",
                        lambda *args: (time.sleep(0.2), notify(*args))[1])
    for name in ("light.yaml", "levels.yaml"):
        shutil.copy(LIGHT / name, tmp_path / name)
    graph = build_file(str(tmp_path / "light.yaml"))
    said = queue.Queue()
    watcher = Watcher(graph, Executor(graph).tuner, write=said.put)
    try:
        assert said.get(timeout=PATIENCE).startswith("watch: 2 files")
        _write(tmp_path / "light.yaml", (tmp_path / "light.yaml").read_text())
        assert said.get(timeout=10.0) == "watch: saved, nothing changed"
    finally:
        watcher.close()


def test_a_watch_that_cannot_start_says_so(tmp_path, monkeypatch):
    # (inotify's limit reached: it said "watch: 2 files", 5 s late, with no watch)
    import watchfiles.main
    from blockflow.tunefiles import Watcher

    def refused(*args):
        raise OSError(28, "OS file watch limit reached")
    monkeypatch.setattr(watchfiles.main, "RustNotify", refused)
    for name in ("light.yaml", "levels.yaml"):
        shutil.copy(LIGHT / name, tmp_path / name)
    graph = build_file(str(tmp_path / "light.yaml"))
    said = []
    Watcher(graph, Executor(graph).tuner, write=said.append).close()
    assert said == ["watch: not watching the files: OSError: [Errno 28] OS file watch limit "
                    "reached"]


def test_watch_reads_every_levels_file_the_graph_s_levels_extend():
    # tests/safety/graphs/stub.yaml: safety ../levels/flat.yaml, which extends
    # safety/sim.yaml, which extends safety/levels.yaml
    from blockflow.load import load
    stub = REPO / "tests" / "safety" / "graphs" / "stub.yaml"
    files = load(str(stub)).files()
    assert files[-3:] == [str(REPO / "tests" / "safety" / "levels" / "flat.yaml"),
                          str(REPO / "safety" / "sim.yaml"), str(REPO / "safety" / "levels.yaml")]
