"""Wheel odometry FMU (land): forward speed from the wheel encoders, scale error and noise.

Truth from the vehicle bus: ``vx vy`` (world) and ``yaw``. At each sample (period ``dt``;
models_src/sensor_common.py):

    u = vx cos(yaw) + vy sin(yaw)                     (body-forward ground speed)
    odom_speed = (1 + k) u + noise_std xi,   k ~ N(0, scale_std^2) drawn at the first sample

``k`` is the wheel-radius / tyre scale error (constant over a run). Meaningful only while the
terrestrial plant holds the vehicle; in other modes it reports the projected bus velocity, and
the consumer (the estimator) uses it in the terrestrial mode only.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.sensor_common import Sampler, declare


def define():
    m = Model("sensor_odometry", description="wheel odometry forward speed: scale error + "
              "white noise, seeded (MRG32k3a)", solver_step=1.0)
    s = Sampler(m, "odom")
    P = declare(m, "sensors", "odom", ("noise_std", "scale_std"))
    vx = m.input("vx", 0.0, "m/s", "true velocity x (world), bus.vx")
    vy = m.input("vy", 0.0, "m/s", "true velocity y (world), bus.vy")
    yaw = m.input("yaw", 0.0, "rad", "true yaw, bus.yaw")
    xi = s.rng.normals(2)
    k, k_new = s.run_constant("scale", P["scale_std"], xi[1], "1", "scale error")
    u = vx * ca.cos(yaw) + vy * ca.sin(yaw)
    y = s.held("odom_speed_held", (1 + k_new) * u + P["noise_std"] * xi[0], "m/s",
               "last sample")
    m.output("odom_speed", y, "m/s", "measured forward speed (wheels)")
    m.output("odom_scale", k, "1", "scale error in the measurement (truth)")
    s.finish()
    return m
