"""libcosim's ``OspSystemStructure.xml`` -> a scenario dict (the TOML's shape).

So that libcosim users can bring their configurations: simulators (FMU, initial values),
variable connections, start/end time, base step. The file is checked against libcosim's own
schema (``OspSystemStructure.xsd``, MPL-2.0, copied unchanged from libcosim) and every element
this tool cannot honour is an error naming it and its line: functions (LinearTransformation,
Sum, VectorSum) and the signal/group connections that use them or OspModelDescription groups,
per-simulator step sizes, the ECCO algorithm.

``fixedStep`` is libcosim's Jacobi algorithm, so the scenario runs Jacobi (``--algorithm``
overrides it): the same configuration gives the same numbers here and in libcosim.
"""
from __future__ import annotations

import functools
from pathlib import Path

from lxml import etree

from ...errors import CliError
from ...master.fmu_instance import FLOAT_TYPES, FmuModel
from ..ssp.common import compatible

NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
ROOT = f"{{{NS}}}OspSystemStructure"


class OspError(CliError):
    """An OspSystemStructure.xml that cannot be run as it is (names the element and line)."""


def is_osp(path) -> bool:
    """Whether ``path`` is an XML file whose root is ``OspSystemStructure``."""
    try:
        for _, el in etree.iterparse(str(path), events=("start",)):
            return el.tag == ROOT
    except (OSError, etree.XMLSyntaxError):
        return False
    return False


@functools.lru_cache(maxsize=None)
def _schema():
    return etree.XMLSchema(file=str(Path(__file__).with_name("OspSystemStructure.xsd")))


def _local(el):
    return etree.QName(el).localname


def _at(where, el):
    name = el.get("name")
    return f"{where}:{el.sourceline}: <{_local(el)}{f' name={name!r}' if name else ''}>"


def read(path) -> dict:
    """A scenario dict from an OspSystemStructure.xml (see module docstring)."""
    path = Path(path)
    where = str(path)
    try:
        root = etree.parse(str(path)).getroot()
    except (OSError, etree.XMLSyntaxError) as err:
        raise OspError(f"{where}: not readable XML: {err}") from None
    if not _schema().validate(root):
        problems = [f"{where}:{e.line}: {e.message}" for e in _schema().error_log]
        raise OspError(f"{where}: does not follow libcosim's OspSystemStructure schema:\n  "
                       + "\n  ".join(problems))
    ns = {"o": NS}

    def value(tag):
        el = root.find(f"o:{tag}", ns)
        return None if el is None else el.text.strip()

    algorithm = value("Algorithm") or "fixedStep"
    if algorithm != "fixedStep":
        el = root.find("o:Algorithm", ns)
        raise OspError(f"{_at(where, el)}: algorithm {algorithm!r} is not supported (only "
                       "fixedStep)")
    for tag in ("Functions", "EccoConfiguration"):
        el = root.find(f"o:{tag}", ns)
        if el is not None:
            raise OspError(f"{_at(where, el)}: not supported ({tag}: the run would ignore it)")
    step = value("BaseStepSize")
    run = {"start": float(value("StartTime") or 0.0),
           "stop": None if value("EndTime") is None else float(value("EndTime")),
           "step": None if step is None else float(step), "algorithm": "jacobi"}
    instances, models, warnings = {}, {}, []
    for sim in root.iterfind("o:Simulators/o:Simulator", ns):
        name, source = sim.get("name"), sim.get("source")
        w = _at(where, sim)
        if sim.get("stepSize") is not None and (step is None or
                                                float(sim.get("stepSize")) != float(step)):
            raise OspError(f"{w}: stepSize={sim.get('stepSize')}: a step of its own (not the "
                           "BaseStepSize) is not supported")
        if ":" in source.split("/")[0] or source.startswith("/"):
            raise OspError(f"{w}: source={source!r}: only FMU paths relative to the file are "
                           "supported")
        fmu = (path.parent / source).resolve()
        if not fmu.is_file():
            raise OspError(f"{w}: source={source!r}: no such file {fmu}")
        try:
            models[name] = model = FmuModel(fmu)
        except Exception as err:
            raise OspError(f"{w}: {err}") from None
        omd = fmu.with_name(f"{fmu.stem}_OspModelDescription.xml")
        if omd.is_file():
            warnings.append(f"{w}: {omd.name} (variable groups) is not used by this tool")
        params = {}
        for iv in sim.iterfind("o:InitialValues/o:InitialValue", ns):
            var, typed = iv.get("variable"), iv[0]
            kind = _local(typed)
            wv = f"{where}:{iv.sourceline}: <InitialValue variable={var!r}>"
            if var not in model.variables:
                raise OspError(f"{wv}: {fmu.name} (simulator {name}) has no such variable")
            vt = model.variables[var].type
            text = typed.get("value")
            if not (compatible(kind, vt) or (kind == "Integer" and vt in FLOAT_TYPES)):
                raise OspError(f"{wv}: {kind} value for a {vt} variable")
            params[var] = (float(text) if vt in FLOAT_TYPES else int(text) if kind == "Integer"
                           else text if kind == "String" else text.strip() in ("true", "1"))
        instances[name] = {"fmu": str(fmu), "parameters": params}
    connections = []
    conns = root.find("o:Connections", ns)
    for c in ([] if conns is None else conns):
        if not isinstance(c.tag, str):
            continue
        w = _at(where, c)
        if _local(c) != "VariableConnection":
            raise OspError(f"{w}: not supported ({_local(c)}: functions and variable groups "
                           "are not supported; use VariableConnection)")
        if c.get("powerBond") is not None:
            raise OspError(f"{w}: powerBond is not supported")
        ends = []
        for v in c.iterfind("o:Variable", ns):
            sim, var = v.get("simulator"), v.get("name")
            if sim not in models:
                raise OspError(f"{w}: unknown simulator {sim!r}")
            if var not in models[sim].variables:
                raise OspError(f"{w}: simulator {sim!r} has no variable {var!r}")
            ends.append((models[sim].variables[var].causality, f"{sim}.{var}"))
        kinds = sorted(k for k, _ in ends)
        if kinds != ["input", "output"]:
            raise OspError(f"{w}: connects {ends[0][1]} ({ends[0][0]}) and {ends[1][1]} "
                           f"({ends[1][0]}): one output and one input are needed")
        src = next(n for k, n in ends if k == "output")
        dst = next(n for k, n in ends if k == "input")
        connections.append(f"{src} -> {dst}")
    return {"name": path.stem, "run": run, "instances": instances, "connections": connections,
            "__warnings__": warnings}
