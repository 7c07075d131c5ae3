"""Unit conversion on connections, from the FMUs' UnitDefinitions (FMI 2 and 3, SSP ssc:Unit).

A unit is what FMI's ``<BaseUnit>`` says: exponents of the SI base units (kg, m, s, A, K, mol,
cd, rad) and ``value_SI = factor * value + offset``. Two units convert into each other exactly
when their exponents agree; the conversion from A to B is then

    y = (factor_A * x + offset_A - offset_B) / factor_B = x * (f_A / f_B) + (o_A - o_B) / f_B

(deg -> rad, km/h -> m/s, degC -> K). Different exponents are incompatible: the connection is an
error unless it says ``unit_check = false`` (then the value is passed as it is, like SSP's
``suppressUnitConversion``). A variable without a unit converts to nothing and from nothing:
there is nothing to check. Two units with the same name and no definition are the same unit;
different names without definitions cannot be compared and are an error (or ``unit_check``).
"""
from __future__ import annotations

from dataclasses import dataclass

from .transform import Linear, compose

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    name: str
    exponents: tuple | None  # per BASE_UNITS; None: declared without a <BaseUnit>
    factor: float = 1.0
    offset: float = 0.0

    def dimension(self):
        if self.exponents is None:
            return "undefined"
        parts = [f"{b}^{e}" if e != 1 else b for b, e in zip(BASE_UNITS, self.exponents) if e]
        return ".".join(parts) or "1"


class UnitError(ValueError):
    """Two units that cannot be converted; the message says why."""


def units_of(md) -> dict[str, Unit]:
    """{name: Unit} of an fmpy ModelDescription's UnitDefinitions."""
    out = {}
    for u in getattr(md, "unitDefinitions", None) or []:
        b = u.baseUnit
        if b is None:
            out[u.name] = Unit(u.name, None)
        else:
            out[u.name] = Unit(u.name, tuple(int(getattr(b, k) or 0) for k in BASE_UNITS),
                               float(b.factor), float(b.offset))
    return out


def conversion(a: Unit, b: Unit) -> Linear | None:
    """The Linear taking a value in ``a`` to ``b`` (None when it is the identity)."""
    if a.name == b.name and (a.exponents is None or b.exponents is None or a == b):
        return None
    if a.exponents is None or b.exponents is None:
        missing = a.name if a.exponents is None else b.name
        raise UnitError(f"unit '{missing}' has no base-unit definition, so '{a.name}' and "
                        f"'{b.name}' cannot be compared")
    if a.exponents != b.exponents:
        raise UnitError(f"'{a.name}' ({a.dimension()}) and '{b.name}' ({b.dimension()}) are "
                        "different quantities")
    lin = Linear(a.factor / b.factor, (a.offset - b.offset) / b.factor)
    return None if lin.identity else lin


def lookup(name, units):
    """The Unit called ``name`` in ``units``; a bare name when the FMU does not define it."""
    return units.get(name) or Unit(name, None)


@dataclass(frozen=True)
class Conversion:
    """One connection's applied transform, for ``plan`` and the sidecar."""

    connection: object
    transform: object
    reason: str

    def __str__(self):
        return f"{self.connection}: {self.reason}: {self.transform}"


def resolve(models, connections, where="connections"):
    """Connections with their effective transform (unit conversion, then the connection's own
    factor/offset or map), the list of Conversions, and the error messages."""
    out, conversions, errors = [], [], []
    for i, c in enumerate(connections):
        key = f"{where}[{i}] ({c})"
        try:
            src = models[c.src].variables[c.src_var]
            dst = models[c.dst].variables[c.dst_var]
        except KeyError:
            out.append(c)  # reported by check_connections
            continue
        unit_xf, why = None, []
        if c.unit_check and src.unit and dst.unit and _floats(src.type, dst.type):
            try:
                unit_xf = conversion(lookup(src.unit, units_of(models[c.src].md)),
                                     lookup(dst.unit, units_of(models[c.dst].md)))
            except UnitError as err:
                errors.append(f"{key}: incompatible units: {err} (say unit_check = false to "
                              "connect them anyway, unconverted)")
                out.append(c)
                continue
            if unit_xf is not None:
                why.append(f"unit {src.unit} -> {dst.unit}")
        if c.transform is not None:
            problem = _type_problem(c.transform, src.type, dst.type)
            if problem:
                errors.append(f"{key}: {problem}")
                out.append(c)
                continue
            why.append("connection transform")
        total = compose(unit_xf, c.transform)
        if total is not None:
            reason = " + ".join(why) + (f" ({c.note})" if c.note else "")
            conversions.append(Conversion(c, total, reason))
        out.append(_with(c, total))
    return out, conversions, errors


def _floats(*types):
    from .fmu_instance import FLOAT_TYPES  # Real (FMI 2 Real, FMI 3 Float64), Float32
    return all(t in FLOAT_TYPES for t in types)


def _type_problem(xf, src_type, dst_type):
    from .fmu_instance import INTEGER_TYPES
    from .transform import Mapping
    if isinstance(xf, Linear) and not _floats(src_type, dst_type):
        return f"factor/offset needs Real on both ends ({src_type} -> {dst_type})"
    ints = src_type in INTEGER_TYPES and dst_type in INTEGER_TYPES
    same = src_type == dst_type and src_type in ("Boolean", "Enumeration")
    if isinstance(xf, Mapping) and not (ints or same):
        return f"a value map needs Integer or Boolean on both ends ({src_type} -> {dst_type})"
    return None


def _with(c, transform):
    from dataclasses import replace
    return c if transform is c.transform else replace(c, transform=transform)
