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


def test_the_subsystem_help_shows_files_that_validate(tmp_path):
    # `blockflow blocks subsystem`: the including block and the included file, as printed
    import textwrap

    from blockflow.cli import SUBSYSTEM_HELP
    from blockflow.graph import build_file
    paragraphs = [textwrap.dedent(p) for p in SUBSYSTEM_HELP.split("\n\n")]
    including = next(p for p in paragraphs if p.startswith("blocks:\n  ctrl:"))
    included = next(p for p in paragraphs if p.startswith("blockflow: 1"))
    (tmp_path / "control").mkdir()
    (tmp_path / "control" / "pd.yaml").write_text(included)
    (tmp_path / "graph.yaml").write_text(
        "blockflow: 1\ndomains: {control: {period: 1ms}}\n" + including + "\n"
        + "  sensor: {type: constant, params: {value: 2.0}}\n")
    graph = build_file(str(tmp_path / "graph.yaml"))
    assert graph.blocks["ctrl.pd"].p.k == 3.0
