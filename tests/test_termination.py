"""Termination, Discard, call sequence and empty records, on hand-written C FMUs (tests/cfmus).

* FMI 3 ``terminateSimulation`` / FMI 2 Discard + ``fmi2Terminated``: the run ends
  "terminated" and keeps the communication point the FMU reached, as fmpy does;
* an FMU failing during initialization never makes the master call Terminate on instances
  still in Initialization Mode (the test FMUs print "Illegal call sequence" if it did);
* a scenario that records nothing runs and writes a time-only CSV.
"""
import json

import fmpy
import numpy as np
import pytest

from _master_fixtures import write_scenario
from cfmus.build import build
from cyclo_cosim.results import files as results
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.master import simulate


@pytest.fixture(scope="session")
def cfmu(tmp_path_factory):
    out = tmp_path_factory.mktemp("cfmus")
    return lambda name, fmi=2: build(name, fmi, out)


def run(path, kernel="auto"):
    sc = scenario.load(path)
    return sc, simulate(sc.system, models=sc.resolved.models, kernel=kernel)


@pytest.mark.parametrize("kernel", ["c", "python"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_stair_terminates_and_keeps_the_last_completed_point(cfmu, tmp_path, fmi, kernel):
    fmu = cfmu("stair", fmi)
    path = write_scenario(tmp_path, f"""
        [run]
        stop = 12
        step = 0.1
        [instances.s]
        fmu = "{fmu}"
    """)
    sc, r = run(path, kernel)
    assert r.status == "terminated"
    assert r.failure["instance"] == "s" and r.failure["time"] == 9.0
    ref = fmpy.simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=12,
                            output_interval=0.1)
    assert r.times[-1] == 9.0 == ref["time"][-1]
    assert np.allclose(r.times, ref["time"], rtol=0, atol=1e-12)
    assert np.array_equal(r.column("s.counter"), ref["counter"])
    assert r.column("s.counter")[-1] == 10
    csv, side = results.write(tmp_path / "out.csv", r, sc)
    meta = json.loads(side.read_text())
    assert meta["status"] == "terminated" and meta["rows"] == 91
    assert csv.read_text().splitlines()[-1] == "9.0,10"


@pytest.mark.parametrize("fmi", [2, 3])
def test_init_failure_calls_nothing_out_of_sequence(cfmu, tmp_path, capfd, fmi):
    path = write_scenario(tmp_path, f"""
        [run]
        stop = 1
        step = 0.1
        [instances.a]
        fmu = "{cfmu('van_der_pol', fmi)}"
        parameters = {{ fail_init = true }}
        [instances.b]
        fmu = "{cfmu('van_der_pol', fmi)}"
        [instances.c]
        fmu = "{cfmu('stair', fmi)}"
    """)
    _, r = run(path)
    err = capfd.readouterr().err
    assert r.status == "failed" and r.failure["instance"] == "a"
    assert "exitInitializationMode" in r.failure["reason"]
    assert "fails as asked" in err  # the FMU really failed where the test says
    assert "Illegal call sequence" not in err, err


@pytest.mark.parametrize("kernel", ["c", "python"])
def test_scenario_recording_nothing_runs(cfmu, tmp_path, kernel):
    path = write_scenario(tmp_path, f"""
        [run]
        stop = 0.5
        step = 0.1
        [instances.v]
        fmu = "{cfmu('van_der_pol', 3)}"
        [record]
        signals = []
    """)
    sc, r = run(path, kernel)
    assert r.status == "ok" and r.columns == [] and r.data.shape == (6, 0)
    csv, side = results.write(tmp_path / "out.csv", r, sc)
    assert csv.read_text().splitlines() == ["time", "0.0", "0.1", "0.2", "0.3", "0.4", "0.5"]
    assert json.loads(side.read_text())["columns"] == []


def test_fmu_whose_only_output_is_an_array_runs(cfmu, tmp_path):
    """The default record of an FMU with no scalar output (here a Float64 array) may be
    empty (or the array's columns, where arrays are supported): either way the run works."""
    path = write_scenario(tmp_path, f"""
        [run]
        stop = 0.3
        step = 0.1
        [instances.a]
        fmu = "{cfmu('array_only', 3)}"
    """)
    sc, r = run(path)
    assert r.status == "ok" and list(r.times) == [0.0, 0.1, 0.2, 0.3]
    csv, _ = results.write(tmp_path / "out.csv", r, sc)
    assert len(csv.read_text().splitlines()) == 5
