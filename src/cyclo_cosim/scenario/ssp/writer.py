"""SSP 1.0 export: a scenario as ``SystemStructure.ssd`` + ``resources/*.fmu`` (+ .ssv).

The archive is what other SSP tools expect: one ``ssd:System`` whose ``ssd:Component``s point at
the FMUs in ``resources/``; an ``ssd:Connector`` for every connected and every recorded variable
(kind = causality, type, unit, with the units' definitions from the FMUs in ``ssd:Units``);
``ssd:Connection``s with the scenario's own transform as ``ssc:LinearTransformation`` /
``ssc:Integer``- or ``ssc:BooleanMappingTransformation`` and ``suppressUnitConversion`` for
``unit_check = false`` (unit conversions follow from the connector units); parameter values
inline in ``ssd:ParameterBindings`` or, with ``parameters="ssv"``, as ``resources/INST.ssv``;
``ssd:DefaultExperiment`` with start and stop. SSP has no field for the communication step, so
it is written twice in annotations: libcosim's ``com.opensimulationplatform`` FixedStepAlgorithm
(so ``cosim`` runs it as is) and ``org.cyclo-cosim`` (step, algorithm, recorded signals,
decimation), which the reader uses to turn the archive back into the same scenario.

SSP cannot say in which order the components step. Other tools step Jacobi-style (fmpy.ssp,
libcosim), so a Gauss-Seidel scenario whose connections are not all one-step delays gives other
results there: ``export`` returns a warning listing those connections.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ...atomic import atomic_path
from ...errors import CliError
from ...master.transform import Linear, Mapping
from ...master.units import BASE_UNITS, units_of
from .schema import NS

for _p, _u in NS.items():
    ET.register_namespace(_p, _u)
KINDS = ("input", "output", "parameter", "calculatedParameter")


def _q(tag):
    p, t = tag.split(":")
    return f"{{{NS[p]}}}{t}"


def _fmt(x):
    return repr(float(x)) if isinstance(x, float) else str(x).lower() if isinstance(x, bool) \
        else str(x)


def order_warning(sc):
    """The warning that another (Jacobi) tool gives other results, or None."""
    plan = sc.resolved.plan
    if plan.algorithm != "gauss-seidel":
        return None
    delayed = set(map(str, plan.delayed))
    direct = [str(c) for c in sc.system.connections if str(c) not in delayed]
    if not direct:
        return None
    return (f"{sc.path}: the result depends on the stepping order: SSP cannot express the "
            f"Gauss-Seidel order ({' -> '.join(plan.order)}), and tools that step Jacobi-style "
            f"(fmpy.ssp, libcosim) delay these {len(direct)} connection(s) by one step, which "
            f"this run does not: {'; '.join(direct)}. Export with --algorithm jacobi for an "
            "archive that runs the same everywhere.")


def ssd_xml(sc, parameters="inline") -> tuple[bytes, dict, dict]:
    """SystemStructure.ssd of scenario ``sc``, {resource name: FMU path} and
    {resource name: .ssv bytes}."""
    if parameters not in ("inline", "ssv"):
        raise CliError(f"parameters={parameters!r}: expected 'inline' or 'ssv'")
    r = sc.resolved
    system = sc.system
    for spec in system.instances:
        if "/" in spec.name or "." in spec.name:
            raise CliError(f"{sc.path}: instance '{spec.name}': names with '/' or '.' (from a "
                           "nested SSP system) cannot be exported as one flat system")
        # master features SSP has no element for: refused rather than dropped
        if getattr(spec, "map", None):
            raise CliError(f"{sc.path}: instances.{spec.name}.map: SSP cannot carry a name "
                           "mapping (its connectors must use the FMU's own names)")
        if getattr(spec, "step_multiple", 1) != 1:
            raise CliError(f"{sc.path}: instances.{spec.name}: SSP cannot carry a per-instance "
                           f"step (step_multiple = {spec.step_multiple})")
    if getattr(system, "loops", None) is not None:
        raise CliError(f"{sc.path}: run.loops: SSP cannot carry the master's loop iteration "
                       "settings")
    root = ET.Element(_q("ssd:SystemStructureDescription"), version="1.0", name=sc.name)
    sysel = ET.SubElement(root, _q("ssd:System"), name=sc.name)
    elements = ET.SubElement(sysel, _q("ssd:Elements"))
    resources, ssv_files, used_units, enumerations = {}, {}, {}, {}
    exposed = {}
    for key in [k for c in system.connections for k in (c.source, c.target)] + list(r.record):
        inst, var = key.split(".", 1)
        if var not in exposed.setdefault(inst, []):
            exposed[inst].append(var)
    for spec in system.instances:
        model = r.models[spec.name]
        res = f"resources/{spec.name}.fmu"
        resources[res] = model.path
        comp = ET.SubElement(elements, _q("ssd:Component"), name=spec.name,
                             type="application/x-fmu-sharedlibrary", source=res)
        if getattr(spec, "interface", "cs") == "me":
            _model_exchange(comp, spec, sc)
        names = [v for v in exposed.get(spec.name, [])
                 if model.variables[v].causality in KINDS]
        if names:
            conns = ET.SubElement(comp, _q("ssd:Connectors"))
            for var in names:
                v = model.variables[var]
                cn = ET.SubElement(conns, _q("ssd:Connector"), name=var, kind=v.causality)
                t = ET.SubElement(cn, _q(f"ssc:{ssp_type(v, sc)}"))
                if v.type == "Enumeration":
                    t.set("name", _use_enumeration(enumerations, v, sc))
                if v.unit and ssp_type(v, sc) == "Real":
                    t.set("unit", v.unit)
                    _use_unit(used_units, v.unit, model, sc)
        if spec.values:
            pb = ET.SubElement(ET.SubElement(comp, _q("ssd:ParameterBindings")),
                               _q("ssd:ParameterBinding"))
            pset = _parameter_set(spec, model, sc)
            if parameters == "ssv":
                name = f"resources/{spec.name}.ssv"
                pb.set("source", name)
                ssv_files[name] = ET.tostring(pset, encoding="UTF-8", xml_declaration=True)
            else:
                ET.SubElement(pb, _q("ssd:ParameterValues")).append(pset)
    if system.connections:
        cons = ET.SubElement(sysel, _q("ssd:Connections"))
        for c in system.connections:
            el = ET.SubElement(cons, _q("ssd:Connection"), startElement=c.src,
                               startConnector=c.src_var, endElement=c.dst, endConnector=c.dst_var)
            if not c.unit_check:
                el.set("suppressUnitConversion", "true")
            _transform(el, c, r.models[c.dst].variables[c.dst_var].type)
    if enumerations:
        enums = ET.SubElement(root, _q("ssd:Enumerations"))
        for name, items in sorted(enumerations.items()):
            e = ET.SubElement(enums, _q("ssc:Enumeration"), name=name)
            for item, value in items:
                ET.SubElement(e, _q("ssc:Item"), name=item, value=str(value))
    if used_units:
        units = ET.SubElement(root, _q("ssd:Units"))
        for name, u in sorted(used_units.items()):
            ue = ET.SubElement(units, _q("ssc:Unit"), name=name)
            base = ET.SubElement(ue, _q("ssc:BaseUnit"))
            if u.exponents is not None:
                for b, e in zip(BASE_UNITS, u.exponents):
                    if e:
                        base.set(b, str(e))
                if u.factor != 1.0:
                    base.set("factor", repr(u.factor))
                if u.offset != 0.0:
                    base.set("offset", repr(u.offset))
    exp = ET.SubElement(root, _q("ssd:DefaultExperiment"), startTime=_fmt(system.start),
                        stopTime=_fmt(system.stop))
    anns = ET.SubElement(exp, _q("ssd:Annotations"))
    a1 = ET.SubElement(anns, _q("ssc:Annotation"), type="com.opensimulationplatform")
    ET.SubElement(ET.SubElement(a1, _q("osp:Algorithm")), _q("osp:FixedStepAlgorithm"),
                  baseStepSize=_fmt(system.step))
    a2 = ET.SubElement(anns, _q("ssc:Annotation"), type="org.cyclo-cosim")
    run = ET.SubElement(a2, _q("cc:Run"), step=_fmt(system.step), algorithm=system.algorithm,
                        decimation=str(system.decimation))
    for s in system.record or []:
        ET.SubElement(run, _q("cc:Record"), signal=s)
    xml = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    return xml, resources, ssv_files


def _use_unit(used, name, model, sc):
    u = units_of(model.md).get(name)
    if u is None:
        return  # the FMU declares the unit without a definition: nothing to write
    if name in used and used[name] != u:
        raise CliError(f"{sc.path}: unit '{name}' is defined differently by two FMUs "
                       f"({model.path.name}); SSP has one definition per unit name")
    used[name] = u


def ssp_type(v, sc):
    """The SSP 1.0 type element for a variable: FMI 3's float and integer types are Real and
    Integer there; Binary and Clock have no connector the master could run."""
    from ...master.fmu_instance import FLOAT_TYPES, INTEGER_TYPES
    if v.type in FLOAT_TYPES:
        return "Real"
    if v.type in INTEGER_TYPES:
        return "Integer"
    if v.type in ("Boolean", "String", "Enumeration"):
        return v.type
    raise CliError(f"{sc.path}: {v.name}: type {v.type} cannot be exported to SSP 1.0")


def _use_enumeration(used, v, sc):
    name = v.declared or v.name
    if name in used and used[name] != tuple(v.items):
        raise CliError(f"{sc.path}: enumeration '{name}' is defined differently by two FMUs")
    used[name] = tuple(v.items)
    return name


def _parameter_set(spec, model, sc):
    pset = ET.Element(_q("ssv:ParameterSet"), version="1.0", name=spec.name)
    params = ET.SubElement(pset, _q("ssv:Parameters"))
    for var, value in spec.values.items():
        v = model.variables[var]
        kind = ssp_type(v, sc)
        p = ET.SubElement(params, _q("ssv:Parameter"), name=var)
        if kind == "Enumeration":  # by item name, as SSP writes enumeration values
            names = {val: item for item, val in v.items}
            text = value if isinstance(value, str) else names.get(int(value), str(value))
        else:
            text = _fmt(float(value) if kind == "Real" else bool(value) if kind == "Boolean"
                        else value if kind == "String" else int(value))
        el = ET.SubElement(p, _q(f"ssv:{kind}"), value=text)
        if kind == "Real" and v.unit:
            el.set("unit", v.unit)
    return pset


def _transform(el, c, dst_type):
    xf = c.transform
    if xf is None:
        return
    if isinstance(xf, Linear):
        ET.SubElement(el, _q("ssc:LinearTransformation"), factor=repr(xf.factor),
                      offset=repr(xf.offset))
    elif isinstance(xf, Mapping):
        kind = "Boolean" if dst_type == "Boolean" else "Integer"
        m = ET.SubElement(el, _q(f"ssc:{kind}MappingTransformation"))
        for a, b in xf.pairs:
            cast = (lambda x: _fmt(bool(x))) if kind == "Boolean" else (lambda x: str(int(x)))
            ET.SubElement(m, _q("ssc:MapEntry"), source=cast(a), target=cast(b))


def _model_exchange(comp, spec, sc):
    """An ME instance is a Component with implementation="ModelExchange" (SSP 1.0); SSP has no
    place for the importer's solver settings, so only the defaults can be exported."""
    from ...master.model_exchange import MeSettings

    if spec.me is not None and spec.me != MeSettings():
        raise CliError(f"{sc.path}: instances.{spec.name}: SSP cannot carry Model Exchange "
                       f"solver settings ({spec.me.describe()}); remove them to export "
                       "(the importing tool then chooses its solver)")
    comp.set("implementation", "ModelExchange")


def export(sc, out_path, parameters="inline"):
    """Write ``out_path`` (.ssp archive, deterministic, atomic) and return it. External CSV
    inputs are not part of SSP 1.0: they become a generated table FMU (``table_fmu``) giving
    the same values. ``order_warning(sc)`` says whether other tools will step it differently."""
    if sc.system.external is not None:
        import tempfile

        from ..table_fmu import with_table_fmu
        with tempfile.TemporaryDirectory(prefix="cyclo-ssp-table-") as tmp:
            return export(with_table_fmu(sc, Path(tmp)), out_path, parameters)
    out_path = Path(out_path)
    xml, resources, ssv_files = ssd_xml(sc, parameters)
    with atomic_path(out_path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        _add(zf, "SystemStructure.ssd", xml)
        for name, path in sorted(resources.items()):
            _add(zf, name, Path(path).read_bytes())
        for name, data in sorted(ssv_files.items()):
            _add(zf, name, data)
    return out_path


def _add(zf, name, data):
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    zf.writestr(info, data)
