"""Units against an independent library (pint): the toolchain's compound unit expressions
(``N/(m.s)``) and the master's conversions on connections, offsets and factors included."""
import math
import re
import zipfile

import numpy as np
import pytest
from lxml import etree

from _master_fixtures import demo  # noqa: F401  (fixture)
from _unit_fmus import DEFINITIONS
from cyclo_cosim.master import simulate
from cyclo_cosim.master.units import Unit, conversion
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.toolchain import build as B
from cyclo_cosim.toolchain import units as U
from test_toolchain import LAG, make_models

pint = pytest.importorskip("pint")
UREG = pint.UnitRegistry()
PINT_BASE = {"kg": "kilogram", "m": "meter", "s": "second", "A": "ampere", "K": "kelvin",
             "mol": "mole", "cd": "candela", "rad": "radian"}


def pint_expr(expr: str) -> str:
    """FMI's unit syntax in pint's: '.' multiplies, a trailing integer is a power."""
    return re.sub(r"([A-Za-z]+)(-?\d+)", r"\1**\2", expr).replace(".", "*")


def si_of(expr: str):
    """(factor to SI, {base: exponent}) by pint (which keeps the radian among the base units,
    as FMI's <BaseUnit rad=...> does)."""
    q = UREG.Quantity(1.0, pint_expr(expr)).to_base_units()
    dims = {}
    for name, power in q.unit_items():
        ours = {v: k for k, v in PINT_BASE.items()}.get(name, name)
        dims[ours] = dims.get(ours, 0) + int(power)
    return q.magnitude, {k: v for k, v in dims.items() if v}


@pytest.mark.parametrize("expr", ["N/(m.s)", "kg.m/s2", "rad/s2", "1/min", "N.m/(rad/s)",
                                  "W/m2", "mA.h", "V.A", "m-1", "kg.m2/s", "rpm/s", "J/(kg.K)",
                                  "Pa.s", "N/m2", "m3/h"])
def test_compound_units_agree_with_pint(expr):
    exps, factor, offset = U.compound(expr, U.builtin())
    assert offset is None
    mag, dims = si_of(expr)
    assert exps == dims
    assert (1.0 if factor is None else factor) == pytest.approx(mag, rel=1e-14)


def test_compound_units_refuse_what_they_cannot_mean():
    table = U.builtin()
    assert U.compound("furlong", table) is None          # a plain name: simply unknown
    with pytest.raises(U.UnitError, match="'degC' has an offset"):
        U.compound("degC/s", table)
    with pytest.raises(U.UnitError, match="its part 'furlong' is not a known unit"):
        U.compound("furlong/s", table)
    with pytest.raises(U.UnitError, match="unbalanced"):
        U.compound("N/(m.s", table)
    # in a model: listed with every other unknown unit, with the reason
    why = U.with_compounds(dict(table), ["degC/s", "N/(m.s)", "furlong/s"])
    assert set(why) == {"degC/s", "furlong/s"} and "offset" in why["degC/s"]
    assert "(its part 'furlong' is not a known unit)" in U.unknown_message(
        [("variable 'w'", "furlong/s")], table, why)


def test_a_model_with_a_compound_unit_builds_and_declares_it(tmp_path):
    """A unit no table names (N/(m.s)) reaches the model description as its own <Unit> with
    pint's base-unit exponents, and fmpy reads it back."""
    from fmpy import read_model_description

    lag = LAG.replace('m.parameter("tau", shared.TAU, "s", "time constant")',
                      'm.parameter("tau", shared.TAU, "s", "time constant")\n'
                      '    m.parameter("c", 2.0, "N/(m.s)", "a damping per length")')
    assert lag != LAG
    [r] = B.build(["lag"], (2,), models_dir=make_models(tmp_path, lag), fmu_dir=tmp_path / "f")
    md = read_model_description(str(r.path))
    unit = {u.name: u for u in md.unitDefinitions}["N/(m.s)"]
    got = {k: int(getattr(unit.baseUnit, k) or 0) for k in ("kg", "m", "s", "A", "K")}
    assert {k: v for k, v in got.items() if v} == si_of("N/(m.s)")[1] == {"kg": 1, "s": -3}


# -- the master's conversions on connections, against pint ---------------------------------

PINT_NAMES = {"degC": "degC", "degF": "degF", "K": "kelvin", "km/h": "km/hour", "m/s": "m/s",
              "deg": "degree", "rad": "radian", "rpm": "rpm", "rad/s": "rad/s"}
UNITS = {"degC": Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15),
         "degF": Unit("degF", (0, 0, 0, 0, 1, 0, 0, 0), 5 / 9, 273.15 - 32 * 5 / 9),
         "K": Unit("K", (0, 0, 0, 0, 1, 0, 0, 0)),
         "km/h": Unit("km/h", (0, 1, -1, 0, 0, 0, 0, 0), 1 / 3.6),
         "m/s": Unit("m/s", (0, 1, -1, 0, 0, 0, 0, 0)),
         "deg": Unit("deg", (0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180),
         "rad": Unit("rad", (0, 0, 0, 0, 0, 0, 0, 1)),
         "rpm": Unit("rpm", (0, 0, -1, 0, 0, 0, 0, 1), math.pi / 30),
         "rad/s": Unit("rad/s", (0, 0, -1, 0, 0, 0, 0, 1))}
PAIRS = [("degF", "degC"), ("degC", "degF"), ("degF", "K"), ("K", "degF"), ("degC", "K"),
         ("km/h", "m/s"), ("m/s", "km/h"), ("deg", "rad"), ("rpm", "rad/s"), ("rad/s", "rpm")]


@pytest.mark.parametrize("a,b", PAIRS)
def test_connection_conversions_agree_with_pint(a, b):
    """y = x f_A/f_B + (o_A - o_B)/f_B for values across the range, offsets on both sides
    (degF -> degC) included: a '*factor' for '/factor' slip or a dropped offset fails here."""
    lin = conversion(UNITS[a], UNITS[b])
    x = np.array([-40.0, 0.0, 1.0, 37.5, 212.0, 1e3])
    expected = UREG.Quantity(x, PINT_NAMES[a]).to(PINT_NAMES[b]).magnitude
    np.testing.assert_allclose(lin.apply(x), expected, rtol=1e-13, atol=1e-11)


def test_a_degF_to_degC_connection_through_the_master_matches_pint(demo, tmp_path):  # noqa: F811
    """End to end: two FMUs whose modelDescriptions declare degF and degC (factor and offset
    on both sides), connected; the received value is pint's conversion of the sent one."""
    from _master_fixtures import write_scenario
    from _unit_fmus import with_units

    DEFINITIONS.setdefault("degF", {"K": "1", "factor": repr(5 / 9),
                                    "offset": repr(273.15 - 32 * 5 / 9)})
    a = with_units(demo("demo_gain"), tmp_path / "a.fmu", {"y": "degF"})
    b = with_units(demo("demo_gain"), tmp_path / "b.fmu", {"u": "degC"})
    osc = demo("demo_oscillator")
    sc = write_scenario(tmp_path, f"""
        connections = ["osc.x -> a.u", "a.y -> b.u"]
        [run]
        stop = 0.5
        step = 0.01
        [instances.osc]
        fmu = "{osc}"
        [instances.a]
        fmu = "{a}"
        parameters = {{ k = 100.0 }}
        [instances.b]
        fmu = "{b}"
        parameters = {{ k = 1.0 }}
        """)
    with zipfile.ZipFile(b) as z:  # the copy really declares the offset unit
        assert b'name="degC"' in etree.tostring(etree.fromstring(z.read("modelDescription.xml")))
    r = simulate(scenario.load(sc).system)
    assert r.status == "ok"
    y, got = r.column("a.y"), r.column("b.y")
    assert np.ptp(y) > 10
    np.testing.assert_allclose(got, UREG.Quantity(y, "degF").to("degC").magnitude,
                               rtol=1e-13, atol=1e-11)
