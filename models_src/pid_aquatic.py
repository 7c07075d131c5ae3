"""Aquatic path-following controller: heading -> steering servo, speed -> rear rotors 3, 4.

Why this structure: on water only the rear rotors push (paper III-A, aquatic driving) and the
servo is the steering angle phi, with yaw rate ~ v tan(phi) / W (paper eq. 5). As on land the
vehicle follows the FSM's moving reference along a segment (along-track e_s, cross-track e_n):

    psi_c = yaw_ref + atan(e_n / lookahead),   v_c = speed_ref + k_s e_s
    surge force  F = d1 v_c + d2 v_c |v_c|  +  (m + m_a)(kp_v e_v + ki_v int(e_v))
                 (drag feed-forward from the plant's drag law + PI on the speed error)
    rotor speed  omega3 = omega4 = sign(F) sqrt(|F| / (2 k_w))     (F = k_w Omega |Omega|)
    steering     phi = atan(W r_c / max(v, v_min)),  r_c = k_yaw wrap(psi_c - psi)

phi is clamped to +-servo_max and the rotors to +-omega_max_water (the speed integrator freezes
while they saturate). Rotors 1, 2 get 0. Outputs are discrete states; 0 while ``active`` is 0.
"""
import casadi as ca

from cyclo_cosim.fmu_build.model import Model
from models_src.ctrl_util import (SURFACE_INPUTS, declare_gains, integrate, line_of_sight, sat,
                                  wrap)
from models_src.parameters import params

GAINS = {
    "k_s": (0.5, "1/s", "along-track error gain"),
    "lookahead": (2.0, "m", "line-of-sight look-ahead distance"),
    "k_yaw": (1.5, "1/s", "heading P gain"),
    "r_max": (1.0, "rad/s", "yaw-rate set-point limit"),
    "v_min": (0.2, "m/s", "speed floor in the steering law"),
    "kp_v": (2.0, "1/s", "speed P gain"),
    "ki_v": (0.5, "1/s2", "speed I gain"),
    "a_int_max": (1.0, "m/s2", "clamp of the speed integral term"),
    "v_max": (1.1, "m/s", "speed set-point limit"),
}


def define():
    m = Model("pid_aquatic", description="aquatic path following: steering servo, rear rotors")
    P = params("aquatic")
    pm = {n: m.parameter(n, P[n], unit, f"plant model: {n}") for n, unit in (
        ("mass", "kg"), ("added_mass_x", "kg"), ("W", "m"), ("k_w", "N.s2/rad2"),
        ("d1", "N.s/m"), ("d2", "N.s2/m2"), ("servo_max", "rad"), ("omega_max_water", "rad/s"))}
    G = declare_gains(m, GAINS)
    u = {n: m.input(n, 0.0, unit, f"{n}") for n, unit in SURFACE_INPUTS}
    active = m.input("active", 0.0, "1", "1: controller engaged, 0: outputs 0")
    h = m.h

    iv = m.state("i_v", 0.0, "m", "integral of the speed error", discrete=True)
    w_cmd = m.state("omega_rear_cmd", 0.0, "rad/s", "rear rotor command", discrete=True)
    phi_cmd = m.state("servo_cmd", 0.0, "rad", "steering command", discrete=True)

    psi = u["yaw"]
    psi_c, v_c, v = line_of_sight(u, G)
    e_v = v_c - v
    force = (pm["d1"] * v_c + pm["d2"] * v_c * ca.fabs(v_c)
             + (pm["mass"] + pm["added_mass_x"]) * (G["kp_v"] * e_v + G["ki_v"] * iv))
    w_raw = ca.sign(force) * ca.sqrt(ca.fabs(force) / (2 * pm["k_w"]))
    w_max = pm["omega_max_water"]
    frozen = ca.logic_and(ca.fabs(w_raw) >= w_max, e_v * force > 0)
    r_c = sat(G["k_yaw"] * wrap(psi_c - psi), -G["r_max"], G["r_max"])
    phi = sat(ca.atan(pm["W"] * r_c / ca.fmax(v, G["v_min"])), -pm["servo_max"], pm["servo_max"])
    on = active > 0.5
    m.update("i_v", integrate(iv, e_v, h, G["a_int_max"] / ca.fmax(G["ki_v"], 1e-9),
                              active, frozen))
    m.update("omega_rear_cmd", ca.if_else(on, sat(w_raw, -w_max, w_max), 0))
    m.update("servo_cmd", ca.if_else(on, phi, 0))
    m.output("omega1", 0.0, "rad/s", "rotor 1 command (idle on water)")
    m.output("omega2", 0.0, "rad/s", "rotor 2 command (idle on water)")
    m.output("omega3", w_cmd, "rad/s", "rear-left rotor command")
    m.output("omega4", w_cmd, "rad/s", "rear-right rotor command")
    m.output("servo", phi_cmd, "rad", "steering (servo) angle command")
    return m
