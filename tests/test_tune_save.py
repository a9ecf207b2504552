"""`tune save`: the tuned values written back where they were written, nothing else moved
(blockflow.tunefiles), or as a patch file of `--set` lines."""

import difflib
import queue
import shutil
from pathlib import Path

import pytest

from blockflow.graph import build_file
from blockflow.run import Executor
from blockflow.tunefiles import replace_scalars, save

REPO = Path(__file__).resolve().parents[1]
FILES = sorted([*(REPO / "graphs").rglob("*.yaml"), *(REPO / "safety").glob("*.yaml")])


@pytest.mark.parametrize("path", FILES, ids=[p.relative_to(REPO).as_posix() for p in FILES])
def test_a_round_trip_leaves_a_file_byte_identical(path):
    source = path.read_text()
    assert replace_scalars(source, {}) == source


def test_a_value_written_back_as_it_was_is_byte_identical():
    source = (REPO / "graphs" / "sim.yaml").read_text()
    same = {("params", "pendulum", "tip", "f0"): "0.91514", ("params", "rate"): "1ms",
            ("run", "duration"): "23s", ("params", "operator", 1, "at"): "0.3s"}
    assert replace_scalars(source, same) == source


def _copy(tmp_path) -> Path:
    shutil.copytree(REPO / "graphs", tmp_path / "graphs")
    shutil.copytree(REPO / "safety", tmp_path / "safety")
    return tmp_path / "graphs" / "sim.yaml"


def _changed_lines(before: str, after: str) -> list[str]:
    return [line for line in difflib.unified_diff(before.splitlines(), after.splitlines(),
                                                  lineterm="", n=0)
            if line[:1] in "+-" and not line.startswith(("---", "+++"))]


def test_save_rewrites_only_the_changed_values_of_a_copy_of_sim_yaml(tmp_path):
    sim = _copy(tmp_path)
    before = {p: p.read_text() for p in (tmp_path / "graphs").rglob("*.yaml")}
    graph = build_file(str(sim))
    executor = Executor(graph)
    executor.tune({"control.pendulum.control.tip.f0": "1.2",
                   "control.pendulum.control.derivative_tau": "2ms",
                   "control.pendulum.control.angle.D": 0.9}, at=0.0)
    executor.run(0.005)
    report = save(graph, executor.tuner)
    assert report == [f"{sim}:32:15: control.pendulum.control.tip.f0 = 1.2",
                      f"{sim}:34:21: control.pendulum.control.derivative_tau = 2ms",
                      f"{sim}:33:29: control.pendulum.control.angle.D = 0.9"]
    after = sim.read_text()
    assert _changed_lines(before[sim], after) == [
        "-    tip: {f0: 0.91514, D: 1.0, kd_divisor: 1}",
        "-    angle: {f0: 3.18310, D: 1.0, kd_divisor: 20}",
        "-    derivative_tau: 5ms",
        "+    tip: {f0: 1.2, D: 1.0, kd_divisor: 1}",
        "+    angle: {f0: 3.18310, D: 0.9, kd_divisor: 20}",
        "+    derivative_tau: 2ms"]
    for path, text in before.items():          # the subsystems' files: untouched
        if path != sim:
            assert path.read_text() == text, path
    control = build_file(str(sim)).blocks["control.pendulum.control"].p       # still valid
    assert (control.tip.f0, control.angle.D, control.derivative_tau) == (1.2, 0.9, 0.002)


def test_what_cannot_go_into_a_file_says_so_and_a_patch_takes_everything(tmp_path):
    path = tmp_path / "g.yaml"
    text = ("blockflow: 1\nparams: {K: 2.0, tau: 0.5}\ndomains: {control: {period: 10ms}}\n"
            "blocks:\n  c: {type: constant, params: {value: \"${K / tau}\"}}\n"
            "  g: {type: gain, params: {k: \"${K}\"}, inputs: {u: c.y}}\n"
            "  l: {type: saturation, params: {lower: -1, upper: 1}, inputs: {u: g.y}}\n"
            "  p: {type: pd, params: {kp: 1, kd: 0}, inputs: {ref: c.y, actual: l.y}}\n")
    path.write_text(text)
    graph = build_file(str(path), {"l.upper": "2"})
    executor = Executor(graph)
    executor.tune({"c.value": 5.0, "g.k": 3.0, "l.upper": 1.5, "p.kd": "0.25"}, at=0.0)
    executor.run(0.01)
    assert save(graph, executor.tuner) == [
        f"c.value: not saved: {path}:5:39 computes it (${{K / tau}}); save --patch",
        f"g.k: not saved: {path}:2:13 is read by other values too (saved, it would change "
        f"c.value 4.0 -> 6.0); save --patch",         # K: c.value's ${K / tau} reads it too
        "l.upper: not saved: given by --set l.upper=2 (save --patch)",
        f"{path}:8:37: p.kd = 0.25"]
    assert path.read_text() == text.replace("kd: 0}", "kd: 0.25}")
    patch = tmp_path / "tuned.txt"
    save(graph, executor.tuner, patch=str(patch))
    assert patch.read_text() == ("--set c.value=5.0\n--set g.k=3.0\n--set l.upper=1.5\n"
                                 "--set p.kd=0.25\n")
    sets = dict(line[len("--set "):].split("=", 1) for line in patch.read_text().splitlines())
    again = build_file(str(path), sets)
    assert (again.blocks["c"].p.value, again.blocks["l"].p.upper) == (5.0, 1.5)


def test_a_refused_command_leaves_nothing_for_save(tmp_path):
    """The text of a refused command is not what save writes: the value that landed is
    (it wrote 1.3, refused with nosuch.x, while get said 1.2)."""
    sim = _copy(tmp_path)
    graph = build_file(str(sim))
    executor = Executor(graph)
    f0 = "control.pendulum.control.tip.f0"
    assert executor.tune({f0: "1.2"}, at=0.0).ok
    refused = executor.tune({f0: "1.3", "nosuch.x": "2"}, at=0.0)
    assert not refused.ok and refused.refused[0].startswith("nosuch.x: no block")
    assert executor.tuner.command("set control.pendulum.control.tip.f0=1.4 "
                                  "control.pendulum.control.tip.D=-1").startswith("refused: ")
    executor.run(0.005)
    assert executor.tuner.get(f0) == 1.2
    assert save(graph, executor.tuner) == [f"{sim}:32:15: {f0} = 1.2"]
    assert "tip: {f0: 1.2, D: 1.0, kd_divisor: 1}" in sim.read_text()
    patch = tmp_path / "tuned.txt"
    save(graph, executor.tuner, patch=str(patch))
    assert patch.read_text() == f"--set {f0}=1.2\n"


def test_a_later_change_given_as_a_number_is_saved_as_that_number(tmp_path):
    sim = _copy(tmp_path)
    graph = build_file(str(sim))
    executor = Executor(graph)
    f0 = "control.pendulum.control.tip.f0"
    executor.tune({f0: "1.2"}, at=0.0)
    executor.tune({f0: 0.75}, at=0.002)         # as the watcher gives it: no text
    executor.run(0.005)
    assert save(graph, executor.tuner) == [f"{sim}:32:15: {f0} = 0.75"]


def test_save_names_the_line_it_wrote_in_a_file_edited_since_the_start(tmp_path):
    sim = _copy(tmp_path)
    graph = build_file(str(sim))
    executor = Executor(graph)
    executor.tune({"control.pendulum.control.tip.f0": "1.2"}, at=0.0)
    executor.run(0.005)
    lines = sim.read_text().splitlines(keepends=True)
    sim.write_text("".join(["# a comment\n", "# and another\n", *lines]))     # 2 lines down
    assert save(graph, executor.tuner) == [f"{sim}:34:15: control.pendulum.control.tip.f0 = 1.2"]
    assert sim.read_text().splitlines()[33] == "    tip: {f0: 1.2, D: 1.0, kd_divisor: 1}"


def test_a_file_no_longer_valid_yaml_is_said_and_nothing_is_saved(tmp_path):
    # two values in two files; the second file was broken since the start: neither is written
    sim = _copy(tmp_path)
    control = tmp_path / "graphs" / "control" / "control_system.yaml"
    graph = build_file(str(sim))
    executor = Executor(graph)
    executor.tune({"control.pendulum.control.tip.f0": "1.2", "control.steering_mid.k": "0.25"},
                  at=0.0)
    executor.run(0.005)
    broken = control.read_text() + "  broken: {type: [\n"
    control.write_text(broken)
    before = sim.read_text()
    from blockflow.tunefiles import saver
    reply = saver(graph, executor.tuner)([])
    assert reply.startswith(f"save: {control}:") and reply.endswith(
        "(the file is not valid YAML now): nothing saved")
    assert sim.read_text() == before and control.read_text() == broken


def _light(tmp_path) -> Path:
    shutil.copytree(REPO / "tests" / "graphs" / "tune", tmp_path / "tune")
    return tmp_path / "tune" / "light.yaml"


def test_a_definition_other_params_read_too_is_not_saved(tmp_path):
    # limit.upper is "${limit}", which limit.lower's "${-limit}" reads too: saving 0.5 into
    # `limit` would give lower -0.5, a value the run never had
    light = _light(tmp_path)
    before = light.read_text()
    graph = build_file(str(light))
    executor = Executor(graph)
    executor.tune({"limit.upper": 0.5, "pd.kp": 5.0}, at=0.0)
    executor.run(0.02)
    assert save(graph, executor.tuner) == [
        f"limit.upper: not saved: {light}:8:10 is read by other values too (saved, it would "
        f"change limit.lower -1.0 -> -0.5); save --patch",
        f"{light}:7:15: pd.kp = 5.0"]
    assert light.read_text() == before.replace("kp: 2.0", "kp: 5.0")
    again = build_file(str(light))
    assert (again.blocks["limit"].p.lower, again.blocks["limit"].p.upper) == (-1.0, 1.0)


def test_a_number_typed_as_a_word_is_saved_as_the_number(tmp_path):
    # `set pd.kp=true`: the model took it as 1.0; `true` in the file is no gain
    light = _light(tmp_path)
    graph = build_file(str(light))
    executor = Executor(graph)
    assert executor.tuner.tune({"pd.kp": "true"}).pending       # (2.0 at the start)
    executor.run(0.02)
    assert save(graph, executor.tuner) == [f"{light}:7:15: pd.kp = 1.0"]
    assert "gains: {kp: 1.0, kd: 0.1}" in light.read_text()
    assert build_file(str(light)).blocks["pd"].p.kp == 1.0


def test_save_in_a_graph_with_its_own_block_file(tmp_path):
    # imports: scale_blocks.py — the check loads the files where they are, the blocks' file
    # too (a copy elsewhere would import it again: "registered twice"). Its own type name:
    # tests/graphs/custom/my_blocks.py may be loaded in this process already
    (tmp_path / "scale_blocks.py").write_text(
        "from blockflow.block import Block, BlockParams, Input, Output\n"
        "from blockflow.registry import register\n\n\n"
        "@register('save_test_scale')\n"
        "class Scale(Block):\n"
        "    class Params(BlockParams):\n"
        "        a: float = 1.0\n\n"
        "    u = Input(())\n"
        "    y = Output(())\n\n"
        "    def step(self, t):\n"
        "        self.y.value = self.p.a * self.u.value\n")
    graph_file = tmp_path / "scale.yaml"
    graph_file.write_text("blockflow: 1\nimports: [scale_blocks.py]\n"
                          "domains: {control: {period: 1ms}}\nblocks:\n"
                          "  c: {type: constant, params: {value: 2}}\n"
                          "  f: {type: save_test_scale, params: {a: 3.0}, inputs: {u: c.y}}\n")
    graph = build_file(str(graph_file))
    executor = Executor(graph)
    executor.tune({"f.a": 4.0}, at=0.0)
    executor.run(0.002)
    assert save(graph, executor.tuner) == [f"{graph_file}:6:42: f.a = 4.0"]
    assert "params: {a: 4.0}" in graph_file.read_text()


def test_a_shared_definition_is_saved_when_the_run_has_what_it_gives_the_others(tmp_path):
    # limit.upper and limit.lower both tuned (0.5, -0.5): `limit: 0.5` gives the run's values
    light = _light(tmp_path)
    graph = build_file(str(light))
    executor = Executor(graph)
    executor.tune({"limit.upper": 0.5, "limit.lower": -0.5}, at=0.0)
    executor.run(0.02)
    assert save(graph, executor.tuner) == [
        f"{light}:8:10: limit.upper = 0.5",
        f"limit.lower: not saved: {light}:18:45 computes it (${{-limit}}); save --patch"]
    again = build_file(str(light)).blocks["limit"].p
    assert (again.lower, again.upper) == (-0.5, 0.5)


def test_values_harmless_alone_are_not_saved_when_together_they_change_another(tmp_path):
    # gm.k = ${min(a, b)}: a = 2 alone or b = 2 alone leaves min(a, b) = 1; both, 2
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\nparams: {a: 1.0, b: 1.0}\ndomains: {control: {period: 1ms}}\n"
                    "blocks:\n  c: {type: constant, params: {value: 2}}\n"
                    "  ga: {type: gain, params: {k: \"${a}\"}, inputs: {u: c.y}}\n"
                    "  gb: {type: gain, params: {k: \"${b}\"}, inputs: {u: c.y}}\n"
                    "  gm: {type: gain, params: {k: \"${min(a, b)}\"}, inputs: {u: c.y}}\n")
    before = path.read_text()
    graph = build_file(str(path))
    executor = Executor(graph)
    executor.tune({"ga.k": 2.0, "gb.k": 2.0}, at=0.0)
    executor.run(0.002)
    assert save(graph, executor.tuner) == [                # the first kept, then not both
        f"{path}:2:13: ga.k = 2.0",
        f"gb.k: not saved: {path}:2:21 is read by other values too (saved, it would change "
        f"gm.k 1.0 -> 2.0), saved with ga.k; save --patch"]
    assert path.read_text() == before.replace("a: 1.0", "a: 2.0")


def test_a_tuned_default_is_said_not_saved():
    # a param the file does not give (the block's default): said, not a KeyError
    graph = build_file(str(REPO / "graphs" / "sim.yaml"))
    executor = Executor(graph)
    executor.tune({"control.robot_control.pwm.duty_limit": 0.9}, at=0.0)
    executor.run(0.002)
    assert save(graph, executor.tuner) == [
        "control.robot_control.pwm.duty_limit: not saved: not written in a file (a default "
        "of the block); add it, or save --patch"]


def _tuned_and_saved(tmp_path, text: str, changes: dict):
    path = tmp_path / "g.yaml"
    path.write_text(text)
    graph = build_file(str(path))
    executor = Executor(graph)
    executor.tune(changes, at=0.0)
    executor.run(0.002)
    return path, save(graph, executor.tuner)


def test_one_scalar_reached_by_two_params_is_not_written_twice(tmp_path):
    # an alias: ga's and gb's k are one scalar; 2.0 and 3.25 cannot both go there (it wrote
    # "k: 2.05"); the same value for both goes there once
    text = ("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
            "  c: {type: constant, params: {value: 2}}\n"
            "  ga: {type: gain, params: &p {k: 1.0}, inputs: {u: c.y}}\n"
            "  gb: {type: gain, params: *p, inputs: {u: c.y}}\n")
    path, said = _tuned_and_saved(tmp_path, text, {"ga.k": 2.0, "gb.k": 3.25})
    assert said == [
        f"ga.k: not saved: {path}:5:35 is read by other values too (saved, it would change "
        f"gb.k 1.0 -> 2.0); save --patch",
        f"gb.k: not saved: {path}:5:35 is read by other values too (saved, it would change "
        f"ga.k 1.0 -> 3.25); save --patch"]
    assert path.read_text() == text
    path, said = _tuned_and_saved(tmp_path, text, {"ga.k": 2.25, "gb.k": 2.25})
    assert path.read_text() == text.replace("k: 1.0", "k: 2.25")


def test_a_definition_a_domain_period_reads_is_not_saved(tmp_path):
    text = ("blockflow: 1\nparams: {dt: 0.001}\ndomains: {control: {period: \"${dt}\"}}\n"
            "blocks:\n  c: {type: constant, params: {value: 2}}\n"
            "  g: {type: gain, params: {k: \"${dt}\"}, inputs: {u: c.y}}\n")
    path, said = _tuned_and_saved(tmp_path, text, {"g.k": 0.01})
    assert said == [f"g.k: not saved: {path}:2:14 is read by other values too (saved, it would "
                    f"change domains.control.period 0.001 -> 0.01); save --patch"]
    assert path.read_text() == text


def test_a_list_in_the_file_is_said_and_the_other_values_are_saved(tmp_path):
    text = ("blockflow: 1\ndomains: {control: {period: 1ms}}\nblocks:\n"
            "  c: {type: constant, params: {value: [1.0, 1.0]}}\n"
            "  v: {type: gain, params: {k: [1.0, 2.0]}, inputs: {u: c.y}}\n"
            "  g: {type: gain, params: {k: 1.0}, inputs: {u: c.y}}\n")
    path, said = _tuned_and_saved(tmp_path, text, {"v.k": [3.0, 4.0], "g.k": 7.0})
    assert said == [f"v.k: not saved: {path}:5:31 cannot take it (blocks.v.params.k is a list "
                    f"or a mapping in the file, not one value); save --patch",
                    f"{path}:6:31: g.k = 7.0"]
    assert path.read_text() == text.replace("k: 1.0}", "k: 7.0}")


def test_none_typed_as_get_prints_it_is_saved_as_null(tmp_path):
    # `set pd.kp=None` (a pd switched to f0, D): the patch said `pd.kp=None`, the string
    graph = build_file(str(_light(tmp_path)))
    executor = Executor(graph)
    assert executor.tuner.tune({"pd.kp": "None", "pd.kd": "None", "pd.f0": "1", "pd.D": "0.7"},
                               at=0.0).pending
    executor.run(0.02)
    patch = tmp_path / "tuned.txt"
    save(graph, executor.tuner, patch=str(patch))
    assert patch.read_text().splitlines() == ["--set pd.kp=null", "--set pd.kd=null",
                                              "--set pd.f0=1", "--set pd.D=0.7"]


def test_a_watched_edit_to_the_value_it_runs_with_is_said_unchanged(tmp_path):
    # tuned to 4, then the file edited to 4: "watch: applied unchanged: ..." read as applied
    from blockflow.tunefiles import Watcher
    light = _light(tmp_path)
    graph = build_file(str(light))
    executor = Executor(graph)
    said = queue.Queue()
    watcher = Watcher(graph, executor.tuner, write=said.put)
    try:
        assert said.get(timeout=60).startswith("watch: 2 files")
        assert executor.tune({"pd.kp": 4.0}, at=0.0).pending
        executor.run(0.02)
        light.write_text(light.read_text().replace("kp: 2.0", "kp: 4.0"))
        assert said.get(timeout=60) == "watch: unchanged: pd.kp = 4"
    finally:
        watcher.close()


def test_a_value_tuned_back_to_its_start_is_nothing_to_save(tmp_path):
    """A pd switched to f0, D and back: save said f0 and D 'not saved: not written in a file'
    (an error: tune save exited 1) and wrote kp back as it was, 2.0 as 2."""
    light = _light(tmp_path)
    text = light.read_text()
    graph = build_file(str(light))
    executor = Executor(graph)
    kp, kd = graph.blocks["pd"].p.kp, graph.blocks["pd"].p.kd
    assert executor.tuner.tune({"pd.kp": "null", "pd.kd": "null", "pd.f0": "3", "pd.D": "0.7"},
                               at=0.0).pending
    back = {"pd.kp": repr(kp), "pd.kd": repr(kd), "pd.f0": "null", "pd.D": "null"}
    asked = []
    executor.on_tick.append(lambda domain, t: t >= 5_000_000 and not asked
                            and asked.append(executor.tuner.tune(back)))
    executor.run(0.02)
    assert len(executor.tuner.log) == 8
    assert save(graph, executor.tuner) == ["nothing to save: every value tuned is what the "
                                           "files hold"]
    assert light.read_text() == text


def test_a_value_tuned_back_after_a_save_is_saved_again(tmp_path):
    """kp 2.0 → 5.0, saved (the file holds 5.0); back to 2.0: saved again (it was 'nothing to
    save', the value at the start, and the file kept 5.0 while the run had 2.0)."""
    light = _light(tmp_path)
    graph = build_file(str(light))
    executor = Executor(graph)
    assert executor.tuner.tune({"pd.kp": "5.0"}, at=0.0).pending
    asked = []

    def later(domain, t):
        if t >= 5_000_000 and not asked:
            asked.append(save(graph, executor.tuner))
            executor.tuner.tune({"pd.kp": "2.0"})

    executor.on_tick.append(later)
    executor.run(0.02)
    assert asked == [[f"{light}:7:15: pd.kp = 5.0"]]
    assert save(graph, executor.tuner) == [f"{light}:7:15: pd.kp = 2.0"]
    assert "gains: {kp: 2.0, kd: 0.1}" in light.read_text()


def test_a_patch_gives_what_the_files_and_the_run_disagree_on(tmp_path):
    """kp 2.0 → 5.0, saved in the file, back to 2.0: the patch says --set pd.kp=2.0 (it said
    'nothing to save', and the files with the patch gave 5.0); a value back at its start with
    nothing saved: the patch is written empty (an older patch there said 5.0)."""
    light = _light(tmp_path)
    graph = build_file(str(light))
    executor = Executor(graph)
    patch = tmp_path / "tuned.txt"
    assert executor.tuner.tune({"pd.kp": "5.0", "pd.kd": "0.2"}, at=0.0).pending
    steps = []

    def later(domain, t):
        if t >= 5_000_000 and not steps:
            steps.append(save(graph, executor.tuner, patch=str(patch)))    # kp 5.0, kd 0.2
            steps.append(patch.read_text())
            steps.append(save(graph, executor.tuner))                      # the file: 5.0
            executor.tuner.tune({"pd.kp": "2.0", "pd.kd": "0.1"})

    executor.on_tick.append(later)
    executor.run(0.03)
    assert steps[1] == "--set pd.kp=5.0\n--set pd.kd=0.2\n"
    assert save(graph, executor.tuner, patch=str(patch)) == [f"{patch}: --set pd.kp=2.0",
                                                            f"{patch}: --set pd.kd=0.1"]
    graph2 = build_file(str(_light(tmp_path / "again")))
    executor2 = Executor(graph2)
    assert executor2.tuner.tune({"pd.kp": "5.0"}, at=0.0).pending
    executor2.on_tick.append(lambda domain, t: t == 10_000_000 and
                             (save(graph2, executor2.tuner, patch=str(patch)),
                              executor2.tuner.tune({"pd.kp": "2.0"})))
    executor2.run(0.03)
    assert save(graph2, executor2.tuner, patch=str(patch)) == [
        f"{patch}: no --set needed: every value tuned is what the files hold"]
    assert patch.read_text() == ""


def test_a_patch_of_nothing_tuned_is_written_empty(tmp_path):
    """An older patch there said --set lines the run does not have (left as it was)."""
    graph = build_file(str(_light(tmp_path)))
    executor = Executor(graph)
    patch = tmp_path / "tuned.txt"
    patch.write_text("--set pd.kp=9.0\n")
    assert save(graph, executor.tuner, patch=str(patch)) == [
        f"{patch}: no --set needed: nothing tuned yet"]
    assert patch.read_text() == ""
    assert save(graph, executor.tuner) == ["nothing tuned yet"]


def test_a_patch_brings_the_files_to_a_value_given_by_set_and_tuned_back(tmp_path, capsys):
    """`run --set pd.kp=3`, kp tuned to 5 and back to 3: `tune save --patch` wrote an empty
    patch ("every value tuned is what the files hold"), and the files with it gave kp 2.0,
    not the 3.0 the run had. The same for a graph param given by --set (gains.kd)."""
    from blockflow.cli import main
    from blockflow.safety import channel
    from blockflow.tune import console
    from blockflow.tunefiles import saver

    light = _light(tmp_path)
    text = light.read_text()
    overrides = {"pd.kp": "3", "gains.kd": "0.3"}          # as `blockflow run --set` gives
    graph = build_file(str(light), overrides)
    executor = Executor(graph)
    assert executor.tune({"pd.kp": "5", "pd.kd": "0.5"}, at=0.0).pending
    executor.on_tick.append(lambda domain, t: t == 10_000_000 and
                            executor.tune({"pd.kp": "3", "pd.kd": "0.3"}))
    executor.run(0.03)
    assert [(c[2], c[4]) for c in executor.tuner.log] == [("kp", 5.0), ("kd", 0.5),
                                                           ("kp", 3.0), ("kd", 0.3)]
    sock, patch = str(tmp_path / "control.sock"), tmp_path / "tuned.txt"
    server = channel.serve(console(executor.tuner, graph.safety,
                                   saver(graph, executor.tuner, overrides)), sock)
    try:
        assert main(["tune", sock, "save", "--patch", str(patch)]) == 0
        assert capsys.readouterr().out == (f"{patch}: --set pd.kp=3\n"
                                           f"{patch}: --set pd.kd=0.3\n")
        assert patch.read_text() == "--set pd.kp=3\n--set pd.kd=0.3\n"
        sets = dict(line[len("--set "):].split("=", 1) for line in patch.read_text().splitlines())
        again = build_file(str(light), sets).blocks["pd"].p          # the files and the patch
        assert (again.kp, again.kd) == (3.0, 0.3)                     # give what the run had
        # into the files: not possible, said (it was "nothing to save"); the files as they were
        assert main(["tune", sock, "save"]) == 1
        assert capsys.readouterr().out == ("pd.kp: not saved: given by --set pd.kp=3 (save "
                                           "--patch)\npd.kd: not saved: given by --set "
                                           "gains.kd=0.3 (save --patch)\n")
        assert light.read_text() == text
    finally:
        server.close()
