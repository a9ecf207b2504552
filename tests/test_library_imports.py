"""A graph's `imports:` makes the blocks of a local Python file available (no packaging);
the bad cases (syntax error, an error raised on import, a class that is not a Block, no
block, a missing file or module) are tests/bad/import_errors.yaml, each at its entry."""

from pathlib import Path

import pytest

from blockflow import registry
from blockflow.errors import ConfigError
from blockflow.graph import build_file
from blockflow.run import simulate

GRAPH = Path(__file__).resolve().parent / "graphs" / "custom" / "affine.yaml"


def test_a_block_from_a_file_next_to_the_graph_runs():
    result = simulate(str(GRAPH))
    times, values = result.signal("f.y")
    assert len(values) == 6 and set(values.tolist()) == {7.0}        # 3 · 2 + 1
    cls = registry.get("affine_test")
    assert cls.__module__.startswith("graph_imports.my_blocks_")


def test_importing_twice_is_harmless(tmp_path):
    build_file(str(GRAPH))
    build_file(str(GRAPH))


def test_a_module_name_is_searched_in_the_graphs_folder(tmp_path):
    (tmp_path / "lab_blocks_test.py").write_text(
        (GRAPH.parent / "my_blocks.py").read_text().replace("affine_test", "affine_module_test"))
    graph = tmp_path / "g.yaml"
    graph.write_text(GRAPH.read_text().replace("my_blocks.py", "lab_blocks_test")
                     .replace("affine_test", "affine_module_test"))
    assert simulate(str(graph)).signal("f.y")[1][-1] == 7.0


def test_params_of_an_imported_block_are_checked_at_their_position(tmp_path):
    graph = tmp_path / "g.yaml"
    text = GRAPH.read_text().replace("my_blocks.py", str(GRAPH.parent / "my_blocks.py"))
    graph.write_text(text.replace("a: 3", "a: three"))
    with pytest.raises(ConfigError) as error:
        build_file(str(graph))
    assert str(error.value).startswith(f"{graph}:10:")
    assert "params: a: Input should be a valid number" in str(error.value)


def test_an_imported_block_whose_set_up_raises_is_an_error_at_its_entry(tmp_path, capsys):
    # not blockflow's bug ("internal error", a traceback, exit 3): the block, where it
    # raised in the user's file, exit 1
    from blockflow.cli import main
    (tmp_path / "bad_setup_blocks.py").write_text(
        "from blockflow.block import Block, Input, Output\n"
        "from blockflow.registry import register\n\n\n"
        "@register('bad_setup_test')\n"
        "class BadSetup(Block):\n"
        "    u = Input(())\n"
        "    y = Output(())\n\n"
        "    def setup(self):\n"
        "        raise RuntimeError('forgot to calibrate')\n")
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\nimports: [bad_setup_blocks.py]\n"
                     "domains: {control: {period: 1ms}}\nblocks:\n"
                     "  c: {type: constant, params: {value: 1.0}}\n"
                     "  b: {type: bad_setup_test, inputs: {u: c.y}}\n")
    assert main(["validate", str(graph)]) == 1
    err = capsys.readouterr().err
    assert f"{graph}:6:6: block 'b' (bad_setup_test): its set-up raised RuntimeError: forgot " \
           f"to calibrate (at {tmp_path / 'bad_setup_blocks.py'}:11)" in err
    assert "Traceback" not in err and "internal error" not in err
