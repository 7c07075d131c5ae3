"""Numerical promises of the FMUs built here, called through fmpy (no master in between):
doStep refuses a step it cannot take, a non-finite input is an error (never a finite output
with status OK), and arithmetic flushes subnormals to zero without changing the caller's FP
mode."""
import math
import sys

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from _master_fixtures import demo  # noqa: F401  (fixture)
from cyclo_cosim.master import InstanceSpec, System, simulate
from cyclo_cosim.master.fmu_instance import FmuModel


class Slave:
    """An instantiated, initialised slave of one FMU through fmpy's own classes."""

    def __init__(self, path, values=None):
        self.model = FmuModel(path)
        md = self.model.md
        self.fmi = self.model.fmi
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        cls = FMU2Slave if self.fmi == 2 else FMU3Slave
        self.s = cls(guid=md.guid if self.fmi == 2 else md.instantiationToken,
                     unzipDirectory=self.model.unzipdir,
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
        self.s.instantiate()
        if self.fmi == 2:
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
        else:
            self.s.enterInitializationMode(startTime=0.0)
        for k, v in (values or {}).items():
            self.set(k, v)
        self.s.exitInitializationMode()

    def set(self, name, value):
        (self.s.setReal if self.fmi == 2 else self.s.setFloat64)([self.vr[name]], [value])

    def get(self, name):
        return (self.s.getReal if self.fmi == 2 else self.s.getFloat64)([self.vr[name]])[0]

    def step(self, t, h):
        return self.s.doStep(t, h)

    def close(self):
        self.s.terminate()
        self.s.freeInstance()
        self.model.cleanup()


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", ["demo_lag", "demo_gain"])  # with / without states
@pytest.mark.parametrize("h", [math.inf, math.nan, 1e300])
def test_do_step_refuses_a_step_it_cannot_take(demo, fmi, model, h):  # noqa: F811
    """h = inf or NaN, or h so large that h / solver_step overflows the sub-step count:
    Error, not OK after one giant (or no) RK4 step."""
    if model == "demo_gain" and h == 1e300:
        pytest.skip("no states: any finite step is one exact update")
    s = Slave(demo(model, fmi))
    try:
        with pytest.raises(FMICallException):
            s.step(0.0, h)
    finally:
        s.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_nan_input_to_the_pid_is_an_error(built_fmus, fmi):
    """The PID saturates with fmin/fmax, which turn NaN into a limit: a NaN measurement
    gave a finite, plausible thrust command with status OK. Now the set is refused."""
    s = Slave(built_fmus("pid_aerial", fmi), {})
    try:
        s.set("active", 1.0)
        s.step(0.0, 0.01)
        with pytest.raises(FMICallException):
            s.set("z", math.nan)
            s.step(0.01, 0.01)
            outputs = [v.name for v in s.model.md.modelVariables if v.causality == "output"]
            assert not all(math.isfinite(s.get(n)) for n in outputs)  # never reached today
    finally:
        s.close()


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("value", [math.inf, -math.inf])
def test_infinite_input_is_an_error(demo, fmi, value):  # noqa: F811
    s = Slave(demo("demo_lag", fmi))
    try:
        with pytest.raises(FMICallException):
            s.set("u", value)
    finally:
        s.close()


def _subnormal(a):
    a = np.abs(np.asarray(a, dtype=float))
    return (a > 0) & (a < sys.float_info.min)


@pytest.mark.parametrize("fmi", [2, 3])
def test_decaying_state_flushes_to_zero_and_caller_mode_is_kept(demo, fmi):  # noqa: F811
    """x' = -x/tau from 1 with tau = 10 ms: after ~7.1 s x is below the smallest normal
    double. Subnormal arithmetic is ~100x slower on x86 (the long mission slowed 5x); the FMU
    flushes to zero inside its own calls and gives the caller its FP mode back. (Under FTZ the
    state stops near 1e-307, once its RK4 increment h*x/tau is itself flushed: a value that
    no physics can tell from zero.)"""
    system = System([InstanceSpec("lag", demo("demo_lag", fmi), {"tau": 0.01, "y0": 1.0})],
                    [], 0.0, 10.0, 0.01)
    r = simulate(system, kernel="c")
    assert r.status == "ok"
    y = r.column("lag.y")
    assert y[0] == 1.0 and abs(y[-1]) < 1e-300
    assert not _subnormal(y).any(), y[_subnormal(y)][:5]
    # the interpreter's own arithmetic still has gradual underflow (FTZ/DAZ were restored)
    tiny = sys.float_info.min
    assert tiny / 4 > 0.0 and 5e-324 * 1.0 == 5e-324
    assert _subnormal(np.array([tiny]) / 4).all()
