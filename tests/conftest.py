"""Shared fixtures: the project's FMUs are built once per test session (incrementally)."""
import sys

import pytest

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build, discover

# Tests import the symbolic models (models_src.vehicle, ...) as the build does.
if str(paths.ROOT) not in sys.path:
    sys.path.insert(0, str(paths.ROOT))


@pytest.fixture(scope="session")
def built_fmus():
    """Build (or keep, when current) every model for FMI 2 and 3; returns path(name, fmi)."""
    build(discover(), (2, 3))
    return lambda name, fmi=2: paths.fmu_path(name, fmi)
