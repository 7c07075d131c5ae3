"""Demo/test model for sensitivity studies: the Ishigami function (Ishigami & Homma 1990),
y = sin(x1) + a sin(x2)^2 + b x3^4 sin(x1), whose Sobol' indices are known in closed form (x_i
uniform on [-pi, pi]; a = 7, b = 0.1: S1 = 0.314, 0.442, 0; ST = 0.558, 0.442, 0.244).

Each argument is a parameter plus an input (x_i = p_i + u_i, inputs 0 by default): a sweep
varies the parameters, one run per point; a scenario with an input table drives thousands of
points through one run (one communication step per point). tests/test_sensitivity.py checks
the sweep + SALib pipeline against the closed form both ways. Static output (direct
feedthrough), so one communication step is a complete run."""
import casadi as ca

from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("demo_ishigami", description="Ishigami function of (x1, x2, x3) = parameters + "
              "inputs")
    x = [m.parameter(f"x{i}", 0.0, "1", f"argument {i} (swept; plus input u{i})")
         + m.input(f"u{i}", 0.0, "1", f"added to parameter x{i} (point-per-step tables)")
         for i in (1, 2, 3)]
    a = m.parameter("a", 7.0, "1", "weight of sin(x2)^2")
    b = m.parameter("b", 0.1, "1", "weight of x3^4 sin(x1)")
    m.output("y", ca.sin(x[0]) + a * ca.sin(x[1]) ** 2 + b * x[2] ** 4 * ca.sin(x[0]), "1",
             "Ishigami function")
    return m
