"""Small CasADi building blocks shared by the controller models (no ``define()``: not an FMU).

Controllers compute everything in the FMU's ``update`` (once per communication step) and expose
their commands as discrete states, so their outputs do not depend on inputs directly: no
controller adds direct feedthrough to the co-simulation graph, and what is read is the same no
matter when the master reads it.
"""
import casadi as ca


def sat(x, lo, hi):
    """Clamp ``x`` to [lo, hi]."""
    return ca.fmin(ca.fmax(x, lo), hi)


def wrap(a):
    """Angle wrapped to (-pi, pi]: heading errors take the short way round."""
    return ca.atan2(ca.sin(a), ca.cos(a))


def integrate(i, e, h, limit, active, frozen=0):
    """Anti-windup integrator: clamped to +-limit, frozen while ``frozen`` (output saturated in
    the direction of the error), reset to zero while the controller is not ``active``."""
    i1 = ca.if_else(frozen, i, sat(i + e * h, -limit, limit))
    return ca.if_else(active > 0.5, i1, 0)


def saturating(u_unsat, lo, hi, e):
    """True when the output is saturated and the error would drive it further (freeze I)."""
    return ca.logic_or(ca.logic_and(u_unsat >= hi, e > 0), ca.logic_and(u_unsat <= lo, e < 0))


def declare_gains(m, gains):
    """Declare ``{name: (value, unit, description)}`` as tunable parameters; return symbols."""
    return {k: m.parameter(k, v, unit, desc, ) for k, (v, unit, desc) in gains.items()}
