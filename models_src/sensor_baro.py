"""Barometric altimeter FMU (MS5611 / BMP388-class): altitude with white noise and drift.

Truth from the vehicle bus: ``z`` (m, up). At each sample (period ``dt``;
models_src/sensor_common.py):

    baro_z = z + e + noise_std xi,   e <- phi e + gm_std sqrt(1 - phi^2) xi',  phi = exp(-dt / gm_tau)

``noise_std`` is the pressure noise expressed in height (data sheet RMS pressure noise divided
by rho g = 12.0 Pa/m at sea level); ``e`` a Gauss-Markov drift (temperature, weather), stationary
with std ``gm_std``, drawn from that distribution at the first sample; exact discretisation.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.sensor_common import Sampler, declare


def define():
    m = Model("sensor_baro", description="barometric altitude: white noise + Gauss-Markov "
              "drift, seeded (MRG32k3a)", solver_step=1.0)
    s = Sampler(m, "baro")
    P = declare(m, "sensors", "baro", ("noise_std", "gm_std", "gm_tau"))
    z = m.input("z", 0.0, "m", "true altitude (world z, up), bus.z")
    xi = s.rng.normals(2)
    phi = ca.exp(-s.dt / P["gm_tau"])
    e = m.state("drift", 0.0, "m", "Gauss-Markov altitude drift", discrete=True)
    e_new = ca.if_else(s.first, P["gm_std"] * xi[1],
                       phi * e + P["gm_std"] * ca.sqrt(1 - phi * phi) * xi[1])
    m.update("drift", ca.if_else(s.sample, e_new, e))
    y = s.held("baro_z_held", z + e_new + P["noise_std"] * xi[0], "m", "last sample")
    m.output("baro_z", y, "m", "barometric altitude (m, up)")
    m.output("baro_drift", e, "m", "drift in the measurement (truth, for estimator checks)")
    s.finish()
    return m
