"""Aquatic plant FMU: surface craft propelled by the rear rotors' tilted thrust (paper III-A).

Paper (aquatic mode and aquatic state): the servo turns the rear rotors' thrust "from the Z-axis
to the X-axis", set "consistent with the direction of movement", and "we will not give power to
the rotor which is without the steering gear": only rotors 3, 4 drive. The plant uses the one
rotor geometry of the aerial mode (``vehicle.rotor_forces``) with the water thrust coefficient
``k_w``: the servo angle delta tilts rear-left thrust by +delta and rear-right thrust by -delta
about body y, so with delta near pi/2 (``servo_max_water``) rotor 3 pushes along +x and rotor 4
along -x; rotor 4 runs reversed (its ESC is bidirectional, as in terrestrial mode) and both
push forward. Per rotor ``T_i = k_w W_i |W_i|``:

    surge force  f_x   = sin(delta) (T3 - T4)           forward drive: T3 > 0 > T4
    yaw torque   tau_z = -l_y sin(delta) (T3 + T4)      steering: unequal magnitudes
    vertical     f_z   = cos(delta) (T3 + T4)           borne by buoyancy (output only)

Surge with linear + quadratic water drag and yaw with added inertia and a first-order response
(Fossen's 3-DOF model reduced to surge and yaw, sway neglected):

    (m + m_a) v'   = f_x - d1 v - d2 v |v|
    r'             = tau_z / (I_zz + N_r) - r / tau_yaw
    theta' = r,   x' = v cos theta,   y' = v sin theta,   z = 0

The paper's eq. 5 (theta' = v tan(phi) / W) is the kinematic reduction: the output
``steer_equiv`` is the steering angle phi = atan(W r / v) that eq. 5 would need for the same
turn. Rotors 1, 2 (no servo) make no propulsion; they are modelled (motor lag) only for the
power: the paper powers only the rear pair on water "to save energy", and
``ctrl_aquatic.powered_rotors`` = 4 shows what the front pair would cost. Power in water
``k_P (k_w / k_T) sum |W_i|^3`` (the torque coefficient scales with the thrust coefficient).
Motors lag (``tau_motor``, limit ``omega_max_water``), follow ``rotor_dir x command``
(input from the mode hardware, start +1: lift direction), and the servo lags with its slew
limit over the mechanical range ``servo_max_water``.

Ideal model (parameter ``ideal`` = 1, scenarios/mission_ideal.toml): the paper's printed eq. 5
exactly, theta' = v tan(phi) / W, x' = v cos theta, y' = v sin theta, in the same FMU, with v and
phi algebraic in the actuator commands: rotor speeds and servo angle are the (clipped) commands
(no lags), v is the speed at which the water drag balances the surge force (no surge dynamics;
the drag law is only the thrust -> speed map, eq. 5 has no dynamics of v) and phi the steering
angle of the steady yaw rate tau_z tau_yaw / (I_zz + N_r) (no yaw dynamics).

Hand-over: on a rising edge of ``active``: x, y from ``x0 y0``, heading ``yaw0``, surge speed =
hand-over velocity projected on the heading, yaw rate, rotor speeds and servo angle zero.
While inactive, state is held.
"""
import casadi as ca

from models_src import vehicle as V
from models_src.parameters import declare
from cyclo_cosim.fmu_build.model import Model

NAMES = ("mass", "Izz", "l_x", "l_y", "W", "k_T", "k_P", "tau_motor", "tau_servo", "servo_rate_max",
         "servo_max_water", "k_w", "omega_max_water", "added_mass_x", "added_inertia_z", "d1",
         "d2", "tau_yaw", "x_init", "y_init", "yaw_init", "ideal")


def water_wrench(W3, W4, delta, P):
    """(surge force, yaw torque, vertical force) of the rear rotors in water."""
    T = [0, 0, P["k_w"] * W3 * ca.fabs(W3), P["k_w"] * W4 * ca.fabs(W4)]
    f, tau = V.rotor_forces(T, delta, P)
    return f[0], tau[2], f[2]


def define() -> Model:
    m = Model("aquatic", description="Cyclocopter aquatic mode: rear rotors' thrust turned "
              "towards x by the servo, surge drag, yaw with added inertia", solver_step=1e-3)
    P = declare(m, "aquatic", NAMES)
    u = V.plant_inputs(m)
    on, rising = V.handover(m, u)
    _, rdir = V.hardware_inputs(m, 1.0, 1.0)

    x = m.state("x", P["x_init"], "m")
    y = m.state("y", P["y_init"], "m")
    th = m.state("theta", P["yaw_init"], "rad", "heading (unwrapped)")
    v = m.state("v", 0.0, "m/s", "surge speed")
    r = m.state("r", 0.0, "rad/s", "yaw rate")
    delta = m.state("servo_act", 0.0, "rad", "actual servo angle (thrust tilt from z to x)")
    W3 = m.state("omega_act3", 0.0, "rad/s", "actual speed of rotor 3")
    W4 = m.state("omega_act4", 0.0, "rad/s", "actual speed of rotor 4")
    # the front rotors have no servo: powered they would push along body z only (borne by the
    # buoyancy), so they only cost energy; they are modelled for the power, not the motion
    W1 = m.state("omega_act1", 0.0, "rad/s", "actual speed of rotor 1 (no propulsion)")
    W2 = m.state("omega_act2", 0.0, "rad/s", "actual speed of rotor 2 (no propulsion)")

    ideal = P["ideal"] > 0.5
    lim = P["omega_max_water"]
    W1u, W2u, W3u, W4u = [ca.if_else(ideal, V.clip(rdir * u[f"omega{i}"], -lim, lim), w)
                          for i, w in zip(range(1, 5), (W1, W2, W3, W4))]
    d_u = ca.if_else(ideal, V.clip(u["servo"], -P["servo_max_water"], P["servo_max_water"]),
                     delta)
    f_x, tau_z, f_z = water_wrench(W3u, W4u, d_u, P)
    drag = P["d1"] * v + P["d2"] * v * ca.fabs(v)
    servo_p = dict(P, servo_max=P["servo_max_water"])
    # ideal: v where d1 v + d2 v |v| = f_x, phi of the steady yaw rate; eq. 5 then gives r_ideal
    v_ideal = ca.sign(f_x) * (ca.sqrt(P["d1"] ** 2 + 4 * P["d2"] * ca.fabs(f_x)) - P["d1"]) / (
        2 * P["d2"])
    r_ideal = tau_z * P["tau_yaw"] / (P["Izz"] + P["added_inertia_z"])
    phi = ca.atan2(P["W"] * r_ideal, ca.fmax(ca.fabs(v_ideal), 1e-9)) * ca.sign(v_ideal)
    r_eq5 = v_ideal * ca.tan(phi) / P["W"]
    v_out, r_out = ca.if_else(ideal, v_ideal, v), ca.if_else(ideal, r_eq5, r)
    m.derivative("x", on * v_out * ca.cos(th))
    m.derivative("y", on * v_out * ca.sin(th))
    m.derivative("theta", on * r_out)
    m.derivative("v", on * (f_x - drag) / (P["mass"] + P["added_mass_x"]))
    m.derivative("r", on * (tau_z / (P["Izz"] + P["added_inertia_z"]) - r / P["tau_yaw"]))
    m.derivative("servo_act", on * V.servo_rate(delta, u["servo"], servo_p))
    for n, w in (("1", W1), ("2", W2), ("3", W3), ("4", W4)):
        m.derivative(f"omega_act{n}", on * V.motor_rate(w, rdir * u[f"omega{n}"],
                                                        P["omega_max_water"], P["tau_motor"]))

    # inactive: every derivative is on * (...) = 0, so the state
    # holds bit for bit; skip the RK4 work (the step costs the latch update alone)
    m.hold_while(ca.logic_not(on))

    m.update("x", ca.if_else(rising, u["x0"], x))
    m.update("y", ca.if_else(rising, u["y0"], y))
    m.update("theta", ca.if_else(rising, u["yaw0"], th))
    v_h = u["vx0"] * ca.cos(u["yaw0"]) + u["vy0"] * ca.sin(u["yaw0"])
    m.update("v", ca.if_else(rising, v_h, v))
    for n, s in (("r", r), ("servo_act", delta), ("omega_act1", W1), ("omega_act2", W2),
                 ("omega_act3", W3), ("omega_act4", W4)):
        m.update(n, ca.if_else(rising, 0, s))

    V.planar_outputs(m, x, y, v_out, th, r_out)
    m.output("v", v_out, "m/s", "surge speed")
    m.output("servo_act", d_u, "rad", "actual servo angle (thrust tilt from body z to x)")
    m.output("omega_act3", W3u, "rad/s", "actual speed of rotor 3")
    m.output("omega_act4", W4u, "rad/s", "actual speed of rotor 4")
    m.output("thrust", f_x, "N", "surge force of the rear rotors")
    m.output("yaw_torque", tau_z, "N.m", "yaw torque of the rear rotors")
    m.output("thrust_vertical", f_z, "N", "vertical thrust component (borne by buoyancy)")
    k_P_water = P["k_P"] * P["k_w"] / P["k_T"]
    m.output("power", on * V.rotor_power(ca.vertcat(W1u, W2u, W3u, W4u), k_P_water), "W",
             "rotor power in water, k_P (k_w / k_T) sum |Omega_i|^3, while active")
    m.output("steer_equiv", ca.atan(P["W"] * r_out / ca.fmax(ca.fabs(v_out), 1e-3)), "rad",
             "eq. 5 steering angle of the same turn, atan(W r / |v|)")
    return m
