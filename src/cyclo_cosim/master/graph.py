"""The connection graph: checks, stepping order, one-step delays, algebraic loops.

Two graphs are derived from the same connections:

* the *variable graph* (nodes ``inst.var``): an edge for every connection ``a.y -> b.u`` and,
  inside each instance, ``b.u -> b.z`` for every output ``z`` that declares a dependency on
  ``u`` (direct feedthrough; an output without declared dependencies depends on all inputs, as
  FMI says). A cycle here is an algebraic loop: no order of get/set calls makes all values at one
  communication point consistent. It is reported with every instance and variable in it and the
  run is refused -- the master never breaks a loop silently. Without loops, the topological
  order of this graph is the order in which initialization propagates values.

* the *instance graph* gives the Gauss-Seidel stepping order. A connection into an input that
  has feedthrough to an output of its instance is *strong*: the consumer's outputs at t+h are
  only right if it steps after the producer. Other connections are *weak*: the consumer only
  integrates the input over the step, so reading last step's value is the ordinary
  sample-and-hold of a plant fed by a controller. The order is a topological sort that respects
  every strong edge and as many weak edges as possible (ties broken by declaration order, so
  the schedule is deterministic). Every connection from a later to an earlier instance carries
  a one-step delay, and ``Plan.delayed`` lists them. In Jacobi mode all connections are delayed.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import MasterError

ALGORITHMS = ("gauss-seidel", "jacobi")


def closest(name, names) -> str:
    """' (closest: a, b)' for a misspelt name, from ``difflib``; '' when nothing is close."""
    import difflib
    near = difflib.get_close_matches(name, list(names), n=3, cutoff=0.6)
    return f" (closest: {', '.join(near)})" if near else ""


@dataclass(frozen=True)
class Connection:
    src: str  # instance
    src_var: str
    dst: str
    dst_var: str
    # Value transform between the two ends (master/transform.py; None: the value is copied)
    # and whether differing units are converted/checked (master/units.py).
    transform: object = None
    unit_check: bool = True
    note: str = ""  # the scenario's description of the connection (shown by plan)

    @property
    def source(self):
        return f"{self.src}.{self.src_var}"

    @property
    def target(self):
        return f"{self.dst}.{self.dst_var}"

    def __str__(self):
        return f"{self.source} -> {self.target}"


class GraphError(MasterError):
    """A connection set that cannot be run; the message names instances and variables."""


class AlgebraicLoopError(GraphError):
    def __init__(self, cycle):
        self.cycle = cycle  # list of "inst.var", first == last
        insts = sorted({n.split(".", 1)[0] for n in cycle})
        super().__init__("algebraic loop (a cycle of direct feedthrough) through instances "
                         f"{', '.join(insts)}: {' -> '.join(cycle)} (Jacobi accepts it, every "
                         "connection being delayed there; or iterate it within the step: "
                         "[run.loops] method = \"fixed-point\" or \"newton\")")


def parse_connection(text: str) -> Connection:
    """``"a.y -> b.u"`` -> Connection (ValueError with a reason otherwise)."""
    if "->" not in text:
        raise ValueError(f"'{text}' is not of the form 'inst.var -> inst.var'")
    left, right = (s.strip() for s in text.split("->", 1))
    return Connection(*split_ref(left), *split_ref(right))


def split_ref(ref: str):
    inst, dot, var = ref.partition(".")
    if not dot or not inst or not var:
        raise ValueError(f"'{ref}' is not of the form 'instance.variable'")
    return inst, var


def compatible(s, d):
    """Can output ``s`` feed input ``d``? The same type; or two integer types (each value is
    range-checked when it is set); or Real/Float32 (a Float32 overflow is an error); or two
    enumerations of the same declared type."""
    from .fmu_instance import FLOAT_TYPES, INTEGER_TYPES
    if s.type == d.type:
        return s.type != "Enumeration" or not (s.declared and d.declared) \
            or s.declared == d.declared
    return ({s.type, d.type} <= set(INTEGER_TYPES)) or ({s.type, d.type} <= set(FLOAT_TYPES))


def check_connections(interfaces, connections, where="connections", models=None):
    """All problems with ``connections`` as a list of messages (empty = fine), plus warnings.

    ``interfaces`` maps instance name -> {variable name -> Var}; ``models`` (instance ->
    FmuModel), when given, explains a missing name (unsupported type, closest names).
    """
    errors, warnings = [], []
    seen_targets = {}
    for i, c in enumerate(connections):
        key = f"{where}[{i}] ({c})"
        ok = True
        for inst, var, role in ((c.src, c.src_var, "source"), (c.dst, c.dst_var, "target")):
            if inst not in interfaces:
                errors.append(f"{key}: unknown instance '{inst}'{closest(inst, interfaces)} "
                              f"(instances: {', '.join(interfaces)})")
                ok = False
            elif var not in interfaces[inst]:
                why = (models[inst].describe_missing(var) if models and inst in models
                       else f"has no variable '{var}'" + closest(var, interfaces[inst]))
                errors.append(f"{key}: instance '{inst}' {why}")
                ok = False
        if not ok:
            continue
        s, d = interfaces[c.src][c.src_var], interfaces[c.dst][c.dst_var]
        if s.causality != "output":
            errors.append(f"{key}: source {c.source} is {s.causality}, not an output")
        if d.causality != "input":
            errors.append(f"{key}: target {c.target} is {d.causality}, not an input")
        if not s.supported or not d.supported:
            bad = s if not s.supported else d
            errors.append(f"{key}: {c.source if bad is s else c.target} has type {bad.type}, "
                          "which the master does not support")
        elif not compatible(s, d):
            st = s.type + (f" ({s.declared})" if s.declared and s.type == "Enumeration" else "")
            dt = d.type + (f" ({d.declared})" if d.declared and d.type == "Enumeration" else "")
            errors.append(f"{key}: type mismatch, {c.source} is {st} but {c.target} is {dt}")
        if c.target in seen_targets:
            errors.append(f"{key}: input {c.target} is already connected by "
                          f"{where}[{seen_targets[c.target]}]")
        else:
            seen_targets[c.target] = i
    return errors, warnings


@dataclass
class Plan:
    algorithm: str
    order: list[str]  # stepping order (Jacobi: declaration order, all parallel)
    delayed: list[Connection]  # connections whose consumer sees last step's value
    init_order: list[str]  # "inst.var" nodes in the order initialization propagates them
    feedthrough: dict[str, dict[str, tuple[str, ...]]] = field(default_factory=dict)
    periods: dict[str, int] = field(default_factory=dict)  # multi-rate: instance -> m
    loops: list = field(default_factory=list)  # algebraic loops: one cycle ["a.u", ..., "a.u"]
    # Gauss-Seidel loop iteration: per block, its instances (contiguous in ``order``) and the
    # connections iterated within the step (the backward ones inside the block)
    blocks: list = field(default_factory=list)
    step: float | None = None  # base communication step (s), for describe()

    def describe(self) -> str:
        lines = [f"algorithm: {self.algorithm}"]
        if self.algorithm == "jacobi":
            lines.append("step: all instances in parallel from the values at t: "
                         + ", ".join(self.order))
        else:
            lines.append("step order:")
            lines += [f"  {i + 1}. {name}" for i, name in enumerate(self.order)]
        if self.periods:
            lines.append("multi-rate schedule (base step "
                         f"{self.step!r} s; others step every base step):")
            for n, m in self.periods.items():
                h = f" = {m * self.step:g} s" if self.step else ""
                lines.append(f"  {n}: every {m} base steps{h} (set + doStep at k % {m} == 0, "
                             f"outputs read at k % {m} == {m - 1}, held in between)")
        for cyc in self.loops:
            how = ("accepted: Jacobi delays every connection" if self.algorithm == "jacobi"
                   else "iterated within the step")
            lines.append(f"algebraic loop ({how}): {' -> '.join(cyc)}")
        for b in self.blocks:
            lines.append(f"  iterated block: {', '.join(b['instances'])}; iterated "
                         f"connections: {'; '.join(map(str, b['torn']))}")
            if not b.get("rollback", True):
                lines.append(f"  no rollback ({', '.join(b['no_state'])}: no FMU state): "
                             "steps once, then iterates at the communication point")
        torn = {c for b in self.blocks for c in b["torn"]}
        delayed = [c for c in self.delayed if c not in torn]
        lines.append(f"connections read from the previous communication point "
                     f"({len(delayed)}; docs/timing.md):")
        lines += [f"  {c}  {self.delay_note(c)}" for c in delayed] or ["  (none)"]
        return "\n".join(lines)

    def delay_note(self, c) -> str:
        """What a delayed connection means: ordinary sample-and-hold when the consumer has no
        direct feedthrough from that input, a real one-step delay in a signal path otherwise."""
        if self.feedthrough.get(c.dst, {}).get(c.dst_var):
            return (f"one-step delay: {c.dst}'s outputs at t_k+1 use {c.source}(t_k) "
                    "(direct feedthrough" + (", Jacobi)" if self.algorithm == "jacobi" else ")"))
        return (f"sample-and-hold: {c.dst} steps t_k -> t_k+1 with {c.source}(t_k) "
                "(no feedthrough from this input: the usual sampled loop)")

    def delay_summary(self) -> str:
        """One line for `run`: counts by kind."""
        held = sum(1 for c in self.delayed if not self.feedthrough.get(c.dst, {}).get(c.dst_var))
        parts = []
        if held:
            parts.append(f"{held} sample-and-hold")
        if len(self.delayed) - held:
            parts.append(f"{len(self.delayed) - held} one-step delay(s) into feedthrough")
        return ", ".join(parts) or "no connection read from the previous step"


def feedthrough_map(interfaces, connections):
    """instance -> connected input -> outputs depending on it."""
    fmap = {name: {} for name in interfaces}
    connected_inputs = {(c.dst, c.dst_var) for c in connections}
    for name, variables in interfaces.items():
        for v in variables.values():
            if v.causality != "output":
                continue
            for u in (v.depends or ()):
                if (name, u) in connected_inputs:
                    fmap[name].setdefault(u, ())
                    fmap[name][u] += (v.name,)
    return fmap


def find_algebraic_loop(interfaces, connections):
    """One cycle of the variable graph as ``["a.u", "a.y", "b.u", "b.y", "a.u"]``, or None.

    An iterative depth-first search (an explicit stack of successor iterators), so a chain of
    thousands of instances does not hit Python's recursion limit."""
    succ = _variable_graph(interfaces, connections)
    color = {}  # 1: on the current path, 2: done
    for root in succ:
        if root in color:
            continue
        path, iters = [root], [iter(succ.get(root, ()))]
        color[root] = 1
        on_path = {root: 0}
        while iters:
            m = next(iters[-1], None)
            if m is None:
                n = path.pop()
                iters.pop()
                color[n] = 2
                del on_path[n]
            elif color.get(m) == 1:
                return path[on_path[m]:] + [m]
            elif m not in color:
                color[m] = 1
                on_path[m] = len(path)
                path.append(m)
                iters.append(iter(succ.get(m, ())))
    return None


def _variable_graph(interfaces, connections):
    succ = {}
    for c in connections:
        succ.setdefault(c.source, []).append(c.target)
    for inst, inputs in feedthrough_map(interfaces, connections).items():
        for u, outs in inputs.items():
            succ.setdefault(f"{inst}.{u}", []).extend(f"{inst}.{y}" for y in outs)
    return succ


def _toposort_variables(interfaces, connections):
    """Kahn's algorithm over the variable graph; nodes in first-seen order (deterministic),
    linear in the graph's size. Nodes in or after a cycle are left out."""
    from collections import deque

    succ = _variable_graph(interfaces, connections)
    nodes = {}  # insertion-ordered set
    for k, v in succ.items():
        nodes.setdefault(k, None)
        for n in v:
            nodes.setdefault(n, None)
    indeg = dict.fromkeys(nodes, 0)
    for n in nodes:
        for m in succ.get(n, ()):
            indeg[m] += 1
    ready = deque(n for n in nodes if indeg[n] == 0)
    out = []
    while ready:
        n = ready.popleft()
        out.append(n)
        for m in succ.get(n, ()):
            indeg[m] -= 1
            if indeg[m] == 0:
                ready.append(m)
    return out


def algebraic_loops(interfaces, connections):
    """One cycle per strongly connected component of the variable graph (Tarjan)."""
    succ = _variable_graph(interfaces, connections)
    index, low, stack, on, comps = {}, {}, [], set(), []
    for root in list(succ):  # Tarjan without recursion: (node, successor iterator) frames
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        frames = [(root, iter(succ.get(root, ())))]
        while frames:
            v, it = frames[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    frames.append((w, iter(succ.get(w, ()))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            frames.pop()
            if frames:  # back in the caller: propagate the low-link
                u = frames[-1][0]
                low[u] = min(low[u], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    comps.append(set(comp))
    cycles = []
    for comp in comps:
        sub = {n: [m for m in succ.get(n, ()) if m in comp] for n in comp}
        start = min(comp)
        path, seen = [start], {start}
        while True:  # walk inside the component until a node repeats: a cycle
            nxt = min(sub[path[-1]])
            if nxt in seen:
                cycles.append(path[path.index(nxt):] + [nxt])
                break
            path.append(nxt)
            seen.add(nxt)
    return cycles


def make_plan(interfaces, connections, algorithm="gauss-seidel", iterate=False) -> Plan:
    """Check for algebraic loops and derive the schedule (see module docstring).

    A loop is refused, except in Jacobi mode (every connection is delayed there, so nothing
    is algebraic) and when ``iterate`` is set (Gauss-Seidel: the loop's instances form a block
    stepped repeatedly within the step until its backward connections agree)."""
    if algorithm not in ALGORITHMS:
        raise GraphError(f"unknown algorithm '{algorithm}' (expected {' or '.join(ALGORITHMS)})")
    loops = algebraic_loops(interfaces, connections)
    if loops and algorithm != "jacobi" and not iterate:
        raise AlgebraicLoopError(find_algebraic_loop(interfaces, connections) or loops[0])
    fmap = feedthrough_map(interfaces, connections)
    names = list(interfaces)
    if algorithm == "jacobi":
        order = names
        delayed = list(connections)
    else:
        order = _gauss_seidel_order(names, connections, fmap)
        pos = {n: i for i, n in enumerate(order)}
        delayed = [c for c in connections if pos[c.src] >= pos[c.dst]]
    init = _toposort_variables(interfaces, connections)
    done = set(init)
    rest = [n for n in _variable_graph(interfaces, connections) if n not in done]
    # variables inside (or after) a loop: one pass in graph order; a loop is not solved at
    # the start time
    plan = Plan(algorithm, order, delayed, init + rest, fmap)
    plan.loops = loops
    if loops and algorithm != "jacobi":
        plan.blocks = _blocks(loops, order, connections)
    return plan


def _blocks(loops, order, connections):
    """Contiguous spans of ``order`` covering each loop's instances (overlaps merged); a
    block's iterated connections are those from a later to an earlier instance in it."""
    pos = {n: i for i, n in enumerate(order)}
    spans = []
    for cyc in loops:
        idx = [pos[n.split(".", 1)[0]] for n in cyc]
        spans.append([min(idx), max(idx)])
    spans.sort()
    merged = []
    for a, b in spans:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    blocks = []
    for a, b in merged:
        insts = order[a:b + 1]
        torn = [c for c in connections if c.src in insts and c.dst in insts
                and pos[c.src] >= pos[c.dst]]
        blocks.append({"instances": insts, "torn": torn})
    return blocks


def _gauss_seidel_order(names, connections, fmap):
    """Repeatedly take the first instance (declaration order) with no connection from an
    instance not yet placed; in feedback, the one with no strong input left and fewest inputs
    left (then the fewest strong ones). Incoming counts are kept per instance and a heap holds
    the ready ones, so a chain of thousands of instances is ordered in linear time."""
    import heapq

    pos = {n: i for i, n in enumerate(names)}
    edges = {}  # (src, dst) -> strong?
    for c in connections:
        if c.src == c.dst:
            continue
        strong = c.dst_var in fmap[c.dst]
        edges[(c.src, c.dst)] = edges.get((c.src, c.dst), False) or strong
    n_in = dict.fromkeys(names, 0)  # connections from instances not yet placed
    n_strong = dict.fromkeys(names, 0)
    out = {n: [] for n in names}
    for (s, d), st in edges.items():
        n_in[d] += 1
        n_strong[d] += st
        out[s].append((d, st))
    remaining = set(names)
    ready = [pos[n] for n in names if n_in[n] == 0]
    heapq.heapify(ready)
    order = []
    while remaining:
        while ready and names[ready[0]] not in remaining:
            heapq.heappop(ready)
        if ready:
            pick = names[heapq.heappop(ready)]
        else:  # feedback: break weak edges first, fewest of them
            cands = [n for n in remaining if n_strong[n] == 0]
            if cands:
                pick = min(cands, key=lambda n: (n_in[n], pos[n]))
            else:  # strong instance cycle without a variable-level loop
                pick = min(remaining, key=lambda n: (n_strong[n], pos[n]))
        order.append(pick)
        remaining.discard(pick)
        for d, st in out[pick]:
            n_in[d] -= 1
            n_strong[d] -= st
            if n_in[d] == 0 and d in remaining:
                heapq.heappush(ready, pos[d])
    return order
