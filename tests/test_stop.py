"""Stopping a run: SIGINT and SIGTERM end it at a tick boundary with the gated outputs at
their safe values, a complete recording, the summary and exit 130; after SIGKILL every
chunk written before reads back; a full disk is a clean error that keeps what was written.
Real `blockflow run graphs/sim.yaml -o rec.mcap` subprocesses, signals at random (seeded)
times."""

import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from blockflow.cli import main
from blockflow.graph import build_file
from blockflow.record import read
from blockflow.run import Executor
from blockflow.summary import summary_text

ROOT = Path(__file__).resolve().parents[1]
SIM = str(ROOT / "graphs" / "sim.yaml")
DURATION = 12.0                 # 12,000 control rows: the signal comes in the first half
RNG = np.random.default_rng(12)
pytestmark = [pytest.mark.slow, pytest.mark.wall]


def arguments(out: Path) -> list[str]:
    """`blockflow run` of the tests here, recording to `out`."""
    return ["run", SIM, "--duration", str(DURATION), "-o", str(out), "--flush", "0.2"]


def start(out: Path, **kwargs) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONDONTWRITEBYTECODE": "1"}
    process = subprocess.Popen([sys.executable, "-m", "blockflow", *arguments(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env, cwd=out.parent, **kwargs)
    assert process.stdout.readline().startswith("running ")
    return process


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The same run, not interrupted (the same command, in this process: its process is not
    what the tests compare)."""
    out = tmp_path_factory.mktemp("ref") / "rec.mcap"
    assert main(arguments(out)) == 0
    return read(str(out))


def ticking(process, out: Path) -> None:
    """Wait until the run has written a random (seeded) number of rows, in the first half of
    the run. (A random while after the first rows was not that: on a quiet machine the run,
    at 7x real time, had ended when the signal came.)"""
    target = RNG.integers(1, int(DURATION * 1000) // 2)
    for _ in range(2400):
        if rows_written(out) >= target:
            return
        assert process.poll() is None
        time.sleep(0.05)


def rows_written(out: Path) -> int:
    """The control rows in `out` so far (0 before the writer has put the file's header in:
    the file exists from its opening on, empty for a moment)."""
    try:
        return len(read(str(out)).frames.get("control", ()))
    except (FileNotFoundError, ValueError):
        return 0


def same_prefix(part, whole) -> int:
    """The frames of `part` equal the first rows of `whole`'s; returns the control rows."""
    for name, frame in part.frames.items():
        pd.testing.assert_frame_equal(frame, whole.frames[name].iloc[:len(frame)], check_exact=True)
    return len(part.frames["control"])


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_sigint_and_sigterm_end_the_run_cleanly(name, reference, tmp_path):
    out = tmp_path / "rec.mcap"
    process = start(out)
    ticking(process, out)
    process.send_signal(getattr(signal, name))
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert f"stopped by {name} at" in stdout and "domain" in stdout and "ticks" in stdout
    assert "Traceback" not in stderr
    rec = read(str(out))
    assert not rec.truncated and rec.meta["end"]["stopped_by"] == name
    rows = same_prefix(rec, reference)
    assert 0 < rows < len(reference.frames["control"])


def test_after_sigkill_every_written_chunk_reads_back(reference, tmp_path):
    from mcap.stream_reader import StreamReader

    out = tmp_path / "rec.mcap"
    process = start(out)
    ticking(process, out)
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL
    rec = read(str(out))
    assert rec.truncated
    rows = same_prefix(rec, reference)
    assert rows > 0
    # the mcap library's own reader: every message of the whole chunks, up to the cut
    poses = []
    with open(out, "rb") as handle:
        try:
            for record in StreamReader(handle, validate_crcs=True).records:
                if type(record).__name__ == "Message" and record.channel_id == pose_channel(rec):
                    poses.append(np.frombuffer(record.data, "<f8", offset=4))
        except Exception:                   # the chunk the kill cut short
            pass
    expected = reference.frames["control"][["plant.pose.x", "plant.pose.y", "plant.pose.phi"]]
    assert len(poses) >= rows
    np.testing.assert_array_equal(np.array(poses), expected.iloc[:len(poses)].to_numpy())


def pose_channel(rec) -> int:
    names = list(rec.meta["signals"])
    return names.index("plant.pose") + 1      # channels are numbered in the order written


def test_a_full_disk_is_a_clean_error_and_keeps_what_was_written(reference, tmp_path):
    limit = 300_000

    def small_disk():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / "rec.mcap"
    process = start(out, preexec_fn=small_disk)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 2
    assert "Traceback" not in stderr
    assert "File too large" in stderr and "what was written before reads back" in stderr
    assert "recording failed" in stdout                  # the summary's warnings
    assert out.stat().st_size <= limit
    rec = read(str(out))
    assert same_prefix(rec, reference) > 0


def test_a_stop_puts_the_gated_outputs_to_their_safe_values_on_the_devices():
    """Stopped while balancing (3.3 s): the duty cycles go to the start level's 0 and the
    plant (the simulated device) takes them after the last tick: it applies no voltage."""
    executor = Executor(build_file(SIM))
    voltage = executor.record("plant.voltage")
    executor.on_tick.append(lambda domain, t: t >= 3_300_000_000 and executor.stop("SIGINT"))
    result = executor.run(DURATION, "sim")
    assert result.stopped_by == "SIGINT" and result.simulated == pytest.approx(3.3)
    assert np.abs(voltage.values[-1]).max() > 0.01                # driving when it was stopped
    gates = result.graph.safety.gates
    assert np.all(gates["duty_a"].value == 0) and np.all(gates["duty_b"].value == 0)
    plant = result.blocks["plant"]
    plant.step(3_302_000_000)                 # its outputs: the voltages it was given last
    np.testing.assert_array_equal(plant.voltage.value, 0.0)


# ---- the stop itself, on small graphs (tests/safety/safety_blocks.py's blocks) ----------------
sys.path.insert(0, str(ROOT / "tests" / "safety"))
import safety_blocks  # noqa: E402,F401

LEVELS = """\
safety: 1
start: Run
fault: {event: Fault}
outputs:
  duty: {target: sat.u}
events:
  Fault: {}
levels:
  Run:
    number: 1
    outputs: {duty: leave}
    events: {Fault: Run}
"""

GRAPH = """\
blockflow: 1
domains: {control: {period: 10ms}}
safety: levels.yaml
blocks:
  sleeper: {type: safety_test_sleeper, params: {sleep: SLEEP, from_tick: FROM, ticks: 1}}
  source: {type: safety_test_signals, params: {values: {y: 0.7}}}
  sat: {type: saturation, params: {lower: -1.0, upper: 0.5}, inputs: {u: source.y}}
  device: {type: safety_test_sink, inputs: {u: sat.y}}
"""


def small_graph(tmp_path, sleep=0.0, period="10ms", from_tick=20):
    (tmp_path / "levels.yaml").write_text(LEVELS)
    (tmp_path / "graph.yaml").write_text(GRAPH.replace("SLEEP", str(sleep))
                                         .replace("FROM", str(from_tick))
                                         .replace("period: 10ms", f"period: {period}"))
    return build_file(str(tmp_path / "graph.yaml"))


def test_a_stop_after_the_last_tick_leaves_the_run_as_it_ended(tmp_path):
    # a signal while the recording closes: the run had run its time, but it was said
    # "stopped by SIGTERM" (exit 130) while its recording said it ran to its end
    graph = small_graph(tmp_path)
    executor = Executor(graph)
    graph.blocks["device"].close = lambda: executor.stop("SIGTERM")    # after the last tick
    result = executor.run(0.3)
    assert result.stopped_by is None and result.simulated == pytest.approx(0.3)
    assert "stopped" not in summary_text(result)
    assert graph.blocks["device"].given[-1][2] == 0.5            # no safe value either


@pytest.mark.parametrize("compile", [False, True])
def test_the_safe_value_reaches_a_device_behind_another_block(tmp_path, compile):
    # the gate drives sat, sat the device: both step once more after the last tick (before,
    # only sat did, and the device kept its 0.5)
    graph = small_graph(tmp_path)
    executor = Executor(graph, compile=compile)
    executor.on_tick.append(lambda domain, t: t >= 50_000_000 and executor.stop("SIGINT"))
    result = executor.run(1.0)
    assert result.stopped_by == "SIGINT"
    given = [u for _, _, u, _ in graph.blocks["device"].given]
    assert given[-2] == 0.5 and given[-1] == 0.0 and len(given) == 7


def test_a_stop_waits_for_a_domain_stuck_in_its_tick(tmp_path, monkeypatch, capsys):
    # tick 21 sleeps 1.5 s; the stop comes 0.3 s into it: the run waits for the tick to end
    # (said after JOIN_S), then the safe value; the device takes nothing after that
    from blockflow import run
    monkeypatch.setattr(run, "JOIN_S", 0.3)
    graph = small_graph(tmp_path, sleep=1.5)
    executor = Executor(graph)
    sleeper, device = graph.blocks["sleeper"], graph.blocks["device"]

    def stop_while_asleep():
        while sleeper.ticks < 21:
            time.sleep(0.01)
        time.sleep(0.3)
        executor.stop("SIGINT")
    threading.Thread(target=stop_while_asleep, daemon=True).start()
    result = executor.run(5.0, "wall")
    returned = time.monotonic_ns()
    assert result.stopped_by == "SIGINT"
    assert "domain 'control' still in its tick after 0.3 s: waiting for it" in capsys.readouterr().err
    assert sleeper.woke and sleeper.woke[0] < returned
    when, _, last, closed = device.given[-1]
    assert last == 0.0 and not closed and when > sleeper.woke[0]   # the safe value, last
    time.sleep(0.1)
    assert device.given[-1][2] == 0.0 and all(not c for _, _, _, c in device.given)


def test_a_second_stop_gives_up_waiting(tmp_path, capsys):
    # (also before JOIN_S, 5 s, has passed: one in that time was lost)
    graph = small_graph(tmp_path, sleep=3.0)
    executor = Executor(graph)
    sleeper = graph.blocks["sleeper"]

    def stop_twice():
        while sleeper.ticks < 21:
            time.sleep(0.01)
        executor.stop("SIGINT")
        time.sleep(0.5)
        executor.stop("SIGINT")
    threading.Thread(target=stop_twice, daemon=True).start()
    started = time.monotonic()
    result = executor.run(10.0, "wall")
    assert time.monotonic() - started < 2.5 and not sleeper.woke   # did not wait the 3 s
    assert result.stopped_by == "SIGINT"
    assert "gave up waiting for domain 'control'" in capsys.readouterr().err
    assert graph.blocks["device"].given[-1][2] == 0.0


def test_a_run_that_ends_while_a_domain_is_stuck_says_so_and_waits(tmp_path, monkeypatch,
                                                                   capsys):
    # 0.3 s, the first tick sleeps 1.5 s: past the end the run goes to `_join` (it waited
    # for the thread to end by itself, silently). (The first: a later one is skipped as
    # missed when the thread starts late on a busy machine)
    from blockflow import run
    monkeypatch.setattr(run, "JOIN_S", 0.3)
    graph = small_graph(tmp_path, sleep=1.5, from_tick=0)
    sleeper = graph.blocks["sleeper"]
    result = Executor(graph).run(0.3, "wall")
    assert result.stopped_by is None and sleeper.woke and sleeper.woke[0] < time.monotonic_ns()
    assert "domain 'control' still in its tick after 0.3 s: waiting for it" in \
        capsys.readouterr().err
    # one stop while it waits past the end: the domains end at their next boundary (the
    # tick is still waited for); only a second one gives the wait up
    graph = small_graph(tmp_path, sleep=1.5, from_tick=0)
    sleeper, executor = graph.blocks["sleeper"], Executor(graph)
    threading.Timer(0.6, executor.stop, args=("SIGINT",)).start()
    result = executor.run(0.3, "wall")
    err = capsys.readouterr().err
    assert result.stopped_by == "SIGINT" and sleeper.woke and "gave up" not in err
    assert graph.blocks["device"].given[-1][2] == 0.0          # the safe value, last


def test_a_stuck_domain_is_said_beside_a_slow_one_and_no_late_tick_is_lost(tmp_path,
                                                                           monkeypatch, capsys):
    # a 10 s domain beside: the run waited for the end + its period, silently; and a domain
    # late at its last ticks lost one (neither ticked nor missed) when the run set the stop
    from blockflow import run
    monkeypatch.setattr(run, "JOIN_S", 0.3)
    (tmp_path / "levels.yaml").write_text(LEVELS + "domain: control\n")
    (tmp_path / "graph.yaml").write_text(
        GRAPH.replace("SLEEP", "1.5").replace("FROM", "0")
        .replace("domains: {control: {period: 10ms}}",
                                              "domains: {control: {period: 10ms, default: true},"
                                              " slow: {period: 10s}}")
        + "  slow_one: {type: constant, domain: slow, params: {value: 1.0}}\n")
    graph = build_file(str(tmp_path / "graph.yaml"))
    started = time.monotonic()
    Executor(graph).run(0.3, "wall")
    assert time.monotonic() - started < 5.0
    assert "domain 'control' still in its tick after 0.3 s" in capsys.readouterr().err
    graph = small_graph(tmp_path)
    executor = Executor(graph)
    late = []           # the first tick from 0.29 s on takes 0.1 s (once)
    executor.on_tick.append(lambda domain, t: t - executor.origin_ns >= 290_000_000
                            and not late and (late.append(t), time.sleep(0.1)))
    result = executor.run(0.3, "wall")
    stats = result.stats["control"]
    assert late and stats["ticks"] + stats["missed"] == 31


def test_a_domain_of_a_long_period_stops_at_once_and_ticks_no_more(tmp_path):
    # 10 s period, stopped at 0.2 s: its thread waited for its next deadline in a sleep the
    # stop did not end (5 s, then the run went on without it, and it ticked after the stop)
    graph = small_graph(tmp_path, period="10s")
    executor = Executor(graph)
    stop = threading.Timer(0.2, executor.stop, args=("SIGINT",))
    executor.on_tick.append(lambda domain, t: stop.ident or stop.start())   # from the 1st tick
    started = time.monotonic()
    result = executor.run(30.0, "wall")
    assert time.monotonic() - started < 1.0
    assert result.stats["control"]["ticks"] == 1
    time.sleep(0.2)
    assert [u for _, _, u, _ in graph.blocks["device"].given] == [0.5, 0.0]


def test_a_stop_before_the_blocks_start_opens_nothing_and_ticks_nothing(tmp_path):
    """A Ctrl-C while the domains compile (before the blocks start): no block is started (a
    first compile's Ctrl-C then waited ~10 s for the blocks' own kernels to compile at their
    start), none gets its safe outputs stepped (a device never opened), the run says it was
    stopped, with no tick."""
    from blockflow.block import Block, Output
    from blockflow.registry import register

    started = []

    @register("stop_test_device")
    class Device(Block):
        y = Output(())

        def start(self):
            started.append(self.name)

    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                     "  d: {type: stop_test_device}\n")
    executor = Executor(build_file(str(graph)))
    rec = tmp_path / "rec.mcap"
    rec.write_text("a recording of another run")
    executor.record("d.y")
    executor.record_to(str(rec))
    executor.stop("SIGINT")                     # as the signal handler does, before the run
    result = executor.run(1.0)
    assert started == [] and result.error is None and result.stopped_by == "SIGINT"
    assert result.stats["control"]["ticks"] == 0 and result.started
    recording = read(str(rec))                  # this run's, no tick in it (the other's was
    assert not recording.truncated             # kept, and the summary named it as this one's)
    assert len(recording.frames["control"]) == 0
