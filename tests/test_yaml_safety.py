"""YAML loading that is safe by construction (blockflow/yamlfile.py): limits, core tags only,
merge keys, and every parser error at FILE:LINE:COL. The malformed files themselves are in
tests/bad/ (checked by tests/test_validation.py); these are the cases a file there cannot show.
"""

import math
from pathlib import Path

import pytest

from blockflow import yamlfile
from blockflow.cli import main
from blockflow.errors import ConfigError
from blockflow.graph import build_file
from blockflow.yamlfile import parse, read

REPO = Path(__file__).resolve().parents[1]


def problems(text, path="t.yaml", **limits):
    with pytest.raises(ConfigError) as error:
        parse(text, path, **limits)
    return [str(p) for p in error.value.problems]


def billion_laughs(levels=9):
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def test_an_alias_bomb_fails_at_the_alias_that_exceeds_the_cap():
    text = billion_laughs()
    assert len(text) < 600
    assert problems(text, "bomb.yaml") == [
        "bomb.yaml:6:10: alias '*a4' (66,430 values) brings what aliases add to this file to "
        "141,148 values, more than the 100,000 allowed (an alias bomb?)"]


def test_the_alias_cap_is_a_loader_argument_and_aliases_under_it_work():
    text = "base: &b {k: 1.0, n: [1, 2]}\ncopy: *b\n"
    doc = parse(text, "t.yaml")
    assert doc.data["copy"] == {"k": 1.0, "n": [1, 2]}
    doc.data["copy"]["n"].append(3)                  # a copy, not the same list
    assert doc.data["base"]["n"] == [1, 2]
    assert str(doc.mark(("copy", "k"))) == "t.yaml:1:14"   # where the value is written
    assert problems(text, max_alias_values=3) == [
        "t.yaml:2:7: alias '*b' (5 values) brings what aliases add to this file to 5 values, "
        "more than the 3 allowed (an alias bomb?)"]


def test_deep_nesting_is_an_error_not_a_crash():
    """libyaml's own composer recursed in C and crashed the interpreter on 100,000 '['."""
    text = "a: " + "[" * 100_000 + "]" * 100_000 + "\n"
    assert problems(text) == ["t.yaml:1:67: collections nested more than 64 deep"]
    assert problems("a: [[[1]]]\n", max_depth=3) == ["t.yaml:1:6: collections nested more than 3 deep"]
    assert parse("a: [[1]]\n", "t.yaml", max_depth=3).data == {"a": [[1]]}


def test_a_recursive_alias_is_an_error():
    assert problems("name: &a [*a]\n") == [
        "t.yaml:1:11: alias '*a' is inside the collection '&a' it names (a recursive structure)"]
    assert problems("m: &m {self: *m}\n") == [
        "t.yaml:1:14: alias '*m' is inside the collection '&m' it names (a recursive structure)"]


def test_the_file_size_limit_is_set_by_argument_or_environment(tmp_path, monkeypatch, capsys):
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\ndomains: {c: {period: 1ms}}\nblocks:\n"
                     "  k: {type: constant, params: {value: 1.0}}\n")
    with pytest.raises(ConfigError) as error:
        read(graph, max_bytes=20)
    assert str(error.value) == (f"{graph}:1:1: file too large: more than 20 bytes (the limit for a "
                                f"YAML file; set BLOCKFLOW_YAML_MAX_BYTES to change it)")
    monkeypatch.setenv("BLOCKFLOW_YAML_MAX_BYTES", "50")
    assert main(["validate", str(graph)]) == 1
    assert "file too large: more than 50 bytes" in capsys.readouterr().err
    monkeypatch.setenv("BLOCKFLOW_YAML_MAX_BYTES", "1000")
    assert main(["validate", str(graph)]) == 0
    for text in ("lots", "-1", "0"):
        monkeypatch.setenv("BLOCKFLOW_YAML_MAX_BYTES", text)
        assert main(["validate", str(graph)]) == 1
        assert f"BLOCKFLOW_YAML_MAX_BYTES must be a positive number of bytes, got '{text}'" in \
            capsys.readouterr().err


def test_an_endless_file_is_read_only_up_to_the_limit(monkeypatch):
    monkeypatch.setenv("BLOCKFLOW_YAML_MAX_BYTES", "1000000")
    with pytest.raises(ConfigError) as error:
        read("/dev/zero")
    assert "file too large: more than 1,000,000 bytes" in str(error.value)


def test_only_the_core_tags():
    doc = parse("a: !!str 1\nb: !!int '7'\nc: !!float 2\nd: !!null ''\ne: !!bool false\n"
                "f: 2001-12-14\ng: yes\nh: ! 12\ni: !!seq [1]\nj: !!map {k: 1}\n", "t.yaml")
    assert doc.data == {"a": "1", "b": 7, "c": 2.0, "d": None, "e": False, "f": "2001-12-14",
                        "g": "yes", "h": "12", "i": [1], "j": {"k": 1}}
    assert problems("a: !!timestamp 2001-12-14\nb: !!binary aGk=\nc: !!set {x}\n") == [
        f"t.yaml:{n}:4: unknown tag '!!{tag}': only the YAML core tags are allowed "
        f"(!!str, !!int, !!float, !!bool, !!null, !!seq, !!map)"
        for n, tag in ((1, "timestamp"), (2, "binary"), (3, "set"))]
    assert problems("a: !!bool maybe\nb: !!null x\nc: !!map [1]\n") == [
        "t.yaml:1:4: 'maybe' is not a valid !!bool", "t.yaml:2:4: 'x' is not a valid !!null",
        "t.yaml:3:4: tag '!!map' on a sequence"]


def test_every_parser_error_class_is_positioned_with_and_without_libyaml(monkeypatch):
    cases = {
        'a: "x\x1b"\n': "t.yaml:1:6: YAML syntax error: unacceptable character #x001b: control "
                        "characters are not allowed (write it as \"\\x1b\" in a double-quoted string)",
        "a: b: c\n": "t.yaml:1:5: YAML syntax error: mapping values are not allowed here",
        "a: [1\nb: 2\n": "t.yaml:2:2: YAML syntax error: expected ',' or ']', but got ':' "
                         "(while parsing a flow sequence at line 1)",
        "a: *x\n": "t.yaml:1:4: undefined alias '*x'",
        "a: !foo 1\n": "t.yaml:1:4: unknown tag '!foo': only the YAML core tags are allowed "
                       "(!!str, !!int, !!float, !!bool, !!null, !!seq, !!map)",
        "a: !!float abc\n": "t.yaml:1:4: 'abc' is not a valid !!float",
        "a: 1\n---\nb: 2\n": "t.yaml:2:1: a second YAML document ('---'): a file holds one document",
    }
    for libyaml in ((True, False) if yamlfile.HAVE_LIBYAML else (False,)):
        monkeypatch.setattr(yamlfile, "HAVE_LIBYAML", libyaml)
        for text, expected in cases.items():
            assert problems(text) == [expected], (libyaml, text)


def test_the_python_parser_reads_the_same_as_libyaml(monkeypatch):
    text = (REPO / "graphs" / "sim.yaml").read_text()
    fast = parse(text, "sim.yaml")
    monkeypatch.setattr(yamlfile, "HAVE_LIBYAML", False)
    slow = parse(text, "sim.yaml")
    assert fast.data == slow.data
    for path in (("blocks", "laser", "params", "world"), ("domains",), ("params", "laser")):
        assert fast.mark(path) == slow.mark(path) and fast.key_mark(path) == slow.key_mark(path)


def test_a_file_that_is_not_utf8_is_positioned(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"a: 1\nname: caf\xe9\n")
    with pytest.raises(ConfigError) as error:
        read(path)
    assert str(error.value).startswith(f"{path}:2:10: cannot read file: not UTF-8 text")


MERGE_GRAPH = """\
blockflow: 1
domains: {c: {period: 1ms}}
params:
  defaults: &defaults {k: 2.0}
blocks:
  src: {type: constant, params: {value: 1.5}}
  g1: {type: gain, params: {<<: *defaults}, inputs: {u: src.y}}
  g2: {type: gain, params: {<<: *defaults, k: 3.0}, inputs: {u: g1.y}}
  g3:
    <<: &gain {type: gain, inputs: {u: g2.y}}
    params: {k: x}
"""


def test_merge_keys_copy_the_keys_a_mapping_does_not_give(tmp_path):
    doc = parse(MERGE_GRAPH, "m.yaml")
    assert doc.data["blocks"]["g1"]["params"] == {"k": 2.0}
    assert doc.data["blocks"]["g2"]["params"] == {"k": 3.0}
    assert doc.data["blocks"]["g3"] == {"type": "gain", "inputs": {"u": "g2.y"}, "params": {"k": "x"}}
    assert str(doc.mark(("blocks", "g1", "params", "k"))) == "m.yaml:4:27"   # in the anchor
    assert str(doc.mark(("blocks", "g2", "params", "k"))) == "m.yaml:8:47"   # its own
    assert parse("a: &a {x: 1}\nb: &b {x: 2, y: 2}\nc: {<<: [*a, *b]}\n", "t.yaml").data["c"] \
        == {"x": 1, "y": 2}                                           # the first one wins
    graph = tmp_path / "m.yaml"
    graph.write_text(MERGE_GRAPH)
    with pytest.raises(ConfigError) as error:
        build_file(str(graph))
    assert [str(p) for p in error.value.problems] == [
        f"{graph}:11:17: block 'g3' (gain): params: k: Input should be a valid number, unable to "
        f"parse string as a number; or Input should be a valid list"]
    graph.write_text(MERGE_GRAPH.replace("{k: x}", "{k: 0.5}"))
    assert len(build_file(str(graph)).blocks) == 4


def test_numbers_are_read_by_the_yaml_1_2_core_schema():
    # PyYAML's YAML 1.1 read 010 as 8, 1:30 as 90, 1_000 as 1000 and 1e-3 as a string
    doc = parse("a: [010, 1:30, 1_000, 1e-3, 0x1f, 0o17, 0b11, +3, -0, 1., .5]\n"
                "b: [.inf, -.Inf, +.INF, .NaN]\nc: [~, null, Null, '', off, 12ms]\n", "t.yaml")
    assert doc.data["a"] == [10, "1:30", "1_000", 0.001, 31, 15, "0b11", 3, 0, 1.0, 0.5]
    assert [type(v) for v in doc.data["a"]] == [int, str, str, float, int, int, str, int,
                                                 int, float, float]
    assert doc.data["b"][:3] == [math.inf, -math.inf, math.inf] and math.isnan(doc.data["b"][3])
    assert doc.data["c"] == [None, None, None, "", "off", "12ms"]
    assert problems("a: !!int 1.5\nb: !!float x\n") == [
        "t.yaml:1:4: '1.5' is not a valid !!int", "t.yaml:2:4: 'x' is not a valid !!float"]
    # a tag takes the core schema's forms, not all that Python's int() and float() read
    assert problems("a: !!int 1_000\nb: !!float 1_0.5\nc: !!int ' 7'\nd: !!int \"7\\n\"\n"
                    "e: !!bool \"true\\n\"\n") == [
        "t.yaml:1:4: '1_000' is not a valid !!int", "t.yaml:2:4: '1_0.5' is not a valid !!float",
        "t.yaml:3:4: ' 7' is not a valid !!int", "t.yaml:4:4: '7\\n' is not a valid !!int",
        "t.yaml:5:4: 'true\\n' is not a valid !!bool"]


def test_set_values_are_read_with_the_same_rules(tmp_path, capsys):
    graph = tmp_path / "g.yaml"
    graph.write_text("blockflow: 1\nparams: {pd: {kp: 1.0}}\ndomains: {c: {period: 1ms}}\n"
                     "blocks:\n  k: {type: constant, params: {value: '${pd.kp}'}}\n")
    assert main(["validate", str(graph), "--set", "pd.kp=[1.0, 2.0]"]) == 0
    assert main(["validate", str(graph), "--set", "pd.kp=!!python/object:os.system x"]) == 1
    assert "Traceback" not in capsys.readouterr().err


def test_a_world_file_with_a_syntax_error_is_positioned_by_validate(tmp_path, capsys):
    """`blockflow validate` of a graph whose laser world cannot be parsed: FILE:LINE:COL, exit 1."""
    worlds = tmp_path / "worlds"
    worlds.mkdir()
    (worlds / "w.yaml").write_text("walls:\n  - [[0, 0], [1, 1]\nboxes: []\n")
    assert main(["validate", str(REPO / "graphs" / "sim.yaml"),
                 "--set", f"laser.world={worlds / 'w.yaml'}"]) == 1
    assert capsys.readouterr().err.strip() == (
        f"{worlds / 'w.yaml'}:3:1: YAML syntax error: expected ',' or ']', but got '<scalar>' "
        f"(while parsing a flow sequence at line 2)")


def test_a_syntax_error_in_a_large_file_keeps_libyamls_message():
    """Above 256 KiB a syntax error is not parsed again by the (slow) pure-Python parser."""
    if not yamlfile.HAVE_LIBYAML:
        pytest.skip("PyYAML without libyaml")
    lines = [f"k{i}: {{type: gain, params: {{k: 1.0}}}}" for i in range(8000)]
    text = "\n".join(lines) + "\nbad: [1\nafter: 2\n"
    assert len(text) > 256 * 2**10
    assert problems(text) == ["t.yaml:8002:6: YAML syntax error: did not find expected ',' or "
                              "']' (while parsing a flow sequence at line 8001)"]
