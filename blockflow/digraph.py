"""A small directed graph: what the builder needs, without importing networkx (0.1 s).

Nodes and edges keep their insertion order, so every algorithm here is deterministic: the
order of the blocks in the file decides ties.
"""

from __future__ import annotations

import heapq
from collections import deque
from collections.abc import Callable, Hashable


class Digraph:
    """Nodes with attributes, edges (several between two nodes allowed) with attributes."""

    def __init__(self):
        self.nodes: dict[Hashable, dict] = {}
        self.edges: list[tuple[Hashable, Hashable, dict]] = []
        self.successors: dict[Hashable, dict[Hashable, None]] = {}

    def add_node(self, node, **attrs) -> None:
        if node in self.nodes:
            self.nodes[node].update(attrs)
        else:
            self.nodes[node] = attrs
            self.successors[node] = {}

    def add_edge(self, src, dst, **attrs) -> None:
        nodes = self.nodes
        if src not in nodes:
            self.add_node(src)
        if dst not in nodes:
            self.add_node(dst)
        self.edges.append((src, dst, attrs))
        self.successors[src][dst] = None

    def has_edge(self, src, dst) -> bool:
        return dst in self.successors.get(src, ())

    def __contains__(self, node) -> bool:
        return node in self.nodes

    def __len__(self) -> int:
        return len(self.nodes)


def acyclic(nodes, edges) -> bool:
    """Do the `edges` (src, dst, ...) between `nodes` form no cycle? Kahn's algorithm on
    plain counts: the cheap check before looking for the cycles themselves."""
    indegree = dict.fromkeys(nodes, 0)
    successors: dict = {}
    for src, dst, *_ in edges:
        indegree[dst] += 1
        successors.setdefault(src, []).append(dst)
    ready = [node for node, count in indegree.items() if count == 0]
    done = 0
    while ready:
        node = ready.pop()
        done += 1
        for child in successors.get(node, ()):
            indegree[child] -= 1
            if indegree[child] == 0:
                ready.append(child)
    return done == len(indegree)


def strongly_connected(graph: Digraph) -> list[set]:
    """The strongly connected components (Tarjan's algorithm, iterative)."""
    index: dict = {}
    low: dict = {}
    stack: list = []
    on_stack: set = set()
    components: list[set] = []
    for root in graph.nodes:
        if root in index:
            continue
        work = [(root, iter(graph.successors[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph.successors[child])))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component = set()
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.add(member)
                        if member == node:
                            break
                    components.append(component)
    return components


def find_cycle(graph: Digraph, within: set) -> list:
    """The nodes of one cycle inside `within` (a strongly connected component), in order:
    depth first from its first node in graph order, the first edge back closes it."""
    start = next(node for node in graph.nodes if node in within)
    path, position = [start], {start: 0}
    work = [iter([c for c in graph.successors[start] if c in within])]
    done: set = set()
    while work:
        for child in work[-1]:
            if child in position:
                return path[position[child]:]
            if child not in done:
                position[child] = len(path)
                path.append(child)
                work.append(iter([c for c in graph.successors[child] if c in within]))
                break
        else:
            work.pop()
            node = path.pop()
            del position[node]
            done.add(node)
    raise ValueError("no cycle")


def topological_order(graph: Digraph, key: Callable) -> list:
    """Every node after its predecessors; among the nodes ready at once, the smallest key
    first (Kahn's algorithm with a heap)."""
    indegree = {node: 0 for node in graph.nodes}
    for node, children in graph.successors.items():
        for child in children:
            indegree[child] += 1
    ready = [(key(node), i, node) for i, node in enumerate(graph.nodes) if indegree[node] == 0]
    order_of = {node: i for i, node in enumerate(graph.nodes)}
    heapq.heapify(ready)
    order = []
    while ready:
        _, _, node = heapq.heappop(ready)
        order.append(node)
        for child in graph.successors[node]:
            indegree[child] -= 1
            if indegree[child] == 0:
                heapq.heappush(ready, (key(child), order_of[child], child))
    if len(order) != len(graph.nodes):
        raise ValueError("the graph has a cycle")
    return order


def topological_indices(keys: list, edges) -> list[int]:
    """`topological_order` for the nodes 0..len(keys)-1 and the (src, dst) pairs `edges`,
    smallest `keys[node]` first among the ready ones: plain lists, no Digraph (a domain of
    20,000 blocks is ordered in a few MB)."""
    count = len(keys)
    indegree = [0] * count
    successors: list = [None] * count
    for src, dst in edges:
        indegree[dst] += 1
        if successors[src] is None:
            successors[src] = [dst]
        else:
            successors[src].append(dst)
    ready = [(keys[node], node) for node in range(count) if indegree[node] == 0]
    heapq.heapify(ready)
    order = []
    while ready:
        _, node = heapq.heappop(ready)
        order.append(node)
        for child in successors[node] or ():
            indegree[child] -= 1
            if indegree[child] == 0:
                heapq.heappush(ready, (keys[child], child))
    if len(order) != count:
        raise ValueError("the graph has a cycle")
    return order


def shortest_path(graph: Digraph, src, dst) -> list | None:
    """The nodes of a shortest path src → dst (breadth first), or None."""
    before = {src: None}
    queue = deque([src])
    while queue:
        node = queue.popleft()
        if node == dst:
            path = [node]
            while before[path[-1]] is not None:
                path.append(before[path[-1]])
            return path[::-1]
        for child in graph.successors.get(node, ()):
            if child not in before:
                before[child] = node
                queue.append(child)
    return None
