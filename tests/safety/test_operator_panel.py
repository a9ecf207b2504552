"""operator_panel's script: timed button presses and settings, operator commands to the
safety system (logged with the panel as origin), and its errors."""

from pathlib import Path

import pytest

from safety_rig import STUB, Rig
from blockflow.block import make
from blockflow.errors import ConfigError
from blockflow.run import simulate

MS = 1_000_000
BUTTONS = "  buttons: {type: operator_panel, params: {estop_ok: false}}\n"


def panel(script, **params):
    block, _ = make("operator_panel", {"script": script, **params}, dt=0.001)
    return block


def states(block, ticks):
    seen = []
    for k in range(ticks):
        block.step(k * MS)
        seen.append((block.estop_ok.value, block.approval.value, block.emergency_reset.value))
        assert block.estop_ok.timestamp == block.approval.timestamp == k * MS   # a source
    return seen


def test_press_holds_a_button_and_set_sets_them_in_the_first_tick_at_or_after_the_step():
    block = panel([{"at": "2ms", "press": "approval", "hold": "3ms"},
                   {"at": "0.5ms", "set": {"estop_ok": False, "emergency_reset": True}},
                   {"at": "4ms", "set": {"emergency_reset": False}}])
    # approval 1 from 2 ms until 2 + 3 = 5 ms; the 0.5 ms step acts in the tick at 1 ms
    assert states(block, 7) == [(1, 0, 0), (0, 0, 1), (0, 1, 1), (0, 1, 1), (0, 1, 0),
                                (0, 0, 0), (0, 0, 0)]
    block.reset()                                # the script starts again
    assert states(block, 2) == [(1, 0, 0), (0, 0, 1)]
    block.set("approval", 1)                     # a hand on the panel still works
    assert states(block, 1) == [(0, 1, 1)]


@pytest.mark.parametrize("step, message", [
    ({"at": "1s", "press": "approval", "command": "Do_Init"},
     "exactly one of press, set, command (got press, command)"),
    ({"at": "1s"}, "exactly one of press, set, command (got none)"),
    ({"at": "1s", "press": "aproval"}, "no button 'aproval'; buttons: estop_ok, approval"),
    ({"at": "1s", "set": {"estop": True}}, "no button 'estop'"),
    ({"at": "-1s", "command": "Do_Init"}, "greater than or equal to 0"),
])
def test_bad_steps_are_named(step, message):
    with pytest.raises(ValueError, match="script") as info:
        panel([step])
    assert message in str(info.value)


def graph_with(tmp_path, script: str) -> Path:
    text = STUB.read_text().replace("safety: ../levels/flat.yaml",
                                    f"safety: {STUB.parent.parent / 'levels' / 'flat.yaml'}")
    assert BUTTONS in text
    text = text.replace(BUTTONS, "  buttons:\n    type: operator_panel\n"
                                 f"    params:\n      estop_ok: false\n      script: {script}\n")
    path = tmp_path / "graph.yaml"
    path.write_text(text)
    return path


def test_scripted_commands_reach_the_safety_system_in_the_same_tick(tmp_path):
    # stub period 2.5 ms; at 50 ms the e-stop opens and the operator asks for
    # Do_Control_stop in the same tick: the failed check wins, the command is logged ignored
    rig = Rig(graph_with(tmp_path, "[{at: 5ms, command: Do_Init}, "
                                   "{at: 20ms, set: {estop_ok: true}}, "
                                   "{at: 50ms, set: {estop_ok: false}}, "
                                   "{at: 50ms, command: Do_Control_stop}]"))
    rig.tick(25)
    log = [(round(c.t * 1e3, 3), c.target.split()[0], c.event, c.origin) for c in rig.safety.log]
    assert log == [(5.0, "Initializing", "Do_Init", "buttons script"),
                   (15.0, "Initialized", "Init_done", "timeout"),
                   (20.0, "Power_on", "Estop_released", "input estop_ok"),
                   (50.0, "LowEmergency", "Do_LowEmergency", "input estop_ok"),
                   (52.5, "ControlStopping", "Do_Control_stop", "timeout")]   # on by itself
    [ignored] = rig.safety.ignored
    assert (ignored.event, ignored.origin) == ("Do_Control_stop", "buttons script")
    assert "Do_LowEmergency (input estop_ok) came first" in ignored.reason
    replies = rig.blocks["buttons"].replies
    assert [(t, c) for t, c, _ in replies] == [(0.005, "Do_Init"), (0.05, "Do_Control_stop")]
    assert replies[0][2].startswith("Do_Init queued: Do_Init (Off -> Initializing)")


def test_a_command_that_is_no_operator_event_is_a_config_error_at_the_panel(tmp_path):
    path = graph_with(tmp_path, "[{at: 5ms, command: Init_done}]")
    with pytest.raises(ConfigError) as info:
        Rig(path)
    text = str(info.value)
    assert text.startswith(f"{path}:")
    assert "script command 'Init_done' is not an operator event" in text
    assert "operator events: Approval, Do_Control_stop, Do_Init" in text


def test_a_command_without_a_safety_system_fails_the_run(tmp_path):
    path = tmp_path / "graph.yaml"
    path.write_text("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
                    "  buttons: {type: operator_panel, params: {script: [{at: 2ms, command: Do_Init}]}}\n")
    with pytest.raises(ConfigError) as error:     # found by validate (blockflow/needs.py)
        simulate(str(path), duration=0.005)
    assert str(error.value) == (f"{path}:4:3: block 'buttons' (operator_panel): needs a safety "
                                f"system (its script types operator commands); the graph has "
                                f"no 'safety:' levels file")
