"""Terrestrial path-following controller: heading + speed -> wheel (rotor) speeds omega1..4.

Why this structure: the skid-steer vehicle follows a *moving* reference point on a straight
segment (the FSM's x_ref, y_ref, with the segment heading as yaw_ref and its speed as
speed_ref). The errors are resolved along the path (along-track e_s, cross-track e_n):

    heading set-point  psi_c = yaw_ref + atan(e_n / lookahead)         (line-of-sight steering)
    speed set-point    v_c   = speed_ref + k_s e_s             (feed-forward + catch-up)
    wheel speed        v_w   = v_c + kp_v (v_c - v) + ki_v int(v_c - v)   (rolling resistance)
    yaw-rate set-point r_c   = k_yaw wrap(psi_c - psi), clamped to +-r_max
    left/right         u_L,R = v_w -/+ r_c chi W / 2,   omega = u / wheel_radius

Left = rotors 1, 3, right = rotors 2, 4 (docs/architecture.md). Commands are clamped to
+-omega_max; the speed integrator is clamped and frozen while the wheels saturate. Outputs are
discrete states (no feedthrough); 0 while ``active`` is 0.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.ctrl_util import (SURFACE_INPUTS, declare_gains, integrate, line_of_sight, sat,
                                  wrap)
from models_src.parameters import params

GAINS = {
    "k_s": (1.0, "1/s", "along-track error gain"),
    "lookahead": (2.0, "m", "line-of-sight look-ahead distance"),
    "k_yaw": (4.0, "1/s", "heading P gain"),
    "r_max": (2.0, "rad/s", "yaw-rate set-point limit"),
    "kp_v": (0.5, "1", "speed P gain"),
    "ki_v": (1.0, "1/s", "speed I gain"),
    "v_int_max": (0.5, "m/s", "speed integrator clamp"),
    "v_max": (4.0, "m/s", "speed set-point limit"),
}


def define():
    m = Model("pid_terrestrial", description="terrestrial path following: wheel speeds")
    P = params("terrestrial")
    W = m.parameter("W", P["W"], "m", "track width")
    chi = m.parameter("chi", P["chi"], "1", "skid-steer factor (model of the controller)")
    r_w = m.parameter("wheel_radius", P["wheel_radius"], "m", "wheel radius")
    w_max = m.parameter("omega_max", P["omega_max"], "rad/s", "rotor speed limit")
    G = declare_gains(m, GAINS)
    u = {n: m.input(n, 0.0, unit, f"{n}") for n, unit in SURFACE_INPUTS}
    active = m.input("active", 0.0, "1", "1: controller engaged, 0: outputs 0")
    h = m.h

    iv = m.state("i_v", 0.0, "m", "integral of the speed error", discrete=True)
    cmd = [m.state(f"omega{i}_cmd", 0.0, "rad/s", f"rotor {i} command", discrete=True)
           for i in range(1, 5)]

    psi = u["yaw"]
    psi_c, v_c, v = line_of_sight(u, G)
    e_v = v_c - v
    v_w = v_c + G["kp_v"] * e_v + G["ki_v"] * iv
    r_c = sat(G["k_yaw"] * wrap(psi_c - psi), -G["r_max"], G["r_max"])
    half = r_c * chi * W / 2
    left, right = (v_w - half) / r_w, (v_w + half) / r_w
    saturated = ca.fmax(ca.fabs(left), ca.fabs(right)) >= w_max
    frozen = ca.logic_and(saturated, e_v * v_w > 0)
    m.update("i_v", integrate(iv, e_v, h, G["v_int_max"] / ca.fmax(G["ki_v"], 1e-9),
                              active, frozen))
    on = active > 0.5
    for i, side in zip(range(1, 5), (left, right, left, right)):
        m.update(f"omega{i}_cmd", ca.if_else(on, sat(side, -w_max, w_max), 0))
        m.output(f"omega{i}", cmd[i - 1], "rad/s", f"rotor {i} (wheel) speed command")
    m.output("servo", 0.0, "rad", "servo command (neutral in terrestrial mode)")
    return m
