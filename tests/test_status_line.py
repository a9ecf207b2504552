"""The wall-clock status line on a terminal: other lines (level changes, replies to the
keyboard) start on a clean line, the status is drawn again under them, and it is cut to the
terminal's width. Run on a pseudo-terminal, as a person runs it."""

import fcntl
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest
from terminal import read_to_end

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = 60


def _screen(raw: str) -> list[str]:
    """The lines a terminal shows for `raw` (\\r, \\n and erase-to-end-of-line only)."""
    lines, col = [""], 0
    for token in re.findall(r"\x1b\[K|.", raw, re.DOTALL):
        if token == "\r":
            col = 0
        elif token == "\n":
            lines.append("")
            col = 0
        elif token == "\x1b[K":
            lines[-1] = lines[-1][:col]
        else:
            line = lines[-1].ljust(col)
            lines[-1] = line[:col] + token + line[col + 1:]
            col += 1
    return lines


def _run_on_a_terminal(args, typed: bytes, after: float) -> str:
    """What `python -m blockflow ARGS` writes to a 60-column terminal (no echo), `typed`
    on its keyboard `after` s after the run started."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, COLUMNS, 0, 0))
    attrs = termios.tcgetattr(slave)
    attrs[3] &= ~termios.ECHO                   # the program's output alone
    termios.tcsetattr(slave, termios.TCSANOW, attrs)
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "COLUMNS", "LINES")}
    proc = subprocess.Popen([sys.executable, "-m", "blockflow", *args], stdin=slave,
                            stdout=slave, stderr=slave, cwd=ROOT, env=env, close_fds=True)
    os.close(slave)
    raw, started, deadline = b"", None, time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.1)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:                 # EIO: the program closed the terminal
                    break
                if not chunk:
                    break
                raw += chunk
            if started is None and b"type help" in raw:
                started = time.monotonic()
            if started is not None and typed and time.monotonic() - started >= after:
                os.write(master, typed)
                typed = b""
        code, said = proc.wait(60), raw.decode(errors="replace")
        # a wall-clock run on a busy machine may stall: its safety system faults, exit 2 (the
        # terminal is what these tests look at)
        assert code == 0 or (code == 2 and re.search(
            r"the safety system faulted \d+ time\(s\), the first: (stall|overrun|missed)",
            said)), said
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    return raw.decode()


@pytest.mark.wall
@pytest.mark.slow
def test_lines_printed_while_the_status_shows_start_on_a_clean_line():
    raw = _run_on_a_terminal(["run", "graphs/sim.yaml", "--clock", "wall", "--duration", "3"],
                             b"level\n", 1.5)
    status = re.compile(r"control \d+/s p99")
    draws = [d for d in re.findall(r"\r\x1b\[K([^\r\n]*)", raw) if status.search(d)]
    assert draws, raw                                       # the status showed
    screen = _screen(raw)
    # every status was wiped before the next line: none is left, nothing appended onto one
    assert not [line for line in screen if status.search(line)], screen
    shown = raw.index(draws[0])                             # a level changed while shown
    assert "\r\x1b[Ksafety: " in raw[shown:], raw
    assert not [line for line in screen if "safety:" in line and not line.startswith("safety:")]
    assert [line for line in screen if re.match(r"level \S+ \(\d+\) since ", line)], screen
    # the reply is a line of its own, and the status is drawn again under it
    assert re.search(r"since [^\r\n]*\r\n\r\x1b\[Klevel \S+ \(\d+\) \| control", raw), raw
    assert max(len(d) for d in draws) <= COLUMNS - 1, draws  # cut to the terminal's width
    ran = [line for line in screen if "ran " in line]
    assert any(line.startswith("ran 3.0") for line in ran), ran       # the summary, after


@pytest.mark.wall
def test_a_warning_on_stderr_clears_the_status_and_the_streams_are_given_back(monkeypatch):
    import threading

    from blockflow.graph import build_file
    from blockflow.progress import Monitor
    from blockflow.run import Executor

    monkeypatch.delenv("CI", raising=False)
    monkeypatch.delenv("COLUMNS", raising=False)
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 40, 0, 0))
    terminal = os.fdopen(slave, "w")
    monkeypatch.setattr(sys, "stderr", terminal)
    executor = Executor(build_file(str(ROOT / "tests" / "graphs" / "multirate.yaml")))
    monitor = Monitor(executor, 1.6, "wall", terminal).start()
    assert sys.stderr is not terminal               # the status's terminal goes through it
    timer = threading.Timer(1.1, lambda: print("warning: something", file=sys.stderr))
    timer.start()
    executor.run(1.6, "wall")
    timer.join()
    monitor.stop()
    assert sys.stderr is terminal                   # given back
    terminal.close()
    raw = read_to_end(master)
    text = raw.decode()
    assert re.search(r"control \d+/s p99[^\r\n]*\r\x1b\[Kwarning: something\r\n\r\x1b\[K"
                     r"control \d+/s", text), text
    draws = re.findall(r"\r\x1b\[K([^\r\n]+)", text)
    assert max(len(d) for d in draws if "control" in d) == 39, draws
