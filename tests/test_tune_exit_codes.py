"""What `blockflow tune set` exits with when its change has not landed when it stops
waiting (2 s): 4, not 0 (it said "queued" and exited 0, as for a change in effect), so that
a script can tell "done" from "still queued" from "refused" (1)."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from blockflow.cli import main
from blockflow.safety import channel

REPO = Path(__file__).resolve().parents[1]
LIGHT = REPO / "tests" / "graphs" / "tune"
PATIENCE = 60.0             # a deadline for a machine under load, not a timing assertion
EXIT_QUEUED = 4             # blockflow.safety.answer.EXIT_QUEUED


def test_the_exit_codes_are_in_the_help(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["tune", "--help"])
    assert exit_.value.code == 0
    help_ = " ".join(capsys.readouterr().out.split())
    from blockflow.safety.answer import EXIT_QUEUED as said
    assert said == EXIT_QUEUED
    assert ("exit codes: 0 done; 1 the reply is an error (refused, partly applied, unknown, "
            "not saved); 2 the socket cannot be reached; 4 set: accepted but not applied yet "
            "(no tick of its domain came within 2 s: it lands at the next one; tune log says "
            "when).") in help_


@pytest.mark.wall
def test_a_set_still_queued_when_it_stops_waiting_exits_4(tmp_path, capsys):
    # a wall-clock run whose next tick is 20 s away: the set is accepted, not applied
    shutil.copy(LIGHT / "levels.yaml", tmp_path / "levels.yaml")
    graph = tmp_path / "slow.yaml"
    graph.write_text((LIGHT / "light.yaml").read_text().replace("period: 10ms", "period: 20s"))
    sock = tmp_path / "control.sock"
    run = subprocess.Popen([sys.executable, "-m", "blockflow", "run", str(graph), "--clock",
                            "wall", "--duration", "600", "--control-socket", str(sock)],
                           env={**os.environ, "PYTHONPATH": str(REPO)},
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + PATIENCE
        while not sock.exists():
            assert run.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        # once this set has its reply the first tick is over, the next ~20 s away: it landed
        # at the first tick, or came after it and waits (waiting for it to land took 20 s)
        first = channel.send(str(sock), "tune set pd.kd=0.2", PATIENCE)
        assert not first.error, first
        capsys.readouterr()
        assert main(["tune", str(sock), "set", "pd.kp=5"]) == EXIT_QUEUED
        assert capsys.readouterr().out == "queued (applied at the next tick of its domain)\n"
        assert main(["tune", str(sock), "get", "pd.kp"]) == 0
        assert capsys.readouterr().out == "pd.kp = 2\n"                # not applied
        # the channel script says the same; a refusal is still 1, a no-change 0
        assert channel.main([str(sock), "tune", "set", "pd.kd=0.5"]) == EXIT_QUEUED
        assert channel.main([str(sock), "tune", "set", "pd.kp=nan"]) == 1
        assert channel.main([str(sock), "tune", "set", "limit.upper=1"]) == 0
        assert capsys.readouterr().out.splitlines()[-1] == "unchanged: limit.upper = 1"
    finally:
        run.send_signal(signal.SIGINT)
        try:
            run.wait(PATIENCE)
        except subprocess.TimeoutExpired:
            run.kill()
