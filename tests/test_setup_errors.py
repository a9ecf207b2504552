"""A block's set-up that raises is said at the block's FILE:LINE:COL with what happened: the
exception's type when its message alone does not say it (a KeyError's is only the key)."""

import pytest

from blockflow.cli import main
from blockflow.errors import ConfigError
from blockflow.graph import build_file

BLOCKS = '''\
from blockflow.block import Block, Input, Output
from blockflow.registry import register


@register("{name}")
class Raising(Block):
    u = Input(())
    y = Output(())

    def setup(self):
        {body}
'''


def _problem(tmp_path, body: str) -> str:
    """The message of building a graph whose block `b`'s set-up runs `body` (in a folder
    `tmp_path` of its own: an imported file is imported once)."""
    name = f"setup_raises_{tmp_path.name}"
    (tmp_path / "raising_blocks.py").write_text(BLOCKS.format(name=name, body=body))
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\nimports: [raising_blocks.py]\n"
                     "domains: {control: {period: 1ms}}\nblocks:\n"
                     "  c: {type: constant, params: {value: 1.0}}\n"
                     f"  b: {{type: {name}, inputs: {{u: c.y}}}}\n")
    with pytest.raises(ConfigError) as error:
        build_file(str(graph))
    return str(error.value).replace(f"{graph}:6:6: block 'b' ({name}): ", "AT: ")


def test_a_key_error_in_set_up_says_it_is_one_and_where(tmp_path, capsys):
    said = _problem(tmp_path, '{}["missing"]')
    assert said == f"AT: its set-up raised KeyError: 'missing' " \
                   f"(at {tmp_path / 'raising_blocks.py'}:11)"          # was "AT: 'missing'"
    assert main(["validate", str(tmp_path / "g.yaml")]) == 1
    err = capsys.readouterr().err
    assert "KeyError: 'missing'" in err and "Traceback" not in err


def test_a_key_error_raised_with_a_sentence_reads_as_the_sentence(tmp_path):
    said = _problem(tmp_path, 'raise KeyError("no channel \'x\' on this board")')
    assert said == "AT: no channel 'x' on this board"       # was quoted: "\"no channel ...\""


def test_a_value_error_is_the_block_refusing_its_params_in_plain_words(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    assert _problem(tmp_path / "a", 'raise ValueError("k must be positive")') == \
        "AT: k must be positive"
    said = _problem(tmp_path / "b", "raise ValueError()")   # no message: at least the type
    assert said == f"AT: its set-up raised ValueError (at {tmp_path / 'b' / 'raising_blocks.py'}:11)"
