"""The mode-change hardware FMU (models_src/mode_hardware.py): gear and ESC-direction ramps.

Driven through fmpy; the travel times are the parameter table's t_gear and t_reverse.
"""
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build

if str(paths.ROOT) not in sys.path:
    sys.path.insert(0, str(paths.ROOT))
from models_src.parameters import params  # noqa: E402

PH = params("hardware")
H = 0.01


@pytest.fixture
def hw():
    build(["mode_hardware"], (2,))
    fmu = str(paths.fmu_path("mode_hardware", 2))
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="hw")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    t = [0.0]

    def run(seconds, gear, rdir):
        out = []
        for _ in range(round(seconds / H)):
            s.setInteger([vr["gear_cmd"], vr["rotor_dir_cmd"]], [gear, rdir])
            s.doStep(t[0], H)
            t[0] += H
            out.append(s.getReal([vr["gear_pos"], vr["rotor_dir"]]))
        return np.array(out)
    yield run
    s.terminate()
    s.freeInstance()


def test_starts_as_the_mission_does_and_holds(hw):
    out = hw(0.5, 0, -1)
    assert np.all(out[:, 0] == PH["gear_init"]) and np.all(out[:, 1] == PH["rotor_dir_init"])


def test_gear_opens_in_t_gear_and_rotors_reverse_in_t_reverse(hw):
    out = hw(2.0, 1, 1)
    t = H * np.arange(1, len(out) + 1)
    n_gear = int(np.argmax(out[:, 0] >= 1.0)) + 1        # steps until fully open
    n_dir = int(np.argmax(out[:, 1] >= 1.0)) + 1
    assert n_gear == round(PH["t_gear"] / H) and n_dir == round(PH["t_reverse"] / H)
    np.testing.assert_allclose(out[: n_gear, 0], t[: n_gear] / PH["t_gear"], atol=1e-12)
    # through 0 half-way: the motors are not driven in the middle of the reversal
    assert abs(out[round(PH["t_reverse"] / 2 / H) - 1, 1]) < 1e-12
    assert np.all(np.diff(out[:, 0]) >= 0) and out[-1, 0] == 1.0 and out[-1, 1] == 1.0


def test_a_reversed_command_mid_travel_turns_back(hw):
    hw(0.3, 1, 1)
    back = hw(0.5, 0, -1)
    assert back[-1, 0] == 0.0 and back[-1, 1] == -1.0
