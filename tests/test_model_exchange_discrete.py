"""Discrete inputs of a Model Exchange instance change in Event Mode, as FMI 2 3.2.3 / FMI 3 3.3
prescribe (enterEventMode, set, event iteration, enterContinuousTimeMode, solver restart).

``switched`` (tests/cfmus, hand-written C) integrates ``x' = on ? rate : -x`` and refuses a set
of ``on`` or ``rate`` in Continuous-Time Mode, so a master setting them there fails the run.
Its inputs come from co-simulation FMUs: ``thr.above`` (Boolean, the toolchain's comparator on
the demo oscillator, switching several times) and ``stair.counter`` (Integer, +1 each second). Checked against the closed form of each held
step and against fmpy's own ME simulation with the same inputs as an input table.
"""
import fmpy
import numpy as np
import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)
from cfmus.build import build
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.model_exchange import MeSettings, check_inputs
from cyclo_cosim.master.fmu_instance import FmuModel

H, STOP = 0.01, 3.0


@pytest.fixture(scope="module")
def cfmu(tmp_path_factory):
    out = tmp_path_factory.mktemp("cfmus")
    return lambda name, fmi=2: build(name, fmi, out)


def run(cfmu, demo, fmi, solver):  # noqa: F811
    settings = (MeSettings("cvode", rtol=1e-10, atol=1e-12) if solver == "cvode"
                else MeSettings("rk4", max_step=H / 10))
    system = System([InstanceSpec("osc", demo("demo_oscillator")),
                     InstanceSpec("thr", demo("demo_threshold"), {"level": 0.3}),
                     InstanceSpec("stair", cfmu("stair", 2)),
                     InstanceSpec("sw", cfmu("switched", fmi), {}, "me", settings)],
                    [parse_connection("osc.x -> thr.u"), parse_connection("thr.above -> sw.on"),
                     parse_connection("stair.counter -> sw.rate")],
                    0.0, STOP, H, record=["sw.on", "sw.rate", "sw.x"])
    r = simulate(system)
    assert r.status == "ok", r.message if hasattr(r, "message") else r.status
    return r


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("solver", ["cvode", "rk4"])
def test_discrete_inputs_switch_the_dynamics_as_the_closed_form_says(cfmu, demo, fmi,  # noqa: F811
                                                                    solver):
    r = run(cfmu, demo, fmi, solver)
    on, rate, x = r.column("sw.on"), r.column("sw.rate"), r.column("sw.x")
    # row k+1 holds the inputs step k used (docs/timing.md); both switch during the run
    assert set(on[1:]) == {0.0, 1.0} and set(rate[1:]) >= {1.0, 2.0, 3.0}
    expect = np.where(on[1:] != 0, x[:-1] + rate[1:] * H, x[:-1] * np.exp(-H))
    assert np.max(np.abs(x[1:] - expect)) < (1e-8 if solver == "cvode" else 1e-9)


@pytest.mark.parametrize("fmi", [2, 3])
def test_matches_fmpy_model_exchange_with_the_inputs_as_a_table(cfmu, demo, fmi):  # noqa: F811
    r = run(cfmu, demo, fmi, "cvode")
    t = r.times
    table = np.array([(t[k], bool(r.column("sw.on")[k + 1]), int(r.column("sw.rate")[k + 1]))
                      for k in range(len(t) - 1)],
                     dtype=[("time", float), ("on", bool), ("rate", np.int32)])
    ref = fmpy.simulate_fmu(str(cfmu("switched", fmi)), fmi_type="ModelExchange", stop_time=STOP,
                            output_interval=H, relative_tolerance=1e-10, input=table,
                            output=["x"])
    # fmpy records an input event twice (before and after, same time): x is continuous, so
    # take the last row at each of our times
    at = np.searchsorted(ref["time"], t + 1e-9, side="right") - 1
    assert np.allclose(ref["time"][at], t, rtol=0, atol=1e-9)
    assert np.max(np.abs(ref["x"][at] - r.column("sw.x"))) < 1e-7  # measured 3.2e-9


def test_discrete_inputs_are_accepted(cfmu):
    m = FmuModel(cfmu("switched", 2), "me")
    assert check_inputs("sw", m, ["on", "rate"], "w") == []
