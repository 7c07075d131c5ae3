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

from ..errors import CliError

ALGORITHMS = ("gauss-seidel", "jacobi")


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


class GraphError(CliError):
    """A connection set that cannot be run; the message names instances and variables."""


class AlgebraicLoopError(GraphError):
    def __init__(self, cycle):
        self.cycle = cycle  # list of "inst.var", first == last
        insts = sorted({n.split(".", 1)[0] for n in cycle})
        super().__init__("algebraic loop (a cycle of direct feedthrough) through instances "
                         f"{', '.join(insts)}: {' -> '.join(cycle)}")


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


def check_connections(interfaces, connections, where="connections"):
    """All problems with ``connections`` as a list of messages (empty = fine), plus warnings.

    ``interfaces`` maps instance name -> {variable name -> Var}.
    """
    errors, warnings = [], []
    seen_targets = {}
    for i, c in enumerate(connections):
        key = f"{where}[{i}] ({c})"
        ok = True
        for inst, var, role in ((c.src, c.src_var, "source"), (c.dst, c.dst_var, "target")):
            if inst not in interfaces:
                errors.append(f"{key}: unknown instance '{inst}' "
                              f"(instances: {', '.join(interfaces)})")
                ok = False
            elif var not in interfaces[inst]:
                errors.append(f"{key}: instance '{inst}' has no variable '{var}'")
                ok = False
        if not ok:
            continue
        s, d = interfaces[c.src][c.src_var], interfaces[c.dst][c.dst_var]
        if s.causality != "output":
            errors.append(f"{key}: source {c.source} is {s.causality}, not an output")
        if d.causality != "input":
            errors.append(f"{key}: target {c.target} is {d.causality}, not an input")
        if not s.supported or not d.supported:
            errors.append(f"{key}: unsupported type ({s.type} -> {d.type})")
        elif s.type != d.type:
            errors.append(f"{key}: type mismatch, {c.source} is {s.type} but {c.target} is "
                          f"{d.type}")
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

    def describe(self) -> str:
        lines = [f"algorithm: {self.algorithm}"]
        if self.algorithm == "jacobi":
            lines.append("step: all instances in parallel from the values at t: "
                         + ", ".join(self.order))
        else:
            lines.append("step order:")
            lines += [f"  {i + 1}. {name}" for i, name in enumerate(self.order)]
        lines.append(f"connections read from the previous communication point "
                     f"({len(self.delayed)}; docs/timing.md):")
        lines += [f"  {c}  {self.delay_note(c)}" for c in self.delayed] or ["  (none)"]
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
    """One cycle of the variable graph as ``["a.u", "a.y", "b.u", "b.y", "a.u"]``, or None."""
    succ = _variable_graph(interfaces, connections)
    color, stack = {}, []

    def dfs(n):
        color[n] = 1
        stack.append(n)
        for m in succ.get(n, ()):
            if color.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in color:
                found = dfs(m)
                if found:
                    return found
        stack.pop()
        color[n] = 2
        return None

    for n in succ:
        if n not in color:
            found = dfs(n)
            if found:
                return found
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
    succ = _variable_graph(interfaces, connections)
    nodes = []
    for targets in [[k] + v for k, v in succ.items()]:
        for n in targets:
            if n not in nodes:
                nodes.append(n)
    indeg = {n: 0 for n in nodes}
    for n in nodes:
        for m in succ.get(n, ()):
            indeg[m] += 1
    ready = [n for n in nodes if indeg[n] == 0]
    out = []
    while ready:
        n = ready.pop(0)
        out.append(n)
        for m in succ.get(n, ()):
            indeg[m] -= 1
            if indeg[m] == 0:
                ready.append(m)
    return out


def make_plan(interfaces, connections, algorithm="gauss-seidel") -> Plan:
    """Check for algebraic loops and derive the schedule (see module docstring)."""
    if algorithm not in ALGORITHMS:
        raise GraphError(f"unknown algorithm '{algorithm}' (expected {' or '.join(ALGORITHMS)})")
    cycle = find_algebraic_loop(interfaces, connections)
    if cycle:
        raise AlgebraicLoopError(cycle)
    fmap = feedthrough_map(interfaces, connections)
    names = list(interfaces)
    if algorithm == "jacobi":
        order = names
        delayed = list(connections)
    else:
        order = _gauss_seidel_order(names, connections, fmap)
        pos = {n: i for i, n in enumerate(order)}
        delayed = [c for c in connections if pos[c.src] >= pos[c.dst]]
    return Plan(algorithm, order, delayed, _toposort_variables(interfaces, connections), fmap)


def _gauss_seidel_order(names, connections, fmap):
    edges = {}  # (src, dst) -> strong?
    for c in connections:
        if c.src == c.dst:
            continue
        strong = c.dst_var in fmap[c.dst]
        edges[(c.src, c.dst)] = edges.get((c.src, c.dst), False) or strong
    remaining = list(names)
    order = []
    while remaining:
        def incoming(n, strong_only):
            return [s for (s, d), st in edges.items()
                    if d == n and s in remaining and s != n and (st or not strong_only)]

        pick = next((n for n in remaining if not incoming(n, False)), None)
        if pick is None:  # feedback: break weak edges first, fewest of them
            cands = [n for n in remaining if not incoming(n, True)]
            if cands:
                pick = min(cands, key=lambda n: (len(incoming(n, False)), names.index(n)))
            else:  # strong instance cycle without a variable-level loop
                pick = min(remaining, key=lambda n: (len(incoming(n, True)), names.index(n)))
        order.append(pick)
        remaining.remove(pick)
    return order
