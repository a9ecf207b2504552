"""docs/blocks.md is `blockflow blocks --markdown` of the library as it is: regenerate it with
`blockflow blocks --markdown > docs/blocks.md` when a block's docstring, ports or params change."""

from pathlib import Path

from blockflow import registry
from blockflow.cli import main

DOCS = Path(__file__).resolve().parents[1] / "docs" / "blocks.md"


def test_the_committed_block_reference_is_current(capsys):
    assert main(["blocks", "--markdown"]) == 0
    generated = capsys.readouterr().out
    assert DOCS.read_text(encoding="utf-8") == generated, \
        "docs/blocks.md is stale: run `blockflow blocks --markdown > docs/blocks.md`"


def test_the_reference_has_every_library_block_with_its_params():
    text = DOCS.read_text(encoding="utf-8")
    library = [name for name, cls in registry.all_types().items()
               if cls.__module__.startswith("blockflow.")]
    for name in library:
        assert f"\n### {name}\n" in text, name
    pid = text.split("\n### pid\n")[1].split("\n### ")[0]
    assert "| `anti_windup` | `'clamping'` |" in pid
    assert "| in `track` | scalar |" in pid and "Actions (safety entry actions): `reset`" in pid
