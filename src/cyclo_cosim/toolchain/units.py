"""Units a model may use, with their SI base-unit exponents for ``<UnitDefinitions>``.

Three places define units, looked up in this order of precedence (a name defined twice with
different meanings is an error, never a silent override):

1. ``UNITS`` below: the SI base units and the usual SI-derived units (mechanics, electrics,
   power, energy), built in;
2. the project's ``models_src/units.toml``, one line per unit::

       rpm = { rad = 1, s = -1, factor = 0.10471975511965977 }
       "V.s/rad" = { kg = 1, m = 2, s = -2, A = -1, rad = -1 }

3. ``Model.unit(name, factor=..., **exponents)`` in one model's ``define()``.

A unit that none of them names is read as a compound expression of the ones they do name, in
the Modelica / FMI unit syntax: ``.`` multiplies, ``/`` divides (left to right: ``a/b/c`` is
``a/(b.c)``), a trailing integer is an exponent (``s2``, ``m-1``), parentheses group
(``N/(m.s)``, ``kg.m/s2``, ``rad/s2``, ``1/min``). Factors multiply; a unit with an offset
(``degC``) cannot be part of a compound (``degC/s`` would be ambiguous) and is refused naming it.

Only the units a model's variables use go into its model description (plus ``s`` for time),
and the FMU's hash covers the model description, so defining a new unit changes only the FMUs
that use it. A variable whose unit is not defined fails the build: ``fmpy`` refuses an FMU
with an undefined unit, so the error is raised where it can be fixed, listing every unknown
unit of the model at once.
"""
from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path

# The FMI <BaseUnit> exponents.
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# name -> exponents of the base units (factor 1 unless listed in FACTORS)
UNITS = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/s3": {"s": -3},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.s2/m2": {"kg": 1, "m": -1},
    "N.s2": {"kg": 1, "m": 1},
    "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "m/s2/N": {"kg": -1},
    "W": {"kg": 1, "m": 2, "s": -3},
    "ms": {"s": 1},
    "N.s2/rad2": {"kg": 1, "m": 1, "rad": -2},  # rotor thrust coefficient k_T
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},  # rotor torque coefficient
    # SI base units not listed above
    "A": {"A": 1},
    "K": {"K": 1},
    "mol": {"mol": 1},
    "cd": {"cd": 1},
    # geometry, mechanics
    "m2": {"m": 2},
    "m3": {"m": 3},
    "kg/m3": {"kg": 1, "m": -3},
    "Hz": {"s": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},  # torsional stiffness
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},  # rotational damping
    "kg.m2/s": {"kg": 1, "m": 2, "s": -1},  # angular momentum
    # electrics
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "F": {"kg": -1, "m": -2, "s": 4, "A": 2},
    "C": {"s": 1, "A": 1},
    "Wb": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "T": {"kg": 1, "s": -2, "A": -1},
    "S": {"kg": -1, "m": -2, "s": 3, "A": 2},
    "N.m/A": {"kg": 1, "m": 2, "s": -2, "A": -1},  # motor torque constant
    "V.s/rad": {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1},  # back-EMF constant
    "V/A": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "A/V": {"kg": -1, "m": -2, "s": 3, "A": 2},
    "V/(rad/s)": {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1},  # speed-loop P gain
    "V/rad": {"kg": 1, "m": 2, "s": -3, "A": -1, "rad": -1},  # speed-loop I gain
    "V.s2/rad": {"kg": 1, "m": 2, "s": -1, "A": -1, "rad": -1},  # speed-loop D gain
    "A/(rad/s)": {"s": 1, "A": 1, "rad": -1},  # PI gain of a speed loop with current output
    "V.s": {"kg": 1, "m": 2, "s": -2, "A": -1},
    # non-SI with a factor
    "deg": {"rad": 1},
    "rpm": {"rad": 1, "s": -1},
    "min": {"s": 1},
    "h": {"s": 1},
    "kW": {"kg": 1, "m": 2, "s": -3},
    "mA": {"A": 1},
    "degC": {"K": 1},
}

# FMI <BaseUnit> factor (and offset) for non-SI units: value_SI = factor * value + offset.
FACTORS = {"ms": 1e-3, "deg": math.pi / 180, "rpm": math.pi / 30, "min": 60.0, "h": 3600.0,
           "kW": 1e3, "mA": 1e-3}
OFFSETS = {"degC": 273.15}


class UnitError(ValueError):
    """A unit definition (units.toml or Model.unit) is malformed or contradicts another."""


def definition(exponents: dict, factor: float | None = None, offset: float | None = None):
    """The normalised form two definitions are compared in."""
    return ({k: int(v) for k, v in sorted(exponents.items()) if v},
            None if factor in (None, 1, 1.0) else float(factor),
            None if offset in (None, 0, 0.0) else float(offset))


def builtin() -> dict:
    """name -> (exponents, factor, offset) of the built-in units."""
    return {n: definition(e, FACTORS.get(n), OFFSETS.get(n)) for n, e in UNITS.items()}


def check_definition(name, spec: dict, where: str):
    """Validate one ``{base: exponent, factor: f, offset: o}`` table; returns a definition."""
    if not isinstance(name, str) or not name or any(c.isspace() or c in "\"<>&" for c in name):
        raise UnitError(f"{where}: bad unit name {name!r}")
    if not isinstance(spec, dict):
        raise UnitError(f"{where}: unit '{name}' must be a table like "
                        f"{{ kg = 1, m = 2, s = -3, A = -1 }}, got {spec!r}")
    bad = [k for k in spec if k not in BASE + ("factor", "offset")]
    if bad:
        raise UnitError(f"{where}: unit '{name}': unknown key(s) {', '.join(map(repr, bad))} "
                        f"(base units: {', '.join(BASE)}; also factor, offset)")
    exps = {}
    for k in BASE:
        if k in spec:
            v = spec[k]
            if isinstance(v, bool) or not isinstance(v, int):
                raise UnitError(f"{where}: unit '{name}': exponent {k} = {v!r} is not an integer")
            exps[k] = v
    for k in ("factor", "offset"):
        v = spec.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not math.isfinite(v) or (k == "factor" and v <= 0)):
            raise UnitError(f"{where}: unit '{name}': {k} = {v!r} is not a "
                            f"{'positive ' if k == 'factor' else ''}finite number")
    return definition(exps, spec.get("factor"), spec.get("offset"))


def compound(expr: str, table: dict):
    """The definition of a compound unit expression over the units of ``table``; None when
    ``expr`` is not one (a name that is simply unknown). UnitError for a compound that uses an
    offset unit or an unknown part, naming it."""
    import re

    tokens = re.findall(r"[A-Za-z_][A-Za-z_]*|-?\d+|[./()]|\S", expr)
    if len(tokens) < 2 or "".join(tokens) != expr.replace(" ", ""):
        return None
    pos = 0

    def peek():
        return tokens[pos] if pos < len(tokens) else None

    def take():
        nonlocal pos
        pos += 1
        return tokens[pos - 1] if pos <= len(tokens) else None

    def power(d, n):
        exps, factor = d
        return {k: v * n for k, v in exps.items()}, factor ** n

    def times(a, b, sign=1):
        exps = dict(a[0])
        for k, v in b[0].items():
            exps[k] = exps.get(k, 0) + sign * v
        return exps, a[1] * b[1] ** sign

    def factor():
        t = take()
        if t == "(":
            d = expression()
            if take() != ")":
                raise UnitError(f"unit '{expr}': unbalanced parentheses")
        elif t == "1":
            d = ({}, 1.0)
        elif t and re.fullmatch(r"[A-Za-z_]+", t):
            if t not in table:
                raise UnitError(f"unit '{expr}': its part '{t}' is not a known unit")
            exps, f, off = table[t]
            if off is not None:
                raise UnitError(f"unit '{expr}': '{t}' has an offset ({off:g}), so it cannot be "
                                "part of a compound unit")
            d = (dict(exps), 1.0 if f is None else f)
        else:
            raise UnitError(f"unit '{expr}': unexpected {t!r}")
        if peek() is not None and re.fullmatch(r"-?\d+", peek()):
            d = power(d, int(take()))
        return d

    def term():
        d = factor()
        while peek() == ".":
            take()
            d = times(d, factor())
        return d

    def expression():
        d = term()
        while peek() == "/":
            take()
            d = times(d, term(), -1)
        return d

    if not any(c in expr for c in "./()") and not re.search(r"[A-Za-z]-?\d", expr):
        return None  # a plain name: unknown, not a compound
    d = expression()
    if pos != len(tokens):
        raise UnitError(f"unit '{expr}': unexpected {tokens[pos]!r}")
    exps, f = d
    bad = [k for k in exps if k not in BASE]
    if bad:
        raise UnitError(f"unit '{expr}': unknown base unit(s) {bad}")
    return definition(exps, f)


def with_compounds(table: dict, used) -> dict:
    """Add to ``table`` the definitions of the compound expressions among ``used`` that it
    does not name (so that they reach the model description as <Unit> entries). Returns why
    the others that look compound cannot be read ({unit: reason}), for the unknown-unit
    message, which lists every unknown unit of a model at once."""
    why = {}
    for u in sorted({u for u in used if u and u not in table}):
        try:
            d = compound(u, table)
        except UnitError as err:
            why[u] = str(err).split(": ", 1)[-1]
            continue
        if d is not None:
            table[u] = d
    return why


def merge(into: dict, new: dict, where: str) -> dict:
    """Add ``new`` definitions to ``into``; the same name with another meaning is an error."""
    clash = [n for n, d in new.items() if n in into and into[n] != d]
    if clash:
        raise UnitError(f"{where}: unit(s) {', '.join(map(repr, clash))} already defined "
                        f"differently (built in or in units.toml); use another name")
    into.update(new)
    return into


def project_units(models_dir: Path) -> dict:
    """The units of ``models_dir/units.toml`` (none when there is no such file)."""
    path = Path(models_dir) / "units.toml"
    if not path.is_file():
        return {}
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise UnitError(f"{path}: {err}") from None
    return {n: check_definition(n, spec, str(path)) for n, spec in data.items()}


def unknown_message(unknown: list[tuple[str, str]], known, why=None) -> str:
    """'x' has unknown unit 'V' ... for every (what, unit), with close known names (or why a
    compound expression cannot be read) and the way to define one."""
    parts = []
    for what, unit in unknown:
        close = difflib.get_close_matches(unit, list(known), n=3, cutoff=0.5)
        parts.append(f"{what} has unknown unit '{unit}'"
                     + (f" ({why[unit]})" if why and unit in why else
                        f" (closest known: {', '.join(close)})" if close else ""))
    return ("; ".join(parts) + ". Define a unit in models_src/units.toml, e.g. "
            "'furlong = { m = 1, factor = 201.168 }', or in define() with "
            "m.unit('furlong', m=1, factor=201.168)")


def xml_rows(used, table: dict) -> list[dict]:
    """The ``<Unit>`` entries of a model description for the units in ``used``."""
    rows = []
    for u in sorted(used):
        exps, factor, offset = table[u]
        rows.append({"name": u, "exponents": sorted(exps.items()), "factor": factor,
                     "offset": offset})
    return rows
