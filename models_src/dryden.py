"""Dryden turbulence FMU (MIL-F-8785C low-altitude form): mean wind + turbulence, world frame.

Outputs ``wind_x wind_y wind_z`` (m/s, world) like models_src/wind_gust.py, so it plugs into
``aerial.wind_*``. Inputs: the vehicle's altitude ``z`` and ground velocity ``vx vy vz`` (from
the bus), which set the scales and the speed at which the vehicle crosses the frozen field.

Standard (MIL-F-8785C sec. 3.7.2 / MIL-HDBK-1797, low altitude, h in ft, 10 <= h <= 1000):

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

W20 = wind speed at 20 ft (6 m), parameter ``w20`` (light 15 kt = 7.7 m/s, moderate 30 kt =
15.4 m/s, severe 45 kt = 23.2 m/s). Spatial spectra (Omega in rad/m, one-sided, integral =
sigma^2):

    Phi_u = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
    Phi_v = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2     (w alike)

Taylor's frozen field crossed at speed V (m/s) gives the temporal spectra (omega = V Omega,
Phi_t(omega) = Phi(omega / V) / V). V = max(|v - mean|, v_min): the vehicle's speed relative
to the mean wind, bounded below so a hovering vehicle in calm air still sees a slowly varying
field (``v_min``, documented approximation). Altitude is clamped to 10 .. 1000 ft (the
standard's low-altitude range; the medium/high-altitude form is not modelled).

Shaping filters with T = L / V, driven by unit white noise: u: sigma_u sqrt(2T) / (1 + T s);
v, w: sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2 = sigma sqrt(T) (sqrt(3)/(1+Ts) +
(1-sqrt(3))/(1+Ts)^2). States are normalised (z = sqrt(T) x) so their stationary covariance
does not depend on T: u: z <- phi z + sqrt(1 - phi^2) xi, phi = exp(-r), r = dt / T;
v, w: two cascaded lags z1, z2 with y = sigma (sqrt(3) z1 + (1 - sqrt(3)) z2),

    z <- e^{-r} [[1, 0], [r, 1]] z + chol(Q) xi,   Q = int_0^r e^{-2s} [[1, s], [s, s^2]] ds

(the exact discretisation of the linear SDE: the samples have exactly the continuous process's
autocovariance; stationary covariance [[1/2, 1/4], [1/4, 1/4]], variance of y = sigma^2).
Coefficients are re-evaluated at each sample from the current altitude and V (frozen over the
sample). The first sample draws the states from the stationary distribution. Turbulence axes:
u along the horizontal mean wind (world x when there is none), v horizontal to its left, w up.
Sampled every ``dt`` (a whole multiple of the step) and held; seeded (substream "dryden").
Before the first sample the wind outputs are the mean wind (turbulence 0).
"""
import math

import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.sensor_common import Sampler, declare

FT = 0.3048
SQ3 = math.sqrt(3.0)


def scales(h_m, w20):
    """(L_u, L_w, sigma_u, sigma_w) in m and m/s of the low-altitude Dryden model at h_m (m)."""
    h = ca.fmin(ca.fmax(h_m / FT, 10.0), 1000.0)
    den = 0.177 + 0.000823 * h
    L_u = h / den ** 1.2 * FT
    L_w = h * FT
    s_w = 0.1 * w20
    return L_u, L_w, s_w / den ** 0.4, s_w


def _integrals(r):
    """int_0^r e^{-2s} s^k ds for k = 0, 1, 2 (series below r = 0.05, where the closed forms
    cancel)."""
    e = ca.exp(-2 * r)
    closed = ((1 - e) / 2, (1 - e * (1 + 2 * r)) / 4, (1 - e * (1 + 2 * r + 2 * r * r)) / 4)
    series = []
    for k in range(3):
        s, term = 0, 1.0
        for n in range(10):
            s = s + term * r ** (n + k + 1) / (n + k + 1)
            term = term * (-2.0) / (n + 1)
        series.append(s)
    return [ca.if_else(r < 0.05, a, b) for a, b in zip(series, closed)]


def second_order_step(z1, z2, r, xi1, xi2):
    """One exact step of the normalised second-order Dryden filter (module docstring)."""
    q11, q12, q22 = _integrals(r)
    l11 = ca.sqrt(q11)
    l21 = q12 / l11
    l22 = ca.sqrt(ca.fmax(q22 - l21 * l21, 0))
    e = ca.exp(-r)
    return e * z1 + l11 * xi1, e * (r * z1 + z2) + l21 * xi1 + l22 * xi2


def define():
    m = Model("dryden", description="Dryden turbulence (MIL-F-8785C low altitude) + mean wind, "
              "world frame, seeded (MRG32k3a)", solver_step=1.0)
    s = Sampler(m, "dryden", section="dryden")
    P = declare(m, "dryden", "dryden", ("w20", "v_min"))
    mean = [m.parameter(f"mean_{a}", 0.0, "m/s", f"mean wind {a} at the vehicle (world)")
            for a in "xyz"]
    z = m.input("z", 0.0, "m", "vehicle altitude above ground (bus.z)")
    v = [m.input(f"v{a}", 0.0, "m/s", f"vehicle ground velocity {a} (world), bus.v{a}")
         for a in "xyz"]
    rel = ca.vertcat(*[v[i] - mean[i] for i in range(3)])
    V = ca.fmax(ca.norm_2(rel), P["v_min"])
    L_u, L_w, s_u, s_w = scales(z, P["w20"])
    xi = s.rng.normals(5)
    # u: first order
    zu = m.state("z_u", 0.0, "1", "normalised u filter state", discrete=True)
    phi = ca.exp(-s.dt * V / L_u)
    zu_new = ca.if_else(s.first, xi[0], phi * zu + ca.sqrt(1 - phi * phi) * xi[0])
    m.update("z_u", ca.if_else(s.sample, zu_new, zu))
    turb = {"u": s_u * zu_new}
    # v, w: second order, stationary start: z1 = xi_a / sqrt(2), z2 = (xi_a + xi_b) / (2 sqrt 2)
    for c, L, sig, (i, j) in (("v", L_u, s_u, (1, 2)), ("w", L_w, s_w, (3, 4))):
        z1 = m.state(f"z_{c}1", 0.0, "1", f"normalised {c} filter state 1", discrete=True)
        z2 = m.state(f"z_{c}2", 0.0, "1", f"normalised {c} filter state 2", discrete=True)
        n1, n2 = second_order_step(z1, z2, s.dt * V / L, xi[i], xi[j])
        st1 = xi[i] / math.sqrt(2)
        st2 = (xi[i] + xi[j]) / (2 * math.sqrt(2))
        n1, n2 = ca.if_else(s.first, st1, n1), ca.if_else(s.first, st2, n2)
        m.update(f"z_{c}1", ca.if_else(s.sample, n1, z1))
        m.update(f"z_{c}2", ca.if_else(s.sample, n2, z2))
        turb[c] = sig * (SQ3 * n1 + (1 - SQ3) * n2)
    mh = ca.sqrt(mean[0] ** 2 + mean[1] ** 2)
    cpsi = ca.if_else(mh > 0, mean[0] / ca.fmax(mh, 1e-300), 1.0)
    spsi = ca.if_else(mh > 0, mean[1] / ca.fmax(mh, 1e-300), 0.0)
    world = (mean[0] + cpsi * turb["u"] - spsi * turb["v"],
             mean[1] + spsi * turb["u"] + cpsi * turb["v"],
             mean[2] + turb["w"])
    for i, a in enumerate("xyz"):
        y = s.held(f"wind_{a}_held", world[i], "m/s", f"wind {a} at the last sample",
                   start=mean[i])
        m.output(f"wind_{a}", y, "m/s", f"wind velocity {a} (world): mean + turbulence")
    for c in "uvw":
        y = s.held(f"turb_{c}_held", turb[c], "m/s", f"turbulence {c} at the last sample")
        m.output(f"turb_{c}", y, "m/s", f"turbulence component {c} (u along the mean wind, "
                 "v left of it, w up)")
    for name, e, unit, desc in (("sigma_u", s_u, "m/s", "intensity of u and v"),
                                ("sigma_w", s_w, "m/s", "intensity of w"),
                                ("L_u", L_u, "m", "scale length of u and v"),
                                ("L_w", L_w, "m", "scale length of w"),
                                ("airspeed", V, "m/s", "speed through the frozen field V")):
        y = s.held(f"{name}_held", e, unit, f"{desc} at the last sample")
        m.output(name, y, unit, f"{desc} (at the last sample)")
    s.finish()
    return m
