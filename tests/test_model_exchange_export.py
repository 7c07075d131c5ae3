"""The toolchain's Model Exchange export (``Model(..., model_exchange=True)``).

demo_oscillator and demo_lag are built with both interfaces: as ME (the importer's solver) and
as CS (the FMU's RK4) the same model must agree to the solver tolerance, and the ME side must
match fmpy's own ME simulation. Models whose behaviour needs doStep (update, projection, ...)
are refused with the reasons.
"""
import textwrap

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from _master_fixtures import demo  # noqa: F401  (fixture)
from cyclo_cosim.errors import CliError
from cyclo_cosim.toolchain import build as B
from cyclo_cosim.toolchain.model import ModelError
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.model_exchange import MeSettings


def osc(demo, fmi, interface="cs", settings=None, stop=2.0):
    return simulate(System([InstanceSpec("o", demo("demo_oscillator", fmi), {}, interface,
                                         settings)], [], 0.0, stop, 0.01))


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", ["demo_oscillator", "demo_lag"])
def test_exported_model_exchange_validates(demo, fmi, model):
    path = demo(model, fmi)
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.numberOfContinuousStates == (2 if model == "demo_oscillator" else 1)


@pytest.mark.parametrize("fmi", [2, 3])
def test_exported_me_matches_fmpy_model_exchange(demo, fmi):
    ref = fmpy.simulate_fmu(str(demo("demo_oscillator", fmi)), fmi_type="ModelExchange",
                            stop_time=2.0, output_interval=0.01, relative_tolerance=1e-6,
                            record_events=False)
    r = osc(demo, fmi, "me", MeSettings(rtol=1e-6))
    for v in ("x", "v"):
        assert np.max(np.abs(r.column(f"o.{v}") - ref[v])) < 1e-12


@pytest.mark.parametrize("fmi", [2, 3])
def test_same_model_as_me_and_as_cs_agree_to_solver_tolerance(demo, fmi):
    cs = osc(demo, fmi)
    tight = osc(demo, fmi, "me", MeSettings(rtol=1e-10, atol=1e-12))
    rk4 = osc(demo, fmi, "me", MeSettings("rk4", max_step=1e-3))  # the CS FMU's own RK4 step
    exact = np.cos(2 * np.pi * cs.times)
    assert np.max(np.abs(cs.column("o.x") - exact)) < 1e-9
    assert np.max(np.abs(tight.column("o.x") - exact)) < 1e-7
    assert np.max(np.abs(tight.column("o.x") - cs.column("o.x"))) < 1e-7
    assert np.max(np.abs(rk4.column("o.x") - cs.column("o.x"))) < 1e-12


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_me_lag_driven_by_a_cs_oscillator_agrees_with_the_cs_lag(demo, algorithm):
    def chain(interface, settings=None):
        return simulate(System([InstanceSpec("o", demo("demo_oscillator", 2)),
                                InstanceSpec("l", demo("demo_lag", 3), {}, interface, settings)],
                               [parse_connection("o.x -> l.u")], 0.0, 2.0, 0.01, algorithm))
    cs = chain("cs")
    me = chain("me", MeSettings(rtol=1e-10, atol=1e-12))
    assert np.max(np.abs(me.column("l.y") - cs.column("l.y"))) < 1e-7
    assert me.executor["name"] == "python" and cs.executor["name"] == "c"


def test_interface_me_on_a_cs_only_fmu_is_refused(demo):
    with pytest.raises(CliError, match="has no Model Exchange interface"):
        simulate(System([InstanceSpec("g", demo("demo_gain"), {}, "me")], [], 0.0, 1.0, 0.1))


MODEL = '''
from cyclo_cosim.toolchain.model import Model

def define():
    m = Model("latch", solver_step=1e-3, model_exchange=True)
    x = m.state("x", start=0.0, unit="m")
    k = m.state("k", start=0, discrete=True)
    m.derivative("x", 1.0)
    m.update("k", k + 1)
    m.projection("x", x)
    m.output("y", x, "m")
    return m
'''


def test_model_exchange_refused_for_a_model_that_needs_do_step(tmp_path):
    models = tmp_path / "models_src"
    models.mkdir()
    (models / "__init__.py").write_text("")
    (models / "latch.py").write_text(textwrap.dedent(MODEL))
    with pytest.raises(ModelError, match="model 'latch': model_exchange=True, but Model "
                       "Exchange cannot express its discrete state 'k', projection of state "
                       "'x'"):
        B.build(["latch"], (2,), models_dir=models, fmu_dir=tmp_path / "fmus")
