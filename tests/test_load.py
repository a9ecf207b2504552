"""Params, subsystems nested to any depth, units, overrides and third-party blocks."""

import textwrap
from pathlib import Path

import numpy as np
import pytest

from blockflow import registry
from blockflow.errors import ConfigError
from blockflow.graph import build_file
from blockflow.run import simulate
from blockflow.units import parse_seconds

NESTED = str(Path(__file__).parent / "graphs" / "nested.yaml")


def test_nested_subsystems_are_flattened_with_params_from_every_level():
    graph = build_file(NESTED)
    assert set(graph.blocks) == {"ref", "outer.pre", "outer.inner.bias", "outer.inner.twice",
                                 "outer.inner.add", "out"}
    assert graph.domains["control"].period_ns == 2_500_000        # "${period}" = 2.5ms
    result = simulate(NESTED, 0.01, record=["out.y"])
    _, y = result.signal("out.y")
    # pre: 10·u (scale overridden by the parent), twice: 0.5·, + offset, out: 0.5·
    expected = 0.5 * (0.5 * 10.0 * np.array([1.0, 2.0, 3.0]) + np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(y[-1], expected)


def test_override_on_the_command_line_reaches_inner_files():
    result = simulate(NESTED, 0.01, overrides={"plant.gain": "2"}, record=["out.y"])
    expected = 2.0 * (2.0 * 10.0 * np.array([1.0, 2.0, 3.0]) + np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(result.signal("out.y")[1][-1], expected)


def test_embedded_reference_is_text_and_whole_reference_keeps_type(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(textwrap.dedent("""
        blockflow: 1
        name: "robot ${robot.name}"
        params:
          robot: {name: omni, rate: 400Hz, gains: [1.0, 2.0]}
        domains: {control: {period: "${robot.rate}"}}
        blocks:
          c: {type: constant, params: {value: "${robot.gains}"}}
    """))
    graph = build_file(str(path))
    assert graph.loaded.spec.name == "robot omni"
    assert graph.domains["control"].period_ns == 2_500_000
    assert graph.signal("c.y").shape == (2,)


@pytest.mark.parametrize("text, seconds", [
    ("2.5ms", 0.0025), ("1 ms", 0.001), ("400Hz", 0.0025), ("1kHz", 0.001), ("5s", 5.0),
    ("170 ms", 0.17), (0.01, 0.01), ("250us", 0.00025), ("1e-3", 0.001)])
def test_durations_accept_units(text, seconds):
    assert parse_seconds(text) == pytest.approx(seconds)


@pytest.mark.parametrize("text", ["fast", "2 parsec", "-5Hz", True, None])
def test_bad_durations_are_rejected(text):
    with pytest.raises(ValueError):
        parse_seconds(text)


def test_parameter_cycle_is_reported(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("blockflow: 1\nparams: {a: '${b}', b: '${a}'}\n"
                    "domains: {c: {period: 1ms}}\nblocks:\n  k: {type: constant, params: {value: '${a}'}}\n")
    with pytest.raises(ConfigError, match="refers to itself"):
        build_file(str(path))


def test_third_party_blocks_register_through_entry_points(tmp_path, monkeypatch):
    package = tmp_path / "thirdparty_blocks.py"
    package.write_text(textwrap.dedent("""
        from blockflow.block import Block, Input, Output

        class Doubler(Block):
            '''y = 2 u (a third-party block).'''
            u = Input(())
            y = Output(())
            def step(self, t):
                self.y.value, self.y.timestamp = 2 * self.u.value, self.u.timestamp
    """))
    dist = tmp_path / "thirdparty_blocks-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: thirdparty-blocks\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[blockflow.blocks]\ndoubler = thirdparty_blocks:Doubler\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_loaded", False)
    graph_file = tmp_path / "g.yaml"
    graph_file.write_text("blockflow: 1\ndomains: {c: {period: 1ms}}\nblocks:\n"
                          "  one: {type: constant, params: {value: 1.5}}\n"
                          "  two: {type: doubler, inputs: {u: one.y}}\n")
    result = simulate(str(graph_file), 0.002, record=["two.y"])
    assert result.signal("two.y")[1][-1] == 3.0
    assert registry.get("doubler").__name__ == "Doubler"


def test_yaml_booleans_are_only_true_and_false(tmp_path):
    """`off`, `on`, `yes`, `no` stay strings (YAML 1.2), as block names and as values."""
    from blockflow.yamlfile import parse
    doc = parse("blocks:\n  off: {mode: on, flag: true, other: no}\n  1ms: x\n", "t.yaml")
    assert doc.data == {"blocks": {"off": {"mode": "on", "flag": True, "other": "no"}, "1ms": "x"}}


def test_file_dir_is_the_folder_of_the_file_it_is_written_in(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "g.yaml").write_text(
        "blockflow: 1\ndescription: '${file_dir}/world.yaml'\ndomains: {c: {period: 1ms}}\n"
        "blocks:\n  s: {type: subsystem, file: sub/s.yaml}\n")
    (tmp_path / "sub" / "s.yaml").write_text(
        "blockflow: 1\ndescription: '${file_dir}'\n"
        "blocks:\n  k: {type: constant, params: {value: 1.0}}\n")
    graph = build_file(str(tmp_path / "g.yaml"))
    assert graph.loaded.spec.description == f"{tmp_path}/world.yaml"


def test_record_accepts_a_subsystems_exposed_output():
    result = simulate(NESTED, 0.01, record=["outer.y", "outer.inner.add.y"])
    exposed, inner = result.signal("outer.y")[1], result.signal("outer.inner.add.y")[1]
    np.testing.assert_array_equal(exposed, inner)
    with pytest.raises(KeyError, match="has no output 'z'"):
        simulate(NESTED, 0.01, record=["outer.z"])


def test_texts_in_place_are_read_in_their_thread_only_and_until_the_block_ends(tmp_path):
    # tune save's check: the edited text for a file, not the file, in this thread only
    import threading

    from blockflow.yamlfile import read, texts_in_place
    path = tmp_path / "a.yaml"
    path.write_text("k: 1\n")
    seen = []
    try:
        with texts_in_place({str(path): "k: 2\n"}):
            thread = threading.Thread(target=lambda: seen.append(read(str(path)).data["k"]))
            thread.start()
            thread.join()
            seen.append(read(str(path)).data["k"])
            raise RuntimeError("a load that raises")
    except RuntimeError:
        pass
    assert seen == [1, 2] and read(str(path)).data["k"] == 1
