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


# Inputs of the surface (terrestrial, aquatic) path-following controllers.
SURFACE_INPUTS = [("x", "m"), ("y", "m"), ("yaw", "rad"), ("vx", "m/s"), ("vy", "m/s"),
                  ("x_ref", "m"), ("y_ref", "m"), ("yaw_ref", "rad"), ("speed_ref", "m/s")]


def line_of_sight(u, G):
    """Line-of-sight guidance along the reference's heading, shared by both surface modes.

    The along-track error speeds the vehicle up or slows it down (``k_s``); the cross-track
    error bends the commanded heading toward the path over the ``lookahead`` distance.
    Returns the commanded heading, the commanded speed (within ``v_max``) and the measured
    speed along the vehicle's heading.
    """
    psi_p = u["yaw_ref"]
    dx, dy = u["x_ref"] - u["x"], u["y_ref"] - u["y"]
    e_s = ca.cos(psi_p) * dx + ca.sin(psi_p) * dy
    e_n = -ca.sin(psi_p) * dx + ca.cos(psi_p) * dy
    psi_c = psi_p + ca.atan(e_n / G["lookahead"])
    v_c = sat(u["speed_ref"] + G["k_s"] * e_s, -G["v_max"], G["v_max"])
    v = ca.cos(u["yaw"]) * u["vx"] + ca.sin(u["yaw"]) * u["vy"]
    return psi_c, v_c, v
