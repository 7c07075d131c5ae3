"""SSP 1.0 export and import: a scenario as ``SystemStructure.ssd`` + ``resources/*.fmu``.

The archive is what other SSP tools expect: one ``ssd:System`` whose ``ssd:Component``s point at
the FMUs in ``resources/``, ``ssd:Connector``s for every connected variable, ``ssd:Connection``s,
parameter values inline in ``ssd:ParameterBindings``, and ``ssd:DefaultExperiment`` with start
and stop. SSP has no field for the communication step, so it is written twice in annotations:
libcosim's ``com.opensimulationplatform`` FixedStepAlgorithm (so ``cosim`` runs it as is) and
``org.cyclo-cosim`` (step, algorithm, recorded signals, decimation), which ``read`` uses to turn
the archive back into the same scenario.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..atomic import atomic_path
from ..errors import CliError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "https://opensimulationplatform.com/SSP/1.0",
    "cc": "https://cyclo-cosim.invalid/ssp/1",
}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


def _q(tag):
    p, t = tag.split(":")
    return f"{{{NS[p]}}}{t}"


def _fmt(x):
    return repr(float(x)) if isinstance(x, float) else str(x).lower() if isinstance(x, bool) \
        else str(x)


def ssd_xml(sc) -> tuple[bytes, dict]:
    """The SystemStructure.ssd of scenario ``sc`` and {resource name: FMU path}."""
    r = sc.resolved
    system = sc.system
    root = ET.Element(_q("ssd:SystemStructureDescription"), version="1.0", name=sc.name)
    sysel = ET.SubElement(root, _q("ssd:System"), name=sc.name)
    elements = ET.SubElement(sysel, _q("ssd:Elements"))
    resources = {}
    used = {}
    for c in system.connections:
        for inst, var in ((c.src, c.src_var), (c.dst, c.dst_var)):
            if var not in used.setdefault(inst, []):
                used[inst].append(var)
    for spec in system.instances:
        model = r.models[spec.name]
        res = f"resources/{spec.name}.fmu"
        resources[res] = model.path
        comp = ET.SubElement(elements, _q("ssd:Component"), name=spec.name,
                             type="application/x-fmu-sharedlibrary", source=res)
        names = used.get(spec.name, [])
        if names:
            conns = ET.SubElement(comp, _q("ssd:Connectors"))
            for var in names:
                v = model.variables[var]
                cn = ET.SubElement(conns, _q("ssd:Connector"), name=var, kind=v.causality)
                ET.SubElement(cn, _q(f"ssc:{v.type}"))
        if spec.values:
            pb = ET.SubElement(ET.SubElement(comp, _q("ssd:ParameterBindings")),
                               _q("ssd:ParameterBinding"))
            pset = ET.SubElement(ET.SubElement(pb, _q("ssd:ParameterValues")),
                                 _q("ssv:ParameterSet"), version="1.0", name="parameters")
            params = ET.SubElement(pset, _q("ssv:Parameters"))
            for var, value in spec.values.items():
                v = model.variables[var]
                p = ET.SubElement(params, _q("ssv:Parameter"), name=var)
                ET.SubElement(p, _q(f"ssv:{v.type}"), value=_fmt(
                    float(value) if v.type == "Real" else
                    bool(value) if v.type == "Boolean" else int(value)))
    if system.connections:
        cons = ET.SubElement(sysel, _q("ssd:Connections"))
        for c in system.connections:
            ET.SubElement(cons, _q("ssd:Connection"), startElement=c.src,
                          startConnector=c.src_var, endElement=c.dst, endConnector=c.dst_var)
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
    return xml, resources


def export(sc, out_path):
    """Write ``out_path`` (.ssp archive, deterministic, atomic). External CSV inputs are not
    part of SSP 1.0: they become a generated table FMU (``table_fmu``) giving the same values."""
    if sc.system.external is not None:
        import tempfile

        from ..table_fmu import with_table_fmu
        with tempfile.TemporaryDirectory(prefix="cyclo-ssp-table-") as tmp:
            return export(with_table_fmu(sc, Path(tmp)), out_path)
    out_path = Path(out_path)
    xml, resources = ssd_xml(sc)
    with atomic_path(out_path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        _add(zf, "SystemStructure.ssd", xml)
        for name, path in sorted(resources.items()):
            _add(zf, name, Path(path).read_bytes())
    return out_path


def _add(zf, name, data):
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    zf.writestr(info, data)
