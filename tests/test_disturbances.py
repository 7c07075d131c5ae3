"""Disturbances in the plant FMUs (issue 15): terrain, current and waves, ground effect.

Every test drives the BUILT FMUs through fmpy (tests/test_plants.py's ``Plant``) and compares
with something written here independently of models_src: closed forms (incline with rolling
resistance, friction-limited acceleration, drag-balance speed, the steady-state amplitude of a
linear oscillator, the Cheeseman-Bennett factor), scipy's solve_ivp of the equations of
docs/plants.md, numpy's FFT and numpy integer arithmetic (Park-Miller phases).
"""
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from test_plants import PA, PT, PW, W_HOVER, plant, run  # noqa: F401  (plant is a fixture)

G = PT["g"]
R_W, TAU = PT["wheel_radius"], PT["tau_traction"]


def drive(w):
    return lambda t: {f"omega{i}": w for i in range(1, 5)}


def segment_speed_ode(slope, mu, crr, wheel):
    """v' of the terrestrial plant on one segment, gear retracted, all wheels at ``wheel(t)``
    (m/s), written from docs/plants.md."""
    def f(t, y):
        v = y[0]
        n = G * math.cos(slope)
        demand = (wheel(t) - v) / TAU
        traction = min(max(demand, -mu * n), mu * n)
        return [traction - crr * n * math.tanh(v / PT["v_eps"]) - G * math.sin(slope)]
    return f


# -- terrain ----------------------------------------------------------------------------------

def test_uphill_drive_loses_the_grade_force_in_steady_state(plant):
    """Constant wheel speed up a 0.1 rad grade: v follows the solve_ivp of the segment ODE
    (motor lag included), and settles tau_traction g (sin a + c_rr cos a) below the wheel
    speed (v' = 0 with tanh = 1), 0.1 m/s slower than on the flat."""
    a, crr = 0.1, 0.03
    terrain = {f"terrain_slope{k}": a for k in range(1, 5)}
    terrain.update({f"terrain_crr{k}": crr for k in range(1, 5)})
    out = run(plant("terrestrial", **terrain), drive(100.0), 4.0, 0.01)
    u = 100.0 * R_W
    v_ss = u - TAU * G * (math.sin(a) + crr * math.cos(a))
    assert abs(out["v"][-1] - v_ss) < 1e-6
    assert np.all(out["slope"] == a) and np.all(out["traction_limited"] == 0)
    wheel = lambda t: u * (1 - math.exp(-t / PT["tau_motor"]))  # noqa: E731  motor lag, 0 -> u
    ref = solve_ivp(segment_speed_ode(a, 100.0, crr, wheel), (0, 4.0), [0.0], method="DOP853",
                    rtol=1e-10, atol=1e-12, t_eval=np.arange(401) * 0.01, max_step=0.01)
    np.testing.assert_allclose(out["v"], ref.y[0], rtol=0, atol=2e-6)
    flat = run(plant("terrestrial"), drive(100.0), 4.0, 0.01)
    assert flat["v"][-1] - out["v"][-1] > 0.09


def test_sliding_down_a_slope_on_ice_is_the_incline_closed_form(plant):
    """Wheels at rest on a 0.2 rad slope with (almost) no grip (mu = 1e-9): the vehicle slides
    downhill and, once |v| >> v_eps, accelerates at -g (sin a - c_rr cos a) (the textbook
    incline with Coulomb friction c_rr); the path distance and x go negative together."""
    a = 0.2
    terrain = {f"terrain_slope{k}": a for k in range(1, 5)}
    terrain.update({f"terrain_mu{k}": 1e-9 for k in range(1, 5)})
    out = run(plant("terrestrial", **terrain), lambda t: {}, 3.0, 0.01)
    acc = -G * (math.sin(a) - PT["terrain_crr1"] * math.cos(a))
    late = np.diff(out["v"][100:]) / 0.01
    np.testing.assert_allclose(late, acc, rtol=1e-6)
    ref = solve_ivp(segment_speed_ode(a, 1e-9, PT["terrain_crr1"], lambda t: 0.0), (0, 3.0),
                    [0.0], method="DOP853", rtol=1e-11, atol=1e-12,
                    t_eval=np.arange(301) * 0.01)
    np.testing.assert_allclose(out["v"], ref.y[0], rtol=0, atol=1e-7)
    assert out["v"][-1] < -1.5 and np.all(out["traction_limited"][1:] == 1)
    np.testing.assert_allclose(out["x"], out["s_path"], rtol=0, atol=1e-12)  # heading 0


def test_friction_limits_traction_to_mu_n_and_the_wheels_slip(plant):
    """A wheel-speed step on a 0.05 rad grade with mu = 0.3: the demanded traction exceeds
    mu N, so the vehicle accelerates at exactly mu g cos a - c_rr g cos a - g sin a (wheel slip)
    until the slip is small enough, then follows the traction lag; against solve_ivp of the
    clipped ODE over the whole run."""
    a, mu = 0.05, 0.3
    terrain = {f"terrain_slope{k}": a for k in range(1, 5)}
    terrain.update({f"terrain_mu{k}": mu for k in range(1, 5)})
    p = plant("terrestrial", **terrain)
    out = run(p, drive(150.0), 3.0, 0.01)
    n = G * math.cos(a)
    acc = mu * n - PT["terrain_crr1"] * n - G * math.sin(a)
    slip = np.flatnonzero(out["traction_limited"] == 1)
    assert slip[0] <= 2 and len(slip) > 50          # slips from the start for > 0.5 s
    k = slip[-1]
    np.testing.assert_allclose(np.diff(out["v"][20:k - 1]) / 0.01, acc, rtol=1e-6)
    np.testing.assert_allclose(out["traction"][20:k], mu * n, rtol=1e-12)
    assert np.all(out["traction_limited"][k + 2:] == 0) and out["v"][-1] > 2.0
    u = 150.0 * R_W
    wheel = lambda t: u * (1 - math.exp(-t / PT["tau_motor"]))  # noqa: E731
    ref = solve_ivp(segment_speed_ode(a, mu, PT["terrain_crr1"], wheel), (0, 3.0), [0.0],
                    method="DOP853", rtol=1e-10, atol=1e-12, t_eval=np.arange(301) * 0.01,
                    max_step=0.002)
    np.testing.assert_allclose(out["v"], ref.y[0], rtol=0, atol=1e-5)


def test_segments_switch_at_their_path_distance(plant):
    """Four segments (flat, uphill, icy, downhill) driven at constant wheel speed: each output
    sample shows the slope and mu of the segment its s_path is in, and the speed matches a
    solve_ivp integrated segment by segment (boundary crossings found as events)."""
    ends = (0.5, 1.2, 2.0)
    slopes, mus = (0.0, 0.15, 0.0, -0.1), (100.0, 100.0, 0.05, 100.0)
    terrain = {f"terrain_end{k + 1}": e for k, e in enumerate(ends)}
    terrain.update({f"terrain_slope{k + 1}": s for k, s in enumerate(slopes)})
    terrain.update({f"terrain_mu{k + 1}": m for k, m in enumerate(mus)})
    T, h = 6.0, 0.01
    out = run(plant("terrestrial", **terrain), drive(60.0), T, h)
    seg = np.searchsorted(ends, out["s_path"], side="right")
    np.testing.assert_array_equal(out["slope"], np.array(slopes)[seg])
    np.testing.assert_array_equal(out["mu"], np.array(mus)[seg])
    assert set(seg) == {0, 1, 2, 3}
    # reference: state (s, v, wheel speed), piecewise per segment
    u = 60.0 * R_W

    def rhs(t, y, k):
        v_dot = segment_speed_ode(slopes[k], mus[k], PT["terrain_crr1"], lambda t: y[2])(t, y[1:2])
        return [y[1], v_dot[0], (u - y[2]) / PT["tau_motor"]]
    t, y, k, ts, vs = 0.0, np.array([0.0, 0.0, 0.0]), 0, [], []
    grid = np.arange(round(T / h) + 1) * h
    while t < T:
        events = []
        if k < 3:
            events.append(lambda t, y, k: y[0] - ends[k])  # solve_ivp passes args on
            events[-1].terminal, events[-1].direction = True, 1
        sol = solve_ivp(rhs, (t, T), y, args=(k,), events=events, method="DOP853", rtol=1e-11,
                        atol=1e-12, dense_output=True)
        t_end = sol.t[-1]
        sel = grid[(grid >= t) & (grid <= t_end)]
        ts += list(sel)
        vs += list(sol.sol(sel)[1])
        t, y, k = t_end, sol.y[:, -1], k + 1
        grid = grid[grid > t_end]
    assert len(ts) == len(out["v"])
    # RK4 sub-steps straddle each boundary: O(h_solver x jump in v') errors (1.2e-4 m/s seen)
    print(f"max |FMU - solve_ivp| across the segments: {np.max(np.abs(out['v'] - vs)):.2e}")
    np.testing.assert_allclose(out["v"], vs, rtol=0, atol=5e-4)
    assert out["traction_limited"].max() == 1               # the icy segment slips


def _run_with(fmu, setting, tmp_path):
    """``cyclo-cosim run FMU --set SETTING`` for 0.1 s: (exit code, stdout + stderr + run log)."""
    cmd = [sys.executable, "-m", "cyclo_cosim", "run", str(fmu), "--stop", "0.1", "--no-build",
           "--set", setting, "-o", str(tmp_path / "bad.csv")]
    got = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    return got.returncode, got.stdout + got.stderr + (tmp_path / "bad.log").read_text()


def test_out_of_order_segments_are_an_error_naming_the_parameters(built_fmus, tmp_path):
    """terrain_end2 < terrain_end1 has no meaning: the first doStep fails and says which."""
    code, text = _run_with(built_fmus("terrestrial", 2), "terrain_end1=60", tmp_path)
    assert code == 1, text
    assert "terrain_end1 = 60 must be <= terrain_end2 = 50" in text


# -- current and waves ----------------------------------------------------------------------

def surge_speed(fx):
    return (-PW["d1"] + math.sqrt(PW["d1"] ** 2 + 4 * PW["d2"] * fx)) / (2 * PW["d2"])


def test_current_carries_the_craft_and_drag_sees_the_water_relative_speed(plant):
    """Constant thrust along x in a current (0.3, -0.2) m/s: the water-relative surge speed
    settles at the still-water drag balance, the ground velocity is that plus the current,
    and the position follows the integral of both (solve_ivp of the surge ODE)."""
    cmd = {"omega3": 120, "omega4": -120, "servo": math.pi / 2}
    cur = dict(current_x=0.3, current_y=-0.2)
    out = run(plant("aquatic", **cur), lambda t: cmd, 25.0, 0.05)
    still = run(plant("aquatic"), lambda t: cmd, 25.0, 0.05)
    np.testing.assert_array_equal(out["v"], still["v"])        # kinetics unchanged
    fx = 2 * PW["k_w"] * 120 ** 2                               # both rotors push along +x
    v_ss = surge_speed(fx)
    assert abs(out["v"][-1] - v_ss) < 1e-6
    assert abs(out["vx"][-1] - (v_ss + 0.3)) < 1e-6 and abs(out["vy"][-1] + 0.2) < 1e-12
    np.testing.assert_allclose(out["y"], -0.2 * 0.05 * np.arange(len(out["y"])), atol=1e-12)
    np.testing.assert_allclose(out["x"] - still["x"], 0.3 * 0.05 * np.arange(len(out["x"])),
                               atol=1e-9)
    # unpowered: drifts with the current exactly
    drift = run(plant("aquatic", **cur), lambda t: {}, 2.0, 0.05)
    assert np.all(drift["v"] == 0)
    np.testing.assert_allclose(drift["vx"], 0.3, rtol=1e-15)


def test_handover_speed_is_taken_relative_to_the_current(plant):
    """Landing on water at 1 m/s in a 0.4 m/s current along the heading: the water-relative
    surge speed starts at 0.6 m/s and the ground speed stays 1 m/s (1 ns step: drag ~2e-9)."""
    p = plant("aquatic", active=0.0, current_x=0.4)
    p.step(0.01, active=0.0)
    got = p.step(1e-9, active=1.0, x0=1.0, y0=0.0, vx0=1.0, vy0=0.0, yaw0=0.0)
    assert abs(got["v"] - 0.6) < 1e-8 and abs(got["vx"] - 1.0) < 1e-8


def test_waves_force_surge_sway_and_yaw_at_their_frequencies_and_amplitudes(plant):
    """Three components on an unpowered craft (linear drag: d2 = d2_y = 0): surge driven by a
    1 s wave along x, sway by a 1.6 s wave along y, yaw by a 2.5 s moment. The FFT of each
    response peaks at its wave's frequency with the steady-state amplitude of the linear
    oscillator F / |d + i M omega| (yaw: N / (I |1/tau + i omega|)). And the whole run is the
    solve_ivp of the equations in docs/plants.md (phase at the moving position included)."""
    F1, F2, N3 = 0.02, 0.015, 2e-4
    waves = dict(d2=0.0, d2_y=0.0, wave_force1=F1, wave_period1=1.0, wave_dir1=0.0,
                 wave_force2=F2, wave_period2=1.6, wave_dir2=math.pi / 2,
                 wave_moment3=N3, wave_period3=2.5, wave_phase1=0.3, wave_phase2=-1.0)
    h, T0, T = 0.02, 10.0, 40.0
    out = run(plant("aquatic", **waves), lambda t: {}, T0 + T, h)
    M, My = PW["mass"] + PW["added_mass_x"], PW["mass"] + PW["added_mass_y"]
    Iz = PW["Izz"] + PW["added_inertia_z"]
    n0 = round(T0 / h)
    freqs = np.fft.rfftfreq(round(T / h), h)
    for name, period, amp in (
            ("v", 1.0, F1 / abs(PW["d1"] + 1j * M * 2 * math.pi / 1.0)),
            ("v_sway", 1.6, F2 / abs(PW["d1_y"] + 1j * My * 2 * math.pi / 1.6)),
            ("wz", 2.5, N3 / Iz / abs(1 / PW["tau_yaw"] + 1j * 2 * math.pi / 2.5))):
        sig = out[name][n0 + 1:]
        spec = np.abs(np.fft.rfft(sig - sig.mean())) * 2 / len(sig)
        k = int(np.argmax(spec))
        assert abs(freqs[k] - 1 / period) < 1e-9, name
        print(f"{name}: FFT amplitude {spec[k]:.5g}, linear theory {amp:.5g}")
        assert abs(spec[k] - amp) < 0.015 * amp, (name, spec[k], amp)
        assert np.sort(spec)[-2] < 0.1 * spec[k], name       # one dominant line

    def rhs(t, s):
        x, y, th, v, vs, r = s
        fx = fy = nz = 0.0
        for Fk, Nk, Tk, bk, pk in ((F1, 0, 1.0, 0.0, 0.3), (F2, 0, 1.6, math.pi / 2, -1.0),
                                   (0, N3, 2.5, 0.0, 0.0)):
            w = 2 * math.pi / Tk
            chi = w * t - w * w / G * (x * math.cos(bk) + y * math.sin(bk)) + pk
            fx += Fk * math.cos(chi) * math.cos(bk)
            fy += Fk * math.cos(chi) * math.sin(bk)
            nz += Nk * math.sin(chi)
        X = fx * math.cos(th) + fy * math.sin(th)
        Y = -fx * math.sin(th) + fy * math.cos(th)
        return [v * math.cos(th) - vs * math.sin(th), v * math.sin(th) + vs * math.cos(th), r,
                (X - PW["d1"] * v) / M, (Y - PW["d1_y"] * vs) / My, nz / Iz - r / PW["tau_yaw"]]
    ref = solve_ivp(rhs, (0, 15.0), np.zeros(6), method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=np.arange(round(15.0 / h) + 1) * h, max_step=0.01)
    m = ref.y.shape[1]
    for i, name in enumerate(("x", "y", "yaw", "v", "v_sway", "wz")):
        np.testing.assert_allclose(out[name][:m], ref.y[i], rtol=0, atol=1e-7, err_msg=name)


def park_miller_phases(seed, n):
    x, out = seed, []
    for _ in range(n):
        x = (16807 * x) % (2 ** 31 - 1)       # numpy-free exact integer arithmetic
        out.append(2 * math.pi * x / (2 ** 31 - 1))
    return out


@pytest.mark.parametrize("seed", [0, 1, 12345, 2 ** 31 - 2])
def test_wave_phases_come_from_the_seed(plant, seed):
    """The wave forces at t = 0 (craft at the origin, heading 0) are F_k cos(phase_k + 2 pi u_k)
    with u_k the Park-Miller numbers of the seed (seed 0: no random phase)."""
    F, N = (0.01, 0.02, 0.03), (1e-4, 2e-4, 3e-4)
    par = {f"wave_force{k + 1}": F[k] for k in range(3)}
    par.update({f"wave_moment{k + 1}": N[k] for k in range(3)})
    par.update(wave_phase2=0.5, wave_seed=float(seed))
    got = plant("aquatic", **par).get("wave_surge", "wave_yaw")
    ph = np.array([0.0, 0.5, 0.0]) + np.array(park_miller_phases(seed, 3))
    assert abs(got["wave_surge"] - np.sum(np.array(F) * np.cos(ph))) < 1e-15
    assert abs(got["wave_yaw"] - np.sum(np.array(N) * np.sin(ph))) < 1e-18


def test_a_fractional_wave_seed_is_an_error(built_fmus, tmp_path):
    code, text = _run_with(built_fmus("aquatic", 2), "wave_seed=1.5", tmp_path)
    assert code == 1 and "parameter wave_seed = 1.5 must be an integer" in text, text


# -- ground effect --------------------------------------------------------------------------

def cheeseman_bennett(z, R, h0=PA["ground_effect_height"], kmax=PA["ground_effect_max"]):
    return min(1 / (1 - (R / (4 * (z + h0))) ** 2), kmax)


def test_ground_effect_factor_and_vertical_motion_near_the_ground(plant):
    """R = 0.033 m: the thrust factor output is Cheeseman-Bennett at the rotor height (clamped),
    and a descent at constant rotor speed (slightly below hover) is the solve_ivp of the 1-D
    vertical ODE with that factor and the plant's drag: it stops above the ground, where the
    factor makes up for the missing thrust."""
    R = 0.033
    for z in (0.0, 0.01, 0.05, 0.2, 1.0):
        got = plant("aerial", z_init=z, ground_effect_radius=R).get("ground_effect")
        assert abs(got["ground_effect"] - cheeseman_bennett(z, R)) < 1e-15, z
    assert cheeseman_bennett(0.0, R) > 1.04
    big = plant("aerial", ground_effect_radius=0.5).get("ground_effect")["ground_effect"]
    assert abs(big - PA["ground_effect_max"]) < 1e-15                         # clamped
    w = 0.99 * W_HOVER                                   # 98 % of the weight out of ground effect
    z_eq = R / (4 * math.sqrt(1 - 0.99 ** 2)) - PA["ground_effect_height"]  # factor = 1 / 0.98
    z0 = z_eq + 0.012
    out = run(plant("aerial", z_init=z0, omega_init=w, ground_effect_radius=R),
              lambda t: {f"omega{i}": w for i in range(1, 5)}, 4.0, 0.01)
    m, T = PA["mass"], 4 * PA["k_T"] * w * w

    def fall(t, s):
        z, vz = s
        drag = PA["kd_z"] * vz + PA["c_body"] * math.sqrt(vz * vz + 1e-4) * vz
        return [vz, (T * cheeseman_bennett(z, R) - drag) / m - PA["g"]]
    ref = solve_ivp(fall, (0, 4.0), [z0, 0.0], method="DOP853", rtol=1e-11, atol=1e-12,
                    t_eval=np.arange(401) * 0.01)
    np.testing.assert_allclose(out["z"], ref.y[0], rtol=0, atol=1e-7)
    # floats on the cushion: oscillates about z_eq, never touches the ground
    assert out["on_ground"].max() == 0 and out["z"].min() > 0.005
    assert out["z"].min() < z_eq < out["z"].max()
    off = run(plant("aerial", z_init=z0, omega_init=w),
              lambda t: {f"omega{i}": w for i in range(1, 5)}, 4.0, 0.01)
    assert off["on_ground"][-1] == 1                    # without it: lands
