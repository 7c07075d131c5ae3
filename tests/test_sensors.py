"""Sensor FMUs (models_src/sensor_*.py) and the MRG32k3a noise source (models_src/noise.py).

References we did not write into the models: the MRG32k3a recurrence and the RngStreams jump
written again here in plain Python integers (square-and-multiply over the whole jump exponent,
not the models' per-bit matrices), L'Ecuyer's published jump matrices A^(2^127), A^(2^76),
scipy's rotations for the IMU's specific force, scipy.stats for the statistics. The FMUs are
the real binaries, stepped through fmpy (fmi 2 and 3) or run by the master.
"""
import math

import casadi as ca
import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build
from models_src import noise
from models_src.parameters import params
from test_plants import Plant

SENSORS = ["sensor_imu", "sensor_gnss", "sensor_baro", "sensor_mag", "sensor_odometry"]
PS = params("sensors")
G = params("vehicle")["g"]

# -- independent MRG32k3a (Python integers) ------------------------------------------------------
M1, M2 = 4294967087, 4294944443
A1 = [[0, 1, 0], [0, 0, 1], [-810728 % M1, 1403580, 0]]
A2 = [[0, 1, 0], [0, 0, 1], [-1370589 % M2, 0, 527612]]
# L'Ecuyer, Simard, Chen & Kelton (2002), RngStreams.c: A1p127, A2p127, A1p76, A2p76
A1P127 = [[2427906178, 3580155704, 949770784], [226153695, 1230515664, 3580155704],
          [1988835001, 986791581, 1230515664]]
A2P127 = [[1464411153, 277697599, 1610723613], [32183930, 1464411153, 1022607788],
          [2824425944, 32183930, 2093834863]]
A1P76 = [[82758667, 1871391091, 4127413238], [3672831523, 69195019, 1871391091],
         [3672091415, 3528743235, 69195019]]
A2P76 = [[1511326704, 3759209742, 1610795712], [4292754251, 1511326704, 3889917532],
         [3859662829, 4292754251, 3708466080]]


def _mm(a, b, m):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) % m for j in range(3)] for i in range(3)]


def _mpow(a, n, m):
    r = [[int(i == j) for j in range(3)] for i in range(3)]
    while n:
        if n & 1:
            r = _mm(r, a, m)
        a, n = _mm(a, a, m), n >> 1
    return r


def _mv(a, v, m):
    return [sum(a[i][k] * v[k] for k in range(3)) % m for i in range(3)]


class RefStream:
    """MRG32k3a at stream ``seed``, substream ``sub`` of the RngStreams package (seed 12345)."""

    def __init__(self, seed, sub):
        n = seed * 2 ** 127 + sub * 2 ** 76
        s0 = [12345] * 3
        self.s = _mv(_mpow(A1, n, M1), s0, M1) + _mv(_mpow(A2, n, M2), s0, M2)

    def uniform(self):
        s = self.s
        p1 = (1403580 * s[1] - 810728 * s[0]) % M1
        p2 = (527612 * s[5] - 1370589 * s[3]) % M2
        self.s = [s[1], s[2], p1, s[4], s[5], p2]
        return (p1 - p2 if p1 > p2 else p1 - p2 + M1) * (1.0 / (M1 + 1))

    def normals(self, n):
        out = []
        while len(out) < n:
            u1, u2 = self.uniform(), self.uniform()
            r = math.sqrt(-2.0 * math.log(u1))
            out += [r * math.cos(2.0 * math.pi * u2), r * math.sin(2.0 * math.pi * u2)]
        return out[:n]


def ref(kind, seed):
    return RefStream(seed, noise.SUBSTREAM[kind])


# -- the generator itself (CasADi expressions evaluated; then the FMUs) ------------------------

def test_published_jump_matrices():
    assert _mpow(A1, 2 ** 127, M1) == A1P127 and _mpow(A2, 2 ** 127, M2) == A2P127
    assert _mpow(A1, 2 ** 76, M1) == A1P76 and _mpow(A2, 2 ** 76, M2) == A2P76
    assert [list(r) for r in noise.JUMPS[0][0]] == A1P127
    assert [list(r) for r in noise.JUMPS[0][1]] == A2P127


def test_first_outputs_of_the_package_seed():
    """Stream 0 from 12345 x 6: the recurrence in doubles (noise.mrg_step, evaluated through
    CasADi) gives exactly the integer sequence."""
    r = RefStream(0, 0)
    s = [ca.SX.sym(f"s{i}") for i in range(6)]
    new, u = noise.mrg_step(s)
    f = ca.Function("f", s, new + [u])
    cur = [12345.0] * 6
    for _ in range(2000):
        out = [float(x) for x in f(*cur)]
        cur, u = out[:6], out[6]
        assert u == r.uniform() and cur == [float(x) for x in r.s]


@pytest.mark.parametrize("seed", [0, 1, 2, 5, 12345, 2 ** 20 - 1])
def test_seed_jump_equals_integer_jump(seed):
    sym = ca.SX.sym("seed")
    for kind in ("imu", "dryden"):
        f = ca.Function("f", [sym], noise.stream_start(sym, kind))
        got = [float(x) for x in f(seed)]
        assert got == [float(x) for x in ref(kind, seed).s], (kind, seed)


@pytest.fixture(scope="module")
def fmus():
    build(SENSORS, (2, 3))
    return lambda name, fmi=2: paths.fmu_path(name, fmi)


MASTER_NEEDS = ["aerial", "dryden", "pid_aerial", "mixer_aerial", "wind_gust"]


@pytest.fixture(scope="module")
def master_fmus(fmus):
    build(MASTER_NEEDS, (2,))


@pytest.fixture
def master(master_fmus, monkeypatch):
    """run_scenario with the FMUs built once (master_fmus) and the per-run staleness check
    skipped (as in test_docs_commands), so each run costs its simulation, not source hashes."""
    from cyclo_cosim.toolchain import build as b
    from cyclo_cosim.scenario import run_scenario
    monkeypatch.setattr(b, "ensure_built", lambda path: None)
    return run_scenario


@pytest.fixture
def sensor(fmus, tmp_path_factory):
    made = []

    def make(name, fmi=2, **start):
        p = Plant(fmus(name, fmi), fmi, tmp_path_factory.getbasetemp(), start)
        made.append(p)
        return p
    yield make
    for p in made:
        p.close()


def _quat(rot):
    x, y, z, w = rot.as_quat()
    return dict(qw=w, qx=x, qy=y, qz=z)


@pytest.mark.parametrize("fmi", [2, 3])
def test_imu_equals_reference_on_a_known_trajectory(sensor, fmi):
    """Constant world acceleration, turning and banked: every sample equals
    R^T (a + g e_z) + bias + white noise computed here from the reference stream, and the
    outputs hold between samples (dt = 2 h)."""
    h, dt, seed = 0.005, 0.01, 7
    imu = sensor("sensor_imu", fmi, dt=dt, seed=seed)
    a = np.array([0.3, -0.2, 0.5])
    v0 = np.array([1.0, 0.5, -0.2])
    w = np.array([0.05, -0.02, 0.4])
    rs = ref("imu", seed)
    P = {k[4:]: PS[k] for k in PS if k.startswith("imu_")}
    b = None
    for k in range(200):
        t = k * h
        rot = Rotation.from_euler("ZYX", [0.4 * t, -0.05, 0.1 + 0.2 * t])
        out = imu.step(h, **dict(zip(("vx", "vy", "vz"), v0 + a * t)), **_quat(rot),
                       **dict(zip(("wx", "wy", "wz"), w)))
        if k % 2:
            assert out == last                                   # held between samples
            continue
        xi = rs.normals(12)
        if b is None:
            b = np.r_[P["acc_bias0_std"] * np.array(xi[3:6]),
                      P["gyro_bias0_std"] * np.array(xi[9:12])]
            f = rot.as_matrix().T @ np.array([0, 0, G])          # first sample: no dv yet
        else:
            b = b + np.r_[math.sqrt(P["acc_bias_rw_psd"] * dt) * np.array(xi[3:6]),
                          math.sqrt(P["gyro_bias_rw_psd"] * dt) * np.array(xi[9:12])]
            f = rot.as_matrix().T @ (a + np.array([0, 0, G]))
        acc = f + b[:3] + math.sqrt(P["acc_noise_psd"] / dt) * np.array(xi[0:3])
        gyro = w + b[3:] + math.sqrt(P["gyro_noise_psd"] / dt) * np.array(xi[6:9])
        np.testing.assert_allclose([out[f"acc_{c}"] for c in "xyz"], acc, rtol=0, atol=1e-9)
        np.testing.assert_allclose([out[f"gyro_{c}"] for c in "xyz"], gyro, rtol=0, atol=1e-12)
        np.testing.assert_allclose([out[f"acc_bias_{c}"] for c in "xyz"], b[:3], atol=1e-13)
        assert out["imu_count"] == k // 2 + 1
        last = out


def _run(p, h, n, **inputs):
    rows = [p.step(h, **inputs) for _ in range(n)]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def test_imu_hover_statistics(sensor):
    """Level hover at rest: acc = +g e_z + bias + white noise. The white part (output minus
    bias truth) has std sqrt(S / dt), is Gaussian (KS) and uncorrelated; bias increments have
    std sqrt(K^2 dt)."""
    h = dt = 0.005
    imu = sensor("sensor_imu", dt=dt, seed=3)
    n = 20000
    r = _run(imu, h, n)
    for kind, truth in (("acc", (0, 0, G)), ("gyro", (0, 0, 0))):
        for c, tv in zip("xyz", truth):
            white = r[f"{kind}_{c}"] - r[f"{kind}_bias_{c}"] - tv
            sd = math.sqrt(PS[f"imu_{kind}_noise_psd"] / dt)
            assert np.std(white) == pytest.approx(sd, rel=0.03), (kind, c)
            assert abs(np.mean(white)) < 4 * sd / math.sqrt(n)
            assert abs(np.corrcoef(white[1:], white[:-1])[0, 1]) < 4 / math.sqrt(n)
            assert stats.kstest(white / sd, "norm").pvalue > 1e-3
            db = np.diff(r[f"{kind}_bias_{c}"])
            assert np.std(db) == pytest.approx(math.sqrt(PS[f"imu_{kind}_bias_rw_psd"] * dt),
                                               rel=0.03)


def _scenario(tmp_path, name, body):
    p = tmp_path / f"{name}.toml"
    p.write_text(body.replace("FMUS", str(paths.FMU_DIR / "fmi2")))
    return p


CLOCK_GNSS = """
name = "gnss_clock"
connections = [{from = "clock.clock", to = "gnss.x", unit_check = false}]
[run]
start = 0.0
stop = 1.0
step = 0.02
[instances.clock]
fmu = "FMUS/wind_gust.fmu"
[instances.gnss]
fmu = "FMUS/sensor_gnss.fmu"
parameters = { dt = 0.1, latency_steps = LAT, pos_std_h = 0, pos_gm_std_h = 0 }
[record]
signals = ["clock.clock", "gnss.gnss_x", "gnss.gnss_count"]
"""


def test_gnss_rate_and_latency_through_the_master(master, tmp_path):
    """Noise off, x = time: gnss_x is the time of the fix. Fixes come every dt = 0.1 s and
    appear latency_steps steps later than without latency; the count steps with them."""
    run_scenario = master
    out = {}
    for lat in (0, 3):
        res = run_scenario(str(_scenario(tmp_path, f"g{lat}", CLOCK_GNSS.replace("LAT", str(lat)))))
        assert res.status == "ok"
        t, gx, cnt = res.times, res.column("gnss.gnss_x"), res.column("gnss.gnss_count")
        out[lat] = (t, gx, cnt)
        new = np.flatnonzero(np.diff(cnt)) + 1                  # rows where a fix appears
        assert np.all(np.diff(cnt)[new - 1] == 1)
        np.testing.assert_allclose(np.diff(t[new]), 0.1, atol=1e-12)     # 10 Hz
        np.testing.assert_allclose(np.diff(gx[new]), 0.1, atol=1e-12)    # one fix per 0.1 s
        # between fixes the output holds
        assert np.all(np.diff(gx)[np.diff(cnt) == 0] == 0)
        # age of the fix when it appears: latency steps. Gauss-Seidel steps the clock first, so
        # in its step t_k -> t_k+1 the sensor sees the clock's t_k+1 (docs/timing.md), and its
        # fix is out at t_k+1 when latency_steps = 0
        np.testing.assert_allclose(t[new] - gx[new], lat * 0.02, atol=1e-12)
    np.testing.assert_array_equal(out[3][1][3:], out[0][1][:-3])


def test_same_seed_same_bytes_other_seed_other_noise(master, tmp_path):
    run_scenario = master
    sc = paths.ROOT / "scenarios" / "sensors_hover.toml"
    run_scenario(str(sc), output=tmp_path / "a.csv", stop=1.0)
    run_scenario(str(sc), output=tmp_path / "b.csv", stop=1.0)
    run_scenario(str(sc), sets=["imu.seed=2"], output=tmp_path / "c.csv", stop=1.0)
    a, b2, c = ((tmp_path / f"{n}.csv").read_bytes() for n in "abc")
    assert a == b2
    import pandas as pd
    da, dc = pd.read_csv(tmp_path / "a.csv"), pd.read_csv(tmp_path / "c.csv")
    assert not np.array_equal(da["imu.acc_x"], dc["imu.acc_x"])
    np.testing.assert_array_equal(da["gnss.gnss_x"], dc["gnss.gnss_x"])   # other sensors same
    np.testing.assert_array_equal(da["turb.wind_x"], dc["turb.wind_x"])
    assert da["turb.wind_x"].std() > 0.01                                # turbulence is on
    # hovering level in the closed loop: the accelerometer reads about +g on body z
    # (body x reads the drag of the ~2.5 m/s turbulent wind, about 1 m/s2: physics, not noise)
    assert da["imu.acc_z"][1:].mean() == pytest.approx(G, abs=0.2)


@pytest.mark.parametrize("bad, state", [("gnss.dt=0.05", "dt_not_multiple_of_step"),
                                        ("gnss.dt=0.01", "dt_not_multiple_of_step"),
                                        ("gnss.seed=1.5", "seed_not_integer_0_to_2p20"),
                                        ("gnss.seed=-1", "seed_not_integer_0_to_2p20"),
                                        ("gnss.latency_steps=17", "latency_steps_out_of_range"),
                                        ("gnss.latency_steps=2.5", "latency_steps_out_of_range")])
def test_unusable_parameters_fail_the_first_step_naming_them(master, tmp_path, caplog, bad,
                                                            state):
    """dt not a whole multiple of the step (0.05 / 0.02, or shorter than the step), a seed
    that is no integer in range, a latency beyond the buffer: the run fails at t = 0 and the
    FMU's message names the guard."""
    res = master(str(_scenario(tmp_path, "bad", CLOCK_GNSS.replace("LAT", "0"))),
                       sets=[bad])
    assert res.status == "failed" and res.failure["instance"] == "gnss"
    assert res.failure["time"] == 0.0
    assert f"continuous state '{state}' is nan" in caplog.text


def test_streams_of_seeds_and_kinds_are_uncorrelated():
    """Different seeds, and the same seed in different sensor kinds, give uncorrelated
    sequences (and seed 0 vs 1 are 2^127 draws apart by construction). On the reference
    stream, which the models reproduce bit for bit (tests above)."""
    n = 20000
    seqs = {(k, s): np.array([r.uniform() for _ in range(n)]) for k in ("imu", "gnss")
            for s in (0, 1) for r in [ref(k, s)]}
    keys = list(seqs)
    for i in range(len(keys)):
        u = seqs[keys[i]]
        assert abs(u.mean() - 0.5) < 4 * math.sqrt(1 / 12 / n)
        assert stats.kstest(u, "uniform").pvalue > 1e-3
        for j in range(i + 1, len(keys)):
            assert abs(np.corrcoef(u, seqs[keys[j]])[0, 1]) < 4 / math.sqrt(n)


def _allan(x, dt, m):
    """Overlapping Allan variance of rate samples x at tau = m dt (IEEE Std 952 form)."""
    c = np.concatenate([[0.0], np.cumsum(x)]) * dt
    d = c[2 * m:] - 2 * c[m:-m] + c[:-2 * m]
    return np.mean(d ** 2) / (2 * (m * dt) ** 2)


def test_imu_allan_deviation_of_the_output_matches_white_noise_plus_random_walk(sensor):
    """From the accelerometer output alone (no bias truth): AVAR(tau) = S / tau + K^2 tau / 3
    for white noise of PSD S plus a bias random walk of PSD K^2. At tau = 1 s the random walk
    is 65 % of the total, so its presence is tested, not only the white part."""
    dt = 0.005
    imu = sensor("sensor_imu", dt=dt, seed=5)
    r = _run(imu, dt, 40000)
    S, K2 = PS["imu_acc_noise_psd"], PS["imu_acc_bias_rw_psd"]
    for c in "xyz":
        x = r[f"acc_{c}"] - (G if c == "z" else 0.0)
        for m, tol in ((2, 0.05), (20, 0.08), (200, 0.3)):
            tau = m * dt
            assert _allan(x, dt, m) == pytest.approx(S / tau + K2 * tau / 3, rel=tol), (c, m)


def _lagged(values, lat):
    return [None] * lat + values[:len(values) - lat] if lat else values


@pytest.mark.parametrize("fmi", [2, 3])
def test_gnss_equals_reference(sensor, fmi):
    """Fixes at 5 Hz on a moving truth: white + Gauss-Markov position error, velocity noise,
    latency 2 steps, all equal to the reference computation."""
    h, dt, seed, lat = 0.05, 0.2, 9, 2
    g = sensor("sensor_gnss", fmi, dt=dt, seed=seed, latency_steps=lat)
    P = {k[5:]: PS[k] for k in PS if k.startswith("gnss_")}
    phi = math.exp(-dt / P["pos_gm_tau"])
    rs = ref("gnss", seed)
    e, expect, outs = None, [], []
    for k in range(120):
        t = k * h
        p = np.array([3 * t, math.sin(t), 2 + 0.1 * t])
        v = np.array([3.0, math.cos(t), 0.1])
        outs.append(g.step(h, **dict(zip("xyz", p)), **dict(zip(("vx", "vy", "vz"), v))))
        if k % 4 == 0:
            xi = rs.normals(9)
            sd = np.array([P["pos_gm_std_h"]] * 2 + [P["pos_gm_std_v"]])
            e = sd * xi[3:6] if e is None else phi * e + sd * math.sqrt(1 - phi ** 2) * np.array(xi[3:6])
            fix = np.r_[p + e + np.array([P["pos_std_h"]] * 2 + [P["pos_std_v"]]) * xi[0:3],
                        v + np.array([P["vel_std_h"]] * 2 + [P["vel_std_v"]]) * xi[6:9],
                        k // 4 + 1]
        expect.append(fix)
    names = [f"gnss_{a}" for a in ("x", "y", "z", "vx", "vy", "vz")] + ["gnss_count"]
    for k, (o, ex) in enumerate(zip(outs, _lagged(expect, lat))):
        got = [o[n] for n in names]
        if ex is None:
            assert got == [0.0] * 7                               # nothing delivered yet
        else:
            np.testing.assert_allclose(got, ex, rtol=0, atol=1e-12, err_msg=str(k))


@pytest.mark.parametrize("name, kind", [("sensor_baro", "baro"), ("sensor_mag", "mag"),
                                        ("sensor_odometry", "odom")])
def test_baro_mag_odometry_equal_reference(sensor, name, kind):
    h, dt, seed = 0.02, 0.04, 21
    s = sensor(name, dt=dt, seed=seed)
    P = {k[len(kind) + 1:]: PS[k] for k in PS if k.startswith(kind + "_")}
    rs = ref(kind, seed)
    err = None
    for k in range(100):
        t = k * h
        truth = dict(z=5 + math.sin(t), yaw=3.0 * math.sin(0.7 * t), vx=2 * math.cos(t),
                     vy=1.0)
        inputs = {"baro": ["z"], "mag": ["yaw"], "odom": ["vx", "vy", "yaw"]}[kind]
        out = s.step(h, **{n: truth[n] for n in inputs})
        if k % 2:
            continue
        xi = rs.normals(2)
        if kind == "baro":
            phi = math.exp(-dt / P["gm_tau"])
            err = P["gm_std"] * xi[1] if err is None else \
                phi * err + P["gm_std"] * math.sqrt(1 - phi ** 2) * xi[1]
            want, got = truth["z"] + err + P["noise_std"] * xi[0], out["baro_z"]
        elif kind == "mag":
            err = P["bias_std"] * xi[1] if err is None else err
            a = truth["yaw"] + err + P["noise_std"] * xi[0]
            want, got = math.atan2(math.sin(a), math.cos(a)), out["mag_yaw"]
        else:
            err = P["scale_std"] * xi[1] if err is None else err
            u = truth["vx"] * math.cos(truth["yaw"]) + truth["vy"] * math.sin(truth["yaw"])
            want, got = (1 + err) * u + P["noise_std"] * xi[0], out["odom_speed"]
        assert got == pytest.approx(want, rel=0, abs=1e-12), k
        assert out[f"{kind}_count"] == k // 2 + 1


def test_baro_noise_and_drift_statistics(sensor):
    """At rest: sample-to-sample differences have std sqrt(2) noise_std (the drift barely
    moves in 20 ms); the drift truth has the stationary std gm_std (estimated over many
    correlation times with gm_tau shortened to 2 s) and the AR(1) coefficient exp(-dt/tau)."""
    s = sensor("sensor_baro", dt=0.02, seed=2, gm_tau=2.0)
    r = _run(s, 0.02, 30000, z=1.0)
    d = np.diff(r["baro_z"] - r["baro_drift"])
    assert np.std(d) == pytest.approx(math.sqrt(2) * PS["baro_noise_std"], rel=0.03)
    assert np.std(r["baro_drift"]) == pytest.approx(PS["baro_gm_std"], rel=0.1)
    x = r["baro_drift"]
    phi = np.dot(x[1:], x[:-1]) / np.dot(x[:-1], x[:-1])      # AR(1) least squares
    assert phi == pytest.approx(math.exp(-0.02 / 2.0), abs=4e-3)   # its std ~ 8e-4 here
