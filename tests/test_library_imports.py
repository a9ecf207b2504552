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
