"""What .ssd, .ssv and .ssm share (the ssc namespace): units, transformations, value types."""
from __future__ import annotations

from ...master.transform import Linear, Mapping
from ...master.units import BASE_UNITS, Unit
from .schema import SspError, at, q, tag

# SSP type element -> the master's type name (None: the master cannot carry it). SSP 1.0 has
# only Real/Integer, which stand for every float/integer type of an FMI 3 variable.
TYPES = {"Real": "Real", "Float64": "Real", "Float32": "Float32",
         "Integer": "Integer", "Int32": "Integer", "Int8": "Int8", "UInt8": "UInt8",
         "Int16": "Int16", "UInt16": "UInt16", "UInt32": "UInt32", "Int64": "Int64",
         "UInt64": "UInt64", "Boolean": "Boolean", "String": "String",
         "Enumeration": "Enumeration", "Binary": None, "Clock": None}


def compatible(ssp_type, var_type):
    """Whether an SSP-declared type fits the FMU variable's type."""
    from ...master.fmu_instance import FLOAT_TYPES, INTEGER_TYPES
    return (ssp_type == var_type or (ssp_type == "Integer" and var_type in INTEGER_TYPES)
            or (ssp_type == "Real" and var_type in FLOAT_TYPES))


TRANSFORMS = ("LinearTransformation", "BooleanMappingTransformation",
              "IntegerMappingTransformation", "EnumerationMappingTransformation")


def units(el, seen, where="", unit_lines=None) -> dict[str, Unit]:
    """{name: Unit} of an ``ssc:Units``-typed element (``ssd:Units``, ``ssv:Units``) or None.

    A name defined twice with different definitions is an error naming both lines;
    ``unit_lines`` (if given) receives {name: its ssc:Unit element} for later messages."""
    out = {}
    unit_lines = {} if unit_lines is None else unit_lines
    if el is None:
        return out
    seen.add(el)
    lines = {}
    for u in el.findall(q("ssc:Unit")):
        seen.add(u)
        b = u.find(q("ssc:BaseUnit"))
        if b is None:
            unit = Unit(u.get("name"), None)
        else:
            seen.add(b)
            unit = Unit(u.get("name"), tuple(int(b.get(k, "0")) for k in BASE_UNITS),
                        float(b.get("factor", "1")), float(b.get("offset", "0")))
        name = unit.name
        if name in out and not same_unit(out[name], unit):
            raise SspError(f"{at(u, where)}: unit {name!r} is defined a second time, "
                           f"differently ({describe(unit)}; line {lines[name]}: "
                           f"{describe(out[name])})")
        out[name], lines[name] = unit, u.sourceline
        unit_lines[name] = u
    return out


def same_unit(a: Unit, b: Unit) -> bool:
    """Whether two definitions of one unit name agree (an undefined one agrees with any)."""
    if a.exponents is None or b.exponents is None:
        return True
    import math
    return (a.exponents == b.exponents and math.isclose(a.factor, b.factor, rel_tol=1e-12)
            and math.isclose(a.offset, b.offset, rel_tol=1e-12, abs_tol=1e-12))


def describe(u: Unit) -> str:
    if u.exponents is None:
        return "no BaseUnit"
    return f"{u.dimension()}, factor {u.factor!r}, offset {u.offset!r}"


def transformation(parent, seen, where, enumerations=None, enum_of=None):
    """(master Transform or None, element name) of the ssc transformation child of ``parent``.

    ``enum_of(side)`` gives the {item name: value} of the source/target enumeration for
    EnumerationMappingTransformation (names are mapped to the FMUs' integer values)."""
    found = [c for c in parent if tag(c).split(":")[-1] in TRANSFORMS]
    if not found:
        return None, None
    el = found[0]
    seen.add(el)
    kind = tag(el).split(":")[-1]
    if kind == "LinearTransformation":
        return Linear(float(el.get("factor", "1.0")), float(el.get("offset", "0.0"))), kind
    pairs = []
    for e in el.findall(q("ssc:MapEntry")):
        seen.add(e)
        a, b = e.get("source"), e.get("target")
        if kind == "BooleanMappingTransformation":
            a, b = (float(x in ("true", "1")) for x in (a, b))
        elif kind == "IntegerMappingTransformation":
            a, b = float(int(a)), float(int(b))
        else:
            if enum_of is None:
                raise SspError(f"{at(e, where)}: an EnumerationMappingTransformation needs "
                               "Enumeration variables on both ends")
            src, dst = enum_of("source"), enum_of("target")
            for name, items, side in ((a, src, "source"), (b, dst, "target")):
                if name not in items:
                    raise SspError(f"{at(e, where)}: {side}={name!r} is not an item of the "
                                   f"{side} enumeration ({', '.join(items)})")
            a, b = float(src[a]), float(dst[b])
        if a in [p for p, _ in pairs]:
            raise SspError(f"{at(e, where)}: source value {e.get('source')!r} is mapped twice")
        pairs.append((a, b))
    return Mapping(tuple(pairs)), kind


def typed_value(el, where):
    """(master type, Python value) of an ``ssv:Real``/``ssv:Integer``/... element."""
    from ...master.fmu_instance import FLOAT_TYPES, INTEGER_TYPES
    kind = tag(el).split(":")[-1]
    master = TYPES.get(kind)
    if master is None:
        raise SspError(f"{at(el, where)}: {kind} values are not supported")
    text = el.get("value")
    if text is None:
        raise SspError(f"{at(el, where)}: {kind} values as ssv:Value lists (arrays) are not "
                       "supported")
    if master in FLOAT_TYPES:
        return master, float(text)
    if master in INTEGER_TYPES:
        return master, int(text)
    if master == "Boolean":
        return master, text.strip() in ("true", "1")
    return master, text  # String; Enumeration: the item name
