"""Model Exchange in the master vs fmpy's own ME simulation, on hand-written C FMUs.

The FMUs (tests/cfmus) have a state event (bouncing ball), time events and termination
(stair) and no events (Van der Pol). ``cvode`` is fmpy's CVODE wrapper, so with the same
tolerances the master must reproduce ``fmpy.simulate_fmu(fmi_type="ModelExchange")`` to
round-off; ``rk4`` (fixed step 1 ms, bisection event location) must agree with a tight CVODE.
"""
import json

import fmpy
import numpy as np
import pytest

from _master_fixtures import write_scenario
from cfmus.build import build
from cyclo_cosim.results import files as results
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.model_exchange import MeSettings

CASES = [("bouncing_ball", 3.0, 0.01), ("stair", 12.0, 0.1), ("van_der_pol", 10.0, 0.01)]


@pytest.fixture(scope="session")
def cfmu(tmp_path_factory):
    out = tmp_path_factory.mktemp("cfmus")
    return lambda name, fmi=2: build(name, fmi, out)


def me_run(fmu, stop, step, settings):
    return simulate(System([InstanceSpec("m", fmu, {}, "me", settings)], [], 0.0, stop, step))


def deviation(r, ref):
    """Max |ours - fmpy| per signal on the rows both have (fmpy ME drops the point at which
    the FMU terminates; the master keeps it, see test_stair_me_terminates...)."""
    n = min(len(ref), len(r.times))
    assert np.allclose(r.times[:n], ref["time"][:n], rtol=0, atol=1e-12)
    return {c: float(np.max(np.abs(r.column(c)[:n] - ref[c.split(".")[1]][:n])))
            for c in r.columns}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name,stop,step", CASES)
def test_cvode_matches_fmpy_model_exchange(cfmu, fmi, name, stop, step):
    fmu = cfmu(name, fmi)
    ref = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=stop,
                            output_interval=step, record_events=False,
                            relative_tolerance=1e-6)
    r = me_run(fmu, stop, step, MeSettings("cvode", rtol=1e-6))
    dev = deviation(r, ref)
    assert max(dev.values()) < 1e-9, dev
    assert r.status == ("terminated" if name == "stair" else "ok")


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name,stop,step", CASES)
def test_rk4_matches_a_tight_fmpy_cvode(cfmu, fmi, name, stop, step):
    fmu = cfmu(name, fmi)
    ref = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=stop,
                            output_interval=step, record_events=False,
                            relative_tolerance=1e-10)
    r = me_run(fmu, stop, step, MeSettings("rk4", max_step=1e-3))
    dev = deviation(r, ref)
    assert max(dev.values()) < 1e-6, dev


def test_bouncing_ball_bounces_where_the_closed_form_says(cfmu):
    """First impact of a ball dropped from 1 m: t = sqrt(2/9.81), then v = 0.7 sqrt(2 g)."""
    r = me_run(cfmu("bouncing_ball", 3), 1.0, 1e-3, MeSettings("cvode", rtol=1e-8))
    t_hit = np.sqrt(2 / 9.81)
    k = int(np.searchsorted(r.times, t_hit))  # first row after the impact
    v_after = 0.7 * np.sqrt(2 * 9.81)
    assert r.column("m.v")[k] == pytest.approx(v_after - 9.81 * (r.times[k] - t_hit), abs=1e-6)
    assert r.column("m.h").min() >= -1e-9


@pytest.mark.parametrize("fmi", [2, 3])
def test_stair_me_terminates_at_its_time_event_and_keeps_the_point(cfmu, fmi):
    r = me_run(cfmu("stair", fmi), 12.0, 0.1, MeSettings())
    assert r.status == "terminated" and r.times[-1] == 9.0
    assert r.column("m.counter")[-1] == 10  # after the event at t = 9 (as co-simulation)
    k = np.searchsorted(r.times, [0.9, 1.0, 1.1])
    assert list(r.column("m.counter")[k]) == [1, 2, 2]  # the time event at 1.0 is taken


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_me_instance_beside_a_cs_instance_with_held_inputs(cfmu, algorithm):
    """van_der_pol (CS) drives lowpass (ME): with u held over each step, the exact update is
    x1 = u + (x0 - u) exp(-h / tau); CVODE must follow it to its tolerance."""
    h, tau = 0.01, 0.5
    system = System([InstanceSpec("vdp", cfmu("van_der_pol", 2)),
                     InstanceSpec("lp", cfmu("lowpass", 3), {"tau": tau}, "me",
                                  MeSettings("cvode", rtol=1e-9, atol=1e-12))],
                    [parse_connection("vdp.x0 -> lp.u")], 0.0, 2.0, h, algorithm,
                    record=["lp.u", "lp.x"])
    r = simulate(system)
    u, x = r.column("lp.u"), r.column("lp.x")
    expect = u[1:] + (x[:-1] - u[1:]) * np.exp(-h / tau)
    assert r.status == "ok" and np.max(np.abs(x[1:] - expect)) < 1e-7
    assert r.executor["name"] == "python" and "lp" in r.executor["reason"]


def test_scenario_keys_and_sidecar(cfmu, tmp_path):
    path = write_scenario(tmp_path, f"""
        [run]
        stop = 1
        step = 0.01
        [instances.ball]
        fmu = "{cfmu('bouncing_ball', 2)}"
        interface = "me"
        solver = "rk4"
        max_step = 0.001
    """)
    sc = scenario.load(path)
    r = simulate(sc.system, models=sc.resolved.models, kernel="c")
    _, side = results.write(tmp_path / "o.csv", r, sc)
    meta = json.loads(side.read_text())
    assert meta["executor"]["name"] == "python"
    assert "Model Exchange" in meta["executor"]["reason"]
    assert meta["fmus"]["ball"]["interface"] == "me"
    assert meta["fmus"]["ball"]["solver"]["solver"] == "rk4"


@pytest.mark.parametrize("extra,message", [
    ('interface = "mx"', 'interface: expected "cs" or "me"'),
    ('rtol = 1e-6', 'rtol: solver settings need interface = "me"'),
    ('interface = "me"\nsolver = "euler"', "solver: expected one of cvode, rk4"),
    ('interface = "me"\nrtol = -1', "rtol: expected a positive number"),
    ('interface = "me"\nsolver = "rk4"\natol = 1e-6', "atol: the fixed-step rk4"),
])
def test_bad_model_exchange_keys_are_named(cfmu, tmp_path, extra, message):
    path = write_scenario(tmp_path, f"""
        [run]
        stop = 1
        step = 0.01
        [instances.ball]
        fmu = "{cfmu('bouncing_ball', 2)}"
        {extra.replace(chr(10), chr(10) + '        ')}
    """)
    with pytest.raises(CliError, match="instances.ball." + message.split(":")[0]) as err:
        scenario.load(path)
    assert message in str(err.value)


@pytest.mark.parametrize("solver", ["cvode", "rk4"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_step_events_from_completed_integrator_step(cfmu, fmi, solver):
    """ramp has no event indicators and no time events: only completedIntegratorStep can
    report that x changed sign, and only the event update counts it."""
    fmu = cfmu("ramp", fmi)
    ref = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=1.0,
                            output_interval=0.1, record_events=False)
    r = me_run(fmu, 1.0, 0.1, MeSettings(solver, max_step=0.01))
    assert list(r.column("m.crossings")) == [0] * 6 + [1] * 5 == list(ref["crossings"])
    assert np.max(np.abs(r.column("m.x") - ref["x"])) < 1e-12


def test_ssp_export_marks_model_exchange_and_refuses_solver_settings(cfmu, tmp_path):
    import zipfile

    from cyclo_cosim.scenario.ssp.writer import export

    body = f"""
        [run]
        stop = 1
        step = 0.01
        [instances.ball]
        fmu = "{cfmu('bouncing_ball', 2)}"
        interface = "me"
    """
    sc = scenario.load(write_scenario(tmp_path, body))
    out = export(sc, tmp_path / "a.ssp")
    ssd = zipfile.ZipFile(out).read("SystemStructure.ssd").decode()
    assert 'implementation="ModelExchange"' in ssd
    back = scenario.load(out)  # read back as an ME instance: the same run
    assert back.data["instances"]["ball"]["interface"] == "me"
    a, b = simulate(sc.system), simulate(back.system)
    assert a.status == b.status == "ok" and a.data.tobytes() == b.data.tobytes()
    sc = scenario.load(write_scenario(tmp_path, body + '        solver = "rk4"\n', "b.toml"))
    with pytest.raises(CliError, match="instances.ball: SSP cannot carry Model Exchange"):
        export(sc, tmp_path / "b.ssp")
    assert not (tmp_path / "b.ssp").exists()


def test_discrete_input_of_an_me_instance_is_accepted(cfmu):
    """stair.counter (Integer) into an ME instance's input: set in Event Mode
    (tests/test_model_exchange_discrete.py runs it), no longer refused."""
    from cyclo_cosim.master.model_exchange import check_inputs
    from cyclo_cosim.master.fmu_instance import FmuModel

    m = FmuModel(cfmu("stair", 2), "me")
    assert check_inputs("s", m, ["counter"], "x.toml: instances.s") == []
    assert check_inputs("lp", FmuModel(cfmu("lowpass", 2), "me"), ["u"], "w") == []
