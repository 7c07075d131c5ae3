"""export-ssp writes an SSP 1.0 archive that fmpy.ssp reads and `run` runs to the same CSV."""
import zipfile

from fmpy.ssp.ssd import read_ssd

from _master_fixtures import chain, demo  # noqa: F401  (fixture)
from cyclo_cosim.cli import main


def test_export_ssp_reads_in_fmpy_and_runs_identically(demo, tmp_path, capsys):
    p = chain(tmp_path, extra="[record]\nsignals = ['lag.y', 'integ.y']\n")
    archive = tmp_path / "chain.ssp"
    assert main(["export-ssp", str(p), str(archive)]) == 0
    with zipfile.ZipFile(archive) as zf:
        names = sorted(zf.namelist())
    assert names == ["SystemStructure.ssd", "resources/gain.fmu", "resources/integ.fmu",
                     "resources/lag.fmu", "resources/osc.fmu"]
    ssd = read_ssd(str(archive))  # validates against the SSP schema
    assert [e.name for e in ssd.system.elements] == ["osc", "gain", "lag", "integ"]
    assert [(c.startElement, c.startConnector, c.endElement, c.endConnector)
            for c in ssd.system.connections] == [
        ("osc", "x", "gain", "u"), ("gain", "y", "lag", "u"), ("lag", "y", "integ", "u")]
    gain = ssd.system.elements[1]
    assert [(q.name, q.value) for q in gain.parameterBindings[0].parameterValues[0].parameters] \
        == [("k", "2.0")]
    a, b = tmp_path / "toml.csv", tmp_path / "ssp.csv"
    assert main(["run", str(p), "-o", str(a), "-q"]) == 0
    assert main(["run", str(archive), "-o", str(b), "-q"]) == 0
    assert a.read_bytes() == b.read_bytes()
    # the archive is deterministic too
    again = tmp_path / "again.ssp"
    assert main(["export-ssp", str(p), str(again)]) == 0
    assert again.read_bytes() == archive.read_bytes()


# -- connectors, units, parameters, transforms, order warning ---------------------------------
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from lxml import etree  # noqa: E402

from _master_fixtures import write_scenario  # noqa: E402
from cyclo_cosim.scenario import loader as scenario, ssp  # noqa: E402
from cyclo_cosim.master import simulate  # noqa: E402
from cyclo_cosim.scenario.ssp.schema import NS, load  # noqa: E402


def _ssd(archive):
    with zipfile.ZipFile(archive) as zf:
        return etree.fromstring(zf.read("SystemStructure.ssd"))


def test_connectors_for_connected_and_recorded_variables_with_units(demo, tmp_path):
    p = chain(tmp_path, extra="[record]\nsignals = ['osc.v', 'integ.y', 'lag.u']\n")
    archive = tmp_path / "c.ssp"
    assert main(["export-ssp", str(p), str(archive)]) == 0
    with zipfile.ZipFile(archive) as zf:
        load(None, "ssd", "exported", zf.read("SystemStructure.ssd"))  # SSP 1.0 XSD
    root = _ssd(archive)
    got = {(c.getparent().getparent().get("name"), c.get("name"), c.get("kind"),
            c[0].get("unit")) for c in root.iterfind(".//ssd:Connector", NS)}
    assert got == {("osc", "x", "output", "1"), ("osc", "v", "output", "1/s"),
                   ("gain", "u", "input", "1"), ("gain", "y", "output", "1"),
                   ("lag", "u", "input", "1"), ("lag", "y", "output", "1"),
                   ("integ", "u", "input", "1"), ("integ", "y", "output", "1")}
    units = {u.get("name"): dict(u[0].attrib) for u in root.iterfind("ssd:Units/ssc:Unit", NS)}
    assert units == {"1": {}, "1/s": {"s": "-1"}}
    exp = root.find("ssd:DefaultExperiment", NS)
    assert (exp.get("startTime"), exp.get("stopTime")) == ("0.0", "0.5")


def test_parameters_as_ssv_files(demo, tmp_path):
    p = chain(tmp_path)
    inline, files = tmp_path / "inline.ssp", tmp_path / "ssv.ssp"
    assert main(["export-ssp", str(p), str(inline)]) == 0
    assert main(["export-ssp", str(p), str(files), "--parameters", "ssv"]) == 0
    with zipfile.ZipFile(files) as zf:
        assert "resources/gain.ssv" in zf.namelist()
        root, _ = load(None, "ssv", "gain.ssv", zf.read("resources/gain.ssv"))  # SSV XSD
    assert [(e.get("name"), e[0].get("value")) for e in root.iterfind(".//ssv:Parameter", NS)] \
        == [("k", "2.0")]
    binding = _ssd(files).find(".//ssd:ParameterBinding", NS)
    assert binding.get("source") == "resources/gain.ssv" and len(binding) == 0
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["run", str(inline), "-o", str(a), "-q"]) == 0
    assert main(["run", str(files), "-o", str(b), "-q"]) == 0
    assert a.read_bytes() == b.read_bytes()


def test_connection_transforms_round_trip(demo, tmp_path):
    p = write_scenario(tmp_path, """
        connections = [{from = "osc.x", to = "gain.u", factor = 2.0, offset = 0.5},
                       {from = "gain.y", to = "lag.u", unit_check = false},
                       "osc.x -> cmp.u",
                       {from = "cmp.above", to = "cnt.enable", map = [[true, false], [false, true]]}]
        [run]
        stop = 0.3
        step = 0.01
        [instances.osc]
        fmu = "{fmus}/fmi2/demo_oscillator.fmu"
        [instances.gain]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        [instances.lag]
        fmu = "{fmus}/fmi2/demo_lag.fmu"
        [instances.cmp]
        fmu = "{fmus}/fmi2/demo_threshold.fmu"
        [instances.cnt]
        fmu = "{fmus}/fmi2/demo_threshold.fmu"
        """)
    archive = tmp_path / "x.ssp"
    assert main(["export-ssp", str(p), str(archive)]) == 0
    cons = _ssd(archive).findall(".//ssd:Connection", NS)
    assert dict(cons[0][0].attrib) == {"factor": "2.0", "offset": "0.5"}
    assert cons[1].get("suppressUnitConversion") == "true"
    assert [(e.get("source"), e.get("target")) for e in cons[3].iterfind(".//ssc:MapEntry", NS)] \
        == [("true", "false"), ("false", "true")]
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["run", str(p), "-o", str(a), "-q"]) == 0
    assert main(["run", str(archive), "-o", str(b), "-q"]) == 0
    assert a.read_bytes() == b.read_bytes()


def test_export_warns_when_the_result_depends_on_the_stepping_order(demo, tmp_path, capsys):
    p = chain(tmp_path)
    assert main(["export-ssp", str(p), str(tmp_path / "gs.ssp")]) == 0
    err = capsys.readouterr().err
    assert "warning: " in err and "depends on the stepping order" in err
    assert "delay these 3 connection(s)" in err and "osc.x -> gain.u" in err
    assert main(["export-ssp", str(p), str(tmp_path / "j.ssp"), "--algorithm", "jacobi"]) == 0
    assert "stepping order" not in capsys.readouterr().err


JACOBI_CHAIN = """
    connections = [{from = "osc.v", to = "gain.u", unit_check = false},  # 1/s -> 1
                   "gain.y -> lag.u", "lag.y -> integ.u"]
    [run]
    stop = 0.5
    step = 0.01
    algorithm = "jacobi"
    [instances.osc]
    fmu = "{fmus}/fmi2/demo_oscillator.fmu"
    parameters = { w = 5.0 }
    [instances.gain]
    fmu = "{fmus}/fmi2/demo_gain.fmu"
    parameters = { k = -3.0 }
    [instances.lag]
    fmu = "{fmus}/fmi2/demo_lag.fmu"
    [instances.integ]
    fmu = "{fmus}/fmi2/demo_integrator.fmu"
"""


def test_exported_archive_runs_in_fmpy_ssp_like_our_jacobi_run(demo, tmp_path):
    """fmpy.ssp.simulation.simulate_ssp: Jacobi, inputs start at 0 (here every connected
    output is 0 at t0: osc.v, and lag.y with y0 = 0), parameters passed as a parameter set
    (it does not apply the SSD's bindings itself), row k holds the values after step k."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    sc = scenario.load(write_scenario(tmp_path, JACOBI_CHAIN))
    ours = simulate(sc.system, models=sc.resolved.models)
    archive = ssp.export(sc, tmp_path / "j.ssp")
    pset = ParameterSet(name="p", version="1.0")
    pset.parameters = []
    for comp in read_ssd(str(archive)).system.elements:  # our bindings as fmpy reads them
        for b in comp.parameterBindings:
            for q in b.parameterValues[0].parameters:
                pset.parameters.append(Parameter(name=f"{comp.name}.{q.name}", type=q.type,
                                                 value=float(q.value)))
    assert sorted(q.name for q in pset.parameters) == ["gain.k", "osc.w"]
    theirs = simulate_ssp(str(archive), stop_time=0.5, step_size=0.01, parameter_set=pset)
    n = len(ours.times) - 1
    assert len(theirs) >= n
    for key in ("osc.v", "gain.y", "lag.y", "integ.y"):
        mine, ref = ours.column(key)[1:], theirs[key][:n]
        assert np.ptp(mine) > 1e-3
        # same FMUs, same Jacobi; fmpy accumulates time (t += h), which these FMUs ignore
        assert np.allclose(mine, ref, rtol=1e-12, atol=1e-15), key


@pytest.mark.parametrize("parameters", ["inline", "ssv"])
def test_exported_archive_runs_in_libcosim_like_our_jacobi_run(demo, tmp_path, parameters):
    pytest.importorskip("libcosimpy")
    from test_libcosim_crossval import compare, libcosim_run
    from libcosimpy.CosimExecution import CosimExecution

    sc = scenario.load(write_scenario(tmp_path, JACOBI_CHAIN))
    ours = simulate(sc.system, models=sc.resolved.models)
    archive = ssp.export(sc, tmp_path / "j.ssp", parameters=parameters)
    ex = CosimExecution.from_ssp_file(str(archive))
    compare(ours, libcosim_run(sc, ex))


def test_the_mission_export_warns_about_the_stepping_order():
    from cyclo_cosim import paths
    sc = scenario.load(paths.ROOT / "scenarios" / "mission.toml")
    warning = ssp.order_warning(sc)
    assert warning is not None and "depends on the stepping order" in warning
    assert ssp.order_warning(scenario.load(paths.ROOT / "scenarios" / "mission.toml",
                                           algorithm="jacobi")) is None
