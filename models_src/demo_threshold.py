"""Demo/test model for the master: Boolean comparator and Integer counter of rising edges.

``above = u > level`` is direct feedthrough (Boolean output); ``count`` counts the steps at
whose start ``enable`` (Boolean input) was true, so Boolean and Integer signals both cross the
master.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model


def define():
    m = Model("demo_threshold", description="above = u > level; count of enabled steps")
    level = m.parameter("level", 0.0, "1", "threshold")
    u = m.input("u", 0.0, "1", "compared input")
    enable = m.input("enable", 0, type="Boolean", description="count this step")
    n = m.state("n", start=0, discrete=True)
    m.update("n", n + ca.if_else(enable, 1, 0))
    m.output("above", u > level, type="Boolean", description="u > level")
    m.output("count", n, type="Integer", description="enabled steps so far")
    return m
