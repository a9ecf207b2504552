"""Tunable parameters (blockflow.tune): a change lands whole at a tick boundary of its
block's domain, is logged, and is refused — changing nothing — when it is invalid, not
tunable, or not allowed in the current safety level."""

from pathlib import Path

import numpy as np
import pytest

from blockflow.graph import build_file
from blockflow.run import Executor
from blockflow.tune import MAX_PATHS, Tuner, tunable_fields

REPO = Path(__file__).resolve().parents[1]
SIM = str(REPO / "graphs" / "sim.yaml")
LIGHT = str(REPO / "tests" / "graphs" / "tune" / "light.yaml")
TIP_F0 = "control.pendulum.control.tip.f0"
AT_NS = 4_000_000_000            # a second into balancing (graphs/sim.yaml: from 3 s)
DURATION = 4.25


def _sim_run(change=None):
    """graphs/sim.yaml to 4.25 s; `change(executor, block)` arranges the retune."""
    executor = Executor(build_file(SIM))
    recorders = [executor.record(r) for r in executor.graph.loaded.spec.record]
    if change is not None:
        change(executor, executor.graph.blocks["control.pendulum.control"])
    result = executor.run(DURATION)
    assert result.error is None, result.error
    return result, {r.signal.name: r.values for r in recorders}, recorders[0].times


def _through_the_api(executor, block):
    """executor.tune() called in the run, after the tick before 4 s: the next boundary."""
    def listener(domain, t):
        if domain.name == "control" and t == AT_NS - domain.period_ns:
            reply = executor.tune({TIP_F0: "1.2"})
            assert reply.ok and reply.pending
    executor.on_tick.append(listener)


def _switched_by_hand(executor, block):
    """The comparison: a scheduled switch of the block's params at the 4 s tick, before
    its steps, written here without the tuner (p replaced, retune called)."""
    new = block.p.model_copy(update={"tip": block.p.tip.model_copy(update={"f0": 1.2})})
    control = executor.graph.domains["control"]

    def switch(t):
        if t == AT_NS:
            block.p = new
            block.retune(("tip.f0",))
    control.calls.insert(0, switch)


@pytest.mark.slow
def test_a_retune_through_the_api_lands_exactly_at_the_tick_boundary():
    tuned, tuned_values, times = _sim_run(_through_the_api)
    switched, switched_values, _ = _sim_run(_switched_by_hand)
    plain, plain_values, _ = _sim_run()
    before = times < AT_NS
    assert tuned.tuning == [(AT_NS, "control.pendulum.control", "tip.f0", 0.91514, 1.2)]
    assert switched.tuning == []
    for name, values in tuned_values.items():
        assert np.array_equal(values, switched_values[name]), name      # bit for bit
        assert np.array_equal(values[before], plain_values[name][before]), name
    # and the change did something from that tick on
    tip = "control.pendulum.control.tip"
    assert not np.array_equal(tuned_values[tip][~before], plain_values[tip][~before])
    assert tuned.blocks["control.pendulum.control"].constants["kp_tip"] == \
        pytest.approx((2 * np.pi * 1.2) ** 2)


def test_a_scheduled_change_and_the_summary(capsys):
    from blockflow.cli import format_summary
    executor = Executor(build_file(LIGHT))
    reply = executor.tune({"pd.kp": 5.0, "limit.upper": "0.5"}, at=0.5)
    assert reply.pending
    result = executor.run(1.0)
    assert not reply.pending and reply.ok
    assert result.tuning == [(500_000_000, "pd", "kp", 2.0, 5.0),
                             (500_000_000, "limit", "upper", 1.0, 0.5)]
    summary = format_summary(result)
    assert "tuned while running:" in summary
    assert "    0.5000 s  pd.kp: 2 -> 5" in summary
    assert (result.blocks["pd"].kp, result.blocks["limit"]._upper) == (5.0, 0.5)


def test_refusals_change_nothing():
    graph = build_file(LIGHT)
    executor = Executor(graph)
    tuner = executor.tuner
    before = {name: block.p for name, block in graph.blocks.items()}
    cases = {
        "pd.kp": ("nan", "pd.kp: Input should be a finite number"),
        "pd.derivative": ("measurement", "pd.derivative: not tunable (a structural param of "
                                         "pd; tunable: kp, kd, f0, D)"),
        "plant.initial": ("1.0", "plant.initial: block 'plant' (integrator) derives its state "
                                 "from its params when it is set up and has no retune hook: its "
                                 "params are fixed while it runs"),
        "pd.f0": ("1.0", "pd: give either kp and kd, or f0 and D, not both (to switch the "
                         "form, give the params of the other one null in the same command)"),
        "limit.upper": ("[1, 2]", "limit: param 'upper' has 2 elements but the signal is scalar"),
        "setpoint.value": ("[1, 2]", "setpoint: the change would change the block's ports"),
        "pd.kpp": ("1", "pd.kpp: block 'pd' has no param 'kpp' (did you mean 'kp'?)"),
        "pdd.kp": ("1", "pdd.kp: no block in 'pdd.kp' (did you mean 'pd.kp'?)"),
    }
    for path, (value, reason) in cases.items():
        reply = tuner.tune({path: value, "pd.kd": "0.3"})      # a good one beside: refused too
        assert reply.refused == [reason] and not reply.pending and not reply.applied, path
    executor.run(0.1)
    assert tuner.log == []
    assert {name: block.p for name, block in graph.blocks.items()} == before



def test_a_command_names_a_bounded_number_of_paths():
    """A socket line of thousands of paths kept the socket's thread (and the GIL) busy for
    seconds, in the did-you-mean of each unknown one: the control missed its ticks."""
    tuner = Executor(build_file(LIGHT)).tuner
    assert tuner.command("get " + "pd.kp " * MAX_PATHS) == "\n".join(["pd.kp = 2"] * MAX_PATHS)
    assert tuner.command("get " + "pdd.kp " * (MAX_PATHS + 1)) == \
        f"refused: get takes at most {MAX_PATHS} paths in one command"
    assert tuner.command("set " + " ".join(f"p{i}.kp=1" for i in range(MAX_PATHS + 1))) == \
        f"refused: set takes at most {MAX_PATHS} values in one command"
    assert tuner.command("set " + " ".join(["pd.kp=3"] * MAX_PATHS)).startswith("queued")

def test_a_level_that_forbids_tuning_refuses():
    graph = build_file(LIGHT)
    executor = Executor(graph)
    graph.safety.operator_command("Lock")
    executor.run(0.05)
    assert graph.safety.level.name == "Locked"
    reply = executor.tune({"pd.kp": 3.0})
    assert reply.refused == ["tuning is forbidden in safety level Locked (200)"]
    executor._stop.clear()
    executor.run(0.05)
    assert graph.blocks["pd"].p.kp == 2.0 and executor.tuner.log == []


def test_a_queued_change_is_refused_if_the_level_forbids_it_when_it_lands():
    graph = build_file(LIGHT)
    executor = Executor(graph)
    reply = executor.tune({"pd.kp": 3.0}, at=0.5)
    executor.on_tick.append(lambda d, t: t == 200_000_000 and graph.safety.operator_command("Lock"))
    executor.run(1.0)
    assert reply.refused == ["tuning became forbidden (level Locked (200)) before it landed"]
    assert graph.blocks["pd"].p.kp == 2.0 and executor.tuner.log == []


def test_two_queued_commands_for_one_block_both_hold():
    # the second was checked against the params before the first landed: it must not put
    # the first one's value back when it lands
    executor = Executor(build_file(LIGHT))
    first = executor.tune({"pd.kp": 5.0}, at=0.2)
    second = executor.tune({"pd.kd": 0.3}, at=0.5)
    result = executor.run(1.0)
    assert first.ok and second.ok
    p = executor.graph.blocks["pd"].p
    assert (p.kp, p.kd) == (5.0, 0.3)
    assert result.tuning == [(200_000_000, "pd", "kp", 2.0, 5.0),
                             (500_000_000, "pd", "kd", 0.1, 0.3)]


def test_a_command_over_two_domains_is_refused_where_the_level_forbids_it_and_says_so():
    # the level turns Locked (tuning: forbidden) in control's tick after the command landed
    # there, before slow's tick of the same time: slow refuses its part, the reply says both
    graph = build_file(str(REPO / "tests" / "graphs" / "tune" / "two_domains.yaml"))
    executor = Executor(graph)
    reply = executor.tune({"pd.kp": 5.0, "g.k": 3.0}, at=0.5)
    executor.on_tick.append(lambda d, t: d.name == "control" and t == 490_000_000
                            and graph.safety.operator_command("Lock"))
    result = executor.run(1.0)
    assert graph.safety.level.name == "Locked"
    assert (graph.blocks["pd"].p.kp, graph.blocks["g"].p.k) == (5.0, 1.0)
    assert result.tuning == [(500_000_000, "pd", "kp", 2.0, 5.0)]
    assert not reply.ok and str(reply) == (
        "partly applied: pd.kp: 2 -> 5 at 0.5000 s; refused: tuning became forbidden "
        "(level Locked (200)) before it landed in domain slow")


def test_a_retune_hook_that_raises_leaves_the_block_as_it_was_and_the_others_land():
    import failing_block  # noqa: F401  (the retune_fails block)
    executor = Executor(build_file(str(REPO / "tests" / "graphs" / "tune" / "retune_fails.yaml")))
    failing = executor.tune({"fails.k": 20.0}, at=0.5)
    other = executor.tune({"pd.kp": 7.0}, at=0.5)
    result = executor.run(1.0)
    assert result.error is None
    assert failing.refused == ["fails: its retune raised RuntimeError: k above 10"]
    assert not failing.pending and failing.done.is_set()
    block = executor.graph.blocks["fails"]
    assert (block.p.k, block.k) == (1.0, 1.0)
    assert other.ok and executor.graph.blocks["pd"].p.kp == 7.0
    assert result.tuning == [(500_000_000, "pd", "kp", 2.0, 7.0)]


def test_a_second_command_that_no_longer_fits_is_refused_where_it_lands(tmp_path):
    # each fits the params it was checked against; landed after the first, the second's
    # setup divides by zero: refused there, the run goes on
    import failing_block  # noqa: F401  (the setup_divides block)
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\ndomains: {control: {period: 10ms}}\nblocks:\n"
                    "  c: {type: constant, params: {value: 1.0}}\n"
                    "  r: {type: setup_divides, inputs: {u: c.y}}\n")
    executor = Executor(build_file(str(path)))
    first = executor.tune({"r.a": 1.0}, at=0.1)
    second = executor.tune({"r.k": 5.0}, at=0.2)
    result = executor.run(0.5)
    assert result.error is None and first.ok
    assert second.refused == ["r: ZeroDivisionError: float division by zero"]
    assert (executor.graph.blocks["r"].p.k, result.tuning) == (1.0, [(100_000_000, "r", "a",
                                                                      0.0, 1.0)])


def test_a_time_that_is_not_a_run_s_time_is_refused():
    executor = Executor(build_file(LIGHT))
    for at in (float("nan"), float("inf"), 1e300):
        reply = executor.tune({"pd.kp": 3.0}, at=at)
        assert reply.refused == [f"at {at}: not a time (seconds since the run's start, at "
                                 f"most a year)"]


def test_what_is_tunable_by_default():
    from blockflow import registry
    assert tunable_fields(registry.get("pd").Params) == ["kp", "kd", "f0", "D"]
    assert tunable_fields(registry.get("gain").Params) == ["k"]
    control = tunable_fields(registry.get("pendulum_control").Params)
    assert "tip.f0" in control and "derivative_tau" in control and "velocity_window" in control
    assert tunable_fields(registry.get("mux").Params) == []            # sizes: a shape


def test_one_tuner_per_graph():
    graph = build_file(LIGHT)
    first = Executor(graph).tuner
    calls = len(graph.domains["control"].calls)
    assert Executor(graph).tuner is first is Tuner.of(graph)
    assert len(graph.domains["control"].calls) == calls


def test_blocks_says_what_is_tunable(capsys):
    from blockflow.cli import main
    assert main(["blocks", "pd"]) == 0
    assert capsys.readouterr().out.rstrip().endswith(
        "tunable while running (blockflow tune): kp, kd, f0, D")
    assert main(["blocks", "integrator"]) == 0
    assert "tunable while running" not in capsys.readouterr().out


BALANCE = str(REPO / "graphs" / "balance.yaml")


def test_blocks_says_an_optional_param_left_out_is_not_tunable_as_tune_does(capsys):
    # `blocks pendulum_control` listed tip.kp, velocity_limit ... (default None) as tunable;
    # on graphs/balance.yaml, which leaves them out, tune refused each ("None -> 5 changes
    # what the block computes")
    from blockflow.cli import main
    assert main(["blocks", "pendulum_control"]) == 0
    *_, always, optional = capsys.readouterr().out.rstrip().splitlines()
    head, _, listed = always.partition(": ")
    assert head == "tunable while running (blockflow tune)"
    head, _, unless_none = optional.partition(": ")
    assert head == "tunable while running where they are not None (left out, they stay out)"
    assert unless_none.split(", ") == ["tip.kp", "tip.kd", "angle.kp", "angle.kd",
                                       "velocity_limit", "velocity_window"]
    name = "pendulum.control"
    executor = Executor(build_file(BALANCE, {f"{name}.velocity_window": "0.1"}))
    tuner = executor.tuner
    assert [p.removeprefix(f"{name}.") for p in tuner.paths(f"{name}.")
            if p.removeprefix(f"{name}.") in listed.split(", ")] == listed.split(", ")
    for param in listed.split(", "):            # each one takes a new value
        value = tuner.get(f"{name}.{param}")
        reply = tuner.tune({f"{name}.{param}": value * 1.01 if value else 0.001})
        assert reply.ok, (param, str(reply))
    for param in unless_none.split(", "):       # left out here: refused, as said
        if param != "velocity_window":
            assert tuner.get(f"{name}.{param}") is None
            reply = tuner.tune({f"{name}.{param}": 0.5})
            assert not reply.ok and "changes what the block computes" in str(reply), param
    assert tuner.tune({f"{name}.velocity_window": 0.2}).ok      # given a value: tunable


def test_the_recording_lists_the_changes(tmp_path):
    from blockflow.record import read
    executor = Executor(build_file(LIGHT))
    executor.record("pd.y")
    executor.record_to(str(tmp_path / "rec.mcap"))
    executor.tune({"pd.kp": 5.0, "limit.upper": "0.5"}, at=0.5)
    executor.run(1.0)
    tuning = read(str(tmp_path / "rec.mcap")).tuning
    assert tuning.to_dict("records") == [
        {"t": 0.5, "block": "pd", "param": "kp", "old": 2.0, "new": 5.0},
        {"t": 0.5, "block": "limit", "param": "upper", "old": 1.0, "new": 0.5}]


@pytest.mark.wall
def test_at_counts_from_the_runs_start_on_the_wall_clock():
    # (it was compared with the monotonic clock's t: a change at=0.3 landed at once, and the
    # reply said "at 85495.1234 s")
    executor = Executor(build_file(LIGHT))
    replies, ticks = [], []
    executor.on_tick.append(lambda domain, t: not replies and replies.append(
        executor.tune({"pd.kp": 5.0}, at=0.3)))
    executor.on_tick.append(lambda domain, t: ticks.append(t))
    result = executor.run(0.6, "wall")
    [reply] = replies
    [(t, block, param, old, new)] = result.tuning
    since_start = (t - result.origin_ns) * 1e-9
    # at the first tick from 0.3 s on (however late the machine made the ticks)
    assert t == min(tick for tick in ticks if tick - result.origin_ns >= 300_000_000)
    assert since_start >= 0.3 and (block, param, new) == ("pd", "kp", 5.0)
    assert str(reply) == f"pd.kp: 2 -> 5 at {since_start:.4f} s"
    assert executor.tuner.command("log") == f"{since_start:10.4f} s  pd.kp: 2 -> 5"


EXAMPLE = str(REPO / "graphs" / "example.yaml")     # a pd given by f0 and D (kp, kd: None)


def test_a_pd_given_by_f0_and_d_takes_kp_and_kd_as_blocks_says(capsys):
    # `blocks pd` says kp, kd, f0, D are tunable; on a pd given by f0, D, kp was refused
    # ("None -> 5 changes what the block computes") whatever the command
    from blockflow.cli import main
    assert main(["blocks", "pd"]) == 0
    assert capsys.readouterr().out.rstrip().endswith(
        "tunable while running (blockflow tune): kp, kd, f0, D")
    graph = build_file(EXAMPLE)
    executor = Executor(graph)
    tuner = executor.tuner
    assert [p for p in tuner.paths("controller.")] == [
        "controller.kp", "controller.kd", "controller.f0", "controller.D"]
    alone = tuner.tune({"controller.kp": "5"})          # both forms at once: the model says
    assert alone.refused == ["controller: give either kp and kd, or f0 and D, not both (to "
                             "switch the form, give the params of the other one null in the "
                             "same command)"]
    switched = tuner.tune({"controller.kp": "5", "controller.kd": "1", "controller.f0": "null",
                           "controller.D": "None"})
    assert switched.ok and switched.pending, switched
    result = executor.run(0.01)
    block = graph.blocks["controller"]
    assert (block.p.kp, block.p.kd, block.p.f0, block.p.D) == (5.0, 1.0, None, None)
    assert (block.kp, block.kd) == (5.0, 1.0)           # the retune's gains
    assert [c[2:] for c in result.tuning] == [("kp", None, 5.0), ("kd", None, 1.0),
                                              ("f0", 1.0, None), ("D", 0.7, None)]


def test_a_value_the_param_has_is_no_change():
    # `set controller.kp=None` (as `get` prints it) was refused: "None -> None changes what
    # the block computes"
    executor = Executor(build_file(EXAMPLE))
    tuner = executor.tuner
    assert tuner.command("get controller.kp") == "controller.kp = None"
    for value in ("None", "null"):
        reply = tuner.command(f"set controller.kp={value}")
        assert (reply, reply.error) == ("unchanged: controller.kp = None", False)
    reply = tuner.tune({"controller.f0": "1.0", "controller.D": "0.8"})
    assert reply.ok and reply.unchanged == ["controller.f0 = 1"]
    assert str(reply) == "queued (applied at the next tick of its domain); unchanged: " \
                         "controller.f0 = 1"
    result = executor.run(0.01)
    assert [c[2:] for c in result.tuning] == [("D", 0.7, 0.8)]        # f0: no change logged


@pytest.mark.slow
def test_an_optional_param_left_out_is_not_listed_and_stays_out():
    # the pendulum's tip.kp (an override of f0's gain, not a second form): None stays None
    tuner = Executor(build_file(SIM)).tuner
    tip = "control.pendulum.control.tip"
    assert tuner.command(f"list {tip}.").splitlines() == [
        f"{tip}.f0 = 0.91514", f"{tip}.D = 1", f"{tip}.kd_divisor = 1"]
    reply = tuner.tune({f"{tip}.kp": "3"})
    assert reply.refused == [f"{tip}.kp: None -> 3 changes what the block computes (set it "
                             f"in the file and restart)"]
    assert str(tuner.tune({f"{tip}.kp": "None"})) == f"unchanged: {tip}.kp = None"
