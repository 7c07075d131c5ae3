"""The one parameter table (``parameters.toml``): loader for models, NMPC and docs.

Sections: ``vehicle`` (shared by every mode: mass, inertia, geometry, actuators) and one per mode
(``aerial``, ``terrestrial``, ``aquatic``). ``params(section)`` returns the ``vehicle`` entries
plus that section's, so a model needs one call; a mode section may not redefine a vehicle entry.

    >>> from models_src.parameters import params
    >>> P = params("aerial"); P["mass"], P["k_T"]
    (0.07, 9.4e-07)

``python -m models_src.parameters`` prints the Markdown table that is ``docs/parameters.md``.
"""
from __future__ import annotations

import math
import tomllib
from functools import lru_cache
from pathlib import Path

TABLE = Path(__file__).with_name("parameters.toml")
SECTIONS = ("vehicle", "aerial", "terrestrial", "aquatic", "hardware", "sensors", "dryden")


@lru_cache(maxsize=1)
def _load() -> dict:
    with open(TABLE, "rb") as f:
        data = tomllib.load(f)
    for sec, entries in data.items():
        if sec not in SECTIONS:
            raise ValueError(f"{TABLE.name}: unknown section [{sec}]")
        for name, e in entries.items():
            missing = {"value", "unit", "source", "description"} - set(e)
            if missing:
                raise ValueError(f"{TABLE.name}: [{sec}.{name}] lacks {', '.join(sorted(missing))}")
            if sec != "vehicle" and name in data["vehicle"]:
                raise ValueError(f"{TABLE.name}: [{sec}.{name}] shadows [vehicle.{name}]")
    return data


def params(section: str = "vehicle") -> dict[str, float]:
    """Values by name: ``vehicle`` entries plus those of ``section``."""
    data = _load()
    if section not in data:
        raise KeyError(f"no parameter section '{section}' (have {', '.join(data)})")
    out = {k: float(e["value"]) for k, e in data["vehicle"].items()}
    if section != "vehicle":
        out.update({k: float(e["value"]) for k, e in data[section].items()})
    return out


def entry(section: str, name: str) -> dict:
    """The full entry (value, unit, source, description) of one parameter."""
    data = _load()
    return data[section][name] if name in data[section] else data["vehicle"][name]


def declare(model, section: str, names=None) -> dict:
    """Declare table entries as (fixed) FMU parameters of ``model``; returns name -> SX symbol.

    ``names`` limits the set (a model declares only what its equations use); default: all of
    ``vehicle`` + ``section``. Values, units and descriptions come from the table.
    """
    values = params(section)
    names = list(values) if names is None else list(names)
    return {n: model.parameter(n, values[n], entry(section, n)["unit"],
                               entry(section, n)["description"]) for n in names}


def table() -> list[dict]:
    """All rows as dicts with section, name, value, unit, description, source (for docs)."""
    return [dict(section=sec, name=name, **e) for sec, entries in _load().items()
            for name, e in entries.items()]


def operating_point() -> dict[str, float]:
    """Derived hover figures quoted in the docs (and checked by the tests)."""
    P = params("vehicle")
    weight = P["mass"] * P["g"]
    w_hover = math.sqrt(weight / (4 * P["k_T"]))
    t_max = 4 * P["k_T"] * P["omega_max"] ** 2
    return {"hover_thrust_per_rotor": weight / 4, "omega_hover": w_hover,
            "hover_rpm": w_hover * 60 / (2 * math.pi),
            "hover_speed_fraction": w_hover / P["omega_max"],
            "hover_thrust_fraction": weight / t_max, "thrust_to_weight": t_max / weight,
            "max_collective_accel": t_max / P["mass"]}


def markdown() -> str:
    op = operating_point()
    lines = ["# Parameter table", "",
             "Generated from `models_src/parameters.toml` by `python -m models_src.parameters`; "
             "edit the TOML, not this file. `params(section)` returns `vehicle` + that section.",
             "", "Operating point:", "",
             f"- hover thrust per rotor {op['hover_thrust_per_rotor']:.4f} N "
             f"({op['hover_thrust_per_rotor'] / 9.80665 * 1000:.1f} gf)",
             f"- hover rotor speed {op['omega_hover']:.1f} rad/s ({op['hover_rpm']:.0f} rpm), "
             f"{100 * op['hover_speed_fraction']:.1f} % of max speed, "
             f"{100 * op['hover_thrust_fraction']:.1f} % of max thrust",
             f"- thrust-to-weight {op['thrust_to_weight']:.2f} "
             f"(max collective acceleration {op['max_collective_accel']:.1f} m/s²)",
             "", "Sources: see the header of `parameters.toml` ([RB23], [SPC07], [MAN07], [MAR05], "
             "[FOS], [CF]); *est.* marks engineering estimates with their reasoning.", ""]
    for sec in SECTIONS:
        lines += [f"## {sec}", "", "| name | value | unit | description | source |",
                  "|---|---|---|---|---|"]
        for r in (r for r in table() if r["section"] == sec):
            lines.append(f"| `{r['name']}` | {r['value']:g} | {r['unit']} | {r['description']} "
                         f"| {r['source']} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(), end="")
