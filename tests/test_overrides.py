"""`--set` reaches every parameter: the top file's, a subsystem file's, any block's; a
mapping merges deeply; a path that names nothing, or a bad value it gives, is an error
placed in the `--set` argument (tests/bad/set/: `# set:` lines are the arguments)."""

from pathlib import Path

import pytest

from blockflow.cli import main
from blockflow.errors import ConfigError
from blockflow.graph import build_file

REPO = Path(__file__).resolve().parents[1]
BAD = sorted((REPO / "tests" / "bad" / "set").glob("*.yaml"))
SIM = "graphs/sim.yaml"


def _lines(path: Path, tag: str) -> list[str]:
    return [line[len(tag):] for line in path.read_text().splitlines() if line.startswith(tag)]


def _expected(path: Path) -> list[str]:
    relative = path.relative_to(REPO).as_posix()
    return [text if text.startswith("--set") else f"{relative}:{text}"
            for text in _lines(path, "# expect: ")]


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_set_reports_the_argument(path, monkeypatch):
    monkeypatch.chdir(REPO)
    sets = dict(line.split("=", 1) for line in _lines(path, "# set: "))
    expected = _expected(path)
    assert sets and expected
    with pytest.raises(ConfigError) as error:
        build_file(path.relative_to(REPO).as_posix(), sets)
    assert [str(p) for p in error.value.problems] == expected


def test_the_cli_prints_the_same(monkeypatch, capsys):
    monkeypatch.chdir(REPO)
    path = "tests/bad/set/unknown_param.yaml"
    assert main(["validate", "--set", "pd.kv=1", path]) == 1
    assert capsys.readouterr().err == f"{_expected(REPO / path)[0]}\n"


def test_set_reaches_a_block_inside_two_subsystems(monkeypatch):
    monkeypatch.chdir(REPO)
    graph = build_file(SIM, {"control.pendulum.control.tip.f0": "1.2"})
    tip = graph.blocks["control.pendulum.control"].p.tip
    assert (tip.f0, tip.D) == (1.2, 1.0)              # D kept: the rest as the files give it


def test_set_reaches_a_subsystem_files_param(monkeypatch):
    monkeypatch.chdir(REPO)
    assert build_file(SIM).blocks["control.drive_mode"].p.selected == 0
    assert build_file(SIM, {"control.mode": "1"}).blocks["control.drive_mode"].p.selected == 1


def test_a_mapping_merges_deeply(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\nparams:\n  pd: {kp: 3.0, kd: 0.5}\n"
                    "domains: {control: {period: 1ms}}\nblocks:\n"
                    "  c: {type: constant, params: {value: 1}}\n"
                    "  p: {type: gain, params: {k: \"${pd.kp}\"}, inputs: {u: c.y}}\n"
                    "  d: {type: gain, params: {k: \"${pd.kd}\"}, inputs: {u: c.y}}\n")
    graph = build_file(str(path), {"pd": "{kp: 80}"})
    assert (graph.blocks["p"].p.k, graph.blocks["d"].p.k) == (80.0, 0.5)
    graph = build_file(str(path), {"p.k": "7", "pd.kd": "2"})
    assert (graph.blocks["p"].p.k, graph.blocks["d"].p.k) == (7.0, 2.0)


@pytest.mark.parametrize("graph", ["graphs/sim.yaml", "graphs/balance.yaml"])
def test_the_first_guess_gains_as_the_readme_gives_them(graph, monkeypatch):
    # README.md and graphs/sim.yaml's description: the thesis's first guess (3.2.1) as two
    # --set arguments; their mappings merge only into keys the file gives
    import re
    monkeypatch.chdir(REPO)
    readme = (REPO / "README.md").read_text()
    sets = dict(arg.split("=", 1) for arg in re.findall(r"--set '(pendulum\.\w+=\{[^}]*\})'",
                                                         readme))
    assert sorted(sets) == ["pendulum.angle", "pendulum.tip"]
    p = build_file(graph, sets).blocks[("control." if "sim" in graph else "")
                                       + "pendulum.control"].p
    assert (p.tip.f0, p.tip.D, p.tip.kd_divisor) == (0.159, 0.7, 1.0)
    assert (p.angle.f0, p.angle.D, p.angle.kd_divisor) == (1.59, 0.7, 1.0)


def test_a_param_and_a_block_of_one_name(monkeypatch):
    """control_system.yaml has a param `pendulum` and a subsystem block `pendulum`: a path
    the param has is the param's, any other goes to the block."""
    monkeypatch.chdir(REPO)
    graph = build_file(SIM, {"control.pendulum.tip.f0": "2.0",
                             "control.pendulum.control.angle.D": "0.5"})
    p = graph.blocks["control.pendulum.control"].p
    assert (p.tip.f0, p.angle.D) == (2.0, 0.5)
