"""Aquatic path-following controller: surge force and yaw torque -> rear rotors 3, 4; servo tilt.

Why this structure: on water only the rear rotors push (paper III-A, aquatic driving) and the
servo turns their thrust from body z towards x, "consistent with the direction of movement"
(aquatic static). The aquatic plant's geometry (models_src/aquatic.py) gives, for servo angle
delta and rear thrusts T3, T4 = k_w W |W|:

    surge f_x = sin(delta) (T3 - T4),    yaw tau_z = -l_y sin(delta) (T3 + T4)

As on land the vehicle follows the FSM's moving reference along a segment (along-track e_s,
cross-track e_n):

    psi_c = yaw_ref + atan(e_n / lookahead),   v_c = speed_ref + k_s e_s
    surge force  F = d1 v_c + d2 v_c |v_c|  +  (m + m_a)(kp_v e_v + ki_v int(e_v))
                 (drag feed-forward from the plant's drag law + PI on the speed error)
    yaw torque   N = (I_zz + N_r) r_c / tau_yaw,   r_c = k_yaw wrap(psi_c - psi)
                 (the plant's steady yaw rate is then r_c: the same heading loop as a steering
                 angle tan(phi) = W r_c / v would give in the paper's eq. 5)
    servo        delta = sigma servo_tilt,  sigma = +1 for speed_ref >= 0, -1 backwards
    allocation   T3 - T4 = F / sin(delta),  T3 + T4 = -N / (l_y sin(delta)),
                 W_i = sign(T_i) sqrt(|T_i| / k_w)

The servo is set whenever ``servo_mode`` = 2 (aquatic, the FSM's static phase included), so the
thrust is turned before the drive starts. Rotors are clamped to +-omega_max_water (the speed
integrator freezes while they saturate); steering has priority: the surge share is cut first.
Rotors 1, 2 get 0. Outputs are discrete states;
rotors 0 while ``active`` is 0.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.ctrl_util import (SURFACE_INPUTS, declare_gains, integrate, line_of_sight, sat,
                                  wrap)
from models_src.parameters import params

GAINS = {
    "k_s": (0.5, "1/s", "along-track error gain"),
    "lookahead": (2.0, "m", "line-of-sight look-ahead distance"),
    "k_yaw": (1.5, "1/s", "heading P gain"),
    "r_max": (1.0, "rad/s", "yaw-rate set-point limit"),
    "kp_v": (2.0, "1/s", "speed P gain"),
    "ki_v": (0.5, "1/s2", "speed I gain"),
    "a_int_max": (1.0, "m/s2", "clamp of the speed integral term"),
    "v_max": (1.1, "m/s", "speed set-point limit"),
    "powered_rotors": (2.0, "1", "2: only the servo rotors 3, 4 drive (paper: 'to save energy'); "
                       "4: the front rotors get the same speeds as the rear rotors of their side "
                       "(a four-rotor drive; their thrust has no servo and points along z)"),
    "servo_tilt": (1.5707963267948966, "rad", "servo angle on water: thrust turned from body z "
                   "to x (paper III-A)"),
}


def define():
    m = Model("pid_aquatic", description="aquatic path following: rear rotors' surge force and "
              "yaw torque, servo turns their thrust towards the direction of motion")
    P = params("aquatic")
    pm = {n: m.parameter(n, P[n], unit, f"plant model: {n}") for n, unit in (
        ("mass", "kg"), ("added_mass_x", "kg"), ("Izz", "kg.m2"), ("added_inertia_z", "kg.m2"),
        ("l_y", "m"), ("k_w", "N.s2/rad2"), ("d1", "N.s/m"), ("d2", "N.s2/m2"),
        ("tau_yaw", "s"), ("servo_max_water", "rad"), ("omega_max_water", "rad/s"))}
    G = declare_gains(m, GAINS)
    u = {n: m.input(n, 0.0, unit, f"{n}") for n, unit in SURFACE_INPUTS}
    active = m.input("active", 0.0, "1", "1: controller engaged, 0: rotors 0")
    servo_mode = m.input("servo_mode", 2, None, "FSM servo mode; 2 (aquatic): servo set to the "
                         "water tilt (connect fsm.servo_mode)", type="Integer")
    h = m.h

    iv = m.state("i_v", 0.0, "m", "integral of the speed error", discrete=True)
    w3 = m.state("omega3_cmd", 0.0, "rad/s", "rotor 3 command", discrete=True)
    w4 = m.state("omega4_cmd", 0.0, "rad/s", "rotor 4 command", discrete=True)
    d_cmd = m.state("servo_cmd", 0.0, "rad", "servo (thrust tilt) command", discrete=True)

    psi = u["yaw"]
    psi_c, v_c, v = line_of_sight(u, G)
    e_v = v_c - v
    force = (pm["d1"] * v_c + pm["d2"] * v_c * ca.fabs(v_c)
             + (pm["mass"] + pm["added_mass_x"]) * (G["kp_v"] * e_v + G["ki_v"] * iv))
    r_c = sat(G["k_yaw"] * wrap(psi_c - psi), -G["r_max"], G["r_max"])
    torque = (pm["Izz"] + pm["added_inertia_z"]) * r_c / pm["tau_yaw"]
    # direction of motion = that of the reference (not of v_c, whose sign flips at every small
    # along-track overshoot and would swing the servo through 180 deg); braking reverses thrust
    sigma = ca.if_else(u["speed_ref"] >= 0, 1, -1)
    delta = sigma * sat(G["servo_tilt"], 1e-3, pm["servo_max_water"])
    s = ca.sin(delta)
    w_max = pm["omega_max_water"]
    t_max = pm["k_w"] * w_max ** 2
    # steering first: the surge share is cut so that neither rotor exceeds t_max
    tot = sat(-torque / (pm["l_y"] * s), -2 * t_max, 2 * t_max)
    diff_raw = force / s
    room = 2 * t_max - ca.fabs(tot)
    diff = sat(diff_raw, -room, room)
    T3, T4 = (tot + diff) / 2, (tot - diff) / 2

    def speed(T):
        return ca.sign(T) * ca.sqrt(ca.fabs(T) / pm["k_w"])
    W3, W4 = speed(T3), speed(T4)
    frozen = ca.logic_and(ca.fabs(diff_raw) > room, e_v * force > 0)
    on = active > 0.5
    m.update("i_v", integrate(iv, e_v, h, G["a_int_max"] / ca.fmax(G["ki_v"], 1e-9),
                              active, frozen))
    m.update("omega3_cmd", ca.if_else(on, sat(W3, -w_max, w_max), 0))
    m.update("omega4_cmd", ca.if_else(on, sat(W4, -w_max, w_max), 0))
    m.update("servo_cmd", ca.if_else(ca.logic_or(on, servo_mode == 2), delta, 0))
    four = G["powered_rotors"] > 3
    m.output("omega1", ca.if_else(four, w3, 0), "rad/s", "rotor 1 command (0: unpowered on "
             "water; powered_rotors = 4: as rotor 3)")
    m.output("omega2", ca.if_else(four, -w4, 0), "rad/s", "rotor 2 command (0: unpowered on "
             "water; powered_rotors = 4: as rotor 4, not reversed)")
    m.output("omega3", w3, "rad/s", "rear-left rotor command")
    m.output("omega4", w4, "rad/s", "rear-right rotor command (reversed for forward drive)")
    m.output("servo", d_cmd, "rad", "servo command: thrust tilt from body z to x")
    return m
