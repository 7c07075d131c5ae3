"""Reading SSP XML files (.ssd, .ssv, .ssm) checked against the standard's XML schemas.

SSP 1.0 is checked with the schemas fmpy ships (``fmpy/ssp/schema``); SSP 2.0 with the
Modelica Association's 2.0 schemas in ``schema2/`` (BSD-2-Clause, copied unchanged from the
standard's release as packaged by pyssp-standard). Both versions use the same namespaces
(``http://ssp-standard.org/SSP1/...``); the root's ``version`` attribute selects the schema.
A schema violation is an ``SspError`` that lists every problem with its line number.
"""
from __future__ import annotations

import functools
from pathlib import Path

from lxml import etree

from ...errors import CliError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "osp": "https://opensimulationplatform.com/SSP/1.0",
    "cc": "https://cyclo-cosim.invalid/ssp/1",
}
PREFIX = {uri: p for p, uri in NS.items()}
SCHEMA_FILES = {"ssd": "SystemStructureDescription.xsd",
                "ssv": "SystemStructureParameterValues.xsd",
                "ssm": "SystemStructureParameterMapping.xsd"}
VERSIONS = ("1.0", "2.0")


class SspError(CliError):
    """An SSP file that cannot be run as it is: names the file, the element and its line."""


def tag(el) -> str:
    """``ssd:Component`` for an lxml element (namespace as its usual prefix)."""
    q = etree.QName(el)
    return f"{PREFIX.get(q.namespace, q.namespace)}:{q.localname}" if q.namespace \
        else q.localname


def at(el, where) -> str:
    """'FILE:LINE: <ssd:Component name="x">' for messages."""
    name = el.get("name")
    return f"{where}:{el.sourceline}: <{tag(el)}{f' name={name!r}' if name else ''}>"


def q(name: str) -> str:
    """``ssd:System`` -> ``{uri}System``."""
    p, local = name.split(":")
    return f"{{{NS[p]}}}{local}"


@functools.lru_cache(maxsize=None)
def _schema(kind, version):
    if version.startswith("1."):
        import fmpy
        folder = Path(fmpy.__file__).parent / "ssp" / "schema"
    else:
        folder = Path(__file__).parent / "schema2"
    return etree.XMLSchema(file=str(folder / SCHEMA_FILES[kind]))


def load(path, kind, where=None, data=None):
    """Parse and schema-check one SSP file; returns (root element, version)."""
    where = where or str(path)
    try:
        parser = etree.XMLParser(remove_blank_text=False, resolve_entities=False)
        root = (etree.fromstring(data, parser) if data is not None
                else etree.parse(str(path), parser).getroot())
    except (OSError, etree.XMLSyntaxError) as err:
        raise SspError(f"{where}: not readable XML: {err}") from None
    return root, check(root, kind, where)


def check(root, kind, where):
    """Schema-check ``root`` (a file's root, or an inline ssv:ParameterSet / ssm:ParameterMapping
    inside an SSD, which the SSD schema only checks laxly); returns its version."""
    version = root.get("version")
    if version is None or not (version.startswith("1.") or version == "2.0"):
        raise SspError(f"{at(root, where)}: version={version!r}: this reader knows SSP "
                       f"{' and '.join(VERSIONS)}")
    # the 1.0 schema's own pattern (1.N, 1.N-tag) decides what else counts as 1.x
    schema = _schema(kind, "1.0" if version.startswith("1.") else "2.0")
    if not schema.validate(root):
        problems = [f"{where}:{e.line}: {e.message}" for e in schema.error_log]
        raise SspError(f"{where}: does not follow the SSP {version} schema "
                       f"({SCHEMA_FILES[kind]}):\n  " + "\n  ".join(problems))
    return version
