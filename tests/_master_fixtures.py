"""Fixtures for the master tests: only the small demo models are built (incrementally)."""
import contextlib
import textwrap
from pathlib import Path

import pytest

from cyclo_cosim import paths

DEMO = ["demo_gain", "demo_lag", "demo_integrator", "demo_oscillator", "demo_threshold",
        "demo_nan", "demo_error"]


@pytest.fixture(scope="session")
def demo():
    """Build the demo FMUs (FMI 2 and 3) once; returns path(name, fmi=2)."""
    from cyclo_cosim.toolchain.build import build

    build(DEMO, (2, 3))
    return lambda name, fmi=2: paths.fmu_path(name, fmi)


@contextlib.contextmanager
def sweep_client(workers: int):
    """A Dask client on the sweep's own LocalCluster (``sweep_cluster.make_client``: the
    configuration ``cyclo-cosim sweep`` runs with), closed afterwards."""
    from cyclo_cosim.sweep.cluster import make_client

    client, cluster = make_client(None, workers)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def write_scenario(tmp_path: Path, text: str, name="s.toml") -> Path:
    """A scenario file in tmp_path; '{fmus}' in the text becomes the project's fmus/ dir."""
    p = tmp_path / name
    p.write_text(textwrap.dedent(text).replace("{fmus}", str(paths.FMU_DIR)))
    return p


CHAIN = """
    connections = ["osc.x -> gain.u", "gain.y -> lag.u", "lag.y -> integ.u"]
    [run]
    stop = 0.5
    step = 0.01
    [instances.osc]
    fmu = "{fmus}/fmi{v}/demo_oscillator.fmu"
    [instances.gain]
    fmu = "{fmus}/fmi{v}/demo_gain.fmu"
    parameters = { k = 2.0 }
    [instances.lag]
    fmu = "{fmus}/fmi{v}/demo_lag.fmu"
    [instances.integ]
    fmu = "{fmus}/fmi{v}/demo_integrator.fmu"
"""


def chain(tmp_path, fmi=2, extra="", name="chain.toml"):
    return write_scenario(tmp_path, CHAIN.replace("{v}", str(fmi)) + textwrap.dedent(extra),
                          name)


# oscillator -> integrator at 10 ms, the integrator's own rate at RATE (a step_multiple or
# step line): the multi-rate tests and the sweep plan cache's re-plan test
SLOW = """
    connections = ["osc.x -> integ.u"]
    [run]
    stop = 1.0
    step = 0.01
    [instances.osc]
    fmu = "{fmus}/fmi2/demo_oscillator.fmu"
    [instances.integ]
    fmu = "{fmus}/fmi2/demo_integrator.fmu"
    RATE
    [record]
    signals = ["osc.x", "integ.y", "integ.steps"]
"""
