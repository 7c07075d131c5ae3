"""SSP parameter bindings applied to the flattened components (part of ``reader.Reader``).

A binding is an ``ssd:ParameterBinding`` on a component (names are the FMU's variables) or on a
system (hierarchical names ``element.variable``, ``sub.element.variable``), with its values
inline or in a .ssv file, an optional .ssm name mapping and a ``prefix``. SSP's precedence:
later bindings win over earlier ones at the same level, a system's over its elements'. A name
that matches no variable is an error (SSP says to ignore it; here it would hide a typo).

A name may also be a system's connector (``connector`` on the system itself, ``sub.connector``
for a subsystem's): an input or parameter connector valued this way is a source fixed before
the run, which ``reader.Reader._propagate`` carries along its connections to the components.
"""
from __future__ import annotations

from ...master.transform import Mapping, UnmappedValue
from ...master.units import UnitError, conversion
from . import common
from .schema import SspError, at, q

PARAMETER_SET = "application/x-ssp-parameter-set"
PARAMETER_MAPPING = "application/x-ssp-parameter-mapping"


class Bindings:
    """Mixin of ``reader.Reader``: uses its comps, nodes, seen, files, where and helpers."""

    def _parameters(self):
        # deeper levels first, so that higher levels (applied later) take precedence
        for depth, order, b, owner, is_comp in sorted(self.bindings,
                                                      key=lambda x: (-x[0], x[1])):
            self._binding(b, owner, is_comp)

    def _binding(self, b, owner, is_comp):
        from .params import read_mapping, read_parameter_set
        self.seen.add(b)
        w = at(b, self.where)
        btype = b.get("type", PARAMETER_SET)
        if btype != PARAMETER_SET:
            raise SspError(f"{w}: type={btype!r}: only SSP parameter sets ({PARAMETER_SET})")
        if b.get("sourceBase", "SSD") != "SSD":
            raise SspError(f"{w}: sourceBase={b.get('sourceBase')!r}: parameter sources "
                           "inside a component are not supported")
        prefix = b.get("prefix", "")
        values_el = b.find(q("ssd:ParameterValues"))
        if b.get("source"):
            path = self._resolve(b.get("source"), w)
            pset, where = read_parameter_set(path, self._shown(path), self.seen,
                                             warnings=self.warnings)
            self.files.append((pset.el, where))
        elif values_el is not None:
            self.seen.add(values_el)
            pset_el = values_el.find(q("ssv:ParameterSet"))
            if pset_el is None:
                raise SspError(f"{at(values_el, self.where)}: no ssv:ParameterSet inside")
            pset, where = read_parameter_set(None, self.where, self.seen, pset_el,
                                             warnings=self.warnings)
        else:
            raise SspError(f"{w}: neither source nor ssd:ParameterValues")
        mapping = {}
        m_el = b.find(q("ssd:ParameterMapping"))
        if m_el is not None:
            self.seen.add(m_el)
            if m_el.get("type", PARAMETER_MAPPING) != PARAMETER_MAPPING:
                raise SspError(f"{at(m_el, self.where)}: type={m_el.get('type')!r} is not "
                               f"{PARAMETER_MAPPING}")
            if m_el.get("sourceBase", "SSD") != "SSD":
                raise SspError(f"{at(m_el, self.where)}: sourceBase="
                               f"{m_el.get('sourceBase')!r} is not supported")
            if m_el.get("source"):
                path = self._resolve(m_el.get("source"), at(m_el, self.where))
                mapping, m_root = read_mapping(path, self._shown(path), self.seen)
                self.files.append((m_root, self._shown(path)))
            else:
                inner = m_el.find(q("ssm:ParameterMapping"))
                if inner is None:
                    raise SspError(f"{at(m_el, self.where)}: no ssm:ParameterMapping inside")
                mapping, _ = read_mapping(None, self.where, self.seen, inner)
        self._annotations(b.find(q("ssd:Annotations")), b)
        for p in pset.parameters:
            name = prefix + p.name
            for entry in mapping.get(name) or [None]:  # one source may feed several targets
                target = entry.target if entry else name
                comp, var = self._parameter_target(target, owner, is_comp, p, where)
                if comp is None:
                    self._set_connector(var, p, entry, where)
                else:
                    self._set_parameter(comp, var, p, entry, where)

    def _parameter_target(self, target, owner, is_comp, p, where):
        w = f"{where}:{p.line}: parameter {p.name!r}"
        if is_comp:
            comp = self.comps[owner]
            if target not in comp.model.variables:
                raise SspError(f"{w}: {comp.model.path.name} (instance {comp.name}) has no "
                               f"variable {target!r}")
            return comp, comp.model.variables[target]
        # hierarchical name inside system ``owner``: element names, then the variable
        parts, path = target.split("."), owner
        for i in range(len(parts)):
            sub = f"{path}/{parts[i]}" if path else parts[i]
            if sub in self.comps:
                var = ".".join(parts[i + 1:])
                comp = self.comps[sub]
                if var not in comp.model.variables:
                    raise SspError(f"{w}: instance {comp.name} has no variable {var!r}")
                return comp, comp.model.variables[var]
            if not any(k[0] == sub or k[0].startswith(sub + "/") for k in self.nodes) and \
                    not any(c.startswith(sub + "/") for c in self.comps):
                break
            path = sub
        # a connector of this system or of a subsystem: SYSTEM.CONNECTOR, the connector's own
        # name may hold dots (longest system path first)
        for i in range(len(parts) - 1, -1, -1):
            sys_path = "/".join(([owner] if owner else []) + parts[:i])
            key = (sys_path, ".".join(parts[i:]))
            if key in self.nodes and self.nodes[key].comp is None:
                return None, key
        raise SspError(f"{w}: names no variable of system {owner or '(root)'} (expected "
                       "ELEMENT.VARIABLE)")

    def _set_connector(self, key, p, entry, where):
        """A system connector given a value: kept in ``self.values`` in the connector's unit
        (or the value's, when the connector has none) for ``_propagate``."""
        w = f"{where}:{p.line}: parameter {p.name!r}"
        node = self.nodes[key]
        label = f"connector {'.'.join(x for x in key if x)!r} of system {key[0] or '(root)'}"
        if node.kind not in ("input", "parameter"):
            raise SspError(f"{w}: {label} is {node.kind}; a value can be given to a system's "
                           "input or parameter connectors")
        if node.type is not None and not common.compatible(p.type, node.type) and \
                not common.compatible(node.type, p.type):
            raise SspError(f"{w}: {p.type} value for {label}, which is {node.type}")
        value, unit = p.value, p.unit
        suppress = entry is not None and entry.suppress
        if p.unit and node.unit and p.unit != node.unit and not suppress:
            try:
                conv = conversion(p.units.get(p.unit) or self._unit(p.unit, None),
                                  self._unit(node.unit, key))
            except UnitError as err:
                raise SspError(f"{w}: incompatible units: {err}") from None
            if conv is not None:
                value = conv.apply(value)
        if node.unit:
            unit = node.unit
        if entry is not None and entry.transform is not None:
            try:
                value = entry.transform.apply(value)
            except UnmappedValue as err:
                raise SspError(f"{entry.where}: {err}") from None
        self.values[key] = (value, unit, node.type or p.type, f"{where}:{p.line}")

    def _set_parameter(self, comp, var, p, entry, where):
        w = f"{where}:{p.line}: parameter {p.name!r}"
        value = p.value
        if not common.compatible(p.type, var.type):
            raise SspError(f"{w}: {p.type} value for {comp.name}.{var.name}, which is "
                           f"{var.type}")
        suppress = entry is not None and entry.suppress
        own = p.units.get(p.unit) if p.unit else None
        if own is not None and not common.same_unit(own, self._unit(p.unit, None)):
            raise SspError(f"{w}: unit {p.unit!r} of the parameter set's ssv:Units "
                           f"({common.describe(own)}) redefines it differently "
                           f"({common.describe(self._unit(p.unit, None))} in the SSD or an FMU)")
        if p.unit and var.unit and p.unit != var.unit and not suppress:
            try:
                conv = conversion(p.units.get(p.unit) or self._unit(p.unit, None),
                                  self._unit(var.unit, (comp.name, var.name)))
            except UnitError as err:
                raise SspError(f"{w}: incompatible units: {err}") from None
            if conv is not None:
                value = conv.apply(value)
        if entry is not None and entry.transform is not None:
            try:
                value = entry.transform.apply(value)
            except UnmappedValue as err:
                raise SspError(f"{entry.where}: {err}") from None
            if isinstance(entry.transform, Mapping):
                value = bool(value) if var.type == "Boolean" else int(value)
        comp.params[var.name] = value
