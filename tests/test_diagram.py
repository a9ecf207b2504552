"""`blockflow graph`: the block diagram (blockflow/diagram.py), checked in the SVG that the
graphviz program `dot` draws (clusters and nodes by their titles) and in the dot source."""

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from blockflow import diagram
from blockflow.cli import main
from blockflow.graph import build_file

ROOT = Path(__file__).resolve().parents[1]
SIM = str(ROOT / "graphs" / "sim.yaml")
NESTED = str(ROOT / "tests" / "graphs" / "nested.yaml")
SVG = "{http://www.w3.org/2000/svg}"
needs_dot = pytest.mark.skipif(shutil.which("dot") is None,
                               reason="no graphviz program 'dot' (.ci/run installs it)")


@pytest.fixture(scope="module")
def sim_graph():
    return build_file(SIM)


def titles(svg: str, kind: str) -> list[str]:
    """The titles of the SVG's groups of class `kind` ('cluster', 'node'): graphviz writes a
    cluster's or a node's name there."""
    root = ET.fromstring(svg)
    return [group.find(f"{SVG}title").text for group in root.iter(f"{SVG}g")
            if group.get("class") == kind]


@needs_dot
@pytest.mark.slow
def test_sim_svg_has_one_cluster_per_subsystem_and_one_node_per_block(sim_graph, tmp_path):
    out = tmp_path / "sim.svg"
    assert main(["graph", SIM, "-o", str(out)]) == 0
    svg = out.read_text()
    clusters = [t for t in titles(svg, "cluster") if t.startswith(diagram.SUBSYSTEM_CLUSTER)]
    assert sorted(clusters) == sorted(diagram.SUBSYSTEM_CLUSTER + name for name in
                                      ("control", "control.avoidance", "control.pendulum",
                                       "control.robot_control"))
    nodes = [t for t in titles(svg, "node") if not t.startswith(diagram.LEGEND_NODE)]
    assert sorted(nodes) == sorted(sim_graph.blocks)          # the safety system too
    assert "safety" in nodes and "control.pendulum.hall" in nodes
    legend = [t for t in titles(svg, "node") if t.startswith(diagram.LEGEND_NODE)]
    assert {diagram.LEGEND_NODE + "control", diagram.LEGEND_NODE + "laser"} <= set(legend)


def test_depth_collapses_subsystems_into_one_node(sim_graph):
    source = diagram.diagram(sim_graph, depth=0).source
    assert f'"{diagram.SUBSYSTEM_CLUSTER}control"' not in source
    assert '"control" [' in source or "\tcontrol [" in source
    assert "control.odometry" not in source
    once = diagram.diagram(sim_graph, depth=1).source
    assert f'"{diagram.SUBSYSTEM_CLUSTER}control"' in once
    assert f'"{diagram.SUBSYSTEM_CLUSTER}control.pendulum"' not in once
    assert '"control.pendulum" [' in once and '"control.odometry" [' in once
    assert "control.pendulum.hall" not in once


def test_domains_transitions_and_gates_are_marked(sim_graph):
    dot = diagram.diagram(sim_graph)
    source = dot.source
    control, laser = diagram.PALETTE[0], diagram.PALETTE[1]
    lines = {line.split(" [")[0].strip().strip('"'): line for line in dot.body
             if " [" in line and "->" not in line}
    assert f'fillcolor="{laser}"' in lines["laser"]
    assert f'fillcolor="{laser}"' in lines["control.avoidance.detection"]
    assert f'fillcolor="{control}"' in lines["plant"]
    assert "shape=cds" in lines["laser_pose"]                      # transitions
    assert "shape=cds" in lines["control.avoidance.obstacles"]
    assert "shape=octagon" in lines["safety"]
    gated = [line for line in dot.body if line.strip().startswith("safety ->")
             and "(gated)" in line]
    assert {line.split("->")[1].split("[")[0].strip() for line in gated} == {"plant", "relay"}
    assert not any(line.strip().startswith('"control.robot_control.pwm" -> plant')
                   for line in dot.body)       # the plant reads the gate, not the controller
    assert "control → laser" in source and "laser → control" in source
    assert "pose→u [3]" in source                                # ports and shape


def test_dot_output_and_stdout(tmp_path, capsys):
    out = tmp_path / "nested.dot"
    assert main(["graph", NESTED, "-o", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("digraph") and "rankdir=LR" in text
    assert f'"{diagram.SUBSYSTEM_CLUSTER}outer"' in text
    capsys.readouterr()
    assert main(["graph", NESTED]) == 0
    assert capsys.readouterr().out == text


def test_unknown_extension_is_refused(tmp_path, capsys):
    assert main(["graph", NESTED, "-o", str(tmp_path / "x.jpeg")]) == 1
    assert "the extension picks the format" in capsys.readouterr().err


def test_without_dot_it_writes_the_dot_file_and_says_how_to_install(tmp_path, monkeypatch,
                                                                   capsys):
    """A PATH without the graphviz programs: the .dot is written beside the asked-for file."""
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    out = tmp_path / "nested.svg"
    assert main(["graph", NESTED, "-o", str(out)]) == 2
    stderr = capsys.readouterr().err
    assert not out.exists()
    dot = tmp_path / "nested.dot"
    assert dot.read_text().startswith("digraph")
    assert "no graphviz program 'dot'" in stderr and "apt-get install graphviz" in stderr
    assert f"dot -Tsvg {dot} -o {out}" in stderr


def test_a_negative_depth_is_an_argument_error(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["graph", NESTED, "--depth", "-1"])
    assert stop.value.code != 0
    assert "argument --depth: must be at least 0, got -1" in capsys.readouterr().err


def graph_file(tmp_path, text: str) -> str:
    path = tmp_path / "g.yaml"
    path.write_text(text)
    return str(path)


def declared_nodes(dot) -> list[str]:
    """The IDs of the node statements of the dot source (a repeated one: one node drawn)."""
    statements = [line.split(" [")[0].strip() for line in dot.body
                  if " [" in line and "->" not in line]
    return [s.strip('"') for s in statements if s not in ("node", "edge", "graph")]


SUB = r"""blockflow: 1
inputs: [u]
outputs: {y: k.y}
blocks:
  k: {type: gain, params: {k: 2.0}, inputs: {u: in.u}}
"""


@needs_dot
def test_backslashes_quotes_and_brackets_in_names_are_drawn_as_written(tmp_path, capsys):
    """A graph name with quotes and `<…>` ending in a backslash, a subsystem's file name
    with backslashes: drawn as written, not a graphviz syntax error."""
    (tmp_path / "sub\\ \\N.yaml").write_text(SUB)
    path = graph_file(tmp_path, r"""blockflow: 1
name: 'say "hi" <b>x</b> \'
domains:
  control: {period: 1ms}
run: {duration: 3ms}
blocks:
  a: {type: step, params: {time: 1ms}}
  s: {type: subsystem, file: 'sub\ \N.yaml', inputs: {u: a.y}}
""")
    out = tmp_path / "g.svg"
    assert main(["graph", path, "-o", str(out)]) == 0
    assert "internal error" not in capsys.readouterr().err
    svg = out.read_text()
    texts = [text.text for text in ET.fromstring(svg).iter(f"{SVG}text")]
    assert f'say "hi" <b>x</b> \\ \u00a0({path})' in texts     # '  ': space, no-break space
    assert "s \u00a0(sub\\ \\N.yaml)" in texts                  # the subsystem's cluster
    assert diagram.SUBSYSTEM_CLUSTER + "s" in titles(svg, "cluster")
    assert sorted(t for t in titles(svg, "node")
                  if not t.startswith(diagram.LEGEND_NODE)) == ["a", "s.k"]


def test_a_failing_dot_program_is_an_error_not_a_crash(tmp_path, monkeypatch, capsys):
    """`dot` refusing the source (exit 1): said with what it printed, exit 2, no traceback."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "dot"
    fake.write_text("#!/bin/sh\necho 'Error: <stdin>: syntax error in line 1' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", str(bin_dir))
    out = tmp_path / "nested.svg"
    assert main(["graph", NESTED, "-o", str(out)]) == 2
    stderr = capsys.readouterr().err
    assert "internal error" not in stderr and "Traceback" not in stderr
    assert f"{out}: the graphviz program 'dot' failed: Error: <stdin>: syntax error" in stderr
    assert not out.exists()


def test_internal_node_ids_are_no_block_or_domain_name(tmp_path):
    """A block named like a legend node, a domain named like the legend's dashed-edge point:
    every node is its own, the block drawn as a block, the legend as a legend."""
    graph = build_file(graph_file(tmp_path, """blockflow: 1
domains:
  a: {period: 1ms}
  fast: {period: 1ms, default: true}
run: {duration: 3ms}
blocks:
  legend_fast: {type: step, params: {time: 1ms}}
  x: {type: step, params: {time: 1ms}, domain: a}
"""))
    dot = diagram.diagram(graph)
    nodes = declared_nodes(dot)
    assert len(nodes) == len(set(nodes)) == len(graph.blocks) + len(graph.domains) + 2
    blocks = [node for node in nodes if node in graph.blocks]
    assert sorted(blocks) == ["legend_fast", "x"]
    legend = [line for line in dot.body if "domain " in line and "->" not in line]
    assert len(legend) == 2 and not any("legend_fast" in line for line in legend)


def test_a_block_named_safety_is_not_the_safety_system(tmp_path):
    graph = build_file(graph_file(tmp_path, """blockflow: 1
domains:
  control: {period: 1ms}
run: {duration: 3ms}
blocks:
  safety: {type: step, params: {time: 1ms}}
  g: {type: gain, params: {k: 2.0}, inputs: {u: safety.y}}
"""))
    assert graph.safety is None
    dot = diagram.diagram(graph)
    lines = {line.split(" [")[0].strip().strip('"'): line for line in dot.body
             if " [" in line and "->" not in line}
    assert "shape=octagon" not in lines["safety"] and "step" in lines["safety"]
    assert "safety levels" not in dot.source and "(gated)" not in dot.source
    assert "y→u" in dot.source                           # an ordinary connection's label
