"""The transport delay FMU (models_src/transport_delay.py) and its scenario.

Driven through fmpy: the output is the input of ``delay_steps`` communication steps ago; with
0 the scenario is exactly the study scenario without the element."""
import numpy as np
import pandas as pd
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build
from cyclo_cosim.scenario import run_scenario


def _run_delay(steps_param, n=20, h=0.02):
    build(["transport_delay"], (2,))
    fmu = str(paths.fmu_path("transport_delay", 2))
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="d")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["delay_steps"]], [steps_param])
    s.exitInitializationMode()
    out = []
    for k in range(n):
        s.setReal([vr["thrust_in"], vr["tau_z_in"]], [1.0 + k, -2.0 * k])
        s.doStep(k * h, h)
        out.append(s.getReal([vr["thrust"], vr["tau_z"]]))
    s.terminate()
    s.freeInstance()
    return np.array(out)


@pytest.mark.parametrize("d", [2.6, 9, 20, -1])
def test_a_delay_it_cannot_honour_fails_the_first_step(d, capfd, caplog):
    """Not rounded or clipped: the first doStep returns an error and the log names it."""
    with pytest.raises(Exception, match="DoStep failed with status 3"):
        _run_delay(d)
    cap = capfd.readouterr()  # the FMU log: stdout, stderr or logging, by what ran before
    out = cap.out + cap.err + caplog.text
    assert "parameter delay_steps = " in out and "must be an integer in [0, 9)" in out


@pytest.mark.parametrize("d,expect", [(0, 0), (3, 3), (8, 8)])
def test_output_is_the_input_of_delay_steps_ago(d, expect):
    out = _run_delay(d)
    k = np.arange(len(out))
    thrust = np.where(k >= expect, 1.0 + k - expect, 0.0)   # start value 0 until filled
    np.testing.assert_array_equal(out[:, 0], thrust)
    np.testing.assert_array_equal(out[:, 1], np.where(k >= expect, -2.0 * (k - expect), 0.0))


def test_zero_delay_scenario_equals_the_study_scenario(tmp_path):
    """aerial_delay.toml with delay_steps = 0 is bit-identical to aerial_pid_vs_nmpc.toml
    (first 60 s: drive and take-off), and a delay changes the flight."""
    a = run_scenario(paths.SCENARIO_DIR / "aerial_delay.toml", output=tmp_path / "a.csv",
                     stop=60.0)
    b = run_scenario(paths.SCENARIO_DIR / "aerial_pid_vs_nmpc.toml", output=tmp_path / "b.csv",
                     stop=60.0)
    assert a.status == b.status == "ok"
    da, db = pd.read_csv(tmp_path / "a.csv"), pd.read_csv(tmp_path / "b.csv")
    pd.testing.assert_frame_equal(da, db)
    c = run_scenario(paths.SCENARIO_DIR / "aerial_delay.toml", sets=["delay.delay_steps=4"],
                     output=tmp_path / "c.csv", stop=60.0)
    dc = pd.read_csv(tmp_path / "c.csv")
    assert np.abs(dc["bus.z"] - da["bus.z"]).max() > 1e-3
