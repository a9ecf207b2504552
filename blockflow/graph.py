"""Loaded spec → validated graph of blocks → instantiated blocks, ordered per domain.

Everything that need not happen per tick happens here, once: types resolved, params
validated, ports bound to the producers' Signals, shapes checked, domains checked, the
execution order of every domain fixed by a topological sort of the data dependencies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import needs, registry, stamps
from .digraph import Digraph, acyclic, find_cycle, strongly_connected, topological_indices
from .block import Block, PortSpec, instantiate
from .errors import ConfigError, Problems, did_you_mean, no_output
from .load import FlatBlock, LoadedGraph, Source, contains_undefined, load
from .signal import Signal
from .spec import DomainSpec, validate
from .units import to_ns

SHAPE_PASSES = 64


@dataclass
class Domain:
    name: str
    spec: DomainSpec
    period_ns: int
    order: list[Block] = field(default_factory=list)
    """Blocks whose step() runs in this domain, in execution order."""
    calls: list = field(default_factory=list)
    """The per-tick call list: steps, transition writes, updates (filled by build)."""

    @property
    def period(self) -> float:
        return self.period_ns * 1e-9


@dataclass
class Graph:
    loaded: LoadedGraph
    blocks: dict[str, Block]
    domains: dict[str, Domain]
    connections: list
    """(dst block, dst port, Source) of every connection, in build order."""
    domain_of: dict[str, str]
    safety: object = None

    @cached_property
    def dependencies(self) -> Digraph:
        """Nodes: block names; edges: connections (src_port, dst_port) between them. Built
        when first asked for (the diagram, the safety plan): validate needs no copy of the
        connections as a graph (16 MB for 20,000 blocks)."""
        return _dependencies(self.domain_of, self.connections)

    def signal(self, reference: str) -> Signal:
        """The output Signal 'block.port': a flattened name (`control.odometry.pose`) or a
        name as the top file sees it (`control.pose`, a subsystem's exposed output)."""
        name, _, port = reference.rpartition(".")
        block = self.blocks.get(name)
        if block is None and self.loaded.scope is not None:
            source = self.loaded.resolve(reference)
            name, port = source.block, source.port
            block = self.blocks.get(name)
        if block is None:
            raise KeyError(f"no block '{name}'{did_you_mean(name, self.blocks)}")
        reference = f"{name}.{port}"
        for signal in block.output_signals:
            if signal.name == reference:
                return signal
        raise KeyError(f"block '{name}' has no output '{port}'")


@dataclass
class _Node:
    flat: FlatBlock
    cls: type[Block]
    params: object
    inputs: list[PortSpec]
    outputs: list[PortSpec]
    domain: str


def build(loaded: LoadedGraph, *, safety: bool = True, stamps_per_block: bool = False) -> Graph:
    """Validate and instantiate; raise ConfigError listing every problem found.

    `stamps_per_block`: stamp each block's outputs after its own step (the readable path
    of `blockflow.stamps`, which the tests hold the planned per-domain path to)."""
    problems = Problems()
    problems.items.extend(loaded.problems)
    if safety and loaded.safety is not None:
        problems.items.extend(loaded.safety.problems)    # the levels file, its references
    domains = _domains(loaded, problems)
    nodes = _nodes(loaded, domains, problems)
    connections = _connect(nodes, problems)
    _check_recorded(nodes, loaded.record, problems)
    needs.check(nodes, loaded, domains, problems)
    # a loop among the valid blocks and connections is one whatever else is wrong: said with
    # the problems so far, which then stop the build (the shapes would only echo them);
    # without them the shapes and domains are checked too, all said at once
    earlier = bool(problems.items)
    looped = _check_loops(nodes, connections, problems)
    if earlier:
        problems.raise_if_any()
    shapes = _infer_shapes(nodes, connections, problems, quiet=looped)
    _check_shapes(nodes, connections, shapes, problems)
    _check_domains(nodes, connections, problems)
    problems.raise_if_any()
    plan = None
    if safety and loaded.safety is not None:
        from .safety.plan import prepare      # checks the levels file against the graph
        plan = prepare(loaded.safety, nodes, connections, shapes, domains)
    graph, connected = _instantiate(loaded, nodes, connections, shapes, domains, problems,
                                    plan.gates if plan else {})
    problems.raise_if_any()
    extra = plan.attach(graph) if plan else None
    if loaded.spec.plots:
        from .plot import check           # the figures' signals, against the built graph
        check(graph, problems)
        problems.raise_if_any()
    _order(nodes, connections, graph.blocks, domains, extra)
    _stamp(nodes, graph.blocks, connected, domains, stamps_per_block)
    return graph


def build_file(path: str, overrides: dict | None = None, *, safety: bool = True,
               stamps_per_block: bool = False) -> Graph:
    return build(load(path, overrides), safety=safety, stamps_per_block=stamps_per_block)


# ---- stages -------------------------------------------------------------------------

def _domains(loaded: LoadedGraph, problems: Problems) -> dict[str, Domain]:
    domains = {}
    for name, spec in loaded.spec.domains.items():
        domains[name] = Domain(name, spec, to_ns(spec.period))
        if domains[name].period_ns <= 0:
            problems.add(loaded.doc.mark(("domains", name, "period")),
                         f"domain '{name}': period must be at least 1 ns")
    defaults = [name for name, spec in loaded.spec.domains.items() if spec.default]
    if len(defaults) > 1:
        problems.add(loaded.doc.mark(("domains", defaults[1], "default")),
                     f"domains {', '.join(defaults)}: only one may be 'default: true'")
    if not domains:
        problems.add(loaded.doc.key_mark(("blocks",)),
                     "no time domains declared: add e.g. 'domains: {control: {period: 1ms}}'")
    return domains


def _nodes(loaded: LoadedGraph, domains: dict[str, Domain], problems: Problems) -> dict[str, _Node]:
    nodes = {}
    shared: dict = {}
    default = next((n for n, d in domains.items() if d.spec.default), None)
    if len(domains) == 1:
        default = next(iter(domains))
    for name, flat in loaded.blocks.items():
        cls = registry.get(flat.spec.type)
        if cls is None:
            known = registry.all_types()
            problems.add(flat.mark("type"), f"block '{name}': unknown block type "
                                            f"'{flat.spec.type}'{did_you_mean(flat.spec.type, known)}")
            continue
        domain = flat.domain
        if domain is None:
            if default is not None:
                domain = default
            else:
                problems.add(flat.mark(),
                             f"block '{name}': no 'domain:' given (one of: {', '.join(domains)}; "
                             f"or mark one domain 'default: true')")
                continue
        elif domain not in domains:
            where = _domain_mark(flat)
            problems.add(where, f"block '{name}': undeclared time domain '{domain}'"
                                f"{did_you_mean(domain, domains)}; declared: {', '.join(domains)}")
            continue
        if loaded.problems and contains_undefined(flat.spec.params):   # (none without)
            continue  # the undefined ${...} was reported where it is written
        params, found = validate(cls.Params, flat.spec.params, flat.doc, flat.path + ("params",),
                                 context=f"block '{name}' ({flat.spec.type}): params: ",
                                 origin=flat.origin)
        problems.items.extend(found)
        if params is None:
            continue
        try:
            inputs, outputs = cls.ports(params)
        except (ValueError, TypeError) as error:
            problems.add(flat.mark("params"), f"block '{name}' ({flat.spec.type}): {error}")
            continue
        nodes[name] = _Node(flat, cls, params, _shared(inputs, shared), _shared(outputs, shared),
                            domain)
    return nodes


def _shared(specs: list[PortSpec], seen: dict) -> list[PortSpec]:
    """One list for equal port lists (the ports of 10,000 scalar gains are the same: 8 MB
    once kept per block). Nothing changes a PortSpec after `ports()` made it."""
    try:
        key = tuple((s.name, s.shape, s.like, s.doc, s.unit, type(s.default), s.default,
                     s.stamp, s.components, s.finite) for s in specs)
        return seen.setdefault(key, specs)
    except TypeError:                  # an unhashable shape or default (an array)
        return specs


def _domain_mark(flat: FlatBlock):
    """Where the block's domain was written: its own `domain:` or an including subsystem's."""
    block = flat
    while block is not None and not block.spec.domain:
        block = block.scope.block if block.scope is not None else None
    return block.mark("domain") if block is not None else flat.mark()


Connection = tuple[str, str, Source]  # (dst block, dst port, source)


def _connect(nodes: dict[str, _Node], problems: Problems) -> list[Connection]:
    connections = []
    for name, node in nodes.items():
        declared = {p.name for p in node.inputs}
        for port, source in node.flat.inputs.items():
            if port not in declared:
                problems.add(node.flat.key_mark("inputs", port),
                             f"block '{name}' ({node.flat.spec.type}) has no input '{port}'"
                             f"{did_you_mean(port, declared)}; inputs: {', '.join(declared) or 'none'}")
        for spec in node.inputs:
            source = node.flat.inputs.get(spec.name)
            if source is None:
                if spec.default is None and spec.name not in node.flat.bad_inputs:
                    problems.add(node.flat.mark(), f"block '{name}': input '{spec.name}' is not connected")
                continue
            producer = nodes.get(source.block)
            if producer is None:
                continue  # its own problem was reported
            outputs = [p.name for p in producer.outputs]
            if source.port not in outputs:
                problems.add(source.mark, f"block '{name}': input '{spec.name}': " + no_output(
                    source.block, producer.flat.spec.type, source.port, outputs))
                continue
            connections.append((name, spec.name, source))
    return connections


def _check_recorded(nodes, record, problems) -> None:
    """Each `record:` entry names an output of its block (the block was found when loaded)."""
    for source in record:
        producer = nodes.get(source.block)
        if producer is None:
            continue                 # not a block of the graph's own (the safety system)
        outputs = [p.name for p in producer.outputs]
        if source.port not in outputs:
            problems.add(source.mark, "record: " + no_output(
                source.block, producer.flat.spec.type, source.port, outputs))


def _default_shape(spec: PortSpec):
    return np.shape(spec.default) if spec.default is not None else (spec.shape or ())


def _infer_shapes(nodes, connections, problems, quiet=frozenset()) -> dict[tuple[str, str], tuple | None]:
    """Output shapes, propagating `Output(like=input)` through the graph (no message for the
    blocks in `quiet`: those on an algebraic loop, already reported)."""
    feeds = {(dst, port): source for dst, port, source in connections}
    shapes: dict[tuple[str, str], tuple | None] = {}
    pending = []
    for name, node in nodes.items():
        for out in node.outputs:
            if out.like is None:
                shapes[(name, out.name)] = out.shape
            else:
                pending.append((name, out))
    for _ in range(SHAPE_PASSES):
        progress = False
        for name, out in list(pending):
            source = feeds.get((name, out.like))
            if source is None:
                spec = next(p for p in nodes[name].inputs if p.name == out.like)
                shapes[(name, out.name)] = _default_shape(spec)
            elif (source.block, source.port) in shapes:
                shapes[(name, out.name)] = shapes[(source.block, source.port)]
            else:
                continue
            pending.remove((name, out))
            progress = True
        if not progress:
            break
    for name, out in pending:
        if name in quiet:
            continue
        problems.add(nodes[name].flat.mark(), f"block '{name}': cannot infer the shape of output "
                                              f"'{out.name}' (it follows input '{out.like}' around a "
                                              f"loop); give the block's shape explicitly")
    return shapes


def _fmt(shape) -> str:
    return "scalar" if shape == () else f"shape {tuple(shape)}"


def _check_shapes(nodes, connections, shapes, problems) -> None:
    for dst, port, source in connections:
        expected = next(p.shape for p in nodes[dst].inputs if p.name == port)
        given = shapes.get((source.block, source.port))
        if expected is not None and given is not None and tuple(expected) != tuple(given):
            problems.add(source.mark, f"block '{dst}': input '{port}' expects {_fmt(expected)} but "
                                      f"'{source}' has {_fmt(given)}")


def _check_domains(nodes, connections, problems) -> None:
    source_domains: dict[str, set] = {}
    for dst, port, source in connections:
        here, there = nodes[dst].domain, nodes[source.block].domain
        if _source_input(nodes[dst].cls, port):
            source_domains.setdefault(dst, set()).add(there)
        elif here != there:
            problems.add(source.mark, f"block '{dst}' (domain '{here}'): input '{port}' reads "
                                      f"'{source}' from domain '{there}'; a connection across domains "
                                      f"must go through a transition block")
    for name, found in source_domains.items():
        if len(found) > 1:
            problems.add(nodes[name].flat.mark(), f"transition '{name}': inputs come from several "
                                                  f"domains ({', '.join(sorted(found))}); use one each")


def _dependencies(domain_of: dict[str, str], connections) -> Digraph:
    graph = Digraph()
    for index, (name, domain) in enumerate(domain_of.items()):
        graph.add_node(name, index=index, domain=domain)
    for dst, port, source in connections:
        graph.add_edge(source.block, dst, src_port=source.port, dst_port=port, mark=source.mark)
    return graph


def _ordering_edges(nodes, connections):
    """Edges that order steps: the consumer reads the input in step() in the same domain."""
    for dst, port, source in connections:
        node = nodes[dst]
        if node.cls.feedthrough and not _source_input(node.cls, port):
            yield source.block, dst, source


def _source_input(cls: type[Block], port: str) -> bool:
    """Is this input of a transition read by write() in the source domain? All of a
    transition's inputs are, unless its class lists them in `source_inputs`; the others are
    ordinary inputs of the block's own domain, read in step()."""
    if not cls.transition:
        return False
    names = getattr(cls, "source_inputs", None)
    return names is None or port in names


def _check_loops(nodes, connections, problems) -> set[str]:
    """Report every algebraic loop; return the blocks on them."""
    edges = list(_ordering_edges(nodes, connections))
    if acyclic(nodes, edges):
        return set()
    ordering = Digraph()
    for name in nodes:
        ordering.add_node(name)
    marks = {}
    for src, dst, source in edges:
        ordering.add_edge(src, dst)
        marks[(src, dst)] = source.mark
    looped: set[str] = set()
    for component in strongly_connected(ordering):
        if len(component) == 1 and not ordering.has_edge(*(2 * tuple(component))):
            continue
        looped |= component
        names = find_cycle(ordering, component)
        start = min(range(len(names)), key=lambda i: (nodes[names[i]].flat.mark(), i))
        names = names[start:] + names[:start]
        first_edge = (names[-1], names[0])
        problems.add(marks.get(first_edge, nodes[names[0]].flat.mark()),
                     "algebraic loop: " + " -> ".join(names + [names[0]])
                     + " (no block on the cycle has state that breaks it; insert a unit_delay "
                       "or an integrator)")
    return looped


def _output_signals(nodes, shapes) -> dict[str, dict[str, Signal]]:
    """Block → port → its output signal. The arrays of a time domain's vector outputs are
    views of one array, in the file's order: a recording of them copies a few pieces of
    memory per tick, not one per signal (`record.Group`). A block may still give an output
    another array."""
    ports = [(name, node.domain, out.name, shapes.get((name, out.name)))
             for name, node in nodes.items() for out in node.outputs]
    ports = [(name, domain, port, tuple(shape or ()), shape is not None)
             for name, domain, port, shape in ports]
    sizes: dict[str, int] = {}
    for _, domain, _, shape, _ in ports:
        sizes[domain] = sizes.get(domain, 0) + (math.prod(shape) if shape else 0)
    arenas = {domain: np.zeros(size) for domain, size in sizes.items()}
    used = dict.fromkeys(sizes, 0)
    outputs: dict[str, dict[str, Signal]] = {name: {} for name in nodes}
    for name, domain, port, shape, known in ports:
        value = None
        if shape:
            start = used[domain]
            used[domain] += math.prod(shape)
            value = arenas[domain][start:used[domain]].reshape(shape)
        outputs[name][port] = Signal(f"{name}.{port}", shape, value, shape_known=known)
    return outputs


def _instantiate(loaded, nodes, connections, shapes, domains, problems, gates) -> Graph:
    """Blocks with their inputs bound; `gates` (block, port) → Signal replaces the producer
    of inputs the safety system drives."""
    feeds = {(dst, port): source for dst, port, source in connections}
    outputs = _output_signals(nodes, shapes)
    blocks: dict[str, Block] = {}
    connected: dict[str, list[str]] = {}
    for name, node in nodes.items():
        inputs = {}
        for spec in node.inputs:
            source = feeds.get((name, spec.name))
            if (name, spec.name) in gates:
                inputs[spec.name] = gates[(name, spec.name)]
            elif source is None:
                default = spec.default
                value = float(default) if np.ndim(default) == 0 else np.array(default, dtype=float)
                inputs[spec.name] = Signal(f"{name}.{spec.name}:default", np.shape(value), value)
            else:
                inputs[spec.name] = outputs[source.block][source.port]
        connected[name] = [spec.name for spec in node.inputs
                           if (name, spec.name) in gates or (name, spec.name) in feeds]
        try:
            blocks[name] = instantiate(node.cls, name, node.params, inputs,
                                       domains[node.domain].period, outputs[name],
                                       (node.inputs, node.outputs))
        except ConfigError as error:      # a data file it reads (a world): where in that file
            problems.extend(error)
        except (ValueError, TypeError, KeyError) as error:
            problems.add(node.flat.mark(), f"block '{name}' ({node.flat.spec.type}): "
                                           f"{setup_error(error, node.cls)}")
        except Exception as error:
            if registry.in_library(node.cls):
                raise                         # a bug of blockflow's: the CLI says so
            problems.add(node.flat.mark(), f"block '{name}' ({node.flat.spec.type}): "
                                           f"{_raised_in(error)}")
    if problems:
        return None, None
    return Graph(loaded, blocks, domains, connections, {n: nodes[n].domain for n in nodes}), connected


def setup_error(error: ValueError | TypeError | KeyError, cls) -> str:
    """A block's refusal, as said: its message when that says what happened (a ValueError's,
    a TypeError's, a KeyError raised with a sentence); else with the type (`KeyError:
    'missing'`), and where for a block of the user's."""
    if isinstance(error, KeyError):
        arg = error.args[0] if len(error.args) == 1 else None
        if isinstance(arg, str) and " " in arg.strip():
            return arg                            # KeyError("no channel 'x'"): unquoted
    elif str(error):
        return str(error)
    return _named(error) if registry.in_library(cls) else _raised_in(error)


def _named(error: BaseException) -> str:
    """`KeyError: 'missing'` (the type alone when there is no message)."""
    return f"{type(error).__name__}: {error}" if str(error) else type(error).__name__


def _raised_in(error: BaseException) -> str:
    """What a block of the user's raised, and where: the innermost line of the traceback."""
    import traceback

    from .imports import _shown
    frames = traceback.extract_tb(error.__traceback__)
    where = f" (at {_shown(frames[-1].filename)}:{frames[-1].lineno})" if frames else ""
    return f"its set-up raised {_named(error)}{where}"


def _order(nodes, connections, blocks, domains, safety=None) -> None:
    """Fix each domain's call list: steps in topological order (file order breaks ties),
    then the writes of transitions fed from this domain (after their producers), then updates.
    The safety system (`safety`: its `name`, `domain`, the blocks it `reads` and `feeds`)
    steps after the blocks it reads and before the feedthrough blocks it feeds."""
    index = {name: i for i, name in enumerate(nodes)}
    if safety is not None:
        index[safety.name] = -1          # as early as its inputs allow
    for domain in domains.values():
        ids: dict[tuple[str, str], int] = {}      # ("step" | "write", block) → 0, 1, ...

        def node(kind: str, name: str) -> int:
            return ids.setdefault((kind, name), len(ids))

        for name, spec in nodes.items():
            if spec.domain == domain.name:
                node("step", name)
        edges = [(node("step", src), node("step", dst))
                 for src, dst, _ in _ordering_edges(nodes, connections)
                 if nodes[dst].domain == domain.name]
        edges += [(node("step", source.block), node("write", dst))
                  for dst, port, source in connections
                  if _source_input(nodes[dst].cls, port) and nodes[source.block].domain == domain.name]
        if safety is not None and safety.domain == domain.name:
            node("step", safety.name)
            edges += [(node("step", src), node("step", safety.name)) for src in safety.reads]
            edges += [(node("step", safety.name), node("step", dst)) for dst in safety.feeds
                      if nodes[dst].cls.feedthrough]
        labels = list(ids)
        order = [labels[i] for i in topological_indices(
            [(index[name], kind) for kind, name in labels], edges)]
        domain.order = [blocks[name] for kind, name in order if kind == "step"]
        calls = [blocks[name].step if kind == "step" else blocks[name].write for kind, name in order]
        calls += [b.update for b in domain.order if b.update is not None]
        domain.calls = calls


def _stamp(nodes, blocks, connected, domains, per_block: bool = False) -> None:
    """Put each domain's timestamp calls into its call list (see `blockflow.stamps`): the
    clock pass first, each "newest" call just before the step of the block that needs it."""
    if per_block:
        for domain in domains.values():
            for block in domain.order:
                if block.name in nodes:
                    step = block.step
                    block.step = stamps.stamping_step(block, connected[block.name])
                    domain.calls[domain.calls.index(step)] = block.step
        return
    outputs = {blocks[name]: [(signal, stamps.policy(node.cls, spec)) for signal, spec
                              in zip(blocks[name].output_signals, node.outputs)]
               for name, node in nodes.items()}
    inputs = {blocks[name]: [getattr(blocks[name], port) for port in ports]
              for name, ports in connected.items()}
    for domain in domains.values():
        clock, before = stamps.plan(domain.order, outputs, inputs)
        calls = list(domain.calls)
        for block, call in before:
            calls.insert(calls.index(block.step), call)
        domain.calls = ([clock] if clock is not None else []) + calls
