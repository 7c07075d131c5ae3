"""Demo/test model for the master: a static gain, y = k * u (direct feedthrough)."""
from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("demo_gain", description="static gain y = k*u (direct feedthrough)")
    k = m.parameter("k", 1.0, "1", "gain", tunable=True)
    u = m.input("u", 0.0, "1", "input")
    m.output("y", k * u, "1", "k * u")
    return m
