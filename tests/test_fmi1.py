"""FMI 1.0 Co-Simulation and Model Exchange in the master, against fmpy, on FMUs built here.

The FMUs are tests/cfmus' bouncing ball (a state event) and stair (time events every second)
as FMI 1.0 FMUs, one per interface (tests/cfmus/fmi1: the FMI 1.0 section of shell.c, compiled
against fmpy's shipped fmi1Functions.h). Reference: ``fmpy.simulate_fmu`` of the same file,
which runs FMI 1.0 with its own code (FMU1Slave / FMU1Model and simulateCS / simulateME).

Tolerances: Co-Simulation 1e-12 (the same doSteps; fmpy computes its communication points as
n * h, the master from integer ticks, so times differ in the last bits); Model Exchange 1e-9
with CVODE at rtol 1e-6 on both sides (the same solver, the same event sequence), as
tests/test_model_exchange.py uses for FMI 2 and 3.
"""
import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cfmus.fmi1.build import build_fmi1
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.fmu_instance import FmuModel
from cyclo_cosim.master.model_exchange import MeSettings

CASES = [("bouncing_ball", 3.0, 0.01), ("stair", 5.0, 0.1)]
CS_TOL, ME_TOL = 1e-12, 1e-9


@pytest.fixture(scope="module")
def fmu1(tmp_path_factory):
    out = tmp_path_factory.mktemp("cfmus1")
    return lambda name, kind: build_fmi1(name, kind, out)


def deviation(r, ref):
    assert len(r.times) == len(ref)
    assert np.allclose(r.times, ref["time"], rtol=0, atol=1e-12)
    return {c: float(np.max(np.abs(r.column(c) - ref[c.split(".")[1]]))) for c in r.columns}


@pytest.mark.parametrize("kind", ["cs", "me"])
@pytest.mark.parametrize("name", ["bouncing_ball", "stair"])
def test_fmpy_validate_passes(fmu1, name, kind):
    fmu = fmu1(name, kind)
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    assert md.fmiVersion == "1.0"
    assert (md.coSimulation is not None) == (kind == "cs")


@pytest.mark.parametrize("kernel", ["c", "python"])
@pytest.mark.parametrize("name,stop,step", CASES)
def test_co_simulation_matches_fmpy(fmu1, name, stop, step, kernel):
    fmu = fmu1(name, "cs")
    ref = fmpy.simulate_fmu(str(fmu), stop_time=stop, output_interval=step)
    r = simulate(System([InstanceSpec("m", fmu, {})], [], 0.0, stop, step), kernel=kernel)
    assert r.status == "ok" and r.executor["name"] == kernel
    assert r.fmus["m"]["fmi"] == 1
    dev = deviation(r, ref)
    assert max(dev.values()) < CS_TOL, dev


@pytest.mark.parametrize("name,stop,step", CASES)
def test_model_exchange_matches_fmpy(fmu1, name, stop, step):
    fmu = fmu1(name, "me")
    ref = fmpy.simulate_fmu(str(fmu), stop_time=stop, output_interval=step,
                            record_events=False, relative_tolerance=1e-6)
    r = simulate(System([InstanceSpec("m", fmu, {}, "me", MeSettings("cvode", rtol=1e-6))],
                        [], 0.0, stop, step))
    assert r.status == "ok"
    dev = deviation(r, ref)
    assert max(dev.values()) < ME_TOL, dev


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_stair_counts_the_closed_form(fmu1, kind):
    """counter(t) = floor(t) + 1: the time event at t = k is taken before the row at k."""
    spec = InstanceSpec("m", fmu1("stair", kind), {}, kind,
                        MeSettings("cvode") if kind == "me" else None)
    r = simulate(System([spec], [], 0.0, 5.0, 0.25))
    assert r.status == "ok" and len(r.times) == 21, r.failure
    assert np.array_equal(r.column("m.counter"), np.floor(r.times + 1e-9) + 1)


def test_stair_me_terminates_at_its_time_event(fmu1):
    """fmiEventUpdate's terminateSimulation (counter 10 at t = 9) ends the run there."""
    r = simulate(System([InstanceSpec("m", fmu1("stair", "me"), {}, "me", MeSettings())],
                        [], 0.0, 12.0, 0.5))
    assert r.status == "terminated"
    assert r.failure["time"] == pytest.approx(9.0)
    assert r.column("m.counter")[-1] == 10


@pytest.mark.parametrize("kernel", ["c", "python"])
def test_parameters_booleans_and_a_mixed_fmi_system(fmu1, tmp_path, kernel):
    """A parameter (FMI 1.0 variability="parameter") and a Boolean local read through the
    1-byte fmiBoolean path; the FMI 1.0 ball drives an FMI 2 low-pass in one system."""
    from cfmus.build import build
    lowpass = build("lowpass", 2, tmp_path)
    ball = fmu1("bouncing_ball", "cs")
    sys_ = System([InstanceSpec("b", ball, {"e": 0.5}), InstanceSpec("f", lowpass, {})],
                  [parse_connection("b.h -> f.u")], 0.0, 3.0, 0.01,
                  record=["b.h", "b.v", "b.resting", "f.u"])
    r = simulate(sys_, kernel=kernel)
    assert r.status == "ok"
    ref = fmpy.simulate_fmu(str(ball), stop_time=3.0, output_interval=0.01,
                            start_values={"e": 0.5}, output=["h", "v", "resting"])
    assert np.max(np.abs(r.column("b.h") - ref["h"])) < CS_TOL
    assert np.array_equal(r.column("b.resting"), ref["resting"].astype(float))
    assert r.column("b.resting")[-1] == 1.0  # with e = 0.5 the ball is at rest before 3 s
    # Gauss-Seidel: the filter's input at row k is the ball's height at row k
    assert np.array_equal(r.column("f.u")[1:], r.column("b.h")[1:])


def test_fail_init_is_a_failed_run(fmu1):
    """Setting a Boolean parameter (fmiSetBoolean, char) before fmiInitializeSlave: the
    FMU's initialization fails as asked and the run says so."""
    r = simulate(System([InstanceSpec("m", fmu1("stair", "cs"), {"fail_init": True})],
                        [], 0.0, 1.0, 0.1))
    assert r.status == "failed"
    assert "fmiInitializeSlave" in r.failure["reason"]


def test_the_model_reads_fmi1_vocabulary(fmu1):
    m = FmuModel(fmu1("bouncing_ball", "me"), "me")
    assert m.fmi == 1 and m.identifier == "bouncing_ball_me"
    assert (m.variables["e"].causality, m.variables["e"].variability) == ("parameter", "fixed")
    assert m.variables["resting"].causality == "local"
    assert m.variables["h"].causality == "output"
    with pytest.raises(Exception, match="not a co-simulation FMU"):
        FmuModel(fmu1("bouncing_ball", "me"), "cs")


def test_inspect_and_validate_read_fmi1(fmu1, capsys):
    from cyclo_cosim.cli import main
    assert main(["inspect", str(fmu1("bouncing_ball", "me"))]) == 0
    out = capsys.readouterr().out
    assert "FMI 1.0 model exchange" in out and "identifier bouncing_ball_me" in out
    assert main(["validate", str(fmu1("stair", "cs"))]) == 0
    assert ": ok: 1 instances" in capsys.readouterr().out


def test_a_missing_fmi1_export_is_named(fmu1, tmp_path):
    """The static check knows FMI 1.0's ID_fmiX names: a library built for another model
    identifier is refused before anything is loaded, naming the function it lacks."""
    import zipfile

    from cyclo_cosim.master import fmu_check
    src = fmu1("stair", "cs")
    bad = tmp_path / "stair_cs.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'modelIdentifier="stair_cs"', b'modelIdentifier="other"')
            name = item.filename.replace("stair_cs.so", "other.so")
            zout.writestr(name, data)
    problems = fmu_check.problems(FmuModel(bad))
    assert any("does not export" in p and "other_fmiDoStep" in p for p in problems), problems


@pytest.mark.parametrize("kernel", ["c", "python"])
def test_a_discarded_fmi1_step_is_a_failure_not_a_crash(fmu1, kernel):
    """The CS stair asks to terminate at t = 9; FMI 1.0 can only say so with fmiDiscard (it
    has no fmiTerminated status). fmpy 0.3.32's bindings would read that status as a string
    pointer and crash (fmi1.fix_status_types); the master reports a failed run at t = 8."""
    r = simulate(System([InstanceSpec("m", fmu1("stair", "cs"), {})], [], 0.0, 12.0, 1.0),
                 kernel=kernel)
    assert r.status == "failed"
    assert r.failure["time"] == 8.0 and "discard" in r.failure["reason"]
    assert r.column("m.counter")[-1] == 9


def test_a_scenario_file_runs_fmi1_me_and_cs_together(fmu1, tmp_path):
    """The TOML path (interface = "me" for the FMI 1.0 ME ball) through the CLI."""
    import csv

    from cyclo_cosim.cli import main
    scen = tmp_path / "s.toml"
    scen.write_text(f"""
[run]
stop = 3.0
step = 0.01

[instances.ball]
fmu = "{fmu1('bouncing_ball', 'me')}"
interface = "me"
rtol = 1e-6

[instances.stair]
fmu = "{fmu1('stair', 'cs')}"
""")
    out = tmp_path / "r.csv"
    assert main(["validate", str(scen)]) == 0
    assert main(["run", str(scen), "-o", str(out)]) == 0
    rows = list(csv.DictReader(open(out)))
    ref = fmpy.simulate_fmu(str(fmu1("bouncing_ball", "me")), stop_time=3.0,
                            output_interval=0.01, record_events=False, relative_tolerance=1e-6)
    h = np.array([float(r["ball.h"]) for r in rows])
    assert len(h) == len(ref) and np.max(np.abs(h - ref["h"])) < ME_TOL
    assert rows[-1]["stair.counter"] == "4"


def test_a_sweep_runner_preloads_an_fmi1_library(fmu1):
    """Sweep runners dlopen each FMU before the first run (ModelCache.load_libraries) with
    the model's own fmpy class (it was FMU3Slave for anything not FMI 2)."""
    from cyclo_cosim.sweep.runner import ModelCache
    cache = ModelCache()
    try:
        m = cache.get(fmu1("stair", "cs"), "cs")
        cache.load_libraries({"s": m})
        r = simulate(System([InstanceSpec("s", m.path, {})], [], 0.0, 2.0, 0.5),
                     models={"s": m})
        assert r.status == "ok" and list(r.column("s.counter")) == [1, 1, 2, 2, 3]
    finally:
        cache.dispose()
