"""A declarative finite-state-machine table and its compiler to a discrete CasADi ``Model``.

Why a table: the mission logic (which mode, which reference, when to switch) is data that a
control engineer reads and edits, not code. ``fsm.py`` writes the table (phases, transitions with
guards, per-phase outputs, a reference generator per phase); ``compile_fsm`` turns it into the
update/output expressions of one discrete FMU built by the ordinary toolchain.

Execution (once per communication step ``h``, the FMU's ``update``):

1. the phase's reference generator advances: a point moving from ``a`` to ``b`` along a straight
   segment with a trapezoidal speed profile (accel ``accel``, cruise speed ``speed``, stopping
   exactly at ``b``; ``stop=False`` keeps cruising, e.g. a landing that descends until contact),
   or a held point;
2. every transition out of the current phase evaluates its guard on the inputs (vehicle bus) and
   the advanced reference; a per-transition confirmation timer counts how long the guard has held
   without a break and the transition fires when it reaches ``confirm`` seconds (and the phase has
   lasted ``min_dwell``). Noise that breaks a guard resets its timer, so no transition chatters;
3. on firing, the phase index changes, time-in-phase, segment progress and all timers reset.

Outputs are functions of the discrete states only (no direct feedthrough), so the FSM never
closes an algebraic loop.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

# -- the table vocabulary -----------------------------------------------------------------------


@dataclass(frozen=True)
class Hold:
    """Reference held at a named point."""
    point: str


@dataclass(frozen=True)
class Segment:
    """Reference moving from point ``a`` to point ``b`` at parameter ``speed`` (m/s)."""
    a: str
    b: str
    speed: str
    accel: str = "a_ref"
    stop: bool = True


@dataclass(frozen=True)
class Phase:
    """One FSM state and what it commands while active."""
    name: str
    mode: int          # 1 terrestrial, 2 aerial, 3 aquatic
    substate: int      # paper's sub-state code (see fsm.py SUBSTATES)
    gear: int          # 0 retracted (wheels), 1 open
    servo_mode: int    # 0 neutral, 1 aerial yaw balance, 2 aquatic steering
    engaged: bool      # the mode's controller drives the actuators
    ref: Hold | Segment
    yaw: str | None = None   # parameter holding yaw_ref; None: heading of the segment
    done: bool = False
    rotor_dir: int | None = None   # ESC direction +1 aerial / -1 reversed; None: by mode

    @property
    def direction(self) -> int:
        """Rotor direction commanded in this phase: reversed (-1) for driving on land (paper
        II-B: the ESCs reverse the motors), the lift direction (+1) in the air and on water."""
        if self.rotor_dir is not None:
            return self.rotor_dir
        return -1 if self.mode == 1 else 1


# Guards: small expression objects compiled against a context (inputs, params, reference).
@dataclass(frozen=True)
class Guard:
    def __and__(self, other):
        return All((self, other))


@dataclass(frozen=True)
class All(Guard):
    parts: tuple


@dataclass(frozen=True)
class Dwell(Guard):
    """Time in the phase >= parameter ``t``."""
    t: str


@dataclass(frozen=True)
class RefDone(Guard):
    """The phase's reference has reached the end of its segment."""


@dataclass(frozen=True)
class Near(Guard):
    """Vehicle within parameter ``tol`` (m) of point ``point`` (3-D distance)."""
    point: str
    tol: str = "tol_pos"


@dataclass(frozen=True)
class Off(Guard):
    """Vehicle horizontally farther than parameter ``tol`` (m) from point ``point`` (x, y only):
    a landing that drifts off its spot."""
    point: str
    tol: str


@dataclass(frozen=True)
class HardwareReady(Guard):
    """The mode hardware has reached what the phase commands: inputs ``gear_pos`` equal to the
    phase's gear and ``rotor_dir_act`` equal to its rotor direction (within 1e-6)."""


@dataclass(frozen=True)
class Slow(Guard):
    """Vehicle speed |v| <= parameter ``tol`` (m/s)."""
    tol: str = "tol_speed"


@dataclass(frozen=True)
class AtLeast(Guard):
    """Input ``signal`` >= parameter ``bound`` - parameter ``margin`` (medium boundaries)."""
    signal: str
    bound: str
    margin: str | None = None


@dataclass(frozen=True)
class AtMost(Guard):
    """Input ``signal`` <= parameter ``bound``; ``absolute`` compares |signal|."""
    signal: str
    bound: str
    absolute: bool = False


@dataclass(frozen=True)
class Transition:
    src: str
    dst: str
    guard: Guard
    confirm: str = "t_confirm"   # parameter: seconds the guard must hold without a break


@dataclass
class Table:
    phases: list[Phase]
    transitions: list[Transition]
    points: dict            # name -> (expr_x, expr_y, expr_z), each a str parameter or callable
    params: dict            # name -> (value, unit, description)
    inputs: tuple = ("x", "y", "z", "vx", "vy", "vz")
    min_dwell: str = "t_min_dwell"
    # inputs from the mode hardware (mode_hardware FMU) and their start values
    hardware: tuple = (("gear_pos", 0.0, "actual landing-gear position (connect hw.gear_pos)"),
                       ("rotor_dir_act", -1.0, "actual ESC direction (connect hw.rotor_dir)"))

    def index(self, name):
        for i, p in enumerate(self.phases):
            if p.name == name:
                return i
        raise KeyError(f"FSM table: no phase '{name}'")


# -- compiler -----------------------------------------------------------------------------------

@dataclass
class Compiled:
    """What the compiled FSM exposes to ``fsm.py`` (and to tests evaluating it in Python)."""
    outputs: dict = field(default_factory=dict)   # name -> SX (of states and parameters)


def _select(idx, values):
    """Value of the phase ``idx``: a chain of if_else, exact for integer-valued idx."""
    out = ca.SX(values[-1])
    for i in range(len(values) - 2, -1, -1):
        out = ca.if_else(idx == i, values[i], out)
    return out


def compile_fsm(m, table: Table) -> Compiled:
    """Declare parameters, inputs, states, updates and outputs of ``table`` on model ``m``."""
    P = {name: m.parameter(name, v, unit, desc) for name, (v, unit, desc) in table.params.items()}
    U = {name: m.input(name, 0.0, "m/s" if name.startswith("v") else "m",
                       f"vehicle bus: {name}") for name in table.inputs}
    U.update({name: m.input(name, start, "1", desc) for name, start, desc in table.hardware})

    def point(name):
        return ca.vertcat(*[P[c] if isinstance(c, str) else c(P) for c in table.points[name]])

    n = len(table.phases)
    st = m.state("phase", 0, description="index of the active FSM phase", discrete=True)
    mode_prev = m.state("mode_prev", table.phases[0].mode, discrete=True,
                        description="mode one step earlier: which plant holds the current state")
    tau = m.state("tau", 0, "s", "time in the phase", discrete=True)
    s = m.state("s", 0, "m", "reference progress along the segment", discrete=True)
    sd = m.state("sd", 0, "m/s", "reference speed along the segment", discrete=True)
    timers = [m.state(f"confirm{k}", 0, "s", f"guard time of transition {t.src}->{t.dst}",
                      discrete=True) for k, t in enumerate(table.transitions)]
    h = m.h

    # geometry of every phase's reference
    a_pts, b_pts, lengths, speeds, accels, stops = [], [], [], [], [], []
    for ph in table.phases:
        if isinstance(ph.ref, Segment):
            a, b = point(ph.ref.a), point(ph.ref.b)
            speeds.append(P[ph.ref.speed])
            accels.append(P[ph.ref.accel])
            stops.append(1.0 if ph.ref.stop else 0.0)
        else:
            a = b = point(ph.ref.point)
            speeds.append(0.0)
            accels.append(1.0)
            stops.append(1.0)
        a_pts.append(a)
        b_pts.append(b)
        lengths.append(ca.norm_2(b - a))
    L = _select(st, lengths)
    A = ca.vertcat(*[_select(st, [p[i] for p in a_pts]) for i in range(3)])
    B = ca.vertcat(*[_select(st, [p[i] for p in b_pts]) for i in range(3)])

    # 1) reference generator: trapezoid, exact stop at the end when stop=1
    acc, vmax, stop = _select(st, accels), _select(st, speeds), _select(st, stops)
    # discrete braking curve: the largest speed from which steps of -acc*h stop exactly within
    # the remaining distance d (d = acc h^2 n (n+1) / 2 for v = n acc h); it reaches the end in
    # finitely many steps without exceeding acc
    dist = ca.fmax(L - s, 0)
    brake = acc * h * (ca.sqrt(0.25 + 2 * dist / (acc * h * h)) - 0.5)
    sd1 = ca.fmin(ca.fmin(sd + acc * h, vmax), ca.if_else(stop > 0.5, brake, vmax))
    s1 = ca.fmin(s + sd1 * h, L)
    sd1 = ca.if_else(s1 >= L, 0, sd1)
    tau1 = tau + h

    def reference(sv, Av, Bv, Lv):
        frac = ca.if_else(Lv > 1e-9, sv / ca.fmax(Lv, 1e-9), 1.0)
        return Av + (Bv - Av) * frac

    pos = ca.vertcat(U["x"], U["y"], U["z"])
    vel = ca.vertcat(U["vx"], U["vy"], U["vz"])

    def guard(g):
        if isinstance(g, All):
            out = ca.SX(1)
            for part in g.parts:
                out = ca.logic_and(out, guard(part))
            return out
        if isinstance(g, Dwell):
            return tau1 >= P[g.t] - 0.5 * h
        if isinstance(g, RefDone):
            return s1 >= L - 1e-9
        if isinstance(g, Near):
            return ca.norm_2(pos - point(g.point)) <= P[g.tol]
        if isinstance(g, Off):
            return ca.norm_2(pos[:2] - point(g.point)[:2]) > P[g.tol]
        if isinstance(g, HardwareReady):
            gear = _select(st, [ph.gear for ph in table.phases])
            rdir = _select(st, [ph.direction for ph in table.phases])
            return ca.logic_and(ca.fabs(U["gear_pos"] - gear) <= 1e-6,
                                ca.fabs(U["rotor_dir_act"] - rdir) <= 1e-6)
        if isinstance(g, Slow):
            return ca.norm_2(vel) <= P[g.tol]
        if isinstance(g, AtLeast):
            return U[g.signal] >= P[g.bound] - (P[g.margin] if g.margin else 0)
        if isinstance(g, AtMost):
            val = ca.fabs(U[g.signal]) if g.absolute else U[g.signal]
            return val <= P[g.bound]
        raise TypeError(f"FSM table: unknown guard {g!r}")

    # 2) confirmation timers and firing, first listed transition wins
    new_phase = st
    fired = ca.SX(0)
    timers1 = []
    for k, tr in enumerate(table.transitions):
        src, dst = table.index(tr.src), table.index(tr.dst)
        holding = ca.logic_and(st == src, guard(tr.guard))
        t1 = ca.if_else(holding, timers[k] + h, 0)
        timers1.append(t1)
        fire = ca.logic_and(ca.logic_and(holding, t1 >= P[tr.confirm] - 0.5 * h),
                            tau1 >= P[table.min_dwell] - 0.5 * h)
        fire = ca.logic_and(fire, ca.logic_not(fired))
        new_phase = ca.if_else(fire, dst, new_phase)
        fired = ca.logic_or(fired, fire)

    # 3) commit
    modes = [ph.mode for ph in table.phases]
    m.update("phase", new_phase)
    m.update("mode_prev", _select(st, modes))
    m.update("tau", ca.if_else(fired, 0, tau1))
    m.update("s", ca.if_else(fired, 0, s1))
    m.update("sd", ca.if_else(fired, 0, sd1))
    for k, t1 in enumerate(timers1):
        m.update(f"confirm{k}", ca.if_else(fired, 0, t1))

    # outputs (states only)
    ref = reference(s, A, B, L)
    seg = B - A
    heading = ca.if_else(ca.norm_2(seg[:2]) > 1e-6, ca.atan2(seg[1], seg[0]), 0)
    yaws = [P[ph.yaw] if ph.yaw else heading for ph in table.phases]
    unit_dir = seg / ca.fmax(L, 1e-9)
    out = Compiled()
    o = out.outputs
    o["mode"] = _select(st, modes)
    o["substate"] = _select(st, [ph.substate for ph in table.phases])
    o["phase"] = st
    o["bus_mode"] = mode_prev
    o["gear"] = _select(st, [ph.gear for ph in table.phases])
    o["servo_mode"] = _select(st, [ph.servo_mode for ph in table.phases])
    o["rotor_dir"] = _select(st, [ph.direction for ph in table.phases])
    for k, name in ((1, "terrestrial"), (2, "aerial"), (3, "aquatic")):
        o[f"active_{name}"] = _select(st, [1.0 if ph.mode == k else 0.0 for ph in table.phases])
        o[f"engage_{name}"] = _select(st, [1.0 if ph.mode == k and ph.engaged else 0.0
                                           for ph in table.phases])
    o["x_ref"], o["y_ref"], o["z_ref"] = ref[0], ref[1], ref[2]
    o["yaw_ref"] = _select(st, yaws)
    o["speed_ref"] = sd
    o["vx_ref"], o["vy_ref"], o["vz_ref"] = (sd * unit_dir[0], sd * unit_dir[1],
                                             sd * unit_dir[2])
    o["time_in_phase"] = tau
    o["done"] = _select(st, [1.0 if ph.done else 0.0 for ph in table.phases])
    return out
