"""The block diagram of a built graph, drawn with graphviz (`blockflow graph`).

As the thesis draws the control system (Fig. 57): signals flow left to right (rankdir LR),
one box per block, one cluster per subsystem (`depth` collapses the subsystems nested
deeper than it into one node each), nodes filled with their time domain's colour (a legend
lists the domains and periods), edges labelled `port [shape]` (`src→dst` when the names
differ; no shape: a scalar). Marked: a connection into another time domain (a transition's
input, dashed, with the transition block drawn as an arrow box) and the outputs the safety
system gates (the safety block, an octagon, with red edges to the inputs it drives).
"""

from __future__ import annotations

import os

import graphviz

from .units import format_seconds

PALETTE = ("#a6cee3", "#fdbf6f", "#b2df8a", "#fb9a99", "#cab2d6", "#ffff99", "#8dd3c7",
           "#bebada")
"""Fill colours of the time domains, in the order the graph declares them."""
GATE_COLOUR = "#d62728"
LEGEND = "cluster_legend"
LEGEND_NODE = "legend/"
"""The legend's node IDs start so: a '/' no block name (identifiers joined by '.') has."""
SUBSYSTEM_CLUSTER = "cluster_sub:"
"""Cluster names: this prefix and the subsystem's full name (`cluster_sub:control.pendulum`)."""


def diagram(graph, depth: int | None = None) -> graphviz.Digraph:
    """The graphviz Digraph of a built `graph.Graph`; `depth`: how many levels of
    subsystems to open (0: every top-level subsystem is one node; None: all)."""
    loaded = graph.loaded
    colours = {name: PALETTE[i % len(PALETTE)] for i, name in enumerate(graph.domains)}
    tree = _subsystems(loaded.scope)
    node_of = {name: _representative(name, tree, depth) for name in graph.blocks}
    gated = set(graph.safety.plan.gates) if graph.safety is not None else set()
    safety = _safety_name(graph)

    dot = graphviz.Digraph(name=_text(loaded.spec.name or os.path.basename(loaded.path)))
    dot.attr(rankdir="LR", compound="true", fontname="Helvetica", fontsize="11",
             label=_text(f"{loaded.spec.name or loaded.path}  ({loaded.path})"), labelloc="t")
    dot.attr("node", shape="box", style="filled,rounded", fontname="Helvetica", fontsize="10")
    dot.attr("edge", fontname="Helvetica", fontsize="8")

    members: dict[str, dict[str, set[str]]] = {}   # node → its blocks' domains
    for name, node in node_of.items():
        members.setdefault(node, {}).setdefault(graph.domain_of[name], set()).add(name)
    contents: dict[str, list[str]] = {}            # innermost open cluster → nodes in it
    for node in members:
        contents.setdefault(_parent(node, tree), []).append(node)

    def add(prefix: str, container) -> None:
        for node in contents.get(prefix, ()):
            container.node(node, **_node_attrs(graph, node, tree, members[node], colours,
                                               safety))
        for child in tree.get(prefix, {}).get("children", ()):
            if child in contents or _has_content(child, tree, contents):
                if child in members:          # collapsed: a node, drawn above
                    continue
                with container.subgraph(name=SUBSYSTEM_CLUSTER + child) as cluster:
                    info = tree[child]
                    cluster.attr(label=_text(f"{child.rpartition('.')[2]}  ({info['file']})"),
                                 style="rounded", color="grey40", fontsize="10")
                    add(child, cluster)

    add("", dot)
    _edges(dot, graph, node_of, gated, safety)
    _legend(dot, graph, colours, bool(gated))
    return dot


def _text(text: str) -> str:
    """`text` as graphviz is to show it: its backslashes literal (a trailing one ends no
    quoted string), `<…>` no HTML."""
    return graphviz.escape(text)


def _safety_name(graph) -> str | None:
    """The block name of the graph's own safety system (None: the graph has none)."""
    if graph.safety is None:
        return None
    return next(name for name, block in graph.blocks.items() if block is graph.safety)


def _subsystems(scope) -> dict[str, dict]:
    """Subsystem full name → {'file', 'children' (full names), 'level' (1: top-level)};
    '' is the top file."""
    tree: dict[str, dict] = {}

    def walk(scope, name: str, level: int) -> None:
        children = [f"{name}.{local}" if name else local for local in scope.subsystems]
        tree[name] = {"file": os.path.basename(scope.doc.path), "children": children,
                      "level": level}
        for local, child in scope.subsystems.items():
            walk(child, f"{name}.{local}" if name else local, level + 1)

    walk(scope, "", 0)
    return tree


def _representative(block: str, tree: dict, depth: int | None) -> str:
    """The node a block is drawn as: itself, or the outermost collapsed subsystem around it."""
    parts = block.split(".")
    for level in range(1, len(parts)):
        prefix = ".".join(parts[:level])
        if prefix not in tree:
            break
        if depth is not None and level > depth:
            return prefix
    return block


def _parent(node: str, tree: dict) -> str:
    """The innermost subsystem that contains `node` ('' for the top file)."""
    prefix = node.rpartition(".")[0]
    while prefix and prefix not in tree:
        prefix = prefix.rpartition(".")[0]
    return prefix


def _has_content(prefix: str, tree: dict, contents: dict) -> bool:
    return prefix in contents or any(_has_content(c, tree, contents)
                                     for c in tree[prefix]["children"])


def _node_attrs(graph, node: str, tree: dict, domains: dict[str, set], colours,
                safety: str | None) -> dict:
    local = node.rpartition(".")[2]
    fill = ":".join(colours[d] for d in domains)
    attrs = {"fillcolor": fill, "tooltip": _text(node)}
    if len(domains) > 1:
        attrs["style"] = "filled,rounded"
        attrs["gradientangle"] = "90"
    if node in tree:                                   # a collapsed subsystem
        count = sum(len(blocks) for blocks in domains.values())
        split = (": " + ", ".join(f"{len(blocks)} {d}" for d, blocks in domains.items())
                 if len(domains) > 1 else "")
        attrs.update(label=_text(f"{local}\nsubsystem {tree[node]['file']}\n{count} blocks"
                                 f"{split}"),
                     shape="box3d", style="filled")
        return attrs
    block = graph.blocks[node]
    if node == safety:
        attrs.update(label=_text(f"{local}\nsafety levels"), shape="octagon", style="filled",
                     color=GATE_COLOUR, penwidth="2")
    elif getattr(block, "transition", False):
        attrs.update(label=_text(f"{local}\n{block.type_name}"), shape="cds", style="filled")
    else:
        attrs["label"] = _text(f"{local}\n{block.type_name}")
    return attrs


def _shape_text(shape) -> str:
    return "" if not shape else f" [{'×'.join(str(n) for n in shape)}]"


def _edges(dot, graph, node_of: dict, gated: set, safety: str | None) -> None:
    shapes = {signal.name: signal.shape for block in graph.blocks.values()
              for signal in block.output_signals}
    drawn = set()
    for src, dst, attrs in graph.dependencies.edges:
        src_port, dst_port = attrs["src_port"], attrs["dst_port"]
        if (dst, dst_port) in gated and src != safety:
            continue                        # the block reads the safety system's gate instead
        tail, head = node_of[src], node_of[dst]
        if tail == head:
            continue                        # inside a collapsed subsystem
        name = src_port if src_port == dst_port or src == safety else f"{src_port}→{dst_port}"
        label = name + _shape_text(shapes.get(f"{src}.{src_port}"))
        style = {}
        if src == safety and dst != safety:
            style = {"color": GATE_COLOUR, "fontcolor": GATE_COLOUR, "penwidth": "2"}
            label += " (gated)"
        elif graph.domain_of[src] != graph.domain_of[dst]:
            style = {"style": "dashed", "penwidth": "2"}
            label += f"\n{graph.domain_of[src]} → {graph.domain_of[dst]}"
        key = (tail, head, label)
        if key in drawn:
            continue
        drawn.add(key)
        dot.edge(tail, head, label=_text(label), **style)


def _legend(dot, graph, colours: dict, gated: bool) -> None:
    with dot.subgraph(name=LEGEND) as legend:
        legend.attr(label="legend", style="rounded", color="grey60", fontsize="10")
        previous = None
        for name, domain in graph.domains.items():
            node = LEGEND_NODE + name       # an identifier: no '.' as the points below have
            legend.node(node, label=_text(f"domain {name}\n{format_seconds(domain.period)}"),
                        fillcolor=colours[name], shape="box", style="filled,rounded")
            if previous is not None:
                legend.edge(previous, node, style="invis")
            previous = node
        transition = (LEGEND_NODE + "transition.tail", LEGEND_NODE + "transition.head")
        for point in transition:
            legend.node(point, label="", shape="point", width="0.05")
        legend.edge(*transition, label="into another domain", style="dashed", penwidth="2")
        if gated:
            gate = (LEGEND_NODE + "gate.tail", LEGEND_NODE + "gate.head")
            for point in gate:
                legend.node(point, label="", shape="point", width="0.05")
            legend.edge(*gate, label="gated by the safety levels", color=GATE_COLOUR,
                        fontcolor=GATE_COLOUR, penwidth="2")


FORMATS = ("svg", "png", "pdf", "dot")
INSTALL = ("install graphviz (the program 'dot'): apt-get install graphviz, dnf install "
           "graphviz, brew install graphviz, or https://graphviz.org/download/")


def write(dot: graphviz.Digraph, path: str) -> tuple[str, bool]:
    """Write the diagram to `path` (its extension: svg, png, pdf or dot). Returns (the file
    written, whether it is the one asked for): without the program `dot` it writes the
    `.dot` source beside it instead."""
    extension = os.path.splitext(path)[1].lstrip(".").lower()
    if extension not in FORMATS:
        raise ValueError(f"{path}: the extension picks the format: one of "
                         f"{', '.join('.' + f for f in FORMATS)}")
    if extension == "dot":
        _write_text(path, dot.source)
        return path, True
    try:
        data = dot.pipe(format=extension)
    except graphviz.ExecutableNotFound:
        source = os.path.splitext(path)[0] + ".dot"
        _write_text(source, dot.source)
        return source, False
    except graphviz.CalledProcessError as error:      # the run failed (exit 2), no traceback
        said = (error.stderr or b"").decode("utf-8", "replace").strip()
        raise OSError(f"{path}: the graphviz program 'dot' failed: {said or error}") from None
    with open(path, "wb") as handle:
        handle.write(data)
    return path, True


def _write_text(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(text)
