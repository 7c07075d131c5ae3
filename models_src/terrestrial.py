"""Terrestrial plant FMU: 4-wheel skid-steer differential drive (paper eq. 4 + realism).

The rotors drive the wheels (the ESCs reverse them for driving, so the sign of ``omegaI`` is the
wheel direction). Wheel surface speed = actual rotor speed x ``wheel_radius``, actual rotor
speeds follow the commands with the motor lag ``tau_motor`` (saturated at ``omega_max``).
Left side = rotors 1, 3, right side = rotors 2, 4:

    u_L = r_w (W1 + W3) / 2,   u_R = r_w (W2 + W4) / 2
    theta' = (u_R - u_L) / (chi W)                       skid-steer yaw rate, chi > 1
    v'     = ((u_L + u_R) / 2 - v) / tau_traction - c_rr g tanh(v / v_eps)
    x' = v cos theta,  y' = v sin theta,  z = 0

Speed model: the vehicle speed v follows the mean wheel speed through a first-order traction
lag; rolling resistance F = c_rr N with N = m g (the rotors act as wheels and make no lift in
this mode) is a deceleration that makes v settle ``tau_traction c_rr g`` (~2 cm/s) below the
wheel speed, a speed loss rather than a hard stop. tanh(v / v_eps) is a smooth sign(v), so the
resistance vanishes at rest and the equations stay smooth for RK4 and the reference tests.
Turning uses the kinematic skid-steer rate of the wheel speeds (Mandow et al. 2007).

Mode-change hardware (inputs ``gear``, ``rotor_dir`` from the ``mode_hardware`` FMU; start
values 0, -1 = gear retracted, ESCs reversed for driving):
- the motors follow ``-rotor_dir x command``: with the ESCs reversed (-1) a positive command
  drives forward; left in the aerial direction (+1) the wheels turn backwards; while the ESCs
  reverse (|rotor_dir| < 1) the motors are only partly driven (at 0 not at all);
- wheel contact ``c = 1 - gear``: the wheels touch the ground only with the gear retracted (paper
  III-A: terrestrial static is "the landing gear retractable state"). The traction and turning
  terms are scaled by c; with the gear open the vehicle stands on its legs and any speed decays
  with ``tau_skid``:

    theta' = c (u_R - u_L) / (chi W)
    v'     = c ((u_L + u_R) / 2 - v) / tau_traction - (1 - c) v / tau_skid - c_rr g tanh(v / v_eps)

Ideal model (parameter ``ideal`` = 1, scenarios/mission_ideal.toml): the paper's printed eq. 4
exactly, in the same FMU: wheel speeds are the (clipped) commands x wheel_radius, algebraically
(no motor lag), v = (v_R + v_L) / 2 algebraically (no traction lag), theta' = (v_R - v_L) / W
(no skid factor, chi -> 1), no rolling resistance. The wheel contact of the gear stays.

Terrain (docs/plants.md, "Terrain"): up to four segments along the path, selected by the path
distance ``s_path`` (state, s' = v: signed distance driven along the heading since the start,
held while inactive, so a later land leg continues it). Segment k covers
``terrain_end{k-1} <= s_path < terrain_end{k}`` (segment 1 from -inf, segment 4 to +inf) and has
a grade ``terrain_slope{k}`` (rad, + = uphill in the direction of travel), a friction
coefficient ``terrain_mu{k}`` and a rolling-resistance coefficient ``terrain_crr{k}``. With
N = m g cos(slope) per unit mass ``n = g cos(slope)``:

    v' = clip(c ((u_L + u_R) / 2 - v) / tau_traction, -mu c n, mu c n)   traction, <= mu N
         - (1 - c) v / tau_skid - c_rr n tanh(v / v_eps) - g sin(slope)

When the traction the wheels demand exceeds mu N they slip: the vehicle accelerates at mu n
at most (output ``traction_limited``). The slope is a force model (grade force, normal force):
the plant stays in the plane z = 0, turning stays kinematic. Defaults (slope 0, mu 100, c_rr
0.02 in every segment) are the plant without terrain bit for bit (``ideal`` = 1 has an algebraic
v and no terrain): the traction demand is
bounded by (|u| + |v|) / tau_traction <= 2 x 7.65 / 0.1 = 153 m/s2 < 100 g.

Hand-over: on a rising edge of ``active``: x, y from ``x0 y0``, heading from ``yaw0``, speed =
hand-over velocity projected on the heading, rotor speeds zero (``s_path`` continues). While
inactive, state is held.
"""
import casadi as ca

from models_src import vehicle as V
from models_src.parameters import declare
from cyclo_cosim.toolchain.model import Model

SEGMENTS = 4
TERRAIN = tuple(f"terrain_end{k}" for k in range(1, SEGMENTS)) + tuple(
    f"terrain_{q}{k}" for q in ("slope", "mu", "crr") for k in range(1, SEGMENTS + 1))
NAMES = ("g", "mass", "k_P", "W", "omega_max", "tau_motor", "wheel_radius", "chi", "tau_traction",
         "v_eps", "tau_skid", "x_init", "y_init", "yaw_init", "ideal") + TERRAIN


def segment_weights(s, ends):
    """One indicator per segment (exactly one is true) of path distance s; ``ends`` the
    SEGMENTS - 1 boundaries."""
    before = [s < e for e in ends]
    w = [before[0]]
    for k in range(1, SEGMENTS - 1):
        w.append(ca.logic_and(ca.logic_not(before[k - 1]), before[k]))
    return w + [ca.logic_not(before[-1])]


def segment_value(weights, values):
    """The value of the segment whose indicator is true: a sum of if_else_zero terms of which
    one is the value and the rest exact zeros, so the value is its segment's bit for bit."""
    out = ca.if_else(weights[0], values[0], 0)
    for w, v in zip(weights[1:], values[1:]):
        out = out + ca.if_else(w, v, 0)
    return out


def terrain_checks():
    """Parameter rules (vehicle.check_parameters): boundaries in order, physical values."""
    rules = [(f"terrain_end{k}", "<=", f"terrain_end{k + 1}") for k in range(1, SEGMENTS - 1)]
    for k in range(1, SEGMENTS + 1):
        rules += [(f"terrain_mu{k}", ">", 0.0), (f"terrain_crr{k}", ">=", 0.0),
                  (f"terrain_slope{k}", ">", -1.5), (f"terrain_slope{k}", "<", 1.5)]
    return rules


def define() -> Model:
    m = Model("terrestrial", description="Cyclocopter terrestrial mode: 4-wheel skid-steer "
              "drive with motor lag and rolling resistance", solver_step=1e-3)
    P = declare(m, "terrestrial", NAMES)
    u = V.plant_inputs(m)
    on, rising = V.handover(m, u)
    gear, rdir = V.hardware_inputs(m, 0.0, -1.0)
    contact = 1 - gear

    x = m.state("x", P["x_init"], "m")
    y = m.state("y", P["y_init"], "m")
    th = m.state("theta", P["yaw_init"], "rad", "heading (unwrapped)")
    v = m.state("v", 0.0, "m/s", "forward speed")
    s_path = m.state("s_path", 0.0, "m", "path distance driven along the heading (selects the "
                     "terrain segment)")
    W = [m.state(f"omega_act{i}", 0.0, "rad/s", f"actual speed of rotor/wheel {i}")
         for i in range(1, 5)]

    ideal = P["ideal"] > 0.5
    Wu = [ca.if_else(ideal, V.clip(-rdir * u[f"omega{i + 1}"], -P["omega_max"], P["omega_max"]),
                     W[i]) for i in range(4)]
    u_l = P["wheel_radius"] * (Wu[0] + Wu[2]) / 2
    u_r = P["wheel_radius"] * (Wu[1] + Wu[3]) / 2
    r = contact * (u_r - u_l) / (ca.if_else(ideal, 1, P["chi"]) * P["W"])
    v_out = ca.if_else(ideal, contact * (u_l + u_r) / 2, v)
    # terrain of the current segment. Per segment, computed once from parameters
    # (vehicle.derived_constant): the traction limit mu n, the rolling-resistance
    # deceleration c_rr n and the grade deceleration g sin(slope), n = g cos(slope) = N / m.
    # With slope 0, cos = 1 and sin = 0 exactly, and an unsaturated clip returns its argument:
    # the expressions reduce to the flat ones bit for bit.
    w = segment_weights(s_path, [P[f"terrain_end{k}"] for k in range(1, SEGMENTS)])
    per = {q: [] for q in ("lim", "roll", "grav")}
    for k in range(1, SEGMENTS + 1):
        n_k = P["g"] * ca.cos(P[f"terrain_slope{k}"])
        for q, e, unit, d in (("lim", P[f"terrain_mu{k}"] * n_k, "m/s2", "traction limit mu n"),
                              ("roll", P[f"terrain_crr{k}"] * n_k, "m/s2",
                               "rolling-resistance deceleration c_rr n"),
                              ("grav", P["g"] * ca.sin(P[f"terrain_slope{k}"]), "m/s2",
                               "grade deceleration g sin(slope)")):
            per[q].append(V.derived_constant(m, f"terrain_{q}{k}", e, unit,
                                             f"segment {k}: {d}"))
    lim, roll, grav = (segment_value(w, per[q]) for q in ("lim", "roll", "grav"))
    demand = contact * ((u_l + u_r) / 2 - v) / P["tau_traction"]
    limit = contact * lim
    traction = V.clip(demand, -limit, limit)
    vdot = (traction - gear * v / P["tau_skid"] - roll * ca.tanh(v / P["v_eps"]) - grav)
    m.derivative("s_path", on * v_out)
    m.derivative("x", on * v_out * ca.cos(th))
    m.derivative("y", on * v_out * ca.sin(th))
    m.derivative("theta", on * r)
    m.derivative("v", on * vdot)
    for i in range(4):
        m.derivative(f"omega_act{i + 1}",
                     on * V.motor_rate(W[i], -rdir * u[f"omega{i + 1}"], P["omega_max"],
                                       P["tau_motor"]))

    # inactive: every derivative is on * (...) = 0, so the state
    # holds bit for bit; skip the RK4 work (the step costs the latch update alone)
    m.hold_while(ca.logic_not(on))

    m.update("x", ca.if_else(rising, u["x0"], x))
    m.update("y", ca.if_else(rising, u["y0"], y))
    m.update("theta", ca.if_else(rising, u["yaw0"], th))
    v_h = u["vx0"] * ca.cos(u["yaw0"]) + u["vy0"] * ca.sin(u["yaw0"])
    m.update("v", ca.if_else(rising, v_h, v))
    for i in range(4):
        m.update(f"omega_act{i + 1}", ca.if_else(rising, 0, W[i]))

    V.planar_outputs(m, x, y, v_out, th, r)
    m.output("v", v_out, "m/s", "forward speed")
    # outputs only (evaluated once per read, not per RK4 stage)
    slope, mu, c_rr = (segment_value(w, [P[f"terrain_{q}{k}"] for k in range(1, SEGMENTS + 1)])
                       for q in ("slope", "mu", "crr"))
    n_g = P["g"] * ca.cos(slope)
    rolling = contact * P["mass"] * ca.if_else(ideal, 0, c_rr) * n_g * ca.fabs(v_out)
    m.output("power", on * (V.rotor_power(ca.vertcat(*Wu), P["k_P"]) + rolling), "W",
             "rotor power sum k_P |Omega_i|^3 plus rolling-resistance power while active")
    m.output("v_left", u_l, "m/s", "left wheel surface speed")
    m.output("v_right", u_r, "m/s", "right wheel surface speed")
    for i in range(4):
        m.output(f"omega_act{i + 1}", Wu[i], "rad/s", f"actual speed of rotor/wheel {i + 1}")
    m.output("s_path", s_path, "m", "path distance driven along the heading (terrain segments)")
    m.output("slope", slope, "rad", "grade of the current terrain segment (+ uphill ahead)")
    m.output("mu", mu, "1", "friction coefficient of the current terrain segment")
    m.output("traction", ca.if_else(ideal, 0, traction), "m/s2",
             "traction acceleration of the wheels, limited to mu g cos(slope)")
    m.output("traction_limited", ca.if_else(ca.logic_and(ca.logic_not(ideal),
                                                         ca.fabs(demand) > limit), 1, 0), "1",
             "1 while the wheels slip: demanded traction exceeds mu N")
    V.check_parameters(m, terrain_checks())
    return m
