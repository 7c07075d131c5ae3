"""Test model for algebraic loops: y = k*u + b (direct feedthrough) and its integral."""
from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("affine", description="y = k*u + b; integral of y (to see rollbacks)",
              solver_step=1e-2)
    k = m.parameter("k", 1.0, "1", "gain", tunable=True)
    b = m.parameter("b", 0.0, "1", "offset", tunable=True)
    u = m.input("u", 0.0, "1", "input")
    x = m.state("x", start=0.0, unit="1")
    m.derivative("x", k * u + b)
    m.output("y", k * u + b, "1", "k*u + b")
    m.output("integral", x, "1", "integral of y")
    return m
