"""Demo/test model for the master: a harmonic oscillator with no inputs (a signal source)."""
from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("demo_oscillator", description="x'' = -w^2 x; outputs x and v (no inputs)",
              solver_step=1e-3, model_exchange=True)
    w = m.parameter("w", 6.283185307179586, "rad/s", "angular frequency")
    a = m.parameter("amplitude", 1.0, "1", "initial x")
    x = m.state("x", start=a, unit="1")
    v = m.state("v", start=0.0, unit="1/s")
    m.derivative("x", v)
    m.derivative("v", -w * w * x)
    m.output("x", x, "1", "position")
    m.output("v", v, "1/s", "velocity")
    return m
