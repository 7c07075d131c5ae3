"""Dryden turbulence FMU (models_src/dryden.py) against the standard and against scipy.

Independent computations: the MIL-F-8785C scale lengths and intensities written again here in
feet; the exact discretisation by Van Loan's method (scipy.linalg.expm of the block matrix,
not the closed-form integrals of the model); the noise from the integer MRG32k3a reference of
test_sensors; the output spectrum by scipy.signal.welch against the analytic Dryden spectra.
"""
import math

import numpy as np
import pytest
from scipy import linalg, signal

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build
from test_plants import Plant
from test_sensors import ref


@pytest.fixture(scope="module")
def fmus():
    build(["dryden"], (2, 3))
    return lambda fmi=2: paths.fmu_path("dryden", fmi)


@pytest.fixture
def dryden(fmus, tmp_path_factory):
    made = []

    def make(fmi=2, **start):
        p = Plant(fmus(fmi), fmi, tmp_path_factory.getbasetemp(), start)
        made.append(p)
        return p
    yield make
    for p in made:
        p.close()


def standard(h_m, w20):
    """MIL-F-8785C low altitude: (L_u, L_w, sigma_u, sigma_w), feet inside, metres out."""
    h = min(max(h_m / 0.3048, 10.0), 1000.0)
    L_u_ft = h / (0.177 + 0.000823 * h) ** 1.2
    sigma_w = 0.1 * w20
    return L_u_ft * 0.3048, h * 0.3048, sigma_w / (0.177 + 0.000823 * h) ** 0.4, sigma_w


@pytest.mark.parametrize("z", [0.0, 3.048, 20.0, 150.0, 400.0])
def test_scales_and_intensities_follow_the_standard(dryden, z):
    d = dryden(w20=7.72)
    out = d.step(0.02, z=z)
    L_u, L_w, s_u, s_w = standard(z, 7.72)
    assert out["L_u"] == pytest.approx(L_u, rel=1e-12) and out["L_w"] == pytest.approx(L_w)
    assert out["sigma_u"] == pytest.approx(s_u, rel=1e-12)
    assert out["sigma_w"] == pytest.approx(0.772, rel=1e-12)


def test_mean_wind_before_the_first_sample_and_held_between_samples(dryden):
    d = dryden(w20=7.72, dt=0.04, mean_x=2.0, mean_y=-1.0, mean_z=0.3)
    assert [d.get(f"wind_{a}")[f"wind_{a}"] for a in "xyz"] == [2.0, -1.0, 0.3]
    a = d.step(0.02, z=10.0)
    b = d.step(0.02, z=10.0)
    c = d.step(0.02, z=10.0)
    assert a == b and c != b and a["wind_x"] != 2.0 and a["dryden_count"] == 1


def _van_loan(A, B, dt):
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -A, B @ B.T, A.T
    F = linalg.expm(M * dt)
    Phi = F[n:, n:].T
    return Phi, Phi @ F[:n, n:]


@pytest.mark.parametrize("fmi", [2, 3])
def test_exact_discretisation_equals_van_loan_with_the_reference_noise(dryden, fmi):
    """Mean wind (3, 4, 0.5), vehicle moving: every sample equals the Van Loan discretised
    shaping filters fed by the reference stream, rotated into the mean-wind axes."""
    h, dt, seed, w20 = 0.01, 0.02, 11, 15.4
    mean = np.array([3.0, 4.0, 0.5])
    vel = np.array([-6.0, 2.0, 1.0])
    z = 12.0
    d = dryden(fmi, dt=dt, seed=seed, w20=w20, mean_x=mean[0], mean_y=mean[1], mean_z=mean[2])
    V = np.linalg.norm(vel - mean)
    L_u, L_w, s_u, s_w = standard(z, w20)
    models = {}
    for c, L in (("u", L_u), ("v", L_u), ("w", L_w)):
        T = L / V
        if c == "u":
            models[c] = _van_loan(np.array([[-1 / T]]), np.array([[math.sqrt(2 / T)]]), dt)
        else:
            models[c] = _van_loan(np.array([[-1 / T, 0], [1 / T, -1 / T]]),
                                  np.array([[1 / math.sqrt(T)], [0]]), dt)
    rs = ref("dryden", seed)
    st = None
    psi = math.atan2(mean[1], mean[0])
    for k in range(300):
        out = d.step(h, z=z, vx=vel[0], vy=vel[1], vz=vel[2])
        if k % 2:
            continue
        xi = rs.normals(5)
        if st is None:
            st = {"u": np.array([xi[0]]),
                  "v": np.array([xi[1] / math.sqrt(2), (xi[1] + xi[2]) / (2 * math.sqrt(2))]),
                  "w": np.array([xi[3] / math.sqrt(2), (xi[3] + xi[4]) / (2 * math.sqrt(2))])}
        else:
            for c, e in (("u", [xi[0]]), ("v", xi[1:3]), ("w", xi[3:5])):
                Phi, Q = models[c]
                st[c] = Phi @ st[c] + np.linalg.cholesky(Q) @ np.array(e)
        u = s_u * st["u"][0]
        v = s_u * (math.sqrt(3) * st["v"][0] + (1 - math.sqrt(3)) * st["v"][1])
        w = s_w * (math.sqrt(3) * st["w"][0] + (1 - math.sqrt(3)) * st["w"][1])
        np.testing.assert_allclose([out["turb_u"], out["turb_v"], out["turb_w"]], [u, v, w],
                                   rtol=1e-9, atol=1e-12)
        world = mean + np.array([math.cos(psi) * u - math.sin(psi) * v,
                                 math.sin(psi) * u + math.cos(psi) * v, w])
        np.testing.assert_allclose([out[f"wind_{a}"] for a in "xyz"], world, rtol=1e-9,
                                   atol=1e-12)
        assert out["airspeed"] == pytest.approx(V, rel=1e-14)


def dryden_psd(f, sigma, L, V, kind):
    """One-sided temporal PSD (units^2/Hz) of the Dryden spectra (module docstring of
    models_src/dryden.py), ∫_0^inf = sigma^2."""
    Om = 2 * math.pi * f / V
    if kind == "u":
        phi = sigma ** 2 * 2 * L / math.pi / (1 + (L * Om) ** 2)
    else:
        phi = sigma ** 2 * L / math.pi * (1 + 3 * (L * Om) ** 2) / (1 + (L * Om) ** 2) ** 2
    return 2 * math.pi * phi / V


def test_spectrum_and_variance_match_the_dryden_model(dryden):
    """10 ft, 40 m/s through the field, moderate turbulence: 2000 s at 50 Hz. Welch PSD of
    each component within 15 % of the analytic Dryden PSD (log-spaced bands, 0.1-5 Hz, where
    aliasing at fs = 50 Hz is < 2 %; measured ratios 0.93-1.06) and
    variances within 12 % of sigma^2 (the estimator's own spread is ~3.5 % for u)."""
    dt, z, V, w20 = 0.02, 3.048, 40.0, 15.4
    d = dryden(dt=dt, seed=4, w20=w20)
    n = 100_000
    vals = {c: np.empty(n) for c in "uvw"}
    for k in range(n):
        out = d.step(dt, z=z, vx=V)
        for c in "uvw":
            vals[c][k] = out[f"turb_{c}"]
    L_u, L_w, s_u, s_w = standard(z, w20)
    for c, L, sig in (("u", L_u, s_u), ("v", L_u, s_u), ("w", L_w, s_w)):
        x = vals[c]
        assert np.var(x) == pytest.approx(sig ** 2, rel=0.12), c
        f, p = signal.welch(x, fs=1 / dt, nperseg=4096)
        edges = np.geomspace(0.1, 5.0, 7)      # >= 8 Welch bins per band
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = (f >= lo) & (f < hi)
            model = np.mean([dryden_psd(fi, sig, L, V, "u" if c == "u" else "vw")
                             for fi in f[sel]])
            assert np.mean(p[sel]) == pytest.approx(model, rel=0.15), (c, lo, hi)
