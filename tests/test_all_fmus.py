"""Every model in models_src/ builds into FMI 2 and FMI 3 FMUs that pass fmpy's validation."""
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cyclo_cosim.toolchain.build import discover

MODELS = discover()


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", MODELS)
def test_fmu_passes_fmpy_validation(built_fmus, name, fmi):
    path = built_fmus(name, fmi)
    assert validate_fmu(str(path)) == [], f"{path} has validation problems"
    md = read_model_description(str(path))
    assert md.fmiVersion == f"{fmi}.0" and md.coSimulation.modelIdentifier == name
