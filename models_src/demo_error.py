"""Demo/test model for the master: an integrator whose 25th doStep returns fmi2Error/fmi3Error."""
from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("demo_error", description="integrator; doStep number 25 fails", solver_step=1e-3)
    u = m.input("u", 0.0, "1", "input")
    x = m.state("x", start=0.0, unit="1")
    m.derivative("x", u)
    m.output("y", x, "1", "integral")
    m.c_after_step = "    if (c->s.steps >= 25) return 1;"
    return m
