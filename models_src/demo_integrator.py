"""Demo/test model for the master: integrator x' = u, y = x, and a step counter (Integer)."""
from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("demo_integrator", description="integrator y = x0 + int u dt; counts its steps",
              solver_step=1e-3)
    x0 = m.parameter("y0", 0.0, "1", "initial output")
    u = m.input("u", 0.0, "1", "input")
    x = m.state("x", start=x0, unit="1")
    n = m.state("n", start=0, discrete=True)
    m.derivative("x", u)
    m.update("n", n + 1)
    m.output("y", x, "1", "integral")
    m.output("steps", n, type="Integer", description="doStep calls so far")
    return m
