"""Unit conversion and value transforms on connections (master/units.py, master/transform.py).

FMUs with units are demo_gain copies whose modelDescription declares them (tests/_unit_fmus.py).
Every conversion is checked against the closed form y = x * f + o computed here in numpy, and
the C kernel against the Python executor bit for bit.
"""
import math

import numpy as np
import pytest

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from _unit_fmus import unit_gains
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate
from cyclo_cosim.master.transform import Linear
from cyclo_cosim.master.units import Unit, UnitError, conversion


def test_conversion_from_base_units():
    deg = Unit("deg", (0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180)
    rad = Unit("rad", (0, 0, 0, 0, 0, 0, 0, 1))
    assert conversion(deg, rad) == Linear(math.pi / 180, 0.0)
    assert conversion(rad, rad) is None
    degc, k = Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15), Unit("K", (0, 0, 0, 0, 1, 0,
                                                                               0, 0))
    assert conversion(degc, k) == Linear(1.0, 273.15)
    assert conversion(k, degc) == Linear(1.0, -273.15)
    kmh = Unit("km/h", (0, 1, -1, 0, 0, 0, 0, 0), 1 / 3.6)
    ms = Unit("m/s", (0, 1, -1, 0, 0, 0, 0, 0))
    assert conversion(kmh, ms).factor == pytest.approx(1 / 3.6, rel=1e-15)
    with pytest.raises(UnitError, match="different quantities"):
        conversion(ms, rad)
    with pytest.raises(UnitError, match="no base-unit definition"):
        conversion(Unit("foo", None), rad)
    assert conversion(Unit("foo", None), Unit("foo", None)) is None


CHAIN = """
    connections = [{conns}]
    [run]
    stop = 0.3
    step = 0.01
    [instances.osc]
    fmu = "{{fmus}}/fmi{fmi}/demo_oscillator.fmu"
    [instances.a]
    fmu = "{a}"
    [instances.b]
    fmu = "{b}"
    parameters = {{ k = 1.0 }}
    [record]
    signals = ["a.y", "b.y"]
"""


def _scenario(demo, tmp_path, ua, ub, conn="'a.y -> b.u'", fmi=2, extra=""):
    f = unit_gains(demo, tmp_path, fmi, a=(None, ua), b=(ub, None))
    text = CHAIN.format(conns=f"'osc.x -> a.u', {conn}", fmi=fmi, a=f["a"], b=f["b"]) + extra
    return write_scenario(tmp_path, text)


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("ua,ub,factor,offset", [
    ("deg", "rad", 0.017453292519943295, 0.0),
    ("km/h", "m/s", 0.2777777777777778, 0.0),
    ("degC", "K", 1.0, 273.15),
    ("rad", "deg", 1 / 0.017453292519943295, 0.0),
])
def test_connection_converts_units_c_and_python_agree(demo, tmp_path, fmi, ua, ub, factor,
                                                     offset):
    sc = scenario.load(_scenario(demo, tmp_path, ua, ub, fmi=fmi))
    [conv] = sc.resolved.conversions
    assert f"unit {ua} -> {ub}" in str(conv)
    c = simulate(sc.system, kernel="c")
    p = simulate(sc.system, kernel="python")
    assert c.status == p.status == "ok"
    assert c.data.tobytes() == p.data.tobytes()
    y, z = c.column("a.y"), c.column("b.y")
    assert np.ptp(y) > 0.1
    assert np.array_equal(z, y * factor + offset)  # Gauss-Seidel: b steps after a


def test_conversion_in_jacobi_and_initialization(demo, tmp_path):
    sc = scenario.load(_scenario(demo, tmp_path, "deg", "rad"), algorithm="jacobi")
    r = simulate(sc.system, kernel="c")
    y, z = r.column("a.y"), r.column("b.y")
    f = 0.017453292519943295
    assert z[0] == y[0] * f  # initialization propagates the converted value
    assert np.array_equal(z[1:], y[:-1] * f)  # Jacobi: one step late, converted
    assert simulate(sc.system, kernel="python").data.tobytes() == r.data.tobytes()


def test_incompatible_units_are_an_error_unless_unit_check_false(demo, tmp_path):
    p = _scenario(demo, tmp_path, "m", "s")
    with pytest.raises(CliError, match=r"a.y -> b.u.*incompatible units: 'm' \(m\) and 's' "
                       r"\(s\) are different quantities.*unit_check = false"):
        scenario.load(p)
    p = _scenario(demo, tmp_path, "m", "s", conn="{from = 'a.y', to = 'b.u', unit_check = false}")
    sc = scenario.load(p)
    assert sc.resolved.conversions == []
    r = simulate(sc.system)
    assert np.array_equal(r.column("b.y"), r.column("a.y"))  # passed as it is


def test_unit_check_false_also_skips_a_convertible_conversion(demo, tmp_path):
    p = _scenario(demo, tmp_path, "deg", "rad",
                  conn="{from = 'a.y', to = 'b.u', unit_check = false}")
    r = simulate(scenario.load(p).system)
    assert np.array_equal(r.column("b.y"), r.column("a.y"))


def test_factor_offset_after_unit_conversion(demo, tmp_path):
    p = _scenario(demo, tmp_path, "degC", "K",
                  conn="{from = 'a.y', to = 'b.u', factor = 2.0, offset = -1.5}")
    sc = scenario.load(p)
    [conv] = sc.resolved.conversions
    assert conv.transform == Linear(2.0, 273.15 * 2.0 - 1.5)
    c, py = simulate(sc.system, kernel="c"), simulate(sc.system, kernel="python")
    assert c.data.tobytes() == py.data.tobytes()
    assert np.array_equal(c.column("b.y"), c.column("a.y") * 2.0 + (273.15 * 2.0 - 1.5))


def test_plan_lists_every_conversion(demo, tmp_path, capsys):
    p = _scenario(demo, tmp_path, "deg", "rad")
    assert main(["plan", str(p)]) == 0
    out = capsys.readouterr().out
    assert "connection conversions (1):" in out
    assert "a.y -> b.u: unit deg -> rad: y = x * 0.017453292519943295 + 0.0" in out


@pytest.mark.parametrize("conn,msg", [
    ("{from = 'a.y', to = 'b.u', factor = 'x'}", "factor: expected a finite number"),
    ("{from = 'a.y', to = 'b.u', map = [[1, 2]], factor = 2.0}", "either factor/offset or map"),
    ("{from = 'a.y', to = 'b.u', map = [[1, 2]]}", "a value map needs Integer or Boolean"),
    ("{from = 'a.y', to = 'b.u', map = [[1.5, 2]]}", "not an integer"),
    ("{from = 'a.y', to = 'b.u', unit_check = 1}", "unit_check: expected true or false"),
    ("{from = 'a.y', to = 'b.u', units = 1}", r"unknown key connections\[1\]\.units"),
])
def test_bad_connection_transforms_are_errors(demo, tmp_path, conn, msg):
    with pytest.raises(CliError, match=msg):
        scenario.load(_scenario(demo, tmp_path, None, None, conn=conn))


def test_boolean_map_inverts(demo, tmp_path):
    p = write_scenario(tmp_path, """
        connections = ["osc.x -> cmp.u",
                       {from = "cmp.above", to = "cnt.enable", map = [[true, false], [false, true]]}]
        [run]
        stop = 1.0
        step = 0.01
        [instances.osc]
        fmu = "{fmus}/fmi2/demo_oscillator.fmu"
        [instances.cmp]
        fmu = "{fmus}/fmi2/demo_threshold.fmu"
        parameters = { level = 0.5 }
        [instances.cnt]
        fmu = "{fmus}/fmi2/demo_threshold.fmu"
        [record]
        signals = ["cmp.above", "cnt.enable"]
        """)
    sc = scenario.load(p)
    c, py = simulate(sc.system, kernel="c"), simulate(sc.system, kernel="python")
    assert c.data.tobytes() == py.data.tobytes()
    above, enable = c.column("cmp.above"), c.column("cnt.enable")
    assert 0 < above.sum() < len(above)
    assert np.array_equal(enable, 1.0 - above)


@pytest.mark.parametrize("kernel", ["c", "python"])
def test_integer_map_and_a_value_without_entry_stops_the_run(demo, tmp_path, kernel):
    # count (0, 1, 2, ...) -> mode via {0: 2, 1: 3, 2: 1}; omega1 = the mode's input value
    p = write_scenario(tmp_path, """
        connections = [{from = "cnt.count", to = "sw.mode", map = [[0, 2], [1, 3], [2, 1]]}]
        [run]
        stop = 0.1
        step = 0.01
        [instances.cnt]
        fmu = "{fmus}/fmi2/demo_threshold.fmu"
        parameters = { enable = true }
        [instances.sw]
        fmu = "{fmus}/fmi2/mode_switch.fmu"
        parameters = { terrestrial_omega1 = 1.0, aerial_omega1 = 2.0, aquatic_omega1 = 3.0 }
        [record]
        signals = ["cnt.count", "sw.mode", "sw.omega1"]
        """)
    sc = scenario.load(p)
    r = simulate(sc.system, kernel=kernel)
    assert r.status == "failed"
    assert r.failure["instance"] == "sw"
    assert "value 3 has no map entry in connection cnt.count -> sw.mode" in r.failure["reason"]
    count, mode, omega = r.column("cnt.count"), r.column("sw.mode"), r.column("sw.omega1")
    assert list(count) == [0, 1, 2]
    assert list(mode) == [2, 3, 1]
    assert list(omega) == [2.0, 3.0, 1.0]
