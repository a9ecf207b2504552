"""Bad levels files, and levels that do not fit the graph: each error with file:line:col."""

import textwrap

import pytest

import safety_blocks  # noqa: F401
from blockflow.errors import ConfigError
from blockflow.graph import build_file
from blockflow.safety import load_levels

LEVELS = """\
safety: 1
start: A
fault: {event: Fault}
inputs:
  ok: {source: src.ok}
outputs:
  duty: {target: motor.duty}
  led: {target: motor.led}
events:
  Fault: {}
  Go: {operator: true}
levels:
  A:
    number: 1
    inputs: {ok: {check: true, event: Fault}}
    outputs: {duty: leave, led: 1}
    events: {Fault: B}
  B:
    number: 2
    inputs: {ok: ignore}
    outputs: {duty: 0, led: 0}
    events: {Go: A}
    entry: [sw.select: 1]
domain: control
"""

GRAPH = """\
blockflow: 1
domains: {control: {period: 1ms}, slow: {period: 10ms}}
safety: levels.yaml
blocks:
  src:
    type: safety_test_signals
    domain: control
    params: {values: {ok: 1, vec: [0, 0, 0], duty: [0.1, 0.2]}}
  motor:
    type: safety_test_signals
    domain: control
    params: {inputs: {duty: 2, led: 0}}
    inputs: {duty: src.duty}
  sw: {type: switch, domain: control, inputs: {u0: src.duty, u1: src.duty}}
  far: {type: safety_test_signals, domain: slow, params: {values: {ok: 1}}}
"""


def write(tmp_path, levels=LEVELS, graph=GRAPH, replace=()):
    for old, new in replace:
        assert old in levels or old in graph, old
        levels, graph = levels.replace(old, new), graph.replace(old, new)
    (tmp_path / "levels.yaml").write_text(levels)
    (tmp_path / "graph.yaml").write_text(graph)
    return tmp_path


def errors_of_levels(tmp_path, *replace) -> str:
    path = write(tmp_path, replace=replace) / "levels.yaml"
    with pytest.raises(ConfigError) as info:
        load_levels(str(path))
    return str(info.value).replace(str(path), "levels.yaml")


def errors_of_graph(tmp_path, *replace) -> str:
    folder = write(tmp_path, replace=replace)
    with pytest.raises(ConfigError) as info:
        build_file(str(folder / "graph.yaml"))
    return str(info.value).replace(str(folder) + "/", "")


def test_the_valid_pair_builds(tmp_path):
    folder = write(tmp_path)
    graph = build_file(str(folder / "graph.yaml"))
    assert graph.safety.level_name == "A"
    order = [(getattr(c, "block", None) or getattr(c, "__self__", c)).name   # (a kernel's call)
             for c in graph.domains["control"].calls]
    assert order.index("src") < order.index("safety") < order.index("motor")
    assert graph.blocks["motor"].duty is graph.safety.gates["duty"]       # rebound input
    assert graph.safety.gates["duty"] in graph.blocks["motor"].input_signals
    assert graph.blocks["src"].duty not in graph.blocks["motor"].input_signals


@pytest.mark.parametrize("replace,expected", [
    (("    events: {Fault: B}", "    events: {Fault: C}"),
     "levels.yaml:17:21: level 'A': event 'Fault' leads to an unknown level 'C'; declared: A, B"),
    (("    events: {Go: A}", "    events: {Goo: A}"),
     "levels.yaml:22:14: level 'B': unknown event 'Goo' (did you mean 'Go'?); declared: Fault, Go"),
    (("    inputs: {ok: ignore}", "    inputs: {ok: ignore, okay: ignore}"),
     "levels.yaml:20:26: level 'B': unknown input 'okay' (did you mean 'ok'?); declared: ok"),
    (("    outputs: {duty: 0, led: 0}", "    outputs: {duty: 0}"),
     "levels.yaml:21:14: level 'B' does not state output 'led' (every level states every "
     "output: a value, leave or toggle)"),
    (("    inputs: {ok: ignore}\n", ""),
     "levels.yaml:19:5: level 'B' does not state input 'ok'"),
    (("{check: true, event: Fault}", "{check: true, event: Go}"),
     "levels.yaml:15:39: level 'A': input 'ok' raises 'Go', which this level does not accept"),
    (("{check: true, event: Fault}", "{check: yes please, event: Fault}"),
     "levels.yaml:15:18: level 'A': input 'ok': expected 'ignore' or {check: true|false, "
     "event: EVENT}, got {'check': 'yes please', 'event': 'Fault'}"),
    (("    outputs: {duty: 0, led: 0}", "    outputs: {duty: lave, led: 0}"),
     "levels.yaml:21:21: level 'B': output 'duty': expected a number, true/false, a list of "
     "numbers, 'leave' or 'toggle', got 'lave'"),
    (("    number: 2", "    number: 1"),
     "levels.yaml:19:13: level 'B': number 1 is already level 'A'"),
    (("    events: {Go: A}", "    events: {}"),
     "levels.yaml:11:3: event 'Go' leads nowhere: no level accepts it"),
    (("    events: {Fault: B}", "    events: {Fault: A}"),
     "levels.yaml:19:5: level 'B' cannot be reached from the start level 'A'"),
    (("    events: {Go: A}", "    events: {Go: A}\n    timeout: {after: 2s, event: Fault}"),
     "levels.yaml:23:33: level 'B': timeout raises 'Fault', which this level does not accept"),
    (("start: A", "start: Off"),
     "levels.yaml:2:8: start: unknown level 'Off'; declared: A, B"),
    (("fault: {event: Fault}", "fault: {event: Fault, overrun: 3}"),
     "levels.yaml:3:23: unknown key 'overrun' (did you mean 'overruns'?); allowed: event, overruns"),
    (("    entry: [sw.select: 1]", "    entry: [select]"),
     "levels.yaml:23:13: level 'B': entry action 'select' is not 'block.action'"),
])
def test_levels_file_errors(tmp_path, replace, expected):
    assert expected in errors_of_levels(tmp_path, replace)


def test_fault_event_must_be_accepted_where_outputs_are_live(tmp_path):
    text = errors_of_levels(tmp_path, ("{check: true, event: Fault}", "{check: true, event: Go}"),
                            ("    events: {Fault: B}", "    events: {Go: B}"),
                            ("    events: {Go: A}", "    events: {Fault: A}"))
    assert ("levels.yaml:14:5: level 'A' leaves, toggles or holds not at 0 'duty', 'led' but "
            "does not accept the fault event 'Fault'") in text


def test_a_level_holding_a_powered_output_not_at_0_must_accept_the_fault_event(tmp_path):
    # a fixed duty drives the motor as `leave` does: a fault there must be able to stop it
    no_fault_in_a = (("{check: true, event: Fault}", "{check: true, event: Go}"),
                     ("    events: {Fault: B}", "    events: {Go: B}"),
                     ("    events: {Go: A}", "    events: {Fault: A}"))
    text = errors_of_levels(tmp_path, ("{duty: leave, led: 1}", "{duty: 0.3, led: 0}"),
                            *no_fault_in_a)
    assert ("levels.yaml:14:5: level 'A' leaves, toggles or holds not at 0 'duty' but does not "
            "accept the fault event 'Fault'") in text
    # with `powered:` naming what drives the motors, a lamp held at 1 does not count
    path = write(tmp_path, replace=(("fault: {event: Fault}\n", "fault: {event: Fault}\n"
                                     "powered: {outputs: [duty], requires: {ok: true}}\n"),
                                    ("{duty: leave, led: 1}", "{duty: 0, led: 1}"),
                                    *no_fault_in_a)) / "levels.yaml"
    assert load_levels(str(path)).levels["A"].outputs["led"].value == 1


def test_the_level_a_failing_guard_leaves_for_requires_nothing(tmp_path):
    # A is left when `ok` fails; were B guarded by another input failing at the same time,
    # the e-stop would find no way out and A would stay, powered
    guarded_b = ("    inputs: {ok: ignore}\n    outputs: {duty: 0, led: 0}",
                 "    requires: {ok2: true}\n    inputs: {ok: ignore, ok2: {check: true, event: Go}}\n"
                 "    outputs: {duty: 0, led: 0}")
    second_input = ("  ok: {source: src.ok}\n", "  ok: {source: src.ok}\n  ok2: {source: src.ok}\n")
    a_checks_ok2 = ("    inputs: {ok: {check: true, event: Fault}}",
                    "    requires: {ok: true}\n    inputs: {ok: {check: true, event: Fault}, ok2: ignore}")
    text = errors_of_levels(tmp_path, second_input, guarded_b, a_checks_ok2)
    assert ("level 'A': input 'ok' failing raises 'Fault', which leads to 'B' only if ok2: true: "
            "the level a failing guard leaves for must require nothing") in text


def test_the_level_a_fault_leads_to_requires_nothing(tmp_path):
    # a fault is raised once: were B guarded by `ok`, a fault while `ok` fails would be
    # ignored for good and A, which leaves the duty to the controller, would stay
    a_ignores_ok = ("    inputs: {ok: {check: true, event: Fault}}", "    inputs: {ok: ignore}")
    guarded_b = ("    inputs: {ok: ignore}\n    outputs: {duty: 0, led: 0}",
                 "    requires: {ok: true}\n    inputs: {ok: {check: true, event: Go}}\n"
                 "    outputs: {duty: 0, led: 0}")
    text = errors_of_levels(tmp_path, a_ignores_ok, guarded_b)
    assert ("levels.yaml:17:21: level 'A': the fault event 'Fault' leads to 'B' only if "
            "ok: true: a fault's level must require nothing") in text


def test_all_problems_at_once(tmp_path):
    text = errors_of_levels(tmp_path, ("    events: {Go: A}", "    events: {Goo: A}"),
                            ("    outputs: {duty: 0, led: 0}", "    outputs: {duty: 0}"))
    assert "unknown event 'Goo'" in text and "does not state output 'led'" in text


@pytest.mark.parametrize("replace,expected", [
    (("ok: {source: src.ok}", "ok: {source: scr.ok}"),
     "levels.yaml:5:16: input 'ok': no block 'scr' (did you mean 'src'?)"),
    (("ok: {source: src.ok}", "ok: {source: src.okay}"),
     "levels.yaml:5:16: input 'ok': block 'src' (safety_test_signals) has no output 'okay' "
     "(did you mean 'ok'?)"),
    (("ok: {source: src.ok}", "ok: {source: src.vec}"),
     "levels.yaml:5:16: input 'ok': 'src.vec' has shape (3,); a safety input is a scalar: pick "
     "one element, e.g. 'src.vec[0]'"),
    (("ok: {source: src.ok}", "ok: {source: 'src.vec[3]'}"),
     "levels.yaml:5:16: input 'ok': index [3] does not fit 'src.vec' of shape (3,)"),
    (("ok: {source: src.ok}", "ok: {source: far.ok}"),
     "levels.yaml:5:16: input 'ok': block 'far' runs in domain 'slow', the safety system in "
     "'control'; pass the value through a transition"),
    (("ok: {source: src.ok}", "ok: {source: src}"),
     "levels.yaml:5:16: input 'ok': 'src' is not a 'block.port' or 'block.port[i]' reference"),
    (("duty: {target: motor.duty}", "duty: {target: motor.dooty}"),
     "levels.yaml:7:18: output 'duty': block 'motor' (safety_test_signals) has no input "
     "'dooty' (did you mean 'duty'?); inputs: duty, led"),
    (("    outputs: {duty: leave, led: 1}", "    outputs: {duty: leave, led: leave}"),
     "levels.yaml:16:33: level 'A': output 'led': input 'motor.led' is not connected in the "
     "graph, so there is nothing to leave it to"),
    (("    outputs: {duty: leave, led: 1}", "    outputs: {duty: toggle, led: 1}"),
     "levels.yaml:16:21: level 'A': output 'duty': toggle needs a scalar, the target has shape (2,)"),
    (("    outputs: {duty: 0, led: 0}", "    outputs: {duty: [0, 0, 0], led: 0}"),
     "levels.yaml:21:21: level 'B': output 'duty': value of shape (3,) does not fit the "
     "target's shape (2,)"),
    (("    entry: [sw.select: 1]", "    entry: [sw.selct: 1]"),
     "levels.yaml:23:13: level 'B': entry action 'sw.selct': block 'sw' (switch) has no "
     "action 'selct' (did you mean 'select'?)"),
    (("    entry: [sw.select: 1]", "    entry: [sw.select: [1, 2]]"),
     "levels.yaml:23:13: level 'B': entry action 'sw.select': too many positional arguments; "
     "it takes (index)"),
    (("    entry: [sw.select: 1]", "    entry: [swx.reset]"),
     "levels.yaml:23:13: level 'B': entry action 'swx.reset': no block 'swx' (did you mean 'sw'?)"),
    (("domains: {control: {period: 1ms}, slow: {period: 10ms}}", "domains: {a: {period: 1ms}, b: {period: 2ms}}"),
     "levels.yaml:13:3: the graph has several time domains (a, b); give the safety system's "
     "with 'domain:'"),
    (("  sw: {type: switch,", "  safety: {type: switch,"),
     "graph.yaml:14:3: block name 'safety' is reserved for the safety system"),
])
def test_levels_that_do_not_fit_the_graph(tmp_path, replace, expected):
    if "domains: {a:" in replace[1]:
        text = errors_of_graph(tmp_path, replace, ("]\ndomain: control\n", "]\n"),
                               ("domain: control", "domain: a"), ("domain: slow", "domain: b"))
    elif "safety: {type" in replace[1]:
        text = errors_of_graph(tmp_path, replace, ("sw.select: 1", "safety.select: 1"))
    else:
        text = errors_of_graph(tmp_path, replace)
    assert expected in text


def test_a_loop_through_the_safety_system_is_an_error(tmp_path):
    """motor (feedthrough, its input gated) feeds what the safety system checks."""
    graph = GRAPH + (
        "  gauge: {type: gain, domain: control, params: {k: 1.0}, inputs: {u: src.ok}}\n"
        "  chain: {type: sum, domain: control, inputs: {u0: gauge.y, u1: src.ok}}\n")
    graph = graph.replace("  motor:\n    type: safety_test_signals", "  motor:\n    type: gain")
    graph = graph.replace("    params: {inputs: {duty: 2, led: 0}}\n    inputs: {duty: src.duty}",
                          "    params: {k: 2.0}\n    inputs: {u: src.ok}")
    levels = LEVELS.replace("ok: {source: src.ok}", "ok: {source: chain.y}")
    levels = levels.replace("duty: {target: motor.duty}", "duty: {target: gauge.u}")
    levels = levels.replace("led: {target: motor.led}", "led: {}")
    folder = write(tmp_path, levels, graph)
    with pytest.raises(ConfigError) as info:
        build_file(str(folder / "graph.yaml"))
    assert ("levels.yaml:7:18: output 'duty': algebraic loop through the safety system: it "
            "drives 'gauge', and gauge -> chain feeds its input 'ok'") in str(info.value)


def test_validate_reports_safety_problems(tmp_path, capsys):
    from blockflow.cli import main
    folder = write(tmp_path, replace=[("ok: {source: src.ok}", "ok: {source: scr.ok}")])
    assert main(["validate", str(folder / "graph.yaml")]) == 1
    assert "levels.yaml:5:16: input 'ok': no block 'scr'" in capsys.readouterr().err


def test_subsystem_outputs_can_be_named_as_in_the_graph(tmp_path):
    (tmp_path / "inner.yaml").write_text(textwrap.dedent("""\
        blockflow: 1
        outputs: {present: sensor.ok}
        blocks:
          sensor: {type: safety_test_signals, params: {values: {ok: 1}}}
        """))
    graph = GRAPH + "  pendulum: {type: subsystem, file: inner.yaml, domain: control}\n"
    levels = LEVELS.replace("ok: {source: src.ok}", "ok: {source: pendulum.present}")
    folder = write(tmp_path, levels, graph)
    built = build_file(str(folder / "graph.yaml"))
    assert built.safety.plan.inputs["ok"].block == "pendulum.sensor"
    levels = LEVELS.replace("ok: {source: src.ok}", "ok: {source: pendulum.sensor.ok}")
    folder = write(tmp_path, levels, graph)
    assert build_file(str(folder / "graph.yaml")).safety.plan.inputs["ok"].port == "ok"


INNER = """\
blockflow: 1
outputs: {present: sensor.ok}
blocks:
  sensor: {type: safety_test_signals, params: {values: {ok: 1}}}
"""


@pytest.mark.parametrize("source,expected", [
    ("pendulum.presnt", "levels.yaml:5:16: input 'ok': subsystem 'pendulum' has no output "
                        "'presnt' (did you mean 'present'?); it exposes: present"),
    ("pendulum.sensr.ok", "levels.yaml:5:16: input 'ok': no block 'pendulum.sensr' (did you "
                          "mean 'pendulum.sensor'?)"),
])
def test_bad_references_into_subsystems(tmp_path, source, expected):
    (tmp_path / "inner.yaml").write_text(INNER)
    graph = GRAPH + "  pendulum: {type: subsystem, file: inner.yaml, domain: control}\n"
    write(tmp_path, LEVELS.replace("ok: {source: src.ok}", f"ok: {{source: {source}}}"), graph)
    with pytest.raises(ConfigError) as info:
        build_file(str(tmp_path / "graph.yaml"))
    assert expected in str(info.value).replace(str(tmp_path) + "/", "")


def test_the_loader_resolves_the_safety_inputs(tmp_path):
    """Like every other reference: once, by the loader, each problem kept with its file:line
    for the builder to report (a graph built without its safety system does not report them)."""
    from blockflow.graph import build
    from blockflow.load import load
    (tmp_path / "inner.yaml").write_text(INNER)
    graph = GRAPH + "  pendulum: {type: subsystem, file: inner.yaml, domain: control}\n"
    write(tmp_path, LEVELS.replace("ok: {source: src.ok}", "ok: {source: pendulum.present}"), graph)
    loaded = load(str(tmp_path / "graph.yaml"))
    assert loaded.safety.path == loaded.safety_path == str(tmp_path / "levels.yaml")
    source = loaded.safety.inputs["ok"]
    assert (source.block, source.port) == ("pendulum.sensor", "ok") and not loaded.safety.problems
    write(tmp_path, LEVELS.replace("ok: {source: src.ok}", "ok: {source: pendulum.presnt}"), graph)
    loaded = load(str(tmp_path / "graph.yaml"))
    assert loaded.safety.inputs == {} and not loaded.problems
    assert [(p.mark.line, p.mark.col) for p in loaded.safety.problems] == [(5, 16)]
    assert build(loaded, safety=False).safety is None


def test_levels_file_problems_come_with_the_graphs(tmp_path):
    text = errors_of_graph(tmp_path, ("start: A", "start: Off"), ("type: switch", "type: swich"))
    assert "graph.yaml:14:14: block 'sw': unknown block type 'swich'" in text
    assert "levels.yaml:2:8: start: unknown level 'Off'" in text


BINDINGS = """\
safety: 1
extends: levels.yaml
inputs:
  ok: {source: src2.ok}
outputs:
  led: {target: null}
"""


def test_a_bindings_file_extends_the_levels_with_other_blocks(tmp_path):
    folder = write(tmp_path, graph=GRAPH.replace("safety: levels.yaml", "safety: sim.yaml")
                   + "  src2: {type: safety_test_signals, domain: control, params: {values: {ok: 0}}}\n")
    (folder / "sim.yaml").write_text(BINDINGS)
    graph = build_file(str(folder / "graph.yaml"))
    assert graph.safety.plan.inputs["ok"].block == "src2"
    assert graph.safety.plan.outputs["led"].target is None
    assert graph.safety.plan.outputs["duty"].target == ("motor", "duty")
    levels = load_levels(str(folder / "sim.yaml"))
    assert levels.extends == str(folder / "levels.yaml") and list(levels.levels) == ["A", "B"]


@pytest.mark.parametrize("bindings,expected", [
    (BINDINGS.replace("  ok: {source: src2.ok}", "  okay: {source: src2.ok}"),
     "sim.yaml:4:3: unknown input 'okay' (did you mean 'ok'?); declared: ok (in "),
    (BINDINGS.replace("  led: {target: null}", "  lamp: {target: null}"),
     "sim.yaml:6:3: unknown output 'lamp'"),
    (BINDINGS.replace("levels.yaml", "nowhere.yaml"), "sim.yaml:2:10: extends: file not found: "),
    (BINDINGS.replace("levels.yaml", "sim.yaml"), "sim.yaml:2:10: extends: the files extend each other"),
    (BINDINGS.replace("inputs:", "start: B\ninputs:"), "sim.yaml:3:1: unknown key 'start'"),
])
def test_bindings_file_errors(tmp_path, bindings, expected):
    folder = write(tmp_path)
    (folder / "sim.yaml").write_text(bindings)
    with pytest.raises(ConfigError) as info:
        load_levels(str(folder / "sim.yaml"))
    assert expected in str(info.value).replace(str(folder) + "/", "")


def test_graph_errors_point_into_the_bindings_file(tmp_path):
    folder = write(tmp_path, graph=GRAPH.replace("safety: levels.yaml", "safety: sim.yaml"))
    (folder / "sim.yaml").write_text(BINDINGS)
    with pytest.raises(ConfigError) as info:
        build_file(str(folder / "graph.yaml"))
    assert "sim.yaml:4:16: input 'ok': no block 'src2' (did you mean 'src'?)" in \
        str(info.value).replace(str(folder) + "/", "")


def test_entry_actions_name_blocks_through_aliases(tmp_path):
    levels = LEVELS.replace("    entry: [sw.select: 1]", "    entry: [switcher.select: 1]")
    levels = levels.replace("events:\n", "blocks: {switcher: sw}\nevents:\n", 1)
    folder = write(tmp_path, levels)
    graph = build_file(str(folder / "graph.yaml"))
    safety, calls = graph.safety, graph.domains["control"].calls
    safety.fault("test")
    for call in calls:
        call(0)
    assert safety.level_name == "B" and graph.blocks["sw"].current == 1
    (folder / "levels.yaml").write_text(levels.replace("{switcher: sw}", "{switcher: sww}"))
    with pytest.raises(ConfigError) as info:
        build_file(str(folder / "graph.yaml"))
    assert ("levels.yaml:9:20: blocks: 'switcher' (for level 'B': entry action "
            "'switcher.select'): no block 'sww' (did you mean 'sw'?)") in \
        str(info.value).replace(str(folder) + "/", "")
    (folder / "levels.yaml").write_text(levels)
    (folder / "sim.yaml").write_text("safety: 1\nextends: levels.yaml\nblocks: {switch: sw}\n")
    with pytest.raises(ConfigError) as info:
        load_levels(str(folder / "sim.yaml"))
    assert "sim.yaml:3:10: unknown block name 'switch' (did you mean 'switcher'?)" in \
        str(info.value).replace(str(folder) + "/", "")


@pytest.mark.parametrize("replace,expected", [
    (("fault: {event: Fault}\n", "fault: {event: Fault}\n"
                                 "powered: {outputs: [duty], requires: {ok: true}}\n"),
     "levels.yaml:15:5: level 'A' is powered (duty not held at 0) but can be entered without "
     "its guard: add 'requires: {ok: true}'"),
    (("    number: 1\n", "    number: 1\n    requires: {ok: false}\n"),
     "levels.yaml:15:20: level 'A' requires ok: false but does not check it"),
    (("fault: {event: Fault}", "fault: {event: Fault, events: {stal: Go}}"),
     "levels.yaml:3:32: fault: events: unknown cause 'stal' (did you mean 'stall'?)"),
    (("fault: {event: Fault}", "fault: {event: Fault, events: {stall: Gone}}"),
     "levels.yaml:3:39: fault: events: stall: unknown event 'Gone'"),
    (("    events: {Go: A}", "    events: {Go: {to: A, requires: {okk: true}}}"),
     "levels.yaml:22:37: level 'B': event 'Go': requires: unknown input 'okk' (did you mean 'ok'?)"),
    (("  ok: {source: src.ok}", "  ok: {source: src.ok, below: [0, 1]}"),
     "levels.yaml:5:31: input 'ok': below: give positive limits"),
])
def test_guard_and_fault_errors(tmp_path, replace, expected):
    assert expected in errors_of_levels(tmp_path, replace)


def test_a_powered_level_with_its_guard_is_valid_and_its_guard_refuses_entry(tmp_path):
    folder = write(tmp_path, replace=[
        ("fault: {event: Fault}\n", "fault: {event: Fault}\n"
                                    "powered: {outputs: [duty], requires: {ok: true}}\n"),
        ("    number: 1\n", "    number: 1\n    requires: {ok: true}\n")])
    graph = build_file(str(folder / "graph.yaml"))
    safety, calls = graph.safety, graph.domains["control"].calls
    graph.blocks["src"].set("ok", 0.0)
    for k in range(3):                      # A's guard fails: Fault to B; Go refused there
        for call in calls:
            call(k * 1_000_000)
        safety.raise_event("Go")
    assert safety.level_name == "B"
    assert [c.event for c in safety.log] == ["Fault"] and safety.log[0].origin == "input ok"
    assert safety.ignored[-1].reason == "A requires ok: true"
    graph.blocks["src"].set("ok", 1.0)
    for call in calls:
        call(3_000_000)
    assert safety.level_name == "A"
