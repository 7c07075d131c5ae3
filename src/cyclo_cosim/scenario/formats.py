"""Scenario files that are not TOML: recognise what a file is before reading it as TOML.

``scenario.read_file`` reads ``.toml`` and SSP (``.ssp``/``.ssd``) itself and asks
``read_other`` about everything else, which

* reads a single FMU (``.fmu``) as a one-instance scenario (``cyclo-cosim run MODEL.fmu``):
  instance = the FMU's model identifier, all outputs recorded, start/stop/step from its
  DefaultExperiment (step: ``stepSize``, else (stop - start) / 500 as ``fmpy simulate`` does);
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


def fmu_scenario(path: Path) -> dict:
    """One FMU as a scenario: instance named by its model identifier, all outputs recorded."""
    from ..master.fmu_instance import FmuModel

    model = FmuModel(path)
    de = model.md.defaultExperiment
    start = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    stop = float(de.stopTime) if de is not None and de.stopTime is not None else start + 1.0
    if de is not None and de.stepSize is not None:
        step = float(de.stepSize)
    else:
        step = round((stop - start) / 500, 9)
    return {"name": path.stem, "description": f"single FMU {path.name}",
            "run": {"start": start, "stop": stop, "step": step},
            "instances": {model.identifier: {"fmu": str(path.resolve())}}}


def fmu_set(item: str, instance: str) -> str:
    """``--set VAR=V`` on a single FMU is ``--set INSTANCE.VAR=V`` (``run.KEY`` and an explicit
    ``INSTANCE.`` prefix stay as they are; variable names may contain dots)."""
    target = item.partition("=")[0].strip()
    if target.startswith(("run.", f"{instance}.")):
        return item
    return f"{instance}.{item.lstrip()}"
