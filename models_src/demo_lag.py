"""Demo/test model for the master: first-order lag x' = (u - x)/tau, y = x (no feedthrough)."""
from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("demo_lag", description="first-order lag, output is the state (no feedthrough)",
              solver_step=1e-3, model_exchange=True)
    tau = m.parameter("tau", 0.1, "s", "time constant")
    x0 = m.parameter("y0", 0.0, "1", "initial output")
    u = m.input("u", 0.0, "1", "input")
    x = m.state("x", start=x0, unit="1")
    m.derivative("x", (u - x) / tau)
    m.output("y", x, "1", "lag output")
    return m
