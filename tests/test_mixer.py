"""Aerial mixer: vehicle.mixer inverts the rotor geometry inside the limits and saturates sanely.

The symbolic round trip runs on random requests; the built mixer_aerial FMU (FMI 2 and 3) is
checked the same way, and against saturation cases, through fmpy.
"""
import math
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cyclo_cosim import paths

if str(paths.ROOT) not in sys.path:  # models_src is a folder of the repo, not an installed package
    sys.path.insert(0, str(paths.ROOT))
from models_src import vehicle as V  # noqa: E402
from models_src.parameters import params  # noqa: E402

P = params("vehicle")
WEIGHT = P["mass"] * P["g"]


def forward(omega, delta):
    thrust, tau = V.rotor_wrench(P["k_T"] * np.asarray(omega) ** 2, delta, P)
    return float(thrust), np.array(tau, dtype=float).ravel()


def requests(n, seed=1):
    """Random wrenches well inside the limits: 0.8-1.2 g thrust, modest torques."""
    rng = np.random.default_rng(seed)
    return [(WEIGHT * rng.uniform(0.8, 1.2), rng.uniform(-1, 1, 3) * [2e-3, 2e-3, 1.5e-3])
            for _ in range(n)]


def test_mixer_inverts_rotor_wrench_inside_limits():
    for thrust, tau in requests(200):
        omega, delta = V.mixer(thrust, tau, P)
        omega = np.array(omega, dtype=float).ravel()
        assert np.all(omega > 0) and np.all(omega < P["omega_max"])
        assert abs(float(delta)) < P["servo_max"]
        got_thrust, got_tau = forward(omega, float(delta))
        assert abs(got_thrust - thrust) < 1e-12
        np.testing.assert_allclose(got_tau, tau, rtol=0, atol=1e-15)


def test_hover_request_gives_equal_rotor_speeds_and_zero_servo():
    omega, delta = V.mixer(WEIGHT, [0, 0, 0], P)
    np.testing.assert_allclose(np.array(omega).ravel(), math.sqrt(WEIGHT / 4 / P["k_T"]),
                               rtol=1e-14)
    assert float(delta) == 0


def test_torque_signs_follow_the_conventions():
    def speeds(tau):
        return np.array(V.mixer(WEIGHT, tau, P)[0]).ravel(), float(V.mixer(WEIGHT, tau, P)[1])
    w, _ = speeds([1e-3, 0, 0])            # +roll (right side down): left rotors 1, 3 faster
    assert w[0] > w[1] and w[2] > w[3]
    w, _ = speeds([0, 1e-3, 0])            # +pitch (nose down): rear pair faster
    assert w[2] > w[0] and w[3] > w[1]
    _, d = speeds([0, 0, 1e-3])            # +yaw (left turn): servo negative
    assert d < 0


@pytest.fixture(scope="module", params=[2, 3])
def mixer_fmu(request, built_fmus, tmp_path_factory):
    fmi = request.param
    path = built_fmus("mixer_aerial", fmi)
    md = read_model_description(str(path))
    unzip = tmp_path_factory.mktemp(f"mixer{fmi}")
    extract(str(path), str(unzip))
    cls = FMU2Slave if fmi == 2 else FMU3Slave
    fmu = cls(guid=md.guid if fmi == 2 else md.instantiationToken, unzipDirectory=str(unzip),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="mixer")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    if fmi == 2:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    set_, get = (fmu.setReal, fmu.getReal) if fmi == 2 else (fmu.setFloat64, fmu.getFloat64)
    outs = ["omega1", "omega2", "omega3", "omega4", "servo", "saturated"]

    def mix(thrust, tau):
        set_([vr[n] for n in ("thrust", "tau_x", "tau_y", "tau_z")], [thrust, *map(float, tau)])
        fmu.doStep(0.0, 0.01)
        y = get([vr[n] for n in outs])
        return np.array(y[:4]), y[4], y[5]
    yield mix
    fmu.terminate()
    fmu.freeInstance()


def test_mixer_fmu_round_trip(mixer_fmu):
    for thrust, tau in requests(50, seed=7):
        omega, delta, sat = mixer_fmu(thrust, tau)
        got_thrust, got_tau = forward(omega, delta)
        assert sat == 0
        assert abs(got_thrust - thrust) < 1e-12
        np.testing.assert_allclose(got_tau, tau, rtol=0, atol=1e-15)


def test_mixer_fmu_saturation(mixer_fmu):
    # yaw beyond the servo: servo clips, thrust, roll and pitch are still delivered exactly
    tau = np.array([5e-4, -3e-4, -0.05])
    omega, delta, sat = mixer_fmu(WEIGHT, tau)
    assert delta == pytest.approx(P["servo_max"], abs=0) and sat == 1
    got_thrust, got_tau = forward(omega, delta)
    assert abs(got_thrust - WEIGHT) < 1e-12 and np.allclose(got_tau[:2], tau[:2], atol=1e-15)
    assert 0 < got_tau[2] * -1 < 0.05  # yaw torque in the right direction, but less
    # more thrust than the rotors have: all at max speed
    omega, delta, sat = mixer_fmu(3 * WEIGHT, [0, 0, 0])
    np.testing.assert_array_equal(omega, P["omega_max"])
    assert sat == 1
    # negative thrust cannot be made: rotors stop, never spin backwards or produce NaN
    omega, delta, sat = mixer_fmu(-1.0, [0, 0, 0])
    np.testing.assert_array_equal(omega, 0.0)
    assert sat == 1 and math.isfinite(delta)
    # roll torque larger than one side can give: the weak side stops at 0, stays finite
    omega, delta, sat = mixer_fmu(WEIGHT, [0.05, 0, 0])
    assert omega[1] == 0 and omega[3] == 0 and sat == 1 and np.all(np.isfinite(omega))
