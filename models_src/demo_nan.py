"""Demo/test model for the master: a clock whose output turns NaN at t >= t_nan (fault test)."""
import casadi as ca

from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("demo_nan", description="y = time until t_nan, then NaN", solver_step=1e-3)
    t_nan = m.parameter("t_nan", 0.5, "s", "time from which y is NaN")
    t = m.state("t", start=0.0, unit="s")
    m.derivative("t", 1)
    m.output("y", ca.if_else(t >= t_nan - 1e-9, float("nan"), t), "s", "clock or NaN")
    return m
