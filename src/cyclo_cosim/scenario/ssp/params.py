"""SSP parameter files: ``ssv:ParameterSet`` (values) and ``ssm:ParameterMapping`` (names).

Both come inline in a ``ssd:ParameterBinding`` or as files in the archive (``source=``); files
are schema-checked on their own. Values are typed (Real/Float64 with an optional unit, Integer
and its 2.0 siblings, Boolean); String, Enumeration and Binary values are refused because the
master cannot set them, rather than skipped.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from . import common
from .schema import SspError, at, check, load, q, tag


@dataclass
class Parameter:
    name: str
    type: str  # master type
    value: object
    unit: str | None
    line: int
    units: dict = field(default_factory=dict)  # the set's own ssv:Units


@dataclass
class ParameterSet:
    name: str
    parameters: list
    el: object = None


@dataclass
class MappingEntry:
    source: str
    target: str
    transform: object
    suppress: bool
    where: str


def read_parameter_set(path, where, seen, el=None):
    """(ParameterSet, where) from a .ssv file or an inline ``ssv:ParameterSet`` element."""
    if el is None:
        el, _ = load(path, "ssv", where)
    else:
        check(el, "ssv", where)
    seen.add(el)
    units = common.units(el.find(q("ssv:Units")), seen, where)
    enums = el.find(q("ssv:Enumerations"))
    if enums is not None:
        seen.update(enums.iter())  # only used by Enumeration values, which are refused
    box = el.find(q("ssv:Parameters"))
    seen.add(box)
    params = []
    names = set()
    for p in box.findall(q("ssv:Parameter")):
        seen.add(p)
        values = [c for c in p if isinstance(c.tag, str) and tag(c).startswith("ssv:")]
        if len(values) != 1:
            raise SspError(f"{at(p, where)}: expected one value element")
        v = values[0]
        seen.add(v)
        typ, value = common.typed_value(v, where)
        if p.get("name") in names:
            raise SspError(f"{at(p, where)}: parameter {p.get('name')!r} appears twice")
        names.add(p.get("name"))
        params.append(Parameter(p.get("name"), typ, value, v.get("unit"), p.sourceline, units))
        ann = p.find(q("ssv:Annotations"))
        if ann is not None:
            seen.update(ann.iter())
    ann = el.find(q("ssv:Annotations"))
    if ann is not None:
        seen.update(ann.iter())
    return ParameterSet(el.get("name"), params, el), where


def read_mapping(path, where, seen, el=None):
    """({source name: MappingEntry}, element) from a .ssm file or an inline
    ``ssm:ParameterMapping``."""
    if el is None:
        el, _ = load(path, "ssm", where)
    else:
        check(el, "ssm", where)
    seen.add(el)
    out = {}
    for e in el.findall(q("ssm:MappingEntry")):
        seen.add(e)
        src = e.get("source")
        if src in out:
            raise SspError(f"{at(e, where)}: source {src!r} is mapped twice")
        xf, _ = common.transformation(e, seen, where)
        out[src] = MappingEntry(src, e.get("target"), xf,
                                e.get("suppressUnitConversion", "false") in ("true", "1"),
                                f"{where}:{e.sourceline}")
        ann = e.find(q("ssm:Annotations"))
        if ann is not None:
            seen.update(ann.iter())
    ann = el.find(q("ssm:Annotations"))
    if ann is not None:
        seen.update(ann.iter())
    return out, el
