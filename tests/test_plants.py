"""Plant FMUs (aerial, terrestrial, aquatic) against physics and against independent numpy.

Every test drives the BUILT FMUs through fmpy. The reference dynamics below are written again
in numpy from the equations in docs/plants.md (rotor geometry by cross products, rotation via
scipy's Rotation, quaternion product by hand), not imported from models_src.vehicle, and
integrated with scipy's solve_ivp (DOP853 at rtol 1e-10) piecewise over each communication
step with the inputs held, as the FMU's zero-order hold does.
"""
import functools
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from cyclo_cosim import paths

if str(paths.ROOT) not in sys.path:  # models_src is a folder of the repo, not an installed package
    sys.path.insert(0, str(paths.ROOT))
from models_src.parameters import operating_point, params  # noqa: E402

PA, PT, PW = params("aerial"), params("terrestrial"), params("aquatic")
W_HOVER = operating_point()["omega_hover"]
FMIS = (2, 3)
# Tolerances of the solve_ivp comparison: rtol 1e-6 (issue 2). atol 1e-6 in SI units (1 um,
# 1 urad, 1 um/s; 1e-6 rad/s for rotor speeds of ~400 rad/s is covered by rtol): the FMU's RK4 at
# 1 ms sub-steps has a truncation error of ~1e-8 for the fastest time constant here (20 ms), so
# atol only matters where a signal crosses zero.
RTOL, ATOL = 1e-6, 1e-6


# -- driving FMUs through fmpy ----------------------------------------------------------------

class Plant:
    """One FMU instance, fmi 2 or 3: set parameters, step with inputs, read outputs."""

    def __init__(self, path: Path, fmi: int, tmp: Path, start=None):
        md = read_model_description(str(path))
        unzip = tmp / f"{path.stem}_fmi{fmi}"
        if not unzip.exists():
            extract(str(path), str(unzip))
        cls = FMU2Slave if fmi == 2 else FMU3Slave
        token = md.guid if fmi == 2 else md.instantiationToken
        self.fmu = cls(guid=token, unzipDirectory=str(unzip),
                       modelIdentifier=md.coSimulation.modelIdentifier, instanceName=path.stem)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        self.fmi, self.t = fmi, 0.0
        self._set = self.fmu.setReal if fmi == 2 else self.fmu.setFloat64
        self._get = self.fmu.getReal if fmi == 2 else self.fmu.getFloat64
        self.fmu.instantiate()
        if fmi == 2:
            self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**(start or {}))
        self.fmu.exitInitializationMode()

    def set(self, **values):
        if values:
            self._set([self.vr[k] for k in values], [float(v) for v in values.values()])

    def get(self, *names):
        names = names or self.outputs
        return dict(zip(names, self._get([self.vr[n] for n in names])))

    def step(self, h, **inputs):
        self.set(**inputs)
        self.fmu.doStep(self.t, h)
        self.t += h
        return self.get()

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def plant(built_fmus, tmp_path_factory):
    made = []
    tmp = tmp_path_factory.getbasetemp()

    def make(name, fmi=2, **start):
        p = Plant(built_fmus(name, fmi), fmi, tmp, start)
        made.append(p)
        return p
    yield make
    for p in made:
        p.close()


def run(p, profile, T, h):
    """Step plant ``p`` for T seconds; inputs ``profile(t)`` held over each step."""
    rows = [p.get()]
    for k in range(round(T / h)):
        rows.append(p.step(h, **profile(k * h)))
    return {n: np.array([r[n] for r in rows]) for n in rows[0]}


@functools.cache
def _reference(rhs, s0, profile, T, h):
    s, out = np.asarray(s0, float), [np.asarray(s0, float)]
    for k in range(round(T / h)):
        u = profile(k * h)
        sol = solve_ivp(lambda t, y: rhs(y, u), (k * h, (k + 1) * h), s, method="DOP853",
                        rtol=1e-10, atol=1e-12)
        s = sol.y[:, -1]
        out.append(s)
    return np.array(out)


def reference(rhs, s0, profile, T, h):
    """solve_ivp of rhs(s, u) over [0, T], restarted at every communication step (ZOH inputs);
    computed once per session and shared by the FMI 2 and FMI 3 tests."""
    return _reference(rhs, tuple(np.asarray(s0, float)), profile, T, h)


# -- independent numpy physics ------------------------------------------------------------------

def lag(cmd, act, lim, tau):
    return (np.clip(cmd, -lim, lim) - act) / tau


def servo(cmd, act, P):
    rate = (np.clip(cmd, -P["servo_max"], P["servo_max"]) - act) / P["tau_servo"]
    return np.clip(rate, -P["servo_rate_max"], P["servo_rate_max"])


def aerial_rhs(s, u, P=PA):
    """In-air aerial plant: s = p(3) v(3) q(4, wxyz) w(3) Omega(4) delta."""
    v, q, w, Om, d = s[3:6], s[6:10], s[10:13], s[13:17], s[17]
    lx, ly = P["l_x"], P["l_y"]
    T = P["k_T"] * Om * np.abs(Om)
    pos = [np.array([lx, ly, 0]), np.array([lx, -ly, 0]), np.array([-lx, ly, 0]),
           np.array([-lx, -ly, 0])]
    tilt = Rotation.from_rotvec([0, d, 0]).apply([0, 0, 1])       # +d about body y
    dirs = [np.array([0, 0, 1.0])] * 2 + [tilt, tilt * [-1, 1, 1]]  # RR tilted by -d
    F = [Ti * e for Ti, e in zip(T, dirs)]
    f_b = np.sum(F, axis=0)
    tau = np.sum([np.cross(r, f) for r, f in zip(pos, F)], axis=0) - P["c_rot"] * w
    R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    v_b = R.T @ v
    f_b = f_b - np.array([P["kd_x"], P["kd_y"], P["kd_z"]]) * v_b
    speed = math.sqrt(v @ v + 1e-4)  # |v| smoothed by 1e-2 m/s (vehicle.V_EPS)
    acc = (R @ f_b - P["c_body"] * speed * v) / P["mass"] - [0, 0, P["g"]]
    qw, qv = q[0], q[1:]
    qdot = 0.5 * np.concatenate([[-qv @ w], qw * w + np.cross(qv, w)])
    qdot += P["quat_stab"] * (1 - q @ q) * q
    J = np.array([P["Ixx"], P["Iyy"], P["Izz"]])
    wdot = (tau - np.cross(w, J * w)) / J
    Omdot = lag(np.array([u.get(f"omega{i}", 0.0) for i in range(1, 5)]), Om,
                P["omega_max"], P["tau_motor"])
    return np.concatenate([v, acc, qdot, wdot, Omdot, [servo(u.get("servo", 0.0), d, P)]])


def terrestrial_rhs(s, u, P=PT):
    """s = x, y, theta, v, Omega(4)."""
    th, v, Om = s[2], s[3], s[4:8]
    uL = P["wheel_radius"] * (Om[0] + Om[2]) / 2
    uR = P["wheel_radius"] * (Om[1] + Om[3]) / 2
    vdot = ((uL + uR) / 2 - v) / P["tau_traction"] - (P["terrain_crr1"] * P["g"]
                                                      * math.tanh(v / P["v_eps"]))
    Omdot = lag(np.array([u.get(f"omega{i}", 0.0) for i in range(1, 5)]), Om,
                P["omega_max"], P["tau_motor"])
    return np.concatenate([[v * math.cos(th), v * math.sin(th), (uR - uL) / (P["chi"] * P["W"]),
                            vdot], Omdot])


def water_wrench(O3, O4, d, P=PW):
    """Surge force and yaw torque of the rear rotors' thrust, tilted by the servo from body z
    towards x (rear-left +d, rear-right -d about body y), by cross products."""
    T = P["k_w"] * np.array([O3 * abs(O3), O4 * abs(O4)])
    tilt = Rotation.from_rotvec([0, d, 0]).apply([0, 0, 1])
    F = [T[0] * tilt, T[1] * tilt * [-1, 1, 1]]
    r = [np.array([-P["l_x"], P["l_y"], 0]), np.array([-P["l_x"], -P["l_y"], 0])]
    return F[0][0] + F[1][0], sum(np.cross(ri, fi) for ri, fi in zip(r, F))[2]


def aquatic_rhs(s, u, P=PW):
    """s = x, y, theta, v, r, delta, Omega3, Omega4."""
    th, v, r, d, O3, O4 = s[2:8]
    fx, tz = water_wrench(O3, O4, d, P)
    vdot = (fx - P["d1"] * v - P["d2"] * v * abs(v)) / (P["mass"] + P["added_mass_x"])
    lim, tm = P["omega_max_water"], P["tau_motor"]
    return np.array([v * math.cos(th), v * math.sin(th), r, vdot,
                     tz / (P["Izz"] + P["added_inertia_z"]) - r / P["tau_yaw"],
                     servo(u.get("servo", 0.0), d, dict(P, servo_max=P["servo_max_water"])),
                     lag(u.get("omega3", 0.0), O3, lim, tm),
                     lag(u.get("omega4", 0.0), O4, lim, tm)])


# -- input profiles (smooth, no saturation or contact events) ----------------------------------

def aerial_profile(t):
    w = W_HOVER
    return {"omega1": w * (1.02 + 0.003 * math.sin(3 * t)),
            "omega2": w * (1.02 - 0.003 * math.sin(3 * t) + 0.002 * math.sin(2 * t)),
            "omega3": w * (1.02 + 0.002 * math.cos(2.5 * t)),
            "omega4": w * (1.02 - 0.001 * math.sin(4 * t)),
            "servo": 0.1 * math.sin(1.5 * t)}


def terrestrial_profile(t):
    return {"omega1": 60 + 20 * math.sin(t), "omega3": 60 + 20 * math.sin(t),
            "omega2": 70 + 10 * math.cos(0.7 * t), "omega4": 65 + 10 * math.cos(0.7 * t)}


def aquatic_profile(t):
    return {"omega3": 120 + 20 * math.sin(0.5 * t), "omega4": -122 - 10 * math.cos(t),
            "omega1": 300.0, "servo": 0.8 * (1 - math.cos(0.4 * t))}  # below the slew limit


def wrap(a):
    return np.angle(np.exp(1j * a))


def _compare(out, ref, cols):
    """assert_allclose per signal; prints the worst deviation (pytest -s shows it)."""
    for name, col in cols.items():
        np.testing.assert_allclose(out[name], col, rtol=RTOL, atol=ATOL, err_msg=name)
    dev = {n: float(np.max(np.abs(out[n] - c))) for n, c in cols.items()}
    worst = max(dev, key=dev.get)
    print(f"max |FMU - solve_ivp|: {dev[worst]:.2e} ({worst})")


@pytest.mark.parametrize("fmi", FMIS)
def test_aerial_matches_solve_ivp(plant, fmi):
    start = dict(x_init=1.0, y_init=-2.0, z_init=10.0, yaw_init=0.4, omega_init=W_HOVER)
    out = run(plant("aerial", fmi, **start), aerial_profile, 5.0, 0.01)
    q0 = Rotation.from_euler("z", 0.4).as_quat()
    s0 = np.r_[1.0, -2.0, 10.0, 0, 0, 0, q0[3], q0[:3], 0, 0, 0, [W_HOVER] * 4, 0]
    ref = reference(aerial_rhs, s0, aerial_profile, 5.0, 0.01)
    names = ["x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz",
             "omega_act1", "omega_act2", "omega_act3", "omega_act4", "servo_act"]
    assert out["on_ground"].max() == 0 and np.ptp(out["z"]) > 1  # in the air, and moving
    assert np.abs(out["roll"]).max() > 0.01 and np.abs(out["wz"]).max() > 0.01
    _compare(out, ref, {n: ref[:, i] for i, n in enumerate(names)})
    eul = Rotation.from_quat(ref[:, [7, 8, 9, 6]]).as_euler("ZYX")
    _compare(out, ref, {"yaw": eul[:, 0], "pitch": eul[:, 1], "roll": eul[:, 2]})


@pytest.mark.parametrize("fmi", FMIS)
def test_terrestrial_matches_solve_ivp(plant, fmi):
    out = run(plant("terrestrial", fmi, yaw_init=0.3), terrestrial_profile, 6.0, 0.01)
    ref = reference(terrestrial_rhs, [0, 0, 0.3, 0, 0, 0, 0, 0], terrestrial_profile, 6.0, 0.01)
    assert np.ptp(out["x"]) > 1 and np.ptp(out["yaw"]) > 0.3
    _compare(out, ref, {"x": ref[:, 0], "y": ref[:, 1], "yaw": wrap(ref[:, 2]), "v": ref[:, 3],
                        "vx": ref[:, 3] * np.cos(ref[:, 2]), "vy": ref[:, 3] * np.sin(ref[:, 2]),
                        "omega_act2": ref[:, 5]})


@pytest.mark.parametrize("fmi", FMIS)
def test_aquatic_matches_solve_ivp(plant, fmi):
    out = run(plant("aquatic", fmi), aquatic_profile, 8.0, 0.02)
    ref = reference(aquatic_rhs, np.zeros(8), aquatic_profile, 8.0, 0.02)
    assert np.ptp(out["x"]) > 1 and np.ptp(out["yaw"]) > 0.3
    _compare(out, ref, {"x": ref[:, 0], "y": ref[:, 1], "yaw": wrap(ref[:, 2]), "v": ref[:, 3],
                        "wz": ref[:, 4], "servo_act": ref[:, 5], "omega_act3": ref[:, 6]})


# -- physics -----------------------------------------------------------------------------------

def hover(f):
    return {f"omega{i}": f * W_HOVER for i in range(1, 5)}


def test_hover_thrust_holds_altitude(plant):
    out = run(plant("aerial", z_init=2.0, omega_init=W_HOVER), lambda t: hover(1.0), 5.0, 0.02)
    assert np.abs(out["z"] - 2.0).max() < 1e-9
    assert np.abs(out["thrust"] - PA["mass"] * PA["g"]).max() < 1e-12
    climb = run(plant("aerial", z_init=2.0, omega_init=W_HOVER), lambda t: hover(1.01), 2.0, 0.02)
    assert climb["z"][-1] > 2.05  # 2 % more thrust climbs: the test above can fail


def test_free_fall_lands_and_stays_on_ground(plant):
    out = run(plant("aerial", z_init=3.0), lambda t: {}, 3.0, 0.01)
    assert out["z"].min() >= 0.0
    landed = np.flatnonzero(out["on_ground"] > 0.5)
    # touch-down time of the 1-D fall with the same drag, by solve_ivp with a ground event
    def fall(t, s):
        v = s[1]
        drag = PA["kd_z"] * v + PA["c_body"] * math.sqrt(v * v + 1e-4) * v
        return [v, -PA["g"] - drag / PA["mass"]]
    ground = lambda t, s: s[0]  # noqa: E731
    ground.terminal = True
    t_ref = solve_ivp(fall, (0, 3), [3.0, 0.0], events=ground, rtol=1e-10).t_events[0][0]
    assert t_ref > math.sqrt(2 * 3.0 / PA["g"]) + 0.02  # drag matters at 7 m/s
    assert landed[0] == math.ceil(t_ref / 0.01)  # first sample after touch-down is on ground
    assert np.all(out["on_ground"][landed[0]:] == 1)
    assert np.all(out["z"][landed[0]:] == 0) and np.all(out["vz"][landed[0]:] == 0)


def test_tilted_landing_is_levelled_and_keeps_yaw(plant):
    p = plant("aerial", z_init=0.5, yaw_init=1.0)
    run(p, lambda t: {"omega1": 300, "omega3": 250, "omega2": 200}, 0.3, 0.01)  # tumble a bit
    mid = p.get()
    assert abs(mid["roll"]) > 0.05 and mid["on_ground"] == 0
    out = run(p, lambda t: {}, 2.0, 0.01)
    assert out["on_ground"][-1] == 1 and out["z"].min() >= 0
    for n in ("roll", "pitch", "wx", "wy", "vx", "vy", "wz"):
        assert abs(out[n][-1]) < 1e-6, n
    assert abs(np.linalg.norm([out[k][-1] for k in ("qw", "qx", "qy", "qz")]) - 1) < 1e-9


def test_lifts_off_only_when_thrust_exceeds_weight(plant):
    below = run(plant("aerial"), lambda t: hover(0.99), 1.0, 0.01)
    assert np.all(below["z"] == 0) and np.all(below["on_ground"] == 1)
    above = run(plant("aerial"), lambda t: hover(1.05), 1.0, 0.01)
    assert above["z"][-1] > 0.1 and above["on_ground"][-1] == 0


def test_equal_wheel_speeds_drive_straight(plant):
    out = run(plant("terrestrial", yaw_init=0.5), lambda t: {f"omega{i}": 100 for i in range(1, 5)},
              5.0, 0.01)
    assert np.abs(out["yaw"] - 0.5).max() == 0 and np.abs(out["wz"]).max() == 0
    np.testing.assert_allclose(out["y"][1:] / out["x"][1:], math.tan(0.5), rtol=1e-9)
    v_ss = 100 * PT["wheel_radius"] - PT["tau_traction"] * PT["terrain_crr1"] * PT["g"]
    assert abs(out["v"][-1] - v_ss) < 1e-3 and out["v"][-1] < 100 * PT["wheel_radius"]


def test_opposite_wheel_speeds_turn_in_place(plant):
    w = 50.0
    out = run(plant("terrestrial"), lambda t: {"omega1": -w, "omega3": -w, "omega2": w,
                                               "omega4": w}, 3.0, 0.01)
    rate = 2 * w * PT["wheel_radius"] / (PT["chi"] * PT["W"])   # skid-adjusted
    assert abs(out["wz"][-1] - rate) < 1e-9 * rate
    assert np.abs(out["x"]).max() == 0 and np.abs(out["y"]).max() == 0
    # heading advanced by the rate minus the motor-lag deficit (tau_motor seconds of rate)
    assert abs(np.unwrap(out["yaw"])[-1] - rate * (3.0 - PT["tau_motor"])) < 1e-3


def test_aquatic_unequal_rear_thrust_steers_a_circle(plant):
    """Servo at 90 deg, rotor 4 reversed: steady surge speed and yaw rate from the force and
    torque balances; the path is a circle of radius v / r, and eq. 5's steering angle of the
    same turn is what ``steer_equiv`` reports."""
    cmd = {"omega3": 130, "omega4": -110, "servo": math.pi / 2}
    out = run(plant("aquatic"), lambda t: cmd, 30.0, 0.05)
    fx, tz = water_wrench(130, -110, math.pi / 2)
    v_ss = (-PW["d1"] + math.sqrt(PW["d1"] ** 2 + 4 * PW["d2"] * fx)) / (2 * PW["d2"])
    r_ss = tz * PW["tau_yaw"] / (PW["Izz"] + PW["added_inertia_z"])
    assert abs(out["v"][-1] - v_ss) < 1e-6 * v_ss and abs(out["wz"][-1] - r_ss) < 1e-6 * abs(r_ss)
    assert r_ss < 0  # rotor 3 (left) pushes harder: the craft turns right
    radius = v_ss / abs(r_ss)
    x, y = out["x"][-80:], out["y"][-80:]
    A = np.c_[2 * x, 2 * y, np.ones_like(x)]
    cx, cy, c = np.linalg.lstsq(A, x ** 2 + y ** 2, rcond=None)[0]
    assert abs(math.sqrt(c + cx ** 2 + cy ** 2) - radius) < 1e-6 * radius
    assert abs(out["steer_equiv"][-1] - math.atan(PW["W"] * r_ss / v_ss)) < 1e-9


def test_aquatic_thrust_along_z_does_not_propel(plant):
    """Servo at 0: the rear thrust points along body z (aerial direction) and pushes nothing
    forward; turned to x it does. The front rotors never drive on water."""
    up = run(plant("aquatic"), lambda t: {"omega3": 140, "omega4": -140}, 1.0, 0.05)
    assert np.all(up["v"] == 0) and np.all(up["x"] == 0)
    front = run(plant("aquatic"), lambda t: {"omega1": 150, "omega2": 150, "servo": 1.5},
                1.0, 0.05)
    assert np.all(front["v"] == 0) and np.all(front["x"] == 0)
    turned = run(plant("aquatic"), lambda t: {"omega3": 140, "omega4": -140, "servo": 1.5},
                 1.0, 0.05)
    assert turned["v"][-1] > 0.3 and abs(turned["yaw"][-1]) < 1e-12


# -- mode-change hardware: gear position and ESC direction ------------------------------------

def test_aerial_lifts_off_only_with_the_gear_open(plant):
    """On the ground the rotors make lift only as far as the gear is open (retracted: they are
    the wheels); in the air the gear does not matter."""
    shut = run(plant("aerial", omega_init=1.2 * W_HOVER), lambda t: dict(hover(1.2), gear=0),
               1.0, 0.01)
    assert np.all(shut["z"] == 0) and np.all(shut["thrust"][1:] == 0)
    half = run(plant("aerial", omega_init=1.2 * W_HOVER), lambda t: dict(hover(1.2), gear=0.5),
               1.0, 0.01)
    assert np.all(half["z"] == 0)  # 0.5 x 1.44 hover thrust < weight
    opened = run(plant("aerial", omega_init=1.2 * W_HOVER), lambda t: dict(hover(1.2), gear=1),
                 1.0, 0.01)
    assert opened["z"][-1] > 0.5
    air = run(plant("aerial", z_init=5.0, omega_init=W_HOVER), lambda t: dict(hover(1.0), gear=0),
              1.0, 0.01)
    assert np.abs(air["z"] - 5.0).max() < 1e-9


def test_reversed_escs_spin_the_rotors_backwards(plant):
    """ESC direction -1: a lift command spins the rotors the other way (thrust < 0, the vehicle
    stays pressed to the ground); 0 (mid-reversal): the motors are not driven at all."""
    rev = run(plant("aerial"), lambda t: dict(hover(1.1), rotor_dir=-1), 0.5, 0.01)
    assert rev["omega_act1"][-1] < -0.99 * 1.1 * W_HOVER and np.all(rev["z"] == 0)
    assert rev["thrust"][-1] < 0
    mid = run(plant("aerial"), lambda t: dict(hover(1.1), rotor_dir=0), 0.5, 0.01)
    assert np.all(mid["omega_act1"] == 0)
    drive = {f"omega{i}": 100 for i in range(1, 5)}
    fwd = run(plant("terrestrial"), lambda t: dict(drive, rotor_dir=-1), 2.0, 0.01)
    back = run(plant("terrestrial"), lambda t: dict(drive, rotor_dir=1), 2.0, 0.01)
    assert fwd["v"][-1] > 1.4 and abs(back["v"][-1] + fwd["v"][-1]) < 1e-9


def test_wheels_drive_only_with_the_gear_retracted(plant):
    """Gear open: the wheels are off the ground, no traction, no turning; a rolling vehicle
    skids to rest with tau_skid."""
    turn = {"omega1": 80, "omega3": 80, "omega2": 120, "omega4": 120}
    up = run(plant("terrestrial"), lambda t: dict(turn, gear=1), 2.0, 0.01)
    assert np.all(up["v"] == 0) and np.all(up["yaw"] == 0)
    p = plant("terrestrial")
    rolling = run(p, lambda t: dict(turn, gear=0), 2.0, 0.01)
    assert rolling["v"][-1] > 1.0 and rolling["wz"][-1] > 1.0
    v0 = rolling["v"][-1]
    stop = run(p, lambda t: dict(turn, gear=1), 0.5, 0.01)
    # speed decay with tau_skid (plus rolling resistance): faster than e^(-t / tau_skid)
    assert stop["v"][-1] < v0 * math.exp(-0.5 / PT["tau_skid"]) + 1e-6
    assert np.ptp(stop["yaw"]) == 0


# -- FMI mechanics -----------------------------------------------------------------------------

@pytest.mark.parametrize("fmi", FMIS)
@pytest.mark.parametrize("name", ["aerial", "terrestrial", "aquatic", "mixer_aerial"])
def test_fmu_validates_and_has_the_vehicle_interface(built_fmus, name, fmi):
    path = built_fmus(name, fmi)
    assert validate_fmu(str(path)) == []
    if name == "mixer_aerial":
        return
    md = read_model_description(str(path))
    by = {v.name: v.causality for v in md.modelVariables}
    for n in ("omega1", "omega2", "omega3", "omega4", "servo", "active", "x0", "y0", "z0", "vx0",
              "vy0", "vz0", "yaw0"):
        assert by[n] == "input", n
    for n in ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "qw", "qx", "qy", "qz",
              "wx", "wy", "wz"):
        assert by[n] == "output", n


PLANTS = {"aerial": (dict(z_init=5.0, omega_init=W_HOVER), aerial_profile),
          "terrestrial": ({}, terrestrial_profile), "aquatic": ({}, aquatic_profile)}


@pytest.mark.parametrize("name", PLANTS)
def test_fmi2_and_fmi3_give_identical_outputs(plant, name):
    start, profile = PLANTS[name]
    a = run(plant(name, 2, **start), profile, 2.0, 0.01)
    b = run(plant(name, 3, **start), profile, 2.0, 0.01)
    assert a.keys() == b.keys()
    for n in a:
        np.testing.assert_array_equal(a[n], b[n], err_msg=n)


@pytest.mark.parametrize("fmi", FMIS)
@pytest.mark.parametrize("name", PLANTS)
def test_fmu_state_reproduces_a_step(plant, name, fmi):
    start, profile = PLANTS[name]
    p = plant(name, fmi, **start)
    run(p, profile, 0.5, 0.01)
    state = p.fmu.getFMUState()
    t0 = p.t
    first = run(p, profile, 0.2, 0.01)
    p.fmu.setFMUState(state)
    p.t = t0
    again = run(p, profile, 0.2, 0.01)
    p.fmu.freeFMUState(state)
    for n in first:
        np.testing.assert_array_equal(first[n], again[n], err_msg=n)
    assert np.ptp(first["x"]) > 0  # the steps did change the state


@pytest.mark.parametrize("name", PLANTS)
def test_handover_latch(plant, name):
    start, profile = PLANTS[name]
    p = plant(name, active=0.0, **start)
    before = p.get()
    held = run(p, lambda t: dict(profile(t), active=0, x0=9, y0=9, yaw0=1), 0.3, 0.01)
    for n in ("x", "y", "z", "vx", "yaw", "qw", "wz"):
        assert np.all(held[n] == before[n]), n            # inactive: state held
    hand = dict(x0=10.0, y0=-3.0, z0=0.0, vx0=0.4 * math.cos(1.2), vy0=0.4 * math.sin(1.2),
                vz0=0.0, yaw0=1.2)
    got = p.step(1e-9, active=1.0, **hand)  # latches; a 1 ns step barely moves
    for n, v in (("x", 10.0), ("y", -3.0), ("z", 0.0), ("yaw", 1.2), ("roll", 0.0),
                 ("pitch", 0.0), ("wz", 0.0)):
        assert abs(got[n] - v) < 1e-6, n
    assert abs(math.hypot(got["vx"], got["vy"]) - 0.4) < 1e-8
    # latched once: later hand-over inputs are ignored while active stays 1
    moved = run(p, lambda t: dict(profile(t), active=1, x0=-50, y0=-50, yaw0=-2), 0.5, 0.01)
    assert abs(moved["x"][-1] - 10.0) < 1.0 and abs(moved["x"][-1] - 10.0) > 1e-4
    # falls inactive, holds, then a second rising edge latches again
    off = run(p, lambda t: dict(profile(t), active=0), 0.1, 0.01)
    assert np.all(off["x"][1:] == off["x"][1])
    p.step(0.01, active=1, x0=1.0, y0=2.0, yaw0=-0.5)
    got = p.get()
    assert abs(got["x"] - 1.0) < 0.1 and abs(got["y"] - 2.0) < 0.1


@pytest.mark.parametrize("name", PLANTS)
def test_inactive_plant_holds_every_output_bit_for_bit_over_many_steps(plant, name):
    """An inactive plant skips its RK4 work (Model.hold_while) and only runs the latch
    update: over 500 steps of varying commands and hand-over inputs every output stays
    exactly as it was (no drift, no -0.0/+0.0 flip), and a rising edge still latches."""
    start, profile = PLANTS[name]
    p = plant(name, **start)
    run(p, profile, 0.3, 0.01)  # moving, active from t = 0
    p.step(0.01, active=0.0)
    before = p.get()
    rng = np.random.default_rng(14)
    for k in range(500):
        cmd = {f"omega{i}": float(rng.uniform(-900, 900)) for i in range(1, 5)}
        got = p.step(0.02, active=0.0, servo=float(rng.uniform(-0.5, 0.5)),
                     x0=float(rng.normal()), yaw0=float(rng.normal()), **cmd)
        for n, v in before.items():
            assert np.float64(got[n]).tobytes() == np.float64(v).tobytes(), (k, n)
    p.step(0.01, active=1.0, x0=3.0, y0=-4.0, z0=0.0, vx0=0.0, vy0=0.0, vz0=0.0, yaw0=0.5)
    got = p.get()
    assert abs(got["x"] - 3.0) < 0.05 and abs(got["y"] + 4.0) < 0.05


@pytest.mark.parametrize("name", PLANTS)
def test_skipped_rk4_step_of_an_inactive_plant_would_not_have_moved_it(name):
    """hold_while is only right where the skipped sub-step is the identity. Check that on
    the plant's own generated functions: at random states and inputs (above and below
    ground) with active = 0 the hold condition is true and one RK4 sub-step plus projection
    returns the state bit for bit; with active = 1 the same step moves it."""
    import importlib

    from cyclo_cosim.toolchain import codegen
    model = importlib.import_module(f"models_src.{name}").define()
    fns = codegen.make_functions(model)
    inputs = [v.name for v in model.of("input")]
    p = np.array([v.start for v in model.of("parameter")])
    rng = np.random.default_rng(7)
    for trial in range(20):
        xc = rng.normal(scale=[50 if s.name.startswith("omega") else 1.0
                               for s in model.continuous])
        names = [s.name for s in model.continuous]
        if "qw" in names:
            i = names.index("qw")
            xc[i:i + 4] /= np.linalg.norm(xc[i:i + 4])
        xd = rng.integers(0, 2, len(model.discrete)).astype(float)
        u = rng.normal(size=len(inputs)) * 100
        u[inputs.index("active")] = 0.0
        t = [float(rng.uniform(0, 100))] if model.uses_time else []  # aquatic: waves
        assert float(fns["hold"](xc, xd, u, p, *t)) == 1.0
        x1 = np.array(fns["step"](xc, xd, u, p, 1e-3, *t)).ravel()
        assert x1.tobytes() == xc.tobytes(), trial
        u[inputs.index("active")] = 1.0
        assert float(fns["hold"](xc, xd, u, p, *t)) == 0.0
        assert np.any(np.array(fns["step"](xc, xd, u, p, 1e-3, *t)).ravel() != xc), trial


# -- the paper's ideal model (parameter ideal = 1: printed eqs. 3-5) ----------------------------

def test_ideal_aerial_is_eq3_without_lags_or_drag(plant):
    """ideal = 1: rotor speeds are the commands at once (no motor lag), no drag: a free fall
    from rest is z0 - g t^2 / 2 exactly (RK4 is exact for it), and a hover command holds."""
    p = plant("aerial", z_init=50.0, ideal=1.0)
    out = run(p, lambda t: {}, 2.0, 0.01)
    t = 0.01 * np.arange(len(out["z"]))
    np.testing.assert_allclose(out["z"], 50.0 - PA["g"] * t ** 2 / 2, rtol=0, atol=1e-9)
    real = run(plant("aerial", z_init=50.0), lambda t: {}, 2.0, 0.01)
    assert real["z"][-1] - out["z"][-1] > 0.02            # the realistic plant has drag
    h = plant("aerial", z_init=5.0, ideal=1.0)
    got = run(h, lambda t: hover(1.0), 1.0, 0.01)
    assert got["omega_act1"][1] == W_HOVER and np.abs(got["z"] - 5.0).max() < 1e-9


def test_ideal_terrestrial_is_eq4_with_algebraic_wheel_speeds(plant):
    """ideal = 1: v = (v_R + v_L) / 2 and theta' = (v_R - v_L) / W from the commanded wheel
    speeds at once (no lag, chi = 1, no rolling resistance)."""
    w_l, w_r = 80.0, 120.0
    out = run(plant("terrestrial", ideal=1.0), lambda t: {"omega1": w_l, "omega3": w_l,
                                                          "omega2": w_r, "omega4": w_r}, 1.0, 0.01)
    v_l, v_r = w_l * PT["wheel_radius"], w_r * PT["wheel_radius"]
    assert np.all(out["v"][1:] == (v_l + v_r) / 2)
    np.testing.assert_allclose(out["wz"][1:], (v_r - v_l) / PT["W"], rtol=1e-12)
    # a circle of radius v / theta' through the origin, from the first step on
    R = (v_l + v_r) / 2 / ((v_r - v_l) / PT["W"])
    np.testing.assert_allclose(np.hypot(out["x"], out["y"] - R), R, rtol=1e-9)


def test_ideal_aquatic_is_eq5_with_algebraic_speed_and_steering(plant):
    """ideal = 1: theta' = v tan(phi) / W with v the drag-balance speed of the surge force and
    phi (steer_equiv) the steering angle of the steady yaw rate, both at once.

    eq. 5's phi is a kinematic reduction: the plant defines it by the turn it gives, so
    theta' = v tan(phi) / W read back from the FMU's own phi would hold for any W. What can fail
    is checked instead against an independent transcription: v and the yaw rate r from the rear
    rotors' wrench (cross products, ``water_wrench``), phi = atan(W r / v) with the table's W,
    and the path the FMU integrates: a circle of radius v / r = W / tan(phi) through the start,
    whose centre lies W / tan(phi) to the left of the heading."""
    cmd = {"omega3": 130, "omega4": -110, "servo": math.pi / 2}
    h, T = 0.02, 2.0
    out = run(plant("aquatic", ideal=1.0), lambda t: cmd, T, h)
    fx, tz = water_wrench(130, -110, math.pi / 2)
    v = (-PW["d1"] + math.sqrt(PW["d1"] ** 2 + 4 * PW["d2"] * fx)) / (2 * PW["d2"])
    r = tz * PW["tau_yaw"] / (PW["Izz"] + PW["added_inertia_z"])
    assert v > 0.1 and abs(r) > 0.05  # moving and turning: not a trivial case
    phi = math.atan(PW["W"] * r / v)
    np.testing.assert_allclose(out["v"][1:], v, rtol=1e-12)
    np.testing.assert_allclose(out["wz"][1:], r, rtol=1e-9)
    np.testing.assert_allclose(out["steer_equiv"][1:], phi, rtol=1e-9)
    radius = PW["W"] / math.tan(phi)  # = v / r by eq. 5
    np.testing.assert_allclose(radius, v / r, rtol=1e-12)
    # x' = v cos(theta), y' = v sin(theta), theta' = r from (0, 0, 0): a circle centred (0, R)
    np.testing.assert_allclose(np.hypot(out["x"], out["y"] - radius), abs(radius), rtol=1e-6)
    np.testing.assert_allclose(wrap(out["yaw"]), wrap(r * h * np.arange(len(out["yaw"]))),
                               atol=1e-9)


def test_ideal_aerial_rotates_as_eq3_rigid_body(plant):
    """ideal = 1 on a rotating case: unequal rotor speeds and a servo angle from rest give roll,
    pitch and yaw accelerations through the rotor geometry and Euler's equations with the
    gyroscopic term w x J w, without drag or actuator lags. Compared with an independent numpy
    transcription (cross products, scipy Rotation) integrated by solve_ivp."""
    w = W_HOVER

    def profile(t):
        return {"omega1": w * 1.03, "omega2": w * 0.99, "omega3": w * 1.01, "omega4": w * 0.98,
                "servo": 0.2}

    def ideal_rhs(s, u):
        P = dict(PA, kd_x=0.0, kd_y=0.0, kd_z=0.0, c_body=0.0, c_rot=0.0)
        cmd = np.clip([u[f"omega{i}"] for i in range(1, 5)], -P["omega_max"], P["omega_max"])
        d = float(np.clip(u["servo"], -P["servo_max"], P["servo_max"]))
        body = aerial_rhs(np.r_[s[:13], cmd, d], u, P)[:13]  # rotor speeds = the commands
        return body

    out = run(plant("aerial", z_init=50.0, ideal=1.0), profile, 1.0, 0.01)
    s0 = np.r_[0, 0, 50.0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0]
    ref = reference(ideal_rhs, s0, profile, 1.0, 0.01)
    assert min(np.abs(out[n]).max() for n in ("wx", "wy", "wz")) > 0.05  # all three axes turn
    names = ["x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz"]
    _compare(out, ref, {n: ref[:, i] for i, n in enumerate(names)})


def test_rotor_power_is_k_p_omega_cubed(plant):
    """Power outputs: aerial 4 k_P Omega^3 in hover; aquatic k_P k_w / k_T sum |Omega|^3 over
    all powered rotors (front ones included, though they do not propel); 0 while inactive."""
    got = run(plant("aerial", z_init=5.0, omega_init=W_HOVER), lambda t: hover(1.0), 0.2, 0.01)
    np.testing.assert_allclose(got["power"], 4 * PA["k_P"] * W_HOVER ** 3, rtol=1e-12)
    cmd = {"omega1": 100, "omega2": 100, "omega3": 120, "omega4": -120, "servo": 1.5}
    w = run(plant("aquatic", ideal=1.0), lambda t: cmd, 0.1, 0.01)
    k = PW["k_P"] * PW["k_w"] / PW["k_T"]
    np.testing.assert_allclose(w["power"][1:], k * (2 * 100 ** 3 + 2 * 120 ** 3), rtol=1e-12)
    off = run(plant("aerial", z_init=5.0, omega_init=W_HOVER, active=0.0),
              lambda t: dict(hover(1.0), active=0), 0.1, 0.01)
    assert np.all(off["power"] == 0)
