"""The executor: exact multi-rate ticks on the simulated clock, the wall clock, failures."""

import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from blockflow.cli import main
from blockflow.graph import build_file
from blockflow.run import Executor, simulate

GRAPHS = Path(__file__).parent / "graphs"
MULTIRATE = str(GRAPHS / "multirate.yaml")


def test_multirate_ticks_at_exact_simulated_times():
    result = simulate(MULTIRATE, 1.0, record=["clock_ms.y", "scan_age.y", "counter.y"])
    t_laser, laser = result.signal("clock_ms.y")
    t_ctrl, seen = result.signal("scan_age.y")
    assert result.stats["control"]["ticks"] == 1001          # t = 0, 1 ms, ..., 1000 ms
    assert result.stats["laser"]["ticks"] == 6               # t = 0, 170, ..., 850 ms
    np.testing.assert_array_equal(result.recorders["clock_ms.y"].times[:6],
                                  np.arange(6) * 170_000_000)
    np.testing.assert_array_equal(result.recorders["scan_age.y"].times[:1001],
                                  np.arange(1001) * 1_000_000)
    # the profile is t in ms: the laser domain sees exactly its tick times
    np.testing.assert_allclose(laser[:, ()] if laser.ndim > 1 else laser, t_laser * 1000)
    # control sees the newest laser value published at or before its own tick
    # (at equal times the domain declared first, control, runs first)
    for k in (0, 1, 169, 170, 171, 339, 340, 1000):
        newest = max(i for i in range(6) if i * 170 < k) if k > 0 else 0
        assert seen[k] == pytest.approx(newest * 170.0), k
    # and keeps the laser sample's timestamp, not its own tick time
    stamps = result.stamps("scan_age.y")
    assert stamps[171] == 170_000_000 and stamps[1000] == 850_000_000
    # integrator of 1: forward Euler, y_k = k dt
    _, counter = result.signal("counter.y")
    assert counter[500] == pytest.approx(0.5)


def test_simulation_is_reproducible():
    first = simulate(MULTIRATE, 0.5, record=["delayed.y"]).signal("delayed.y")[1]
    second = simulate(MULTIRATE, 0.5, record=["delayed.y"]).signal("delayed.y")[1]
    assert first.tobytes() == second.tobytes()


def test_cycle_through_unit_delay_runs_in_dependency_order():
    graph = build_file(MULTIRATE)
    order = [b.name for b in graph.domains["control"].order]
    # the delay's output is its state, so it runs before the sum that reads it
    assert order.index("scan_age") < order.index("feedback")
    assert order.index("delayed") < order.index("feedback")
    result = simulate(MULTIRATE, 0.4, record=["feedback.y"])
    _, fb = result.signal("feedback.y")
    # feedback_k = scan_k - feedback_{k-1}: an alternating sum of the transitioned values
    assert fb[171] == pytest.approx(170.0 - fb[170])


@pytest.mark.wall
def test_wall_clock_runs_multirate_graph_and_prints_statistics(capsys):
    # 0.5 s: 500 control ticks, the laser's at 0, 170 and 340 ms
    assert main(["run", MULTIRATE, "--clock", "wall", "--duration", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "on the wall clock" in out
    lines = {line.split()[0]: line.split() for line in out.splitlines() if line.split()}
    assert int(lines["control"][1]) > 100 and int(lines["laser"][1]) >= 2
    assert "jitter p50/p99/max" in out and "overruns" in out


@pytest.mark.wall
def test_a_wall_clock_run_has_the_ticks_of_a_simulated_one():
    # ticks at 0, period, ... up to the duration, as on the simulated clock: 0.5 s gives 501
    # control ticks and the laser's at 0, 170 and 340 ms (the run ended 20 ms early, the
    # first tick's delay, and a tick could run after the end)
    wall, sim = (Executor(build_file(MULTIRATE)).run(0.5, clock) for clock in ("wall", "sim"))
    for domain in ("control", "laser"):
        assert wall.stats[domain]["ticks"] + wall.stats[domain]["missed"] == \
            sim.stats[domain]["ticks"], domain
    assert sim.stats["control"]["ticks"] == 501 and sim.stats["laser"]["ticks"] == 3


def test_block_exception_stops_run_names_block_and_keeps_recording(tmp_path):
    sys.path.insert(0, str(Path(__file__).parent))
    import failing_block  # noqa: F401  (registers 'fail_after')
    graph = tmp_path / "fail.yaml"
    graph.write_text(textwrap.dedent("""
        blockflow: 1
        domains: {control: {period: 1ms}}
        blocks:
          one: {type: constant, params: {value: 1.0}}
          bomb: {type: fail_after, params: {ticks: 10}, inputs: {u: one.y}}
    """))
    result = simulate(str(graph), 1.0, record=["one.y"])
    assert result.failed_block == "bomb"
    assert isinstance(result.error, RuntimeError)
    assert result.stats["control"]["ticks"] == 10
    assert result.recorders["one.y"].count == 10
    out = tmp_path / "rec.npz"
    result.save(str(out))
    assert np.load(out)["one.y"].shape == (10,)


def test_run_cli_refuses_invalid_graph(capsys):
    bad = Path(__file__).parent / "bad" / "algebraic_loop.yaml"
    assert main(["run", str(bad), "--duration", "1"]) == 1
    err = capsys.readouterr().err
    assert "algebraic loop" in err and "not started" in err


def test_executor_stop_and_on_tick_listener():
    executor = Executor(build_file(MULTIRATE))
    seen = []

    def listener(domain, t):
        seen.append((domain.name, t))
        if len(seen) == 5:
            executor.stop()

    executor.on_tick.append(listener)
    executor.run(1.0)
    assert seen[:2] == [("control", 0), ("laser", 0)]
    assert len(seen) == 5


@pytest.mark.wall
def test_wall_clock_applies_priority_and_cpu_pinning_where_allowed(tmp_path, capfd):
    import os
    sys.path.insert(0, str(Path(__file__).parent))
    import failing_block  # noqa: F401  (registers 'thread_probe')
    graph_file = tmp_path / "rt.yaml"
    graph_file.write_text("blockflow: 1\ndomains: {control: {period: 1ms, priority: 10, cpu: 0}}\n"
                          "blocks:\n  probe: {type: thread_probe}\n")
    result = simulate(str(graph_file), 0.2, clock="wall")
    probe = result.blocks["probe"]
    warnings = capfd.readouterr().err
    if "no SCHED_FIFO" not in warnings:
        assert probe.policy == os.SCHED_FIFO
    if "cannot pin" not in warnings:
        assert probe.cpus == {0}
    assert result.stats["control"]["ticks"] > 10
    # the main thread's own scheduling is untouched
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


def test_block_that_cannot_start_ends_run_before_a_tick_and_others_are_closed(tmp_path, capsys):
    sys.path.insert(0, str(Path(__file__).parent))
    import failing_block  # noqa: F401  (registers 'no_device')
    graph = tmp_path / "dev.yaml"
    graph.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                     "  first: {type: no_device, params: {fail: false}}\n"
                     "  second: {type: no_device, params: {fail: true}}\n")
    assert main(["validate", str(graph)]) == 0          # validation never opens a device
    assert main(["run", str(graph), "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "  FileNotFoundError: /dev/nothing (block 'second')" in err
    assert "ran " not in capsys.readouterr().out
    result = simulate(str(graph), 1.0)
    assert result.stats["control"]["ticks"] == 0
    assert result.blocks["first"].closed and result.blocks["second"].closed


def test_a_handled_block_error_lets_the_rest_of_the_tick_run(tmp_path):
    """When a listener (the safety system) handles an exception, the blocks after the failing
    one still run in that tick: the recorder and the block after it keep going."""
    sys.path.insert(0, str(Path(__file__).parent))
    import failing_block  # noqa: F401
    graph_file = tmp_path / "g.yaml"
    graph_file.write_text(textwrap.dedent("""
        blockflow: 1
        domains: {control: {period: 1ms}}
        blocks:
          one: {type: constant, params: {value: 1.0}}
          bomb: {type: fail_after, params: {ticks: 3}, inputs: {u: one.y}}
          again: {type: fail_after, params: {ticks: 5}, inputs: {u: one.y}}
          after: {type: integrator, inputs: {u: one.y}}
    """))
    executor = Executor(build_file(str(graph_file)))
    failures = []
    executor.on_error.append(lambda domain, name, error: failures.append(name) or True)
    executor.record("after.y")
    result = executor.run(0.009)                     # 10 ticks
    assert result.error is None
    # bomb fails from tick 4 on, again from tick 6 on; both are reported in every tick
    assert failures == ["bomb"] * 2 + ["bomb", "again"] * 5
    _, integral = result.signal("after.y")
    assert len(integral) == 10 and integral[-1] == pytest.approx(0.009)


STAMP_GRAPHS = [str(GRAPHS / "stamps.yaml"), MULTIRATE, str(GRAPHS / "nested.yaml"),
                str(Path(__file__).parents[1] / "graphs" / "sim.yaml")]


@pytest.mark.parametrize("path", STAMP_GRAPHS, ids=lambda p: Path(p).name)
def test_planned_stamps_equal_the_per_block_path(path):
    """The per-domain stamp plan (clock pass, calls per root set) gives every output, every
    tick, the stamp the readable path gives (each block stamped after its own step)."""
    def stamps(per_block):
        graph = build_file(path, stamps_per_block=per_block)
        executor = Executor(graph)
        for block in graph.blocks.values():
            for signal in block.output_signals:
                executor.record(signal.name)
        result = executor.run(0.3, "sim")
        assert result.error is None, result.error
        return {name: result.stamps(name) for name in result.recorders}

    planned, per_block = stamps(False), stamps(True)
    assert planned.keys() == per_block.keys()
    for name in planned:
        np.testing.assert_array_equal(planned[name], per_block[name], err_msg=name)


def test_a_source_chain_is_stamped_in_one_pass():
    graph = build_file(str(GRAPHS / "stamps.yaml"))
    first, *rest = graph.domains["control"].calls
    assert {s.name for s in first.signals} == {"one.y", "scaled.y"}
    result = simulate(str(GRAPHS / "stamps.yaml"), 0.05, record=["mixed.y", "late_seen.y", "pick.y"])
    ms = 1_000_000
    assert list(result.stamps("mixed.y")[:3]) == [0, ms, 2 * ms]          # held state + clock: t
    assert list(result.stamps("late_seen.y")[:3]) == [0, 0, ms]           # held state, with the transition
    assert result.stamps("late_seen.y")[10] == 9 * ms                      # newer than the slow domain's 7 ms


def test_the_newest_stamps_run_in_the_tick_as_their_loop_does():
    """The stamping calls of the 'newest' policy run inside the tick as straight-line
    statements (`NewestStamps.body`, spliced in by `straight_line`): for any timestamps of
    their roots, ties and negatives too, the outputs get the stamps the loop gives them."""
    import random

    from blockflow.tickcode import straight_line
    from blockflow.stamps import NewestStamps

    graph = build_file(str(Path(__file__).parents[1] / "graphs" / "sim.yaml"))
    stampers = [c for d in graph.domains.values() for c in d.calls if isinstance(c, NewestStamps)]
    assert len(stampers) >= 4
    rng = random.Random(7)
    for stamper in stampers:
        roots = {id(r): r for roots, _, _ in stamper.plan for r in roots}.values()
        outputs = [s for _, _, outs in stamper.plan for s in outs]
        tick = straight_line([stamper])
        assert "max" in tick.__code__.co_names           # run in place, not called
        for _ in range(200):
            t = rng.choice([0, 5, 10**9])
            for root in roots:
                root.timestamp = rng.choice([-3, 0, 5, t, t + 1, 10**9])
            stamper(t)
            by_loop = [s.timestamp for s in outputs]
            for s in outputs:
                s.timestamp = -99
            tick(t)
            assert [s.timestamp for s in outputs] == by_loop


def test_a_block_error_is_said_at_the_tick_that_raised_it(tmp_path, capsys):
    # u reaches 0 at 0.7 s (0.5 - (t - 0.2 s)): 1 / u raises in that tick, not the one before;
    # raised in the first tick it is a tick's error too, not a failed start
    from blockflow.cli import main
    path = tmp_path / "g.yaml"
    for ramp, at in (("{slope: -1.0, initial: 0.5, start: 0.2s}", "0.7"), ("{slope: -1.0}", "0")):
        path.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                        f"  r: {{type: ramp, params: {ramp}}}\n"
                        "  d: {type: expression, params: {formula: 1 / u}, inputs: {u: r.y}}\n")
        assert main(["run", str(path), "--duration", "1"]) == 2
        out, err = capsys.readouterr()
        assert f"ended by an error of block 'd' at {float(at):.3f} s" in out, out   # stdout too
        assert f"error: block 'd' raised ZeroDivisionError: float division by zero (at {at} s)" \
            in err, err
