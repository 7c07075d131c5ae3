"""GNSS-like position and velocity FMU (u-blox M8/M9-class receiver), with latency.

Truth from the vehicle bus: ``x y z vx vy vz`` (world). At each fix (period ``dt``, 5-10 Hz;
models_src/sensor_common.py):

    gnss_p = p + e + sigma_p xi           per axis, sigma_p = pos_std_h (x, y) or pos_std_v (z)
    e     <- phi e + sigma_gm sqrt(1 - phi^2) xi',   phi = exp(-dt / pos_gm_tau)
    gnss_v = v + vel_std_h|v xi''

``e`` is a first-order Gauss-Markov position error (the slowly wandering part of a real fix:
atmosphere, multipath), stationary with standard deviation ``pos_gm_std_h`` / ``pos_gm_std_v``
(it starts from that distribution at the first fix); the discretisation is exact for any dt.
The white part is the fix-to-fix scatter. Latency: the fix and ``gnss_count`` come out
``latency_steps`` communication steps after a sensor without latency would show them (a shift
register of ``MAX_LATENCY_STEPS`` + 1 slots; ``latency_steps`` must be an integer in
0 .. MAX_LATENCY_STEPS, else the first doStep fails naming ``latency_steps_out_of_range``: a
latency of 2.6 steps is refused, not rounded).
``gnss_count`` increments when a new fix appears at the output. Outputs are 0 before the first
fix reaches the output (``gnss_count`` = 0).
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.sensor_common import Sampler, declare

MAX_LATENCY_STEPS = 16
NOISE = ("pos_std_h", "pos_std_v", "pos_gm_std_h", "pos_gm_std_v", "pos_gm_tau", "vel_std_h",
         "vel_std_v", "latency_steps")


def define():
    m = Model("sensor_gnss", description="GNSS position + velocity fixes: white + Gauss-Markov "
              "error, latency, seeded (MRG32k3a)", solver_step=1.0)
    s = Sampler(m, "gnss", count_output=False)
    P = declare(m, "sensors", "gnss", NOISE)
    lat = P["latency_steps"]
    m.state("latency_steps_out_of_range", 0.0, "1",
            f"NaN (doStep fails) unless latency_steps is an integer 0 .. {MAX_LATENCY_STEPS}")
    m.derivative("latency_steps_out_of_range", 0)
    m.update("latency_steps_out_of_range",
             ca.if_else(ca.logic_and(ca.logic_and(lat >= 0, lat <= MAX_LATENCY_STEPS),
                                     lat == ca.floor(lat)), 0.0, float("nan")))
    p = [m.input(a, 0.0, "m", f"true position {a} (world), bus.{a}") for a in "xyz"]
    v = [m.input(f"v{a}", 0.0, "m/s", f"true velocity {a} (world), bus.v{a}") for a in "xyz"]
    xi = s.rng.normals(9)
    phi = ca.exp(-s.dt / P["pos_gm_tau"])
    signals = []
    for i, a in enumerate("xyz"):
        hv = "h" if a in "xy" else "v"
        e = m.state(f"pos_gm_{a}", 0.0, "m", f"Gauss-Markov position error {a}",
                    discrete=True)
        sg = P[f"pos_gm_std_{hv}"]
        e_new = ca.if_else(s.first, sg * xi[3 + i],
                           phi * e + sg * ca.sqrt(1 - phi * phi) * xi[3 + i])
        m.update(f"pos_gm_{a}", ca.if_else(s.sample, e_new, e))
        fix_p = s.held(f"fix_{a}", p[i] + e_new + P[f"pos_std_{hv}"] * xi[i], "m",
                       f"position {a} of the last fix")
        fix_v = s.held(f"fix_v{a}", v[i] + P[f"vel_std_{hv}"] * xi[6 + i], "m/s",
                       f"velocity {a} of the last fix")
        signals += [(f"gnss_{a}", fix_p, "m", f"GNSS position {a} (world)"),
                    (f"gnss_v{a}", fix_v, "m/s", f"GNSS velocity {a} (world)")]
    signals.append(("gnss_count", s.count, "1", "number of fixes delivered (increments at each "
                    "new fix at the output)"))
    for name, held, unit, desc in signals:
        buf = [m.state(f"{name}_d{j}", 0.0, unit, f"{name} {j} steps ago", discrete=True)
               for j in range(1, MAX_LATENCY_STEPS + 1)]
        m.update(f"{name}_d1", held)
        for j in range(2, MAX_LATENCY_STEPS + 1):
            m.update(f"{name}_d{j}", buf[j - 2])
        out = buf[-1]
        for j in range(MAX_LATENCY_STEPS - 1, 0, -1):
            out = ca.if_else(lat == j, buf[j - 1], out)
        out = ca.if_else(lat == 0, held, out)
        m.output(name, out, unit, f"{desc}, latency_steps late")
    s.finish()
    return m
