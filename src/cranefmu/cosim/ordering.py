"""Default Gauss-Seidel stepping order of a system, from its connection graph.

Strongly connected components (loops) in topological order, sources first; inside a loop
the FMU with the fewest inputs fed from inside that loop goes first (ties by instance
name), it is removed and the rest of the loop is ordered the same way. For
trajectory -> plant -> controller this steps trajectory, plant, controller: the controller
reads the measurement and reference of ``t_k + h`` and its command acts in the next step
without an extra delay (docs/ARCHITECTURE.md, "Timing in a loop").
"""

from __future__ import annotations

from collections.abc import Iterable

from .system import Connection


def _sccs(nodes: list[str], edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components (Tarjan), each sorted by name."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    for n in sorted(nodes):
        if n not in index:
            visit(n)
    return out


def stepping_order(instances: Iterable[str], connections: Iterable[Connection]) -> list[str]:
    """Default Gauss-Seidel order (module docstring).

    Args:
        instances: Instance names.
        connections: Resolved connections.

    Returns:
        Every instance once: components in topological order (sources first, ties by
        name); inside a loop the instance with the fewest inputs fed from inside the loop
        first (ties by name), then the rest of the loop ordered recursively.
    """
    conns = list(connections)
    nodes = sorted(set(instances))

    def order(sub: list[str]) -> list[str]:
        subset = set(sub)
        edges: dict[str, set[str]] = {n: set() for n in sub}
        n_in: dict[str, int] = dict.fromkeys(sub, 0)
        for c in conns:
            if c.src_inst in subset and c.dst_inst in subset:
                edges[c.src_inst].add(c.dst_inst)
                n_in[c.dst_inst] += 1
        comps = _sccs(sub, edges)
        comp_of = {n: i for i, comp in enumerate(comps) for n in comp}
        deps: dict[int, set[int]] = {i: set() for i in range(len(comps))}
        for a, bs in edges.items():
            for b in bs:
                if comp_of[a] != comp_of[b]:
                    deps[comp_of[b]].add(comp_of[a])
        done: list[int] = []
        remaining = set(range(len(comps)))
        result: list[str] = []
        while remaining:
            # Kahn's algorithm, ties broken by the component's first name.
            ready = sorted((i for i in remaining if deps[i] <= set(done)),
                           key=lambda i: comps[i][0])
            i = ready[0]
            remaining.discard(i)
            done.append(i)
            comp = comps[i]
            if len(comp) == 1:
                result.extend(comp)
            else:
                first = min(comp, key=lambda n: (n_in[n], n))
                result.append(first)
                result.extend(order([n for n in comp if n != first]))
        return result

    return order(nodes)

