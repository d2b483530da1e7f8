"""The connection graph of a system: which outputs feed through, the Gauss-Seidel
stepping order and the direct-feedthrough loops (the rules are in
orchestrator.engine.master's docstring)."""


from .errors import ConfigError
from .lazylog import Logger

log = Logger("orchestrator.engine.master")


def feedthrough_kind(model, output):
    """'yes' (declared to depend on inputs), 'no' (declared not to) or 'unknown'."""
    deps = model.feedthrough(output)
    if deps is None:
        return "unknown"
    return "yes" if deps else "no"


def _has_path(adj, a, b):
    stack, seen = [a], {a}
    while stack:
        n = stack.pop()
        if n == b:
            return True
        for m in adj.get(n, ()):
            if m not in seen:
                seen.add(m)
                stack.append(m)
    return False


def gauss_seidel_order(system, models, order=None):
    """Component stepping order for Gauss-Seidel (see the module docstring)."""
    names = list(system.components)
    if order is not None:
        order = list(order)
        if sorted(order) != sorted(names):
            raise ConfigError(f"Gauss-Seidel order {order} must list each component once: "
                              f"{', '.join(names)}")
        return order
    constraints = {"feedthrough": [], "discrete": [], "unknown": [], "continuous": []}
    for c in system.connections:
        if c.start_element == c.end_element:
            continue
        model = models.get(c.start_element)
        var = model.variable(c.start_connector) if model is not None else None
        kind = feedthrough_kind(model, c.start_connector) if var is not None else "unknown"
        if kind == "yes":
            constraints["feedthrough"].append((c.start_element, c.end_element))
        elif var is not None and var.variability == "discrete":
            constraints["discrete"].append((c.start_element, c.end_element))
        elif kind == "unknown":
            constraints["unknown"].append((c.start_element, c.end_element))
        else:
            constraints["continuous"].append((c.end_element, c.start_element))  # consumer first
    adj = {n: set() for n in names}
    for kind, pairs in constraints.items():
        for a, b in pairs:
            if b in adj[a]:
                continue
            if _has_path(adj, b, a):
                log.debug("Gauss-Seidel order: constraint %s before %s (%s) skipped: cycle",
                          a, b, kind)
                continue
            adj[a].add(b)
    indeg = {n: 0 for n in names}
    for a in names:
        for b in adj[a]:
            indeg[b] += 1
    result, ready = [], [n for n in names if indeg[n] == 0]
    while ready:
        ready.sort(key=names.index)
        n = ready.pop(0)
        result.append(n)
        for m in adj[n]:
            indeg[m] -= 1
            if indeg[m] == 0:
                ready.append(m)
    return result


def feedthrough_loops(system, models):
    """Direct-feedthrough (algebraic) loops: (declared, possible) lists of cycles, each a
    list of 'COMPONENT.VARIABLE' names closing on its first element."""
    out_edges = {}  # node -> list of (node, declared)
    inputs_of = {}
    for c in system.connections:
        out_edges.setdefault(c.start, []).append((c.end, True))
        inputs_of.setdefault(c.end_element, set()).add(c.end_connector)
    for c in system.connections:
        model = models.get(c.start_element)
        if model is None:
            continue
        deps = model.feedthrough(c.start_connector)
        for inp in inputs_of.get(c.start_element, ()):
            if deps is None or inp in deps:
                edge = (c.start, deps is not None)
                lst = out_edges.setdefault(f"{c.start_element}.{inp}", [])
                if edge not in lst:
                    lst.append(edge)

    def cycles(declared_only):
        found, seen_sets = [], set()
        nodes = sorted(out_edges)
        for start in nodes:
            stack = [(start, [start])]
            while stack:
                node, path = stack.pop()
                for nxt, declared in out_edges.get(node, ()):
                    if declared_only and not declared:
                        continue
                    if nxt == start:
                        key = frozenset(path)
                        if key not in seen_sets:
                            seen_sets.add(key)
                            found.append(path + [start])
                    elif nxt not in path and nxt > start:
                        stack.append((nxt, path + [nxt]))
        return found

    declared = cycles(True)
    declared_sets = {frozenset(c) for c in declared}
    possible = [c for c in cycles(False) if frozenset(c) not in declared_sets]
    # a loop only counts if it passes through at least one component's inside
    def internal(c):
        return any(a.split(".", 1)[0] == b.split(".", 1)[0] for a, b in zip(c, c[1:], strict=False))
    return [c for c in declared if internal(c)], [c for c in possible if internal(c)]
