"""Exit codes of `blockflow` (README.md): 0 ok, 1 invalid input, 2 the run failed, 3 an
internal error (a bug: the only exit with a traceback), 130 interrupted."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from blockflow.cli import main

REPO = Path(__file__).resolve().parents[1]


def test_ok_and_invalid_input(tmp_path, capsys):
    assert main(["validate", str(REPO / "graphs" / "example.yaml")]) == 0
    assert main(["validate", str(REPO / "tests" / "bad" / "unknown_type.yaml")]) == 1
    assert main(["run", str(REPO / "tests" / "bad" / "unknown_type.yaml")]) == 1
    with pytest.raises(SystemExit) as exit_:            # a usage error is invalid input too
        main(["run", str(REPO / "graphs" / "example.yaml"), "--duration", "1kHz"])
    assert exit_.value.code == 1
    with pytest.raises(SystemExit) as exit_:
        main(["frobnicate"])
    assert exit_.value.code == 1
    assert "Traceback" not in capsys.readouterr().err


def test_a_bug_exits_3_with_a_traceback_and_says_so(tmp_path, capsys, monkeypatch):
    # a library block with a bug in its setup (an AttributeError); an imported block's
    # error is the user's (exit 1, tests/test_library_imports.py)
    from blockflow.blocks.core.math import Gain

    def setup(self):
        self.nothing.value = 1.0
    monkeypatch.setattr(Gain, "setup", setup)
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\ndomains: {c: {period: 1ms}}\nblocks:\n"
                    "  c: {type: constant, params: {value: 1.0}}\n"
                    "  b: {type: gain, params: {k: 2.0}, inputs: {u: c.y}}\n")
    assert main(["validate", str(path)]) == 3
    err = capsys.readouterr().err
    assert err.startswith("Traceback") and "AttributeError" in err
    assert "internal error: this is a bug in blockflow, not a problem with your input" in err


@pytest.mark.wall
def test_interrupted_exits_130():
    """A SIGINT sent the moment the run says it is on stops the run itself (at a tick
    boundary, its summary printed), not the process in the middle of starting it: the
    handlers are in place before that line (a SIGINT in the gap once hung a CI run)."""
    run = subprocess.Popen([sys.executable, "-m", "blockflow", "run", "graphs/example.yaml",
                            "--clock", "wall", "--duration", "60s"], cwd=REPO, text=True,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    try:
        assert run.stdout.readline().startswith("running graphs/example.yaml for 60 s")
        run.send_signal(signal.SIGINT)
        out, err = run.communicate(timeout=30)
    finally:
        run.kill()
    assert run.returncode == 130
    assert "stopped by SIGINT at" in err and "Traceback" not in err
    assert "control" in out                      # the summary of the domain's ticks


def test_a_run_whose_safety_system_faulted_exits_2_and_says_the_first_fault(capsys):
    """A block's exception under a safety system is a fault: the level drops, the run goes
    on to its end (tests/safety/test_safety_faults.py), and the run failed (exit 2, the
    first fault said), as a block's error without one; a run without a fault exits 0."""
    sys.path.insert(0, str(REPO / "tests" / "safety"))
    import safety_blocks  # noqa: F401  (registers safety_test_raiser)
    faults = str(REPO / "tests" / "safety" / "graphs" / "faults.yaml")
    assert main(["run", faults, "--duration", "0.1", "--set", "fail_at=5"]) == 2
    captured = capsys.readouterr()
    assert "level: Emergency (100)" in captured.out                 # ran on, its summary said
    assert captured.err.rstrip().splitlines()[-1] == (
        "error: the safety system faulted 1 time(s), the first: error: exception in block "
        "'trouble' (domain 'control'): RuntimeError: test failure in tick 5")
    assert main(["run", faults, "--duration", "0.1"]) == 0


@pytest.mark.wall
def test_sigterm_stops_a_command_as_ctrl_c_does(tmp_path):
    """SIGTERM killed a command that has no stop of its own (exit 143, nothing said): it
    stops as Ctrl-C does, exit 130. Here `blockflow tune` waits for the reply of a socket
    that never answers."""
    import socket
    path = str(tmp_path / "mute.sock")
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(path)
        server.listen(1)
        server.settimeout(60)
        proc = subprocess.Popen([sys.executable, "-m", "blockflow", "tune", path, "get", "x.k"],
                                stderr=subprocess.PIPE, text=True)
        connection, _ = server.accept()            # it waits for the reply now
        with connection:
            connection.settimeout(60)
            assert connection.recv(4096)           # its command came
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(60) == 130
    assert proc.stderr.read().strip().splitlines()[-1] == "blockflow: interrupted"
