"""Aquatic plant FMU: surface craft driven by the rear rotors as paddles (paper eq. 5 + realism).

Only rotors 3 and 4 drive (actual speeds lag the commands by ``tau_motor``, saturated at the
in-water limit ``omega_max_water``); the servo, with its lag and slew limit, is the steering
angle phi. Surge with linear + quadratic water drag (Fossen's 3-DOF model reduced to surge and a
first-order yaw response, sway neglected):

    (m + m_a) v' = k_w (W3 |W3| + W4 |W4|) - d1 v - d2 v |v|
    r'     = (v tan(phi) / W - r) / tau_yaw
    theta' = r,   x' = v cos theta,   y' = v sin theta,   z = 0

At steady state r = v tan(phi) / W, i.e. the paper's eq. 5, and the path is a circle of radius
W / tan(phi).

Hand-over: on a rising edge of ``active``: x, y from ``x0 y0``, heading ``yaw0``, surge speed =
hand-over velocity projected on the heading, yaw rate, rotor speeds and servo angle zero.
While inactive, state is held.
"""
import casadi as ca

from models_src import vehicle as V
from models_src.parameters import declare
from cyclo_cosim.fmu_build.model import Model

NAMES = ("mass", "W", "tau_motor", "tau_servo", "servo_rate_max", "servo_max", "k_w",
         "omega_max_water", "added_mass_x", "d1", "d2", "tau_yaw", "x_init", "y_init",
         "yaw_init")


def define() -> Model:
    m = Model("aquatic", description="Cyclocopter aquatic mode: rear-rotor paddle drive, servo "
              "steering, surge drag and first-order yaw response", solver_step=1e-3)
    P = declare(m, "aquatic", NAMES)
    u = V.plant_inputs(m)
    on, rising = V.handover(m, u)

    x = m.state("x", P["x_init"], "m")
    y = m.state("y", P["y_init"], "m")
    th = m.state("theta", P["yaw_init"], "rad", "heading (unwrapped)")
    v = m.state("v", 0.0, "m/s", "surge speed")
    r = m.state("r", 0.0, "rad/s", "yaw rate")
    phi = m.state("servo_act", 0.0, "rad", "actual steering (servo) angle")
    W3 = m.state("omega_act3", 0.0, "rad/s", "actual speed of rotor 3")
    W4 = m.state("omega_act4", 0.0, "rad/s", "actual speed of rotor 4")

    thrust = P["k_w"] * (W3 * ca.fabs(W3) + W4 * ca.fabs(W4))
    drag = P["d1"] * v + P["d2"] * v * ca.fabs(v)
    m.derivative("x", on * v * ca.cos(th))
    m.derivative("y", on * v * ca.sin(th))
    m.derivative("theta", on * r)
    m.derivative("v", on * (thrust - drag) / (P["mass"] + P["added_mass_x"]))
    m.derivative("r", on * (v * ca.tan(phi) / P["W"] - r) / P["tau_yaw"])
    m.derivative("servo_act", on * V.servo_rate(phi, u["servo"], P))
    for n, w in (("3", W3), ("4", W4)):
        m.derivative(f"omega_act{n}", on * V.motor_rate(w, u[f"omega{n}"],
                                                        P["omega_max_water"], P["tau_motor"]))

    m.update("x", ca.if_else(rising, u["x0"], x))
    m.update("y", ca.if_else(rising, u["y0"], y))
    m.update("theta", ca.if_else(rising, u["yaw0"], th))
    v_h = u["vx0"] * ca.cos(u["yaw0"]) + u["vy0"] * ca.sin(u["yaw0"])
    m.update("v", ca.if_else(rising, v_h, v))
    for n, s in (("r", r), ("servo_act", phi), ("omega_act3", W3), ("omega_act4", W4)):
        m.update(n, ca.if_else(rising, 0, s))

    V.planar_outputs(m, x, y, v, th, r)
    m.output("v", v, "m/s", "surge speed")
    m.output("servo_act", phi, "rad", "actual steering angle")
    m.output("omega_act3", W3, "rad/s", "actual speed of rotor 3")
    m.output("omega_act4", W4, "rad/s", "actual speed of rotor 4")
    m.output("thrust", thrust, "N", "water thrust of the rear rotors")
    return m
