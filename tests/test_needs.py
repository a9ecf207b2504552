"""Validation catches what the first tick would: what a block needs from its graph
(blockflow/needs.py) and what its params must satisfy are checked by `blockflow validate`."""

import shutil
from pathlib import Path

from blockflow import needs
from blockflow.block import Block, BlockParams, Output
from blockflow.cli import main
from blockflow.registry import register

REPO = Path(__file__).resolve().parents[1]


@register("test_needy")
class Needy(Block):
    """A test-only source that needs a domain and a file named by its params."""

    class Params(BlockParams):
        domain: str = "laser"
        file: str = "/nonexistent"

    y = Output(())

    @classmethod
    def needs(cls, params):
        return [needs.DomainNamed(params.domain, "it hands its scans there"),
                needs.File(params.file, "its table")]

    def step(self, t):
        self.y.value = 0.0


def test_sim_yaml_without_its_safety_line_is_invalid_at_the_operator_panel(tmp_path, capsys):
    shutil.copytree(REPO / "graphs", tmp_path / "graphs")
    shutil.copytree(REPO / "safety", tmp_path / "safety")
    graph = tmp_path / "graphs" / "sim.yaml"
    lines = graph.read_text().splitlines(keepends=True)
    lines = [line for line in lines if not line.startswith("safety:")]
    graph.write_text("".join(lines))
    row = next(i for i, line in enumerate(lines, 1) if line.startswith("  buttons:"))
    assert main(["validate", str(graph)]) == 1
    assert capsys.readouterr().err.splitlines() == [
        f"{graph}:{row}:3: block 'buttons' (operator_panel): needs a safety system (its script "
        f"types operator commands); the graph has no 'safety:' levels file"]


def test_a_panel_without_commands_needs_no_safety_system(tmp_path, capsys):
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\ndomains: {c: {period: 10ms}}\nblocks:\n"
                    "  b: {type: operator_panel, params: {script: [{at: 1s, press: approval}]}}\n")
    assert main(["validate", str(path)]) == 0


def test_a_needed_domain_and_file(tmp_path, capsys):
    table = tmp_path / "table.csv"
    table.write_text("1\n")
    path = tmp_path / "g.yaml"
    path.write_text(f"blockflow: 1\ndomains: {{control: {{period: 10ms}}}}\nblocks:\n"
                    f"  a: {{type: test_needy}}\n"
                    f"  b: {{type: test_needy, params: {{domain: control, file: '{table}'}}}}\n")
    assert main(["validate", str(path)]) == 1
    assert capsys.readouterr().err.splitlines() == [
        f"{path}:4:3: block 'a' (test_needy): needs a time domain 'laser' (it hands its scans "
        f"there); declared: control",
        f"{path}:4:3: block 'a' (test_needy): needs the file /nonexistent (its table): not found"]
