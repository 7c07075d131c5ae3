"""Scenario files that are not TOML: recognise what a file is before reading it as TOML.

``scenario.read_file`` reads ``.toml`` and SSP (``.ssp``/``.ssd``) itself and asks
``read_other`` about everything else, which

* reads a single FMU (``.fmu``) as a one-instance scenario (``cyclo-cosim run MODEL.fmu``):
  instance = the FMU's model identifier, all outputs recorded, start/stop from its
  DefaultExperiment (else 0 and start + 1), the interface it has (Co-Simulation when it has
  both, as fmpy), and the step computed after the overrides by ``default_step``, the rule of
  ``fmpy.simulate_fmu``'s output interval;
* hands an SSP archive or SystemStructure.ssd that has another suffix to the SSP reader;
* reads libcosim's ``OspSystemStructure.xml`` (whatever its file name) with ``osp.read``;
* recognises other formats (a Maestro / INTO-CPS multi-model JSON, an FMU's bare
  modelDescription.xml, other XML, JSON, binary files) and refuses them with a message that
  says what the file is and what is supported, instead of "invalid TOML";
* returns None for anything else (read as TOML).

Hook for more readers: ``READERS[kind] = function(path) -> raw scenario dict`` (the dict that a
TOML scenario parses to; see docs/scenarios.md). ``kind`` is one of ``KINDS``; a registered
reader replaces the refusal (or, for "osp", the built-in reader).
"""
from __future__ import annotations

import json
import zipfile
from pathlib import Path

from ..errors import ScenarioError

KINDS = {
    "osp": "an OSP system structure (OspSystemStructure.xml, libcosim / Open Simulation "
           "Platform)",
    "maestro": "a Maestro / INTO-CPS multi-model configuration (JSON)",
    "model_description": "an FMU's modelDescription.xml (run the .fmu archive instead)",
}
READERS: dict = {}
SUPPORTED = ("supported scenario formats: TOML (.toml, docs/scenarios.md), SSP (.ssp archive "
             "or SystemStructure.ssd), libcosim's OspSystemStructure.xml; a single FMU (.fmu) "
             "runs directly")


def read_other(path: Path):
    """The raw scenario dict of a non-TOML file, None to read it as TOML; ScenarioError for
    a recognised format that cannot be read (saying what it is)."""
    path = Path(path)
    kind, what = identify(path)
    if kind is None:
        return None
    if kind == "fmu":
        return fmu_scenario(path)
    if kind == "ssp":
        from . import ssp
        return ssp.read(path)
    if kind in READERS:
        return READERS[kind](path)
    if kind == "osp":
        from . import osp
        return osp.read(path)
    xml = ", not libcosim's OspSystemStructure" if kind in ("xml", "model_description") else ""
    raise ScenarioError(f"{path}: this is {what}{xml}, which is not read here; {SUPPORTED}")


def identify(path: Path):
    """(kind, description) of a file that is not TOML, or (None, None)."""
    head = path.read_bytes()[:65536]
    if head[:4] == b"PK\x03\x04":
        try:
            names = set(zipfile.ZipFile(path).namelist())
        except zipfile.BadZipFile:
            return "binary", "a damaged zip archive"
        if "modelDescription.xml" in names:
            return "fmu", "an FMU"
        if "SystemStructure.ssd" in names:
            return "ssp", "an SSP archive"
        return "zip", "a zip archive that is neither an FMU nor an SSP"
    if path.suffix.lower() == ".fmu":
        return "binary", "not an FMU (an FMU is a zip archive)"
    text = head.lstrip(b"\xef\xbb\xbf").lstrip()
    if text.startswith(b"<"):
        root = _xml_root(path)
        if root == "OspSystemStructure":
            return "osp", KINDS["osp"]
        if root == "SystemStructureDescription":
            return "ssp", "an SSP SystemStructure.ssd"
        if root == "fmiModelDescription":
            return "model_description", KINDS["model_description"]
        return "xml", f"an XML document (root element <{root}>), not a scenario"
    if text.startswith(b"{") and path.suffix.lower() != ".toml":
        try:
            data = json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError):
            return "json", "a JSON file that does not parse"
        if isinstance(data, dict) and "fmus" in data and "connections" in data:
            return "maestro", KINDS["maestro"]
        return "json", "a JSON file, not a scenario"
    if b"\0" in head:
        return "binary", "a binary file"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as err:
        if err.start < len(head) - 4:  # not just a character cut at the 64 KiB boundary
            return "binary", "not a text file (not UTF-8)"
    return None, None


def _xml_root(path):
    from lxml import etree

    try:
        for _, el in etree.iterparse(str(path), events=("start",)):
            return etree.QName(el).localname
    except etree.XMLSyntaxError as err:
        raise ScenarioError(f"{path}: invalid XML: {err}") from None
    return "?"


SINGLE = "__single_fmu__"  # marks the scenario dict of a single FMU (popped by the loader)


def fmu_scenario(path: Path) -> dict:
    """One FMU as a scenario: instance named by its model identifier, all outputs recorded;
    the interface is Co-Simulation if the FMU has it, else Model Exchange (as fmpy picks)."""
    from fmpy import read_model_description

    from ..master.fmu_instance import FmuModel

    try:
        md = read_model_description(str(path), validate=False)
    except Exception:
        md = None  # FmuModel reports what is wrong with the file
    interface = "me" if md is not None and md.coSimulation is None and md.modelExchange else "cs"
    model = FmuModel(path, interface)
    de = model.md.defaultExperiment
    start = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    stop = float(de.stopTime) if de is not None and de.stopTime is not None else start + 1.0
    inst = {"fmu": str(path.resolve())}
    if interface == "me":
        inst["interface"] = "me"
    return {"name": path.stem, "description": f"single FMU {path.name}",
            "run": {"start": start, "stop": stop},  # step: default_step, after the overrides
            "instances": {model.identifier: inst}, SINGLE: True}


def apply_fmu_options(data: dict, interface=None, solver=None, rtol=None) -> None:
    """``--interface me|cs``, ``--solver``, ``--rtol`` of a single-FMU run, into its instance
    table (checked there by ``master.model_exchange.settings_from_table``)."""
    from fmpy import read_model_description

    inst = next(iter(data["instances"].values()))
    if interface is not None:
        md = read_model_description(inst["fmu"], validate=False)
        has = {"cs": md.coSimulation is not None, "me": md.modelExchange is not None}
        if not has[interface]:
            raise ScenarioError(f"--interface {interface}: {inst['fmu']} has no "
                                f"{'Co-Simulation' if interface == 'cs' else 'Model Exchange'} "
                                f"interface (it has {' and '.join(k for k, v in has.items() if v)})")
        inst.pop("interface", None)
        if interface == "me":
            inst["interface"] = "me"
    if (solver is not None or rtol is not None) and inst.get("interface") != "me":
        raise ScenarioError(f"--{'solver' if solver is not None else 'rtol'}: a Co-Simulation "
                            "FMU integrates itself; solver settings need --interface me")
    if solver is not None:
        inst["solver"] = solver
    if rtol is not None:
        inst["rtol"] = rtol


def default_step(md, interface: str, start: float, stop: float) -> float:
    """The communication step of a single-FMU run without --step: fmpy.simulate_fmu's output
    interval (fmpy 0.3), computed from the run window after the overrides.

    Co-Simulation: the FMU's fixedInternalStepSize (FMI 3), else its DefaultExperiment
    stepSize, doubled while the run would have more than 1000 steps; without either,
    ``fmpy.util.auto_interval(stop - start)`` (a round step giving 500 to 1000 steps).
    Model Exchange: 10^(round(log10(stop - start)) - 3), doubled while more than 1000 steps
    (fmpy ignores stepSize there)."""
    import math

    from fmpy.util import auto_interval

    span = stop - start
    if not span > 0:
        raise ScenarioError(f"run: stop ({stop!r}) must be after start ({start!r})")
    if interface == "me":
        h = 10.0 ** (round(math.log10(span)) - 3)
    else:
        cs = md.coSimulation
        de = md.defaultExperiment
        h = getattr(cs, "fixedInternalStepSize", None)
        if h is None and de is not None:
            h = de.stepSize
        if h is None:
            return float(auto_interval(span))
        h = float(h)
    while span / h > 1000:
        h *= 2
    return float(h)


def fmu_set(item: str, instance: str) -> str:
    """``--set VAR=V`` on a single FMU is ``--set INSTANCE.VAR=V`` (``run.KEY`` and an explicit
    ``INSTANCE.`` prefix stay as they are; variable names may contain dots)."""
    target = item.partition("=")[0].strip()
    if target.startswith(("run.", f"{instance}.")):
        return item
    return f"{instance}.{item.lstrip()}"
