"""Copies of built demo FMUs whose modelDescription declares other units (binaries unchanged).

The toolchain's unit registry (fmu_build/units.py) knows SI units only; the conversions under
test (deg, km/h, degC) are declared here by editing the XML of a copy, the way another tool's
FMU would declare them. Only ``unit`` attributes and ``<UnitDefinitions>`` change.
"""
import zipfile
from pathlib import Path

from lxml import etree

# name -> (BaseUnit attributes) as FMI writes them
DEFINITIONS = {
    "rad": {"rad": "1"},
    "deg": {"rad": "1", "factor": "0.017453292519943295"},
    "m/s": {"m": "1", "s": "-1"},
    "km/h": {"m": "1", "s": "-1", "factor": "0.2777777777777778"},
    "K": {"K": "1"},
    "degC": {"K": "1", "offset": "273.15"},
    "m": {"m": "1"},
    "s": {"s": "1"},
}


def with_units(src, dst: Path, units: dict) -> Path:
    """Copy FMU ``src`` to ``dst`` with ``units`` = {variable: unit name} declared."""
    dst = Path(dst)
    with zipfile.ZipFile(src) as zin:
        md = etree.fromstring(zin.read("modelDescription.xml"))
        fmi3 = md.get("fmiVersion").startswith("3")
        defs = md.find("UnitDefinitions")
        have = {u.get("name") for u in defs}
        for name in sorted(set(units.values()) - have):
            u = etree.SubElement(defs, "Unit", name=name)
            etree.SubElement(u, "BaseUnit", **DEFINITIONS[name])
        for var, unit in units.items():
            if fmi3:
                el = md.find(f"ModelVariables/*[@name='{var}']")
            else:
                el = md.find(f"ModelVariables/ScalarVariable[@name='{var}']/Real")
            assert el is not None, var
            el.set("unit", unit)
        with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = etree.tostring(md, xml_declaration=True, encoding="UTF-8")
                zout.writestr(item, data)
    return dst


def unit_gains(demo, tmp_path, fmi=2, **pairs):
    """demo_gain copies named by ``pairs`` = {name: (unit of u, unit of y)}."""
    out = {}
    for name, (u, y) in pairs.items():
        units = {k: v for k, v in (("u", u), ("y", y)) if v}
        out[name] = with_units(demo("demo_gain", fmi), tmp_path / f"{name}.fmu", units)
    return out

