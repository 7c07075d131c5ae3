"""Controller FMUs on the real plant FMUs (through the project's master): step responses,
saturation limits, anti-windup, path following.

Bounds (docs/controllers.md): aerial hover at 5 m, communication step 20 ms,
- 2 m x step: overshoot <= 5 %, 2 % settling <= 6 s;   2 m z step: <= 8 %, <= 9 s;
- 0.5 rad yaw step: overshoot <= 5 %, settling <= 3 s;
- 50 m steps: measured |roll|, |pitch| <= pi/6, thrust/mass within [-5, 15] m/s2, the vertical
  limit actually reached and overshoot <= 2 % (anti-windup);
- the combined (20, -20, +10) m + 1 rad yaw step: measured |roll|, |pitch| <= pi/6, the rotors
  never all at omega_max (attitude authority kept), the target reached.
"""
import math

import numpy as np
import pytest

from cyclo_cosim import paths
from cyclo_cosim.results import metrics
from cyclo_cosim.toolchain.build import build
from cyclo_cosim.master import ExternalInputs, InstanceSpec, System, parse_connection, simulate

H = 0.02
MASS = 0.07
STATE = ["x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "qw", "qx", "qy", "qz",
         "wx", "wy", "wz"]
ACT = ["omega1", "omega2", "omega3", "omega4", "servo"]


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build(["aerial", "mixer_aerial", "pid_aerial", "terrestrial", "pid_terrestrial", "aquatic",
           "pid_aquatic"], (2,))


def run(instances, conns, ext, T):
    t = np.arange(0, T + H / 2, H)
    cols = {k: np.array([f(tt) for tt in t], dtype=float) for k, f in ext.items()}
    system = System([InstanceSpec(n, paths.fmu_path(f), p) for n, f, p in instances],
                    [parse_connection(c) for c in conns], stop=T, step=H,
                    external=ExternalInputs(t, cols))
    r = simulate(system)
    assert r.status == "ok", r.failure
    return r


def aerial_loop(ref, T=20.0):
    conns = ([f"plant.{n} -> pid.{n}" for n in STATE]
             + [f"pid.{s} -> mixer.{s}" for s in ("thrust", "tau_x", "tau_y", "tau_z")]
             + [f"mixer.{s} -> plant.{s}" for s in ACT])
    ext = {f"pid.{k}": (lambda t, i=i: ref(t)[i])
           for i, k in enumerate(("x_ref", "y_ref", "z_ref", "yaw_ref"))}
    ext["pid.active"] = lambda t: 1.0
    return run([("plant", "aerial", {"z_init": 5.0}), ("pid", "pid_aerial", {}),
                ("mixer", "mixer_aerial", {})], conns, ext, T)


def step_of(r, signal, y0, y1, t0=5.0):
    t = r.times
    m = t >= t0
    return metrics.step_response(t[m], r.column(signal)[m], y0, y1)


@pytest.mark.parametrize("axis,ref,y0,y1,os_max,ts_max", [
    ("x", lambda t: (2.0 if t >= 5 else 0.0, 0.0, 5.0, 0.0), 0.0, 2.0, 5.0, 6.0),
    ("z", lambda t: (0.0, 0.0, 7.0 if t >= 5 else 5.0, 0.0), 5.0, 7.0, 8.0, 9.0),
    ("yaw", lambda t: (0.0, 0.0, 5.0, 0.5 if t >= 5 else 0.0), 0.0, 0.5, 5.0, 3.0),
])
def test_aerial_step_response(axis, ref, y0, y1, os_max, ts_max):
    r = aerial_loop(ref)
    s = step_of(r, f"plant.{axis}", y0, y1)
    assert s["overshoot_pct"] <= os_max
    assert s["settling_time"] <= ts_max        # NaN (never settles) fails too
    assert s["rise_time"] > 0.3                 # a response, not a jump


def test_aerial_large_steps_respect_tilt_and_thrust_limits():
    r = aerial_loop(lambda t: (50.0 if t >= 5 else 0.0, 0.0, 5.0, 0.0), T=30.0)
    tilt = max(np.abs(r.column("plant.roll")).max(), np.abs(r.column("plant.pitch")).max())
    assert 0.3 < tilt <= math.pi / 6             # it tilts hard, but inside the bound
    acc = r.column("pid.thrust") / MASS
    assert acc.min() >= -5.0 and acc.max() <= 15.0
    assert step_of(r, "plant.x", 0.0, 50.0)["overshoot_pct"] <= 2.0

    r = aerial_loop(lambda t: (0.0, 0.0, 55.0 if t >= 5 else 5.0, 0.0), T=30.0)
    acc = r.column("pid.thrust") / MASS
    tilt_max = math.pi / 6 - 0.03
    assert acc.max() == pytest.approx(15.0 * math.cos(tilt_max), rel=1e-6)  # limit reached
    assert acc.max() <= 15.0
    assert step_of(r, "plant.z", 5.0, 55.0)["overshoot_pct"] <= 2.0  # no wound-up integrator


def test_aerial_climbing_tilting_yawing_step_keeps_tilt_and_attitude_authority():
    """The study's large combined step (20, -20, +10) m with 1 rad of yaw (study.STEPS): the
    climb and the tilt together used to ask for more collective than the rotors have, the
    mixer pinned all four at omega_max, the torques were lost and the tilt reached 43 deg."""
    r = aerial_loop(lambda t: (20.0, -20.0, 15.0, 1.0) if t >= 5 else (0.0, 0.0, 5.0, 0.0))
    roll, pitch = np.abs(r.column("plant.roll")), np.abs(r.column("plant.pitch"))
    assert 0.3 < max(roll.max(), pitch.max()) <= math.pi / 6
    rotors = np.array([r.column(f"mixer.omega{i}") for i in range(1, 5)])
    assert not np.any(rotors.min(axis=0) >= 510.0 - 1e-6)  # never all four at omega_max
    acc = r.column("pid.thrust") / MASS
    assert acc.min() >= -5.0 and acc.max() <= 15.0
    p = np.c_[r.column("plant.x"), r.column("plant.y"), r.column("plant.z")]
    assert np.linalg.norm(p[-1] - [20.0, -20.0, 15.0]) < 0.2       # and it still gets there
    assert r.column("plant.yaw")[-1] == pytest.approx(1.0, abs=0.01)


def test_pid_limits_are_the_nmpcs():
    """Same limits for both aerial controllers (paper eq. 9 read as thrust/mass, eq. 10 with one
    back-off): the PID FMU's defaults, read from its modelDescription.xml by fmpy, equal the
    NMPC formulation's Config."""
    from fmpy import read_model_description

    from models_src.nmpc_formulation import Config
    md = read_model_description(str(paths.fmu_path("pid_aerial")))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    c = Config()
    assert c.tilt_max == math.pi / 6
    assert start["tilt_max"] == pytest.approx(c.tilt_max - c.tilt_margin, abs=1e-12)
    assert (start["acc_min"], start["acc_max"]) == (c.acc_min, c.acc_max)


def pid_alone(name, ext, T=1.0, params=None):
    return run([("c", name, params or {})], [], {f"c.{k}": v for k, v in ext.items()}, T)


@pytest.mark.parametrize("z_ref,x_ref", [(1000.0, 0.0), (-1000.0, 0.0), (5.0, 1000.0)])
def test_aerial_outputs_saturate_within_limits(z_ref, x_ref):
    r = pid_alone("pid_aerial", {"qw": lambda t: 1.0, "z": lambda t: 5.0,
                                 "z_ref": lambda t: z_ref, "x_ref": lambda t: x_ref,
                                 "active": lambda t: 1.0})
    acc = r.column("c.thrust")[1:] / MASS
    assert np.all(acc >= -5.0) and np.all(acc <= 15.0)
    assert np.all(np.isfinite(r.column("c.tau_y")))


def test_inactive_controllers_output_zero():
    for name, outs in (("pid_aerial", ("thrust", "tau_x", "tau_y", "tau_z")),
                       ("pid_terrestrial", ACT), ("pid_aquatic", ACT)):
        # pid_aquatic presets the servo (thrust turned to x) whenever servo_mode = 2, engaged
        # or not: with servo_mode 0 (not in aquatic mode) every output is 0
        params = {"servo_mode": 0} if name == "pid_aquatic" else None
        r = pid_alone(name, {"x_ref": lambda t: 10.0, "active": lambda t: 0.0}, params=params)
        for o in outs:
            assert np.all(r.column(f"c.{o}") == 0.0), (name, o)
    preset = pid_alone("pid_aquatic", {"x_ref": lambda t: 10.0, "active": lambda t: 0.0})
    assert np.all(preset.column("c.servo")[1:] == pytest.approx(np.pi / 2))
    assert all(np.all(preset.column(f"c.omega{i}") == 0.0) for i in range(1, 5))


def test_surface_controllers_saturate():
    far = {"x_ref": lambda t: 1e4, "y_ref": lambda t: -1e4, "speed_ref": lambda t: 50.0,
           "active": lambda t: 1.0}
    r = pid_alone("pid_terrestrial", far, params={"v_max": 20.0})  # wheels, not v_max, limit
    for i in range(1, 5):
        assert np.abs(r.column(f"c.omega{i}")).max() <= 510.0
    assert np.abs(r.column("c.omega1")).max() == pytest.approx(510.0)
    r = pid_alone("pid_aquatic", far)
    assert np.abs(r.column("c.omega3")).max() == pytest.approx(150.0)
    assert np.abs(r.column("c.servo")).max() <= np.pi / 2 + 1e-12   # servo_max_water
    assert np.all(r.column("c.omega1") == 0.0)


@pytest.mark.parametrize("plant,ctrl,heading,speed,T,tol", [
    ("terrestrial", "pid_terrestrial", 0.0, 2.0, 20.0, 0.05),
    ("aquatic", "pid_aquatic", math.pi / 4, 0.8, 40.0, 0.2),
])
def test_path_following_converges_from_an_offset(plant, ctrl, heading, speed, T, tol):
    """Start 1 m beside a line, reference moving along it: the error shrinks below tol."""
    c, s = math.cos(heading), math.sin(heading)
    conns = ([f"plant.{n} -> ctrl.{n}" for n in ("x", "y", "yaw", "vx", "vy")]
             + [f"ctrl.{a} -> plant.{a}" for a in ACT])
    ext = {"ctrl.x_ref": lambda t: speed * t * c, "ctrl.y_ref": lambda t: speed * t * s,
           "ctrl.yaw_ref": lambda t: heading, "ctrl.speed_ref": lambda t: speed,
           "ctrl.active": lambda t: 1.0}
    r = run([("plant", plant, {"y_init": 1.0}), ("ctrl", ctrl, {})], conns, ext, T)
    t = r.times
    ex = r.column("plant.x") - speed * t * c
    ey = r.column("plant.y") - speed * t * s
    err = np.hypot(ex, ey)
    assert err[0] == pytest.approx(1.0)
    assert err[t >= T - 5].max() <= tol
