"""SSP import: an .ssp archive or a SystemStructure.ssd -> a scenario dict (the TOML's shape).

What the reader does, in order:

1. parse every XML file against the standard's schema (``schema.py``; errors with lines);
2. walk the system tree: components (FMUs) with their declared connectors, nested systems
   (flattened: an instance is named by its system path, ``sub/ctrl``), connections;
3. read each connection in the direction its two kinds give (a reversed one with a warning),
   and flatten connections through system connectors into component-to-component connections,
   (after step 4, which says which inputs are fed by fixed values), composing on the way
   unit conversions (connector units, ``ssd:Units`` or the FMUs' own
   UnitDefinitions; not where ``suppressUnitConversion``) and the connections' transformations;
4. apply parameter bindings (``bindings.py``: inline ``ssv:ParameterSet`` or ``source=`` .ssv,
   optional .ssm mapping, prefix; later bindings win, higher levels over lower ones), also to
   system connectors, and propagate the values that are fixed before the run (valued system
   connectors, parameters, constants) along their connections (``_propagate``);
5. take start/stop from ``ssd:DefaultExperiment`` and the step from the OSP
   (``FixedStepAlgorithm``) or cyclo-cosim annotation;
6. refuse every element that no step above used (``unsupported element ... at line N``),
   except the purely graphical ones. Annotations of other tools are reported as warnings.

The result is checked and run like a TOML scenario; the reader has already applied the unit
conversions, so its connections say ``unit_check = false`` and carry the composed transform.
"""
from __future__ import annotations

import atexit
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from ...master.fmu_instance import FmuModel
from ...master.transform import Linear, Mapping, UnmappedValue, compose
from ...master.units import Unit, UnitError, conversion, units_of
from . import common
from .bindings import Bindings
from .schema import SspError, at, load, q, tag

GRAPHICAL = {"ssd:ElementGeometry", "ssd:ConnectorGeometry", "ssd:ConnectionGeometry",
             "ssd:SystemGeometry", "ssd:GraphicalElements"}
INFORMATIONAL = {"ssc:MetaData", "ssc:Signature"}  # SSP 2.0: about the file, not the model
KINDS = {"input": "input", "output": "output", "parameter": "parameter",
         "calculatedParameter": "calculatedParameter",
         "structuralParameter": "structuralParameter", "local": "local"}
FMU_TYPE = "application/x-fmu-sharedlibrary"

_TMP_DIRS = []


@atexit.register
def _cleanup():
    for d in _TMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


@dataclass
class Node:
    """A connector: of a component (``comp`` set) or of a system."""

    el: object
    kind: str
    unit: str | None
    type: str | None  # master type, None if the connector does not say
    comp: "Comp | None" = None
    var: object = None  # the FMU's Var for component connectors
    unsupported: str | None = None  # "Binary", "Clock": left out unless connected (refused)


@dataclass
class Comp:
    name: str  # qualified instance name
    el: object
    fmu: str
    model: FmuModel
    params: dict = field(default_factory=dict)  # var -> value
    interface: str = "cs"  # cs | me (implementation="ModelExchange")
    validate: bool = True  # False: <cc:Instance validate="false"/> (run a non-conforming FMU)


@dataclass
class Hop:
    el: object  # the ssd:Connection
    transform: object
    suppress: bool


def read(path) -> dict:
    """A scenario dict from an .ssp archive or an .ssd file (see module docstring)."""
    return Reader(Path(path)).read()


class Reader(Bindings):
    def __init__(self, path: Path):
        self.path = path
        if path.suffix.lower() == ".ssp":
            if not zipfile.is_zipfile(path):
                raise SspError(f"{path}: not an SSP archive (not a zip file)")
            from ...master import scratch  # this process's directory, reaped if it dies
            tmp = str(scratch.make_dir("ssp-"))
            _TMP_DIRS.append(tmp)
            with zipfile.ZipFile(path) as zf:
                zf.extractall(tmp)
            self.base = Path(tmp)
            self.ssd = self.base / "SystemStructure.ssd"
            if not self.ssd.is_file():
                raise SspError(f"{path}: no SystemStructure.ssd in the archive")
            self.where = f"{path}:SystemStructure.ssd"
            self.archive = True
        else:
            self.base, self.ssd, self.where, self.archive = path.parent, path, str(path), False
        self.seen = set()
        self.warnings = []
        self.comps: dict[str, Comp] = {}
        self.nodes: dict[tuple, Node] = {}
        self.edges: dict[tuple, list] = {}
        self.bindings = []  # (depth, order, element, owner, is_component)
        self.units: dict[str, Unit] = {}
        self.enumerations = {}
        self.values = {}  # system connector key -> (value, unit, type, where) from a binding
        self.run = {}
        self.files = []  # (root, where) of the .ssv/.ssm files read, checked like the SSD

    # -- top level -----------------------------------------------------------------------------
    def read(self) -> dict:
        root, self.version = load(self.ssd, "ssd", self.where)
        self.seen.add(root)
        self.unit_els = {}
        self.units = common.units(root.find(q("ssd:Units")), self.seen, self.where,
                                  self.unit_els)
        self._enumerations(root.find(q("ssd:Enumerations")))
        self._system(root.find(q("ssd:System")), "", 0)
        self._check_units(self.units, self.unit_els, self.where)
        exp = root.find(q("ssd:DefaultExperiment"))
        if exp is not None:
            self._experiment(exp)
        self._annotations(root.find(q("ssd:Annotations")), root)
        self._parameters()
        self._propagate()
        connections = self._flatten()
        for el, where in [(root, self.where)] + self.files:
            self._refuse_unseen(el, where)
        run = {"start": self.run.get("start", 0.0), "stop": self.run.get("stop"),
               "step": self.run.get("step")}
        if "algorithm" in self.run:
            run["algorithm"] = self.run["algorithm"]
        data = {"name": root.get("name") or self.path.stem, "run": run,
                "instances": {c.name: {"fmu": c.fmu, "parameters": dict(c.params),
                                       **({"interface": "me"} if c.interface == "me" else {}),
                                       **({} if c.validate else {"validate": False})}
                              for c in self.comps.values()},
                "connections": connections}
        if "record" in self.run:
            data["record"] = self.run["record"]
        data["__warnings__"] = self.warnings
        return data

    def _enumerations(self, el):
        if el is None:
            return
        self.seen.add(el)
        for e in el.findall(q("ssc:Enumeration")):
            self.seen.add(e)
            items = {}
            for it in e.findall(q("ssc:Item")):
                self.seen.add(it)
                items[it.get("name")] = int(it.get("value"))
            self.enumerations[e.get("name")] = items

    # -- the system tree -----------------------------------------------------------------------
    def _system(self, el, path, depth):
        self.seen.add(el)
        for cn in _children(el, "ssd:Connectors", "ssd:Connector", self.seen):
            self.nodes[(path, cn.get("name"))] = self._connector(cn, None)
        for b in _children(el, "ssd:ParameterBindings", "ssd:ParameterBinding", self.seen):
            self.bindings.append((depth, len(self.bindings), b, path, False))
        names = set()
        elements = el.find(q("ssd:Elements"))
        if elements is not None:
            self.seen.add(elements)
            for child in elements:
                if not isinstance(child.tag, str):
                    continue  # comments
                name = child.get("name")
                if "." in name or "/" in name:
                    raise SspError(f"{at(child, self.where)}: element names with '.' or '/' "
                                   "cannot be instance names here")
                names.add(name)
                sub = f"{path}/{name}" if path else name
                if tag(child) == "ssd:Component":
                    self._component(child, sub, depth + 1)
                elif tag(child) == "ssd:System":
                    self._system(child, sub, depth + 1)
                else:  # ssd:SignalDictionaryReference (refused in _refuse_unseen)
                    continue
        for c in _children(el, "ssd:Connections", "ssd:Connection", self.seen):
            self._connection(c, path, names)
        self._annotations(el.find(q("ssd:Annotations")), el)

    def _component(self, el, name, depth):
        self.seen.add(el)
        w = at(el, self.where)
        ctype = el.get("type", FMU_TYPE)
        if ctype != FMU_TYPE:
            raise SspError(f"{w}: type={ctype!r}: only FMU components ({FMU_TYPE}) are "
                           "supported")
        impl = el.get("implementation", "any")
        interfaces = {"any": "cs", "CoSimulation": "cs", "ModelExchange": "me"}
        if impl not in interfaces:
            raise SspError(f"{w}: implementation={impl!r} is not supported (CoSimulation, "
                           "ModelExchange)")
        interface = interfaces[impl]
        source = el.get("source")
        if not source:
            raise SspError(f"{w}: no source (a component must name its FMU)")
        fmu = self._resolve(source, w)
        try:
            model = FmuModel(fmu, interface)
        except Exception as err:
            raise SspError(f"{w}: {err}") from None
        shown = str(fmu) if self.archive else source
        comp = Comp(name, el, shown, model, interface=interface)
        self.comps[name] = comp
        for cn in _children(el, "ssd:Connectors", "ssd:Connector", self.seen):
            self.nodes[(name, cn.get("name"))] = self._connector(cn, comp)
        for b in _children(el, "ssd:ParameterBindings", "ssd:ParameterBinding", self.seen):
            self.bindings.append((depth, len(self.bindings), b, name, True))
        self._annotations(el.find(q("ssd:Annotations")), el, comp=comp)

    def _connector(self, el, comp):
        self.seen.add(el)
        w = at(el, self.where)
        kind = el.get("kind")
        if kind not in KINDS:
            raise SspError(f"{w}: kind={kind!r} is not supported (input, output, parameter, "
                           "calculatedParameter" + (", structuralParameter, local"
                                                    if self.version == "2.0" else "") + ")")
        typ, unit, unsupported = None, None, None
        for child in el:
            t = tag(child) if isinstance(child.tag, str) else ""
            if t.startswith("ssc:") and t[4:] in common.TYPES:
                self.seen.add(child)
                typ = common.TYPES[t[4:]]
                if typ is None:  # refused in _connection if connected, by the master if recorded
                    unsupported = t[4:]
                    self.warnings.append(f"{at(child, self.where)}: {t[4:]} connector "
                                         f"{el.get('name')!r} is left out (this tool cannot "
                                         f"carry {t[4:]} values; only an unconnected one can "
                                         "be ignored)")
                    continue
                if typ == "Enumeration" and child.get("name") not in self.enumerations:
                    known = ", ".join(self.enumerations) or "none: no ssd:Enumerations"
                    raise SspError(f"{at(child, self.where)}: enumeration "
                                   f"{child.get('name')!r} is not defined in the SSD's "
                                   f"ssd:Enumerations ({known})")
                unit = child.get("unit")
        self._annotations(el.find(q("ssd:Annotations")), el)
        node = Node(el, kind, unit, typ, comp, unsupported=unsupported)
        if comp is None:
            return node
        var = comp.model.variables.get(el.get("name"))
        if var is None:
            raise SspError(f"{w}: {comp.model.path.name} has no variable "
                           f"{el.get('name')!r}")
        if var.causality != KINDS[kind]:
            raise SspError(f"{w}: kind={kind!r} but the FMU's variable is {var.causality}")
        if unsupported:
            node.var = var
            return node
        if typ is not None and not common.compatible(typ, var.type):
            raise SspError(f"{w}: type {typ} but the FMU's variable is {var.type}")
        if unit and var.unit and unit != var.unit:
            raise SspError(f"{w}: unit {unit!r} but the FMU's variable is in {var.unit!r} "
                           "(a conversion at a component boundary is not supported)")
        node.type, node.unit, node.var = var.type, unit or var.unit, var
        return node

    def _connection(self, el, path, names):
        self.seen.add(el)
        w = at(el, self.where)
        for attr in ("startIndices", "endIndices"):
            if el.get(attr) is not None:
                raise SspError(f"{w}: {attr}: array connections are not supported")
        ends = []
        for side in ("start", "end"):
            elem, conn = el.get(f"{side}Element"), el.get(f"{side}Connector")
            if elem and elem not in names:
                raise SspError(f"{w}: {side}Element={elem!r}: no such element in this system")
            owner = (f"{path}/{elem}" if path else elem) if elem else path
            if (owner, conn) not in self.nodes:
                what = f"element {elem!r}" if elem else "this system"
                raise SspError(f"{w}: {side}Connector={conn!r}: {what} declares no such "
                               "connector")
            ends.append((owner, conn))
        start, end = ends
        sn, en = self.nodes[start], self.nodes[end]
        for key, n in ((start, sn), (end, en)):
            if n.unsupported:
                raise SspError(f"{w}: {_label(key, n)} is a {n.unsupported} connector; this "
                               f"tool cannot carry {n.unsupported} values")
        roles = (_role(start, sn, path), _role(end, en, path))
        if roles in (("sink", "source"), ("sink", "either"), ("either", "source")):
            self.warnings.append(f"{w}: written from {_label(start, sn)} ({sn.kind}) to "
                                 f"{_label(end, en)} ({en.kind}); read in the direction the "
                                 f"kinds give, from {_label(end, en)} to {_label(start, sn)}")
            start, end, sn, en = end, start, en, sn
        elif roles in (("sink", "sink"), ("source", "source")):
            raise SspError(f"{w}: connects {_label(start, sn)} ({sn.kind}) and "
                           f"{_label(end, en)} ({en.kind}): both are {roles[0]}s, so no "
                           "direction fits")
        if sn.comp is not None and sn.kind not in ("output", "parameter"):
            raise SspError(f"{w}: starts at {sn.comp.name}.{start[1]}, which is {sn.kind} "
                           "(a connection runs from an output or a parameter)")
        if en.comp is not None and en.kind not in ("input", "parameter"):
            raise SspError(f"{w}: ends at {en.comp.name}.{end[1]}, which is {en.kind} "
                           "(a connection runs into an input or a parameter)")
        suppress = el.get("suppressUnitConversion", "false") in ("true", "1")
        xf, kind = common.transformation(el, self.seen, self.where,
                                         enum_of=lambda s: self._enum_items(el, start, end, s))
        from ...master.fmu_instance import FLOAT_TYPES, INTEGER_TYPES
        wants = {"LinearTransformation": FLOAT_TYPES,
                 "BooleanMappingTransformation": ("Boolean",),
                 "IntegerMappingTransformation": INTEGER_TYPES + ("Enumeration",),
                 "EnumerationMappingTransformation": ("Enumeration",)}.get(kind)
        for n in (sn, en):
            if wants and n.type and n.type not in wants:
                raise SspError(f"{w}: {kind} on a {n.type} connector")
        self.edges.setdefault(start, []).append((end, Hop(el, xf, suppress)))
        self._annotations(el.find(q("ssd:Annotations")), el)

    def _enum_items(self, el, start, end, side):
        """{item name: value} of the enumeration at the source or target of a connection."""
        node = self.nodes[start if side == "source" else end]
        if node.var is None or node.var.type != "Enumeration":
            raise SspError(f"{at(el, self.where)}: EnumerationMappingTransformation needs "
                           "Enumeration variables of components on both ends")
        return dict(node.var.items)

    # -- connections through system connectors ------------------------------------------------
    def _flatten(self):
        out, reached = [], set(self.fed)
        for start, node in self.nodes.items():
            if node.comp is None or node.kind != "output" or _fixed(node):
                continue
            for end, hops, xf, notes in self._walk(start, node.unit, None, [], []):
                en = self.nodes[end]
                target = f"{en.comp.name}.{end[1]}"
                if en.kind == "parameter":
                    raise SspError(
                        f"{at(hops[-1].el, self.where)}: {node.comp.name}.{start[1]} sets the "
                        f"parameter {target}, but it is a {node.var.variability} output, not "
                        f"fixed before the run starts. A connection into a parameter is "
                        f"evaluated once, before initialisation, from a parameter, a constant "
                        f"output or a system connector given a value")
                if end in self.fed:
                    raise SspError(f"{at(hops[-1].el, self.where)}: {target} is fed by "
                                   f"{node.comp.name}.{start[1]} and also by a fixed value "
                                   f"({self.fed[end]})")
                reached.add(end)
                src = f"{node.comp.name}.{start[1]}"
                dst = f"{self.nodes[end].comp.name}.{end[1]}"
                item = {"from": src, "to": dst, "unit_check": False,
                        "description": "SSP " + "; ".join(
                            notes or [f"line {h.el.sourceline}" for h in hops])}
                if isinstance(xf, Linear):
                    item.update(factor=xf.factor, offset=xf.offset)
                elif isinstance(xf, Mapping):
                    kind = self.nodes[end].type
                    cast = bool if kind == "Boolean" else int
                    item["map"] = [[cast(a), cast(b)] for a, b in xf.pairs]
                out.append(item)
        for start, targets in self.edges.items():
            for end, hop in targets:
                n = self.nodes[end]
                if n.comp is not None and end not in reached:
                    raise SspError(f"{at(hop.el, self.where)}: no output reaches "
                                   f"{n.comp.name}.{end[1]} through this connection (a system "
                                   "input without a source: connect it, or give it a value "
                                   "with a ParameterBinding)")
        return out

    # -- parameter propagation -----------------------------------------------------------------
    def _propagate(self):
        """Connections whose source is fixed before the run starts: a component's parameter
        (its bound or start value), a constant output, or a system connector given a value by
        a ParameterBinding. Each value is carried to the component inputs and parameters it
        reaches (with the unit conversions and transformations on the way) and set there as
        a start value, once, before initialisation; a chain (system parameter -> parameter ->
        parameter) is evaluated in its order. What a component computes (outputs, calculated
        parameters) is refused as a parameter's source in ``_flatten``."""
        self.fed = {}  # component node key -> "where the value comes from"
        incoming = {}  # target key -> (source key, composed transform, connection element)
        for key in self.values:
            for start, targets in self.edges.items():
                for end, hop in targets:
                    if end == key:
                        raise SspError(f"{at(hop.el, self.where)}: {_label(key, self.nodes[key])}"
                                       f" is given a value at {self.values[key][3]} and fed by "
                                       "this connection")
        for key, (_, _, _, where) in self.values.items():
            if key not in self.edges:
                self.warnings.append(f"{where}: {_label(key, self.nodes[key])} is given a "
                                     "value but connected to nothing: the value is not used")
        for start, node in self.nodes.items():
            if start not in self.edges or not (start in self.values or _fixed(node)):
                continue
            unit = self.values[start][1] if start in self.values else node.unit
            for end, hops, xf, notes in self._walk(start, unit, None, [], []):
                if end in incoming:
                    other = incoming[end][2].sourceline
                    raise SspError(f"{at(hops[-1].el, self.where)}: "
                                   f"{_label(end, self.nodes[end])} is fed twice (also through "
                                   f"the connection at line {other})")
                incoming[end] = (start, xf, hops[-1].el)
        bound = {(c.name, v) for c in self.comps.values() for v in c.params}
        memo = {}

        def value(key, stack):
            if key in memo:
                return memo[key]
            node = self.nodes[key]
            if key in stack:
                raise SspError(f"{at(node.el, self.where)}: parameter connections form a "
                               f"cycle through {_label(key, node)}")
            if key in incoming:
                src, xf, el = incoming[key]
                v = self._carry(value(src, stack + [key]), self.nodes[src], src, node, key, xf,
                                el)
                if node.comp is not None:
                    if (node.comp.name, node.var.name) in bound:
                        self.warnings.append(
                            f"{at(el, self.where)}: {_label(key, node)} is set by a "
                            "ParameterBinding and by this connection: the connection's value "
                            f"({v!r}) is used")
                    node.comp.params[node.var.name] = v
                    self.fed[key] = f"line {el.sourceline}"
            elif node.comp is None:
                v = self.values[key][0]
            else:
                v = node.comp.params.get(node.var.name)
                if v is None:
                    v = _start(node.var, at(node.el, self.where))
            memo[key] = v
            return v

        for key in incoming:
            value(key, [])

    def _carry(self, v, sn, src, dn, dst, xf, el):
        """The value ``v`` of connector ``src`` as the connector ``dst`` gets it."""
        from ...master.fmu_instance import FLOAT_TYPES, INTEGER_TYPES
        w = at(el, self.where)
        kinds = {}
        for n, key in ((sn, src), (dn, dst)):
            t = n.type or (self.values[key][2] if key in self.values else None)
            kinds[key] = ("float" if t in FLOAT_TYPES else "integer" if t in INTEGER_TYPES
                          + ("Enumeration",) else t)
        if None not in kinds.values() and kinds[src] != kinds[dst] and \
                not (kinds[src] == "integer" and kinds[dst] == "float"):
            raise SspError(f"{w}: {_label(src, sn)} ({sn.type}) cannot set {_label(dst, dn)} "
                           f"({dn.type})")
        if xf is not None:
            try:
                v = xf.apply(float(v))
            except UnmappedValue as err:
                raise SspError(f"{w}: {err}") from None
        target = dn.type or (self.values[dst][2] if dst in self.values else None)
        if target in FLOAT_TYPES:
            return float(v)
        if target == "Boolean":
            return bool(v)
        if target in INTEGER_TYPES + ("Enumeration",):
            if float(v) != int(v):
                raise SspError(f"{w}: {_label(dst, dn)} is {target}, but gets {v!r}")
            return int(v)
        return v

    def _walk(self, node_key, unit, xf, hops, notes):
        """(end node, hops, composed transform, notes) for every component input reached."""
        for end, hop in self.edges.get(node_key, []):
            if any(h is hop for h in hops):
                raise SspError(f"{at(hop.el, self.where)}: connections form a cycle through "
                               "system connectors")
            n = self.nodes[end]
            target_unit = n.unit or unit
            step = None
            w = at(hop.el, self.where)
            if not hop.suppress and unit and target_unit and unit != target_unit:
                try:
                    step = conversion(self._unit(unit, node_key), self._unit(target_unit, end))
                except UnitError as err:
                    raise SspError(f"{w}: incompatible units: {err} (suppressUnitConversion="
                                   "\"true\" connects them unconverted)") from None
            try:
                total = compose(compose(xf, step), hop.transform)
            except ValueError as err:
                raise SspError(f"{w}: {err}") from None
            line = f"line {hop.el.sourceline}"
            more = ([f"{line}: unit {unit} -> {target_unit}"] if step is not None else []) + \
                ([f"{line}: {hop.transform}"] if hop.transform is not None else [])
            if n.comp is not None:
                yield end, hops + [hop], total, notes + more
            else:
                yield from self._walk(end, target_unit, total, hops + [hop], notes + more)

    def _check_units(self, defs, elements, where):
        """A unit the SSP file defines must agree with the FMUs' definitions of that name:
        which one a conversion would use must not decide the result."""
        for name, unit in defs.items():
            for c in self.comps.values():
                theirs = units_of(c.model.md).get(name)
                if theirs is not None and not common.same_unit(unit, theirs):
                    raise SspError(f"{at(elements[name], where)}: unit {name!r} is defined "
                                   f"differently here ({common.describe(unit)}) than in "
                                   f"{c.model.path.name} (instance {c.name}: "
                                   f"{common.describe(theirs)})")

    def _unit(self, name, node_key):
        """The definition of unit ``name``: the SSD's, else that of the connector's FMU, else
        any FMU's; a bare name (comparable only by name) when nobody defines it."""
        if name in self.units:
            return self.units[name]
        n = self.nodes.get(node_key)
        if n is not None and n.comp is not None:
            found = units_of(n.comp.model.md).get(name)
            if found is not None:
                return found
        for c in self.comps.values():
            found = units_of(c.model.md).get(name)
            if found is not None:
                return found
        return Unit(name, None)

    # -- experiment and annotations ------------------------------------------------------------
    def _experiment(self, el):
        self.seen.add(el)
        for key, attr in (("start", "startTime"), ("stop", "stopTime")):
            if el.get(attr) is not None:
                self.run[key] = float(el.get(attr))
        self._annotations(el.find(q("ssd:Annotations")), el, experiment=True)

    def _annotations(self, el, owner, experiment=False, comp=None):
        if el is None:
            return
        self.seen.add(el)
        for a in el.findall(q("ssc:Annotation")):
            kind = a.get("type")
            if experiment and kind == "com.opensimulationplatform":
                self._osp_algorithm(a)
            elif experiment and kind == "org.cyclo-cosim":
                self._cc_run(a)
            elif comp is not None and kind == "org.cyclo-cosim":
                self._cc_instance(a, comp)
            else:
                self.seen.add(a)
                for sub in a.iter():
                    self.seen.add(sub)
                self.warnings.append(f"{at(a, self.where)}: annotation type {kind!r} on "
                                     f"<{tag(owner)}> is not used by this tool")

    def _osp_algorithm(self, a):
        self.seen.add(a)
        for alg in a.findall(q("osp:Algorithm")):
            self.seen.add(alg)
            for fs in alg:
                if tag(fs) != "osp:FixedStepAlgorithm":
                    continue  # refused as unseen
                self.seen.add(fs)
                if fs.get("baseStepSize") is None:
                    raise SspError(f"{at(fs, self.where)}: no baseStepSize")
                self.run.setdefault("step", float(fs.get("baseStepSize")))
                for attr in fs.keys():
                    if attr != "baseStepSize":
                        raise SspError(f"{at(fs, self.where)}: attribute {attr!r} is not "
                                       "supported")

    def _cc_run(self, a):
        """Our own annotation: every attribute is known, or the file means something this
        reader would drop (a ``stop="0.5"`` must not be ignored)."""
        self.seen.add(a)
        for run in a.findall(q("cc:Run")):
            self.seen.add(run)
            _known_attributes(run, ("step", "algorithm", "decimation"), self.where)
            if run.get("step") is None:
                raise SspError(f"{at(run, self.where)}: no step")
            try:
                self.run["step"] = float(run.get("step"))
                decimation = int(run.get("decimation", "1"))
            except ValueError as err:
                raise SspError(f"{at(run, self.where)}: {err}") from None
            if run.get("algorithm") is not None:
                self.run["algorithm"] = run.get("algorithm")
            rec = {"decimation": decimation}
            signals = []
            for r in run.findall(q("cc:Record")):
                self.seen.add(r)
                _known_attributes(r, ("signal",), self.where)
                if r.get("signal") is None:
                    raise SspError(f"{at(r, self.where)}: no signal")
                signals.append(r.get("signal"))
            if signals:
                rec["signals"] = signals
            self.run["record"] = rec

    def _cc_instance(self, a, comp):
        """``<cc:Instance validate="false"/>`` on a component: the TOML's ``validate``."""
        self.seen.add(a)
        for inst in a.findall(q("cc:Instance")):
            self.seen.add(inst)
            _known_attributes(inst, ("validate",), self.where)
            flag = inst.get("validate", "true")
            if flag not in ("true", "false"):
                raise SspError(f"{at(inst, self.where)}: validate={flag!r}: expected true or "
                               "false")
            comp.validate = flag == "true"

    # -- helpers -------------------------------------------------------------------------------
    def _resolve(self, source, w):
        if ":" in source.split("/")[0] or source.startswith("/"):
            raise SspError(f"{w}: source={source!r}: only paths relative to the SSD are "
                           "supported")
        path = (self.base / source).resolve()
        if self.archive and self.base.resolve() not in path.parents:
            raise SspError(f"{w}: source={source!r} points outside the archive")
        if not path.is_file():
            raise SspError(f"{w}: source={source!r}: no such file "
                           f"{'in the archive' if self.archive else str(path)}")
        return path

    def _shown(self, path):
        if self.archive:
            return f"{self.path}:{Path(path).relative_to(self.base.resolve())}"
        return str(path)

    def _refuse_unseen(self, root, where):
        for el in root.iter():
            if isinstance(el.tag, str) and tag(el) in INFORMATIONAL and el not in self.seen:
                self.warnings.append(f"{at(el, where)}: not used by this tool")
                self.seen.update(el.iter())
            elif isinstance(el.tag, str) and tag(el) in GRAPHICAL:
                self.seen.update(el.iter())
        for el in root.iter():
            if not isinstance(el.tag, str) or el in self.seen:
                continue
            t = tag(el)
            hint = {"ssd:SignalDictionaries": "signal dictionaries",
                    "ssd:SignalDictionaryReference": "signal dictionary references",
                    "ssc:Dimension": "arrays (Dimension)",
                    "ssc:Clock": "clocks"}.get(t, "this element")
            raise SspError(f"{at(el, where)}: not supported: {hint} (the run would "
                           "ignore it)")


def _fixed(node) -> bool:
    """A component connector whose value is known before the run: a parameter, or an output
    the FMU declares constant."""
    return node.comp is not None and (node.kind == "parameter" or (
        node.kind == "output" and node.var is not None and node.var.variability == "constant"))


def _start(var, where):
    """A variable's start value as a Python value of its type."""
    from ...master.fmu_instance import FLOAT_TYPES, INTEGER_TYPES
    if var.start is None:
        raise SspError(f"{where}: {var.name} has no start value to pass on")
    text = str(var.start).strip()
    if var.type in FLOAT_TYPES:
        return float(text)
    if var.type in INTEGER_TYPES or var.type == "Enumeration":
        return int(text)
    if var.type == "Boolean":
        return text in ("true", "1")
    return text


def _role(key, node, path):
    """What a connector can be in a connection of system ``path``: "source", "sink" or
    "either" (a component's parameter: a source for another parameter, or fed itself); None
    when its kind does not say. A system's own input is a source inside it; a subsystem's
    input (seen from outside) a sink."""
    if node.comp is not None:
        return {"output": "source", "input": "sink", "parameter": "either",
                "calculatedParameter": "source"}.get(node.kind)
    own = key[0] == path
    if node.kind in ("input", "parameter"):
        return "source" if own else "sink"
    if node.kind == "output":
        return "sink" if own else "source"
    return None


def _label(key, node):
    if node.comp is not None:
        return f"{node.comp.name}.{key[1]}"
    return f"system connector {key[1]!r}" + (f" of {key[0]}" if key[0] else "")


def _known_attributes(el, allowed, where):
    for attr in el.keys():
        if attr not in allowed:
            raise SspError(f"{at(el, where)}: unknown attribute {attr!r} (this reader knows "
                           f"{', '.join(allowed)}; it would be ignored)")


def _children(el, container, item, seen):
    box = el.find(q(container))
    if box is None:
        return []
    seen.add(box)
    return box.findall(q(item))
