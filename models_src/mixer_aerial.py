"""Aerial mixer FMU: (thrust, tau_x, tau_y, tau_z) -> (omega1..4, servo), vehicle.mixer.

Pure direct feedthrough, no state: the closed-form inverse of the rotor geometry in
``vehicle.rotor_forces`` (see vehicle.py for the formulas and sign conventions). Inside the
limits the aerial plant, fed these commands at steady state, produces exactly the requested
wrench; outside them rotor speeds clip to [0, omega_max] and the servo to +-servo_max (yaw is
the first to saturate). ``saturated`` is 1 when any clipping happened.
"""
import casadi as ca

from models_src import vehicle as V
from models_src.parameters import declare
from cyclo_cosim.toolchain.model import Model


def define() -> Model:
    m = Model("mixer_aerial", description="Cyclocopter aerial control allocation: thrust and "
              "body torques to rotor speeds and servo angle")
    P = declare(m, "vehicle", ("l_x", "l_y", "k_T", "omega_max", "servo_max"))
    thrust = m.input("thrust", 0.0, "N", "commanded collective body-z thrust")
    tau = ca.vertcat(*[m.input(f"tau_{a}", 0.0, "N.m", f"commanded torque about body {a}")
                       for a in "xyz"])
    omega, delta = V.mixer(thrust, tau, P)
    for i in range(4):
        m.output(f"omega{i + 1}", omega[i], "rad/s", f"speed command of rotor {i + 1}")
    m.output("servo", delta, "rad", "servo angle command")
    # saturation flag: the forward wrench of the clipped commands differs from the request
    got_thrust, got_tau = V.rotor_wrench(V.rotor_thrust(omega, P), delta, P)
    err = ca.fabs(got_thrust - thrust) + ca.norm_1(got_tau - tau) / P["l_x"]
    m.output("saturated", ca.if_else(err > 1e-9 * (1 + ca.fabs(thrust)), 1, 0), "1",
             "1 when the request is outside the actuator limits")
    return m
