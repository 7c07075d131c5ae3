"""IMU FMU: accelerometer (body specific force) and gyroscope (body rates), BMI088-class.

Truth from the vehicle bus: world velocity ``vx vy vz``, attitude ``qw qx qy qz`` (body ->
world), body rates ``wx wy wz``. At each sample (period ``dt``, models_src/sensor_common.py):

    f   = R(q)^T ((v - v_prev) / dt + g e_z)        specific force, body frame (z up: a
                                                     level vehicle at rest reads f = +g e_z)
    acc = f + b_a + sqrt(acc_noise_psd / dt) xi      b_a <- b_a + sqrt(acc_bias_rw_psd dt) xi'
    gyro = w + b_g + sqrt(gyro_noise_psd / dt) xi    b_g <- b_g + sqrt(gyro_bias_rw_psd dt) xi'

with xi, xi' independent N(0, 1) from the seeded stream. ``v_prev`` is the velocity of the
previous sample, so ``acc`` is the mean specific force over the last sample period (what a
delta-velocity IMU integrates); the first sample reads ``R^T g e_z`` (no previous velocity).
The biases start at the first sample from N(0, acc_bias0_std^2) / N(0, gyro_bias0_std^2) per
axis (turn-on residual) and then random-walk. White noise of one-sided PSD S sampled every dt
has variance S / dt; a random walk driven by PSD K^2 grows its variance by K^2 dt per sample.
The biases are outputs too (``acc_bias_*``, ``gyro_bias_*``: the truth an estimator's bias
states are compared with). Outputs hold between samples and are 0 before the first doStep.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.parameters import params
from models_src.sensor_common import Sampler, declare
from models_src.vehicle import quat_to_rot

NOISE = ("acc_noise_psd", "acc_bias_rw_psd", "acc_bias0_std", "gyro_noise_psd",
         "gyro_bias_rw_psd", "gyro_bias0_std")


def define():
    m = Model("sensor_imu", description="IMU: accelerometer + gyroscope, white noise + bias "
              "random walk, seeded (MRG32k3a)", solver_step=1.0)
    s = Sampler(m, "imu")
    P = declare(m, "sensors", "imu", NOISE)
    g = m.parameter("g", params("vehicle")["g"], "m/s2", "gravitational acceleration")
    v = ca.vertcat(*[m.input(f"v{a}", 0.0, "m/s", f"true velocity {a} (world), bus.v{a}")
                     for a in "xyz"])
    q = ca.vertcat(*[m.input(f"q{a}", 1.0 if a == "w" else 0.0, "1",
                             f"true attitude quaternion {a} (body -> world), bus.q{a}")
                     for a in "wxyz"])
    w = ca.vertcat(*[m.input(f"w{a}", 0.0, "rad/s", f"true body rate {a}, bus.w{a}")
                     for a in "xyz"])
    xi = s.rng.normals(12)
    v_prev = [s.held(f"v_prev_{a}", v[i], "m/s", f"velocity {a} at the last sample")
              for i, a in enumerate("xyz")]
    dv = ca.if_else(s.first, ca.DM.zeros(3), v - ca.vertcat(*v_prev))
    R = quat_to_rot(q)
    f = ca.mtimes(R.T, dv / s.dt + ca.vertcat(0, 0, g))
    for i, a in enumerate("xyz"):
        for kind, true, unit, runit in (("acc", f[i], "m/s2", "m/s2"),
                                        ("gyro", w[i], "rad/s", "rad/s")):
            j = (0 if kind == "acc" else 6) + i
            b = m.state(f"{kind}_bias_{a}", 0.0, runit, f"{kind} bias {a}", discrete=True)
            b_new = ca.if_else(s.first, P[f"{kind}_bias0_std"] * xi[j + 3],
                               b + ca.sqrt(P[f"{kind}_bias_rw_psd"] * s.dt) * xi[j + 3])
            m.update(f"{kind}_bias_{a}", ca.if_else(s.sample, b_new, b))
            meas = true + b_new + ca.sqrt(P[f"{kind}_noise_psd"] / s.dt) * xi[j]
            y = s.held(f"{kind}_{a}_held", meas, unit, f"{kind} {a} at the last sample")
            what = "specific force" if kind == "acc" else "angular rate"
            m.output(f"{kind}_{a}", y, unit, f"measured {what} {a} (body frame)")
            m.output(f"{kind}_bias_{a}", b, runit, f"{kind} bias {a} in the measurement "
                     "(truth, for estimator checks)")
    s.finish()
    return m
