"""A graph's `imports:` file that registers a block type name already taken (the library's,
another file's) is an error at its `imports:` entry (FILE:LINE:COL), naming the files by
their paths, whether or not the library's module was imported before."""

import subprocess
import sys
from pathlib import Path

import pytest

from blockflow.errors import ConfigError
from blockflow.graph import build_file

ROOT = Path(__file__).resolve().parents[1]

BLOCKS = '''\
from blockflow.block import Block, Input, Output
from blockflow.registry import register


@register("{name}")
class {cls}(Block):
    u = Input(())
    y = Output(())

    def step(self, t):
        self.y.value = 0.0
'''


def _graph(folder: Path, imports: list[str], block_type: str = "constant") -> Path:
    graph = folder / "g.yaml"
    graph.write_text(f"blockflow: 1\nimports: [{', '.join(imports)}]\n"
                     "domains: {control: {period: 1ms}}\nblocks:\n"
                     "  c: {type: constant, params: {value: 1.0}}\n"
                     f"  g: {{type: {block_type}, inputs: {{u: c.y}}}}\n")
    return graph


@pytest.mark.wall
@pytest.mark.parametrize("loaded_first", [False, True], ids=["lazy", "loaded"])
def test_a_library_name_is_refused_at_the_imports_entry(tmp_path, loaded_first):
    # in a fresh process: whether the library's module is imported yet is the case here
    (tmp_path / "clash_blocks.py").write_text(BLOCKS.format(name="gain", cls="MyGain"))
    _graph(tmp_path, ["clash_blocks.py"], "gain")
    first = "import blockflow.blocks.core.math; " if loaded_first else ""
    done = subprocess.run(
        [sys.executable, "-c", (f"{first}from blockflow.cli import main; "
                                "raise SystemExit(main(['validate', 'g.yaml']))")],
        cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 1, done.stderr
    assert done.stderr == ("g.yaml:2:11: imports: 'clash_blocks.py': block type 'gain' is "
                           "already blockflow's (blockflow.blocks.core.math.Gain); give yours "
                           "another name (clash_blocks.py:5)\n")


def test_a_name_two_imported_files_register_names_the_first_file(tmp_path):
    (tmp_path / "first_blocks.py").write_text(BLOCKS.format(name="clash_twice_test", cls="A"))
    (tmp_path / "second_blocks.py").write_text(BLOCKS.format(name="clash_twice_test", cls="B"))
    graph = _graph(tmp_path, ["first_blocks.py", "second_blocks.py"], "clash_twice_test")
    with pytest.raises(ConfigError) as error:
        build_file(str(graph))
    assert str(error.value) == (
        f"{graph}:2:28: imports: 'second_blocks.py': block type 'clash_twice_test' is already "
        f"registered by {tmp_path / 'first_blocks.py'} (A); give yours another name "
        f"({tmp_path / 'second_blocks.py'}:5)")
    assert "graph_imports" not in str(error.value)
