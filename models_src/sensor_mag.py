"""Magnetometer / yaw sensor FMU: heading with a constant offset and white noise.

Truth from the vehicle bus: ``yaw`` (rad). At each sample (period ``dt``;
models_src/sensor_common.py):

    mag_yaw = wrap(yaw + b + noise_std xi),   b ~ N(0, bias_std^2) drawn at the first sample

``b`` is the heading offset left after hard/soft-iron calibration and from local field
disturbance (constant over a run); wrap to (-pi, pi]. The heading is what a tilt-compensated
3-axis magnetometer gives after declination correction; the FMU models that output directly.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.sensor_common import Sampler, declare
from models_src.vehicle import wrap_angle


def define():
    m = Model("sensor_mag", description="magnetometer heading: offset + white noise, seeded "
              "(MRG32k3a)", solver_step=1.0)
    s = Sampler(m, "mag")
    P = declare(m, "sensors", "mag", ("noise_std", "bias_std"))
    yaw = m.input("yaw", 0.0, "rad", "true yaw (Z-Y-X Euler), bus.yaw")
    xi = s.rng.normals(2)
    b, b_new = s.run_constant("offset", P["bias_std"], xi[1], "rad", "heading offset")
    y = s.held("mag_yaw_held", wrap_angle(yaw + b_new + P["noise_std"] * xi[0]), "rad",
               "last sample")
    m.output("mag_yaw", y, "rad", "measured heading (rad, wrapped to (-pi, pi])")
    m.output("mag_offset", b, "rad", "offset in the measurement (truth, for estimator checks)")
    s.finish()
    return m
