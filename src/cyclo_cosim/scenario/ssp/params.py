"""SSP parameter files: ``ssv:ParameterSet`` (values) and ``ssm:ParameterMapping`` (names).

Both come inline in a ``ssd:ParameterBinding`` or as files in the archive (``source=``); files
are schema-checked on their own. A parameter given twice in one set: the SSP standard states no
rule, so the last one is used, as OMSimulator does, with a warning naming both lines. One
mapping source may feed several targets (one value, several parameters). Values are typed (Real/Float64 with an optional unit, Integer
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


def read_parameter_set(path, where, seen, el=None, warnings=None):
    """(ParameterSet, where) from a .ssv file or an inline ``ssv:ParameterSet`` element;
    ``warnings`` (a list) receives what was overridden."""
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
    params = {}  # name -> Parameter, in the order first given
    for p in box.findall(q("ssv:Parameter")):
        seen.add(p)
        values = [c for c in p if isinstance(c.tag, str) and tag(c).startswith("ssv:")]
        if len(values) != 1:
            raise SspError(f"{at(p, where)}: expected one value element")
        v = values[0]
        seen.add(v)
        typ, value = common.typed_value(v, where)
        name = p.get("name")
        if name in params:
            first = params.pop(name).line
            if warnings is None:
                raise SspError(f"{at(p, where)}: parameter {name!r} appears twice")
            warnings.append(f"{where}:{p.sourceline}: parameter {name!r} is given twice in one "
                            f"parameter set (lines {first} and {p.sourceline}): the last one, "
                            f"line {p.sourceline}, is used")
        params[name] = Parameter(name, typ, value, v.get("unit"), p.sourceline, units)
        ann = p.find(q("ssv:Annotations"))
        if ann is not None:
            seen.update(ann.iter())
    ann = el.find(q("ssv:Annotations"))
    if ann is not None:
        seen.update(ann.iter())
    return ParameterSet(el.get("name"), list(params.values()), el), where


def read_mapping(path, where, seen, el=None):
    """({source name: [MappingEntry, ...]}, element) from a .ssm file or an inline
    ``ssm:ParameterMapping``; a source may have several targets, a pair may appear once."""
    if el is None:
        el, _ = load(path, "ssm", where)
    else:
        check(el, "ssm", where)
    seen.add(el)
    out = {}
    for e in el.findall(q("ssm:MappingEntry")):
        seen.add(e)
        src = e.get("source")
        for other in out.get(src, []):
            if other.target == e.get("target"):
                raise SspError(f"{at(e, where)}: source {src!r} is mapped to "
                               f"{e.get('target')!r} twice (also at {other.where})")
        xf, _ = common.transformation(e, seen, where)
        out.setdefault(src, []).append(MappingEntry(
            src, e.get("target"), xf, e.get("suppressUnitConversion", "false") in ("true", "1"),
            f"{where}:{e.sourceline}"))
        ann = e.find(q("ssm:Annotations"))
        if ann is not None:
            seen.update(ann.iter())
    ann = el.find(q("ssm:Annotations"))
    if ann is not None:
        seen.update(ann.iter())
    return out, el
