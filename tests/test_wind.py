"""Wind: the aerial plant's wind inputs (drag on the air-relative velocity) and the wind_gust FMU.

The reference drag is written again in numpy from docs/plants.md ("Wind"), not imported from
models_src.vehicle. Hovering level with the rotors at the hover speed, the thrust cancels
gravity and nothing produces a torque, so the vehicle stays level with constant yaw and its
translation is m v' = R diag(kd) R^T (w - v) + c_body |w - v|_eps (w - v).
"""
import math
import tomllib

import casadi as ca
import numpy as np
import pytest
from fmpy import read_model_description
from scipy.integrate import solve_ivp

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build
from cyclo_cosim.scenario import run_scenario
from cyclo_cosim.sweep.driver import Sweep, parse_metrics, parse_params, run_sweep
from models_src import vehicle as V
from models_src.parameters import operating_point, params
from test_plants import Plant, run

PA = params("aerial")
W_HOVER = operating_point()["omega_hover"]
GUST_SCENARIO = paths.ROOT / "scenarios" / "aerial_gust.toml"
GUST_SWEEP = paths.ROOT / "scenarios" / "sweeps" / "wind_gust.toml"
NEEDED = ["aerial", "wind_gust", "pid_aerial", "mixer_aerial"]


@pytest.fixture(scope="module")
def fmus():
    build(NEEDED, (2, 3))
    return lambda name, fmi=2: paths.fmu_path(name, fmi)


@pytest.fixture
def fmu(fmus, tmp_path_factory):
    made = []

    def make(name, fmi=2, **start):
        p = Plant(fmus(name, fmi), fmi, tmp_path_factory.getbasetemp(), start)
        made.append(p)
        return p
    yield make
    for p in made:
        p.close()


# -- the symbolic rigid body ------------------------------------------------------------------

def test_rigid_body_rhs_wind_none_equals_zero_wind_and_moving_with_the_air_has_no_drag():
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.normal(size=4)
        x = np.r_[rng.normal(size=3), 3 * rng.normal(size=3), q / np.linalg.norm(q),
                  rng.normal(size=3)]
        args = (x, 0.8, [1e-3, -2e-3, 5e-4], PA)
        a = np.array(ca.DM(V.rigid_body_rhs(*args))).ravel()
        b = np.array(ca.DM(V.rigid_body_rhs(*args, wind=[0.0, 0.0, 0.0]))).ravel()
        assert np.array_equal(a, b)                                  # bit for bit
        # drifting with the air (v = wind): no drag at all, only thrust and gravity
        c = np.array(ca.DM(V.rigid_body_rhs(*args, wind=list(x[3:6])))).ravel()
        free = dict(PA, kd_x=0, kd_y=0, kd_z=0, c_body=0)
        np.testing.assert_array_equal(c, np.array(ca.DM(V.rigid_body_rhs(*args[:3], free))).ravel())
        assert np.abs(a[3:6] - c[3:6]).max() > 1e-2                   # drag did matter


# -- aerial plant under constant wind -----------------------------------------------------------

WIND = np.array([3.0, -1.5, 0.5])
YAW = 0.7          # rotor drag in the body frame (kd_x = kd_y here, kd_z differs)


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def drag_acc(v, wind=WIND, yaw=YAW, P=PA):
    """World acceleration from rotor drag (body frame) + body drag on the air velocity."""
    R = _rot_z(yaw)
    va = np.asarray(v) - wind
    rotor = -R @ (np.array([P["kd_x"], P["kd_y"], P["kd_z"]]) * (R.T @ va))
    body = -P["c_body"] * math.sqrt(va @ va + 1e-4) * va      # |.| smoothed by 1e-2 m/s
    return (rotor + body) / P["mass"]


def hover_in_wind(t):
    return dict({f"omega{i}": W_HOVER for i in range(1, 5)},
                wind_x=WIND[0], wind_y=WIND[1], wind_z=WIND[2])


@pytest.mark.parametrize("fmi", (2, 3))
def test_constant_wind_accelerates_hover_by_the_drag_law(fmu, fmi):
    start = dict(x_init=0.5, y_init=-1.0, z_init=5.0, yaw_init=YAW, omega_init=W_HOVER)
    # initial acceleration (v = 0): from a 1 ms step, against the drag law
    p = fmu("aerial", fmi, **start)
    a0 = drag_acc(np.zeros(3))
    got = p.step(1e-3, **hover_in_wind(0))
    a_fmu = np.array([got["vx"], got["vy"], got["vz"]]) / 1e-3
    print(f"a0 numpy {a0}, FMU {a_fmu}")
    assert a0 @ WIND > 0 and np.linalg.norm(a0) > 0.8         # toward the wind, ~1 m/s2
    np.testing.assert_allclose(a_fmu, a0, rtol=2e-3)           # mean over 1 ms vs the rate at 0
    # the trajectory over 6 s, against solve_ivp of the same drag
    p = fmu("aerial", fmi, **start)
    out = run(p, hover_in_wind, 6.0, 0.02)
    sol = solve_ivp(lambda t, s: np.r_[s[3:], drag_acc(s[3:])], (0, 6.0),
                    [0.5, -1.0, 5.0, 0, 0, 0], t_eval=np.arange(301) * 0.02, method="DOP853",
                    rtol=1e-11, atol=1e-12)
    for i, n in enumerate(("x", "y", "z", "vx", "vy", "vz")):
        np.testing.assert_allclose(out[n], sol.y[i], rtol=1e-6, atol=1e-6, err_msg=n)
    for n in ("roll", "pitch", "wx", "wy", "wz"):
        assert np.abs(out[n]).max() < 1e-12, n                # stays level: drag has no moment
    assert np.abs(out["yaw"] - YAW).max() < 1e-12
    slip = np.linalg.norm(np.c_[out["vx"], out["vy"], out["vz"]] - WIND, axis=1)
    assert np.all(np.diff(slip) < 0)                           # carried along by the air:
    assert slip[-1] < 0.12 * slip[0]                           # measured 0.102 after 6 s


def test_zero_wind_inputs_leave_the_plant_unchanged(fmu):
    prof = lambda t: {f"omega{i}": W_HOVER * (1.01 + 0.01 * math.sin(3 * t + i))  # noqa: E731
                      for i in range(1, 5)}
    a = run(fmu("aerial", z_init=3.0, omega_init=W_HOVER), prof, 1.0, 0.01)
    b = run(fmu("aerial", z_init=3.0, omega_init=W_HOVER),
            lambda t: dict(prof(t), wind_x=0.0, wind_y=0.0, wind_z=0.0), 1.0, 0.01)
    for n in a:
        np.testing.assert_array_equal(a[n], b[n], err_msg=n)
    assert np.ptp(a["x"]) > 1e-3


# -- wind_gust FMU ------------------------------------------------------------------------------

GUST = dict(mean_x=0.5, mean_y=-0.3, mean_z=0.1, amplitude=3.0, azimuth=0.6, elevation=0.2,
            t_start=1.0, duration=1.5)


def gust_closed_form(t, g=GUST):
    tau = (t - g["t_start"]) / g["duration"]
    s = np.where((tau >= 0) & (tau <= 1), 0.5 * (1 - np.cos(2 * np.pi * tau)), 0.0)
    d = np.array([math.cos(g["elevation"]) * math.cos(g["azimuth"]),
                  math.cos(g["elevation"]) * math.sin(g["azimuth"]), math.sin(g["elevation"])])
    mean = np.array([g["mean_x"], g["mean_y"], g["mean_z"]])
    return mean[:, None] + g["amplitude"] * s[None, :] * d[:, None], g["amplitude"] * s


@pytest.mark.parametrize("fmi", (2, 3))
def test_gust_fmu_is_the_one_minus_cosine_profile(fmu, fmus, fmi):
    md = read_model_description(str(fmus("wind_gust", fmi)))
    assert not [v for v in md.modelVariables if v.causality == "input"]
    assert all(not o.dependencies for o in md.outputs)         # no feedthrough
    out = run(fmu("wind_gust", fmi, **GUST), lambda t: {}, 4.0, 0.01)
    t = np.arange(401) * 0.01
    wind, gust = gust_closed_form(t)
    np.testing.assert_allclose(out["clock"], t, rtol=0, atol=1e-12)
    for i, n in enumerate(("wind_x", "wind_y", "wind_z")):
        np.testing.assert_allclose(out[n], wind[i], rtol=0, atol=1e-9, err_msg=n)
    np.testing.assert_allclose(out["gust"], gust, rtol=0, atol=1e-9)
    k_peak = round((GUST["t_start"] + GUST["duration"] / 2) / 0.01)
    assert abs(out["gust"][k_peak] - GUST["amplitude"]) < 1e-9 and out["gust"].argmax() == k_peak
    assert np.all(out["gust"][t < 1.0] == 0) and np.all(out["gust"][t > 2.5 + 1e-9] == 0)
    speed = np.linalg.norm(np.c_[out["wind_x"], out["wind_y"], out["wind_z"]]
                           - [0.5, -0.3, 0.1], axis=1)
    np.testing.assert_allclose(speed, gust, atol=1e-9)         # unit direction vector


# -- closed loop: PID hover through a gust ------------------------------------------------------

def test_pid_rejects_a_2ms_gust(fmus):
    res = run_scenario(str(GUST_SCENARIO))
    assert res.status == "ok"
    t = res.times
    x, y, z = (res.column(f"aerial.{a}") for a in "xyz")
    wind = res.column("gust.wind_x")
    assert wind.max() == pytest.approx(2.0, abs=1e-9) and abs(t[wind.argmax()] - 3.0) < 0.011
    dev = np.sqrt(x ** 2 + y ** 2 + (z - 2.0) ** 2)
    assert np.all(x[t <= 2.0] == 0)                            # calm before the gust
    # measured: downwind peak x = 0.284 m at t = 3.9 s, |z - 2| <= 0.019 m during the gust,
    # |pitch| <= 0.078 rad; after the gust the PID's integrator overshoots upwind to -0.041 m
    # (t ~ 10 s) and decays slowly (-0.010 m at 25 s).
    assert 0.25 < x.max() < 0.32 and 3.5 < t[x.argmax()] < 4.3
    assert dev.max() < 0.32 and np.abs(y).max() < 1e-6
    assert np.abs(z[t >= 2.0] - 2.0).max() < 0.03
    assert np.abs(res.column("aerial.pitch")).max() < 0.1
    assert res.column("mixer.saturated").max() == 0
    after = t >= 6.0                                           # 2 s after the gust ended
    print(f"peak {x.max():.4f} m at {t[x.argmax()]:.2f} s; after 6 s max dev "
          f"{dev[after].max():.4f} m")
    assert dev[after].max() < 0.05


def test_gust_amplitude_sweep_grows_monotonically(fmus, tmp_path):
    with open(GUST_SWEEP, "rb") as f:
        sw = tomllib.load(f)["sweep"]
    sweep = Sweep(GUST_SWEEP.parent / sw["scenario"], parse_params(["gust.amplitude=1,2,4"]),
                  metrics=parse_metrics(sw["metric"]), metric_signals=sw["metric_signals"],
                  timeout=120)
    df = run_sweep(sweep, tmp_path / "sw", workers=1, progress=False)
    assert (df["status"] == "ok").all() and list(df["gust.amplitude"]) == [1, 2, 4]
    peak = df["aerial.x.max"].to_numpy()
    rmse = df["rmse(aerial.x,ctrl.x_ref)"].to_numpy()
    print(dict(zip(df["gust.amplitude"], peak)))
    assert np.all(np.diff(peak) > 0) and np.all(np.diff(rmse) > 0)
    # measured 0.1244, 0.2839, 0.6917 m: faster than linear (quadratic body drag)
    np.testing.assert_allclose(peak, [0.1244, 0.2839, 0.6917], rtol=0.02)
    assert peak[2] / peak[1] > 2.0
