"""SSP archives written by an independent library (pyssp-standard, PyPI) read by our importer.

pyssp-standard writes the XML with its own classes (not our exporter, not hand-written text),
so these tests catch a reader that only understands its own writer. Each archive is compared
with the TOML scenario that means the same, bit for bit.
"""
from pathlib import Path

import numpy as np
import pytest

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.master import simulate

pyssp = pytest.importorskip("pyssp_standard")
from pyssp_standard.common_content_ssc import TypeReal  # noqa: E402
from pyssp_standard.ssd import (Component, Connection, Connector, DefaultExperiment,  # noqa: E402
                                ParameterBinding, ParameterMapping, System)
from pyssp_standard.ssm import SSM  # noqa: E402
from pyssp_standard.ssp import SSP  # noqa: E402
from pyssp_standard.ssv import SSV  # noqa: E402
from pyssp_standard.transformation_types import Transformation  # noqa: E402
from pyssp_standard.unit import BaseUnit, Unit  # noqa: E402


def comp(name, fmu, connectors, bindings=None):
    c = Component()
    c.name, c.source = name, f"resources/{fmu}"
    c.component_type = "application/x-fmu-sharedlibrary"
    for cname, kind, unit in connectors:
        c.connectors.append(Connector(name=cname, kind=kind, type_=TypeReal(unit)))
    if bindings:
        c.parameter_bindings = bindings
    return c


def conn(a, x, b, y):
    return Connection(start_element=a, start_connector=x, end_element=b, end_connector=y)


def build(out: Path, resources, system, version="1.0", stop=0.2, units=()):
    """An .ssp written by pyssp-standard from ``system`` and the files ``resources``."""
    with SSP(out, mode="w") as ssp:
        for r in resources:
            ssp.add_resource(Path(r))
        with ssp.system_structure as ssd:
            ssd.name, ssd.version = "pyssp", version
            ssd.system = system
            for name, base in units:
                ssd.units.add_unit(Unit(name, base_unit=BaseUnit(base)))
            if stop is not None:
                de = DefaultExperiment()
                de.start_time, de.stop_time = 0.0, stop
                ssd.default_experiment = de
    return out


def twin(tmp_path, connections, instances):
    body = f"connections = {connections!r}\n[run]\nstop = 0.2\nstep = 0.01\n"
    for name, (fmu, params) in instances.items():
        body += f'[instances.{name}]\nfmu = "{fmu}"\nparameters = {{ {params} }}\n'
    return write_scenario(tmp_path, body, name="twin.toml")


def run(path, **kw):
    sc = scenario.load(path, **kw)
    r = simulate(sc.system, models=sc.resolved.models)
    assert r.status == "ok"
    return sc, r


def test_flat_system_with_ssv_and_ssm_files(demo, tmp_path):
    ssv_path, ssm_path = tmp_path / "gain.ssv", tmp_path / "gain.ssm"
    with SSV(ssv_path, mode="w") as f:
        f.add_parameter("gain_factor", "Real", value=2.5, unit="1")
        f.add_parameter("w", "Real", value=7.0, unit="1")
    with SSM(ssm_path, mode="w") as f:
        f.add_mapping("gain_factor", "k", transformation=Transformation(
            "LinearTransformation", {"factor": 2.0, "offset": 1.0}))
    system = System(name="top")
    system.elements = [
        comp("osc", "demo_oscillator.fmu", [("x", "output", None)],
             [ParameterBinding(source="resources/gain.ssv", prefix="")]),
        comp("gain", "demo_gain.fmu", [("u", "input", None), ("y", "output", None)],
             [ParameterBinding(source="resources/gain.ssv",
                               parameter_mapping=ParameterMapping(source="resources/gain.ssm"))])]
    system.connections = [conn("osc", "x", "gain", "u")]
    archive = build(tmp_path / "flat.ssp", [demo("demo_oscillator"), demo("demo_gain"),
                                            ssv_path, ssm_path], system)
    # the parameter set names gain_factor, which osc does not have: refused, not ignored
    with pytest.raises(Exception, match="has no variable 'gain_factor'"):
        scenario.load(archive, step=0.01)
    system.elements[0].parameter_bindings = None
    archive = build(tmp_path / "flat.ssp", [demo("demo_oscillator"), demo("demo_gain"),
                                            ssv_path, ssm_path], system)
    with pytest.raises(Exception, match="has no variable 'w'"):
        scenario.load(archive, step=0.01)  # gain has no w either
    with SSV(ssv_path, mode="w") as f:
        f.add_parameter("gain_factor", "Real", value=2.5, unit="1")
    archive = build(tmp_path / "flat.ssp", [demo("demo_oscillator"), demo("demo_gain"),
                                            ssv_path, ssm_path], system)
    sc, r = run(archive, step=0.01)
    assert sc.data["instances"]["gain"]["parameters"] == {"k": 6.0}
    _, ref = run(twin(tmp_path, ["osc.x -> gain.u"], {
        "osc": (demo("demo_oscillator"), ""), "gain": (demo("demo_gain"), "k = 6.0")}))
    assert r.columns == ref.columns and r.data.tobytes() == ref.data.tobytes()


@pytest.mark.parametrize("version", ["1.0", "2.0"])
def test_nested_system(demo, tmp_path, version):
    inner = System(name="ctrl")
    inner.connectors = [Connector(name="in", kind="input", type_=TypeReal(None)),
                        Connector(name="out", kind="output", type_=TypeReal(None))]
    inner.elements = [comp("gain", "demo_gain.fmu", [("u", "input", None), ("y", "output", None)])]
    inner.connections = [Connection(start_connector="in", end_element="gain", end_connector="u"),
                         Connection(start_element="gain", start_connector="y",
                                    end_connector="out")]
    top = System(name="top")
    top.elements = [comp("osc", "demo_oscillator.fmu", [("x", "output", None)]), inner,
                    comp("lag", "demo_lag.fmu", [("u", "input", None), ("y", "output", None)])]
    top.connections = [conn("osc", "x", "ctrl", "in"), conn("ctrl", "out", "lag", "u")]
    archive = build(tmp_path / "nested.ssp", [demo("demo_oscillator"), demo("demo_gain"),
                                              demo("demo_lag")], top, version=version)
    sc, r = run(archive, step=0.01)
    assert [str(c) for c in sc.system.connections] == ["osc.x -> ctrl/gain.u",
                                                       "ctrl/gain.y -> lag.u"]
    _, ref = run(twin(tmp_path, ["osc.x -> g.u", "g.y -> lag.u"], {
        "osc": (demo("demo_oscillator"), ""), "g": (demo("demo_gain"), ""),
        "lag": (demo("demo_lag"), "")}))
    assert r.data.tobytes() == ref.data.tobytes()


def test_units_from_the_ssd(demo, tmp_path):
    from _unit_fmus import with_units
    osc = with_units(demo("demo_oscillator"), tmp_path / "osc_deg.fmu", {"x": "deg"})
    gain = with_units(demo("demo_gain"), tmp_path / "gain_rad.fmu", {"u": "rad"})
    top = System(name="top")
    top.elements = [comp("osc", "osc_deg.fmu", [("x", "output", "deg")]),
                    comp("gain", "gain_rad.fmu", [("u", "input", "rad"), ("y", "output", None)])]
    top.connections = [conn("osc", "x", "gain", "u")]
    units = [("deg", {"rad": 1, "factor": 0.017453292519943295}), ("rad", {"rad": 1})]
    # pyssp-standard 0.9.1 writes ssd:Units after ssd:DefaultExperiment, which the SSP schema
    # does not allow: the reader must say so (with the line), not guess
    bad = build(tmp_path / "bad.ssp", [osc, gain], top, units=units)
    with pytest.raises(Exception, match=r"does not follow the SSP 1.0 schema.*\n.*Units"):
        scenario.load(bad, step=0.01)
    archive = build(tmp_path / "units.ssp", [osc, gain], top, units=units, stop=None)
    sc, r = run(archive, step=0.01, stop=0.2)
    assert np.array_equal(r.column("gain.y"), r.column("osc.x") * 0.017453292519943295)
