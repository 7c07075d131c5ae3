"""Wind source FMU: mean wind plus one discrete "1 - cosine" gust (the certification gust shape).

    wind(t) = mean + A s(t) d,   s(t) = (1 - cos(2 pi (t - t_start) / duration)) / 2
                                      for t_start <= t <= t_start + duration, else 0,
    d = (cos(elevation) cos(azimuth), cos(elevation) sin(azimuth), sin(elevation)),

so the gust rises smoothly from 0 to its peak ``amplitude`` A at ``t_start + duration / 2`` and
falls back to 0 at ``t_start + duration`` (continuous with a continuous first derivative; the
CS-25 / FAR 25.341 discrete gust ``U/2 (1 - cos(pi s / H))`` with gradient distance H = half the
gust length, here written in time for a hovering vehicle). Azimuth is measured from world +x
toward +y, elevation up from the horizontal plane; e.g. azimuth 0, elevation 0 blows along +x.

Outputs ``wind_x wind_y wind_z`` (world frame, m/s) connect to the aerial plant's inputs of the
same names. The Model API has no time symbol, so the FMU carries its own clock: a continuous
state ``clock`` with derivative 1 that starts at ``clock_start`` (set it to the scenario's start
time when that is not 0). No inputs, no direct feedthrough.
"""
import math

import casadi as ca

from cyclo_cosim.toolchain.model import Model


def define() -> Model:
    m = Model("wind_gust", description="mean wind + one discrete 1-cosine gust (world frame)",
              solver_step=1e-3)
    mean = [m.parameter(f"mean_{a}", 0.0, "m/s", f"mean wind {a} (world frame)") for a in "xyz"]
    amp = m.parameter("amplitude", 0.0, "m/s", "gust peak speed (along the gust direction)")
    azi = m.parameter("azimuth", 0.0, "rad", "gust direction: azimuth from +x toward +y")
    ele = m.parameter("elevation", 0.0, "rad", "gust direction: elevation above horizontal")
    t0 = m.parameter("t_start", 1.0, "s", "time the gust begins")
    dur = m.parameter("duration", 2.0, "s", "gust length in time (peak at t_start + duration/2)")
    c0 = m.parameter("clock_start", 0.0, "s", "clock value at the start (the scenario's start)")

    t = m.state("clock", start=c0, unit="s", description="time (derivative 1)")
    m.derivative("clock", 1)

    tau = (t - t0) / ca.fmax(dur, 1e-9)
    inside = ca.logic_and(ca.logic_and(tau >= 0, tau <= 1), dur > 0)
    shape = ca.if_else(inside, 0.5 * (1 - ca.cos(2 * math.pi * tau)), 0)
    gust = amp * shape
    d = ca.vertcat(ca.cos(ele) * ca.cos(azi), ca.cos(ele) * ca.sin(azi), ca.sin(ele))
    for i, a in enumerate("xyz"):
        m.output(f"wind_{a}", mean[i] + gust * d[i], "m/s", f"wind velocity {a} (world frame)")
    m.output("gust", gust, "m/s", "gust speed along its direction (0 outside the gust)")
    m.output("clock", t, "s", "the FMU's clock")
    return m
