"""blockflow/digraph.py against networkx on random directed graphs.

The builder orders and checks graphs with its own small digraph (networkx's import was a
third of the start-up budget); networkx, a test dependency, is the reference here.
"""

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blockflow.digraph import (Digraph, find_cycle, shortest_path, strongly_connected,
                               topological_order)


@st.composite
def digraphs(draw, acyclic=False):
    n = draw(st.integers(1, 12))
    pairs = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1))
    edges = draw(st.lists(pairs, max_size=3 * n))
    if acyclic:                                   # edges only from a lower to a higher rank
        rank = draw(st.permutations(range(n)))
        edges = [(a, b) for a, b in edges if rank[a] < rank[b]]
    order = draw(st.permutations(range(n)))       # insertion order of the nodes
    ours, theirs = Digraph(), nx.MultiDiGraph()
    for node in order:
        ours.add_node(node)
        theirs.add_node(node)
    for a, b in edges:
        ours.add_edge(a, b)
        theirs.add_edge(a, b)
    return ours, theirs


def is_cycle(graph: Digraph, nodes: list) -> bool:
    return bool(nodes) and all(graph.has_edge(a, b) for a, b in zip(nodes, nodes[1:] + nodes[:1]))


@settings(max_examples=200, deadline=None)
@given(digraphs())
def test_components_and_cycles_are_networkx_s(pair):
    ours, theirs = pair
    components = strongly_connected(ours)
    assert sorted(map(sorted, components)) == sorted(map(sorted, nx.strongly_connected_components(theirs)))
    for component in components:
        looped = len(component) > 1 or ours.has_edge(*(2 * tuple(component)))
        if looped:
            cycle = find_cycle(ours, component)
            assert is_cycle(ours, cycle) and set(cycle) <= component
        else:
            with pytest.raises(ValueError):
                find_cycle(ours, component)


@settings(max_examples=200, deadline=None)
@given(digraphs(acyclic=True), st.randoms(use_true_random=False))
def test_topological_order_is_networkx_s_lexicographic_one(pair, random):
    ours, theirs = pair
    keys = {node: random.random() for node in ours.nodes}
    assert topological_order(ours, keys.__getitem__) == list(
        nx.lexicographical_topological_sort(theirs, key=keys.__getitem__))


@settings(max_examples=100, deadline=None)
@given(digraphs())
def test_a_cycle_has_no_topological_order(pair):
    ours, theirs = pair
    if nx.is_directed_acyclic_graph(theirs):
        assert len(topological_order(ours, lambda node: node)) == len(ours)
    else:
        with pytest.raises(ValueError, match="cycle"):
            topological_order(ours, lambda node: node)


@settings(max_examples=200, deadline=None)
@given(digraphs(), st.data())
def test_shortest_path_has_networkx_s_length(pair, data):
    ours, theirs = pair
    src, dst = data.draw(st.sampled_from(list(ours.nodes))), data.draw(st.sampled_from(list(ours.nodes)))
    path = shortest_path(ours, src, dst)
    if not nx.has_path(theirs, src, dst):
        assert path is None
        return
    assert path[0] == src and path[-1] == dst
    assert all(ours.has_edge(a, b) for a, b in zip(path, path[1:]))
    assert len(path) - 1 == nx.shortest_path_length(theirs, src, dst)
