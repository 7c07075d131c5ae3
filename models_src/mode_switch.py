"""Actuator command selector: the active mode's controller commands -> the plants' actuators.

Why an FMU: a scenario connects each input once, statically, so switching controllers at run
time has to happen inside an FMU. Inputs ``{mode}_omega1..4`` and ``{mode}_servo`` for mode in
aerial (from the mixer), terrestrial and aquatic (from their controllers); ``mode`` from the FSM
(1 terrestrial, 2 aerial, 3 aquatic). Outputs ``omega1..4``, ``servo``, connected to every
plant: only the active plant integrates them (inactive plants hold their state).
Pure direct feedthrough, no state; a mode outside 1..3 selects all zeros.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model

MODES = ("terrestrial", "aerial", "aquatic")   # mode codes 1, 2, 3
SIGNALS = [("omega1", "rad/s"), ("omega2", "rad/s"), ("omega3", "rad/s"), ("omega4", "rad/s"),
           ("servo", "rad")]


def select(mode, by_mode):
    """``by_mode[k]`` for mode == k + 1, else 0 (mode compared with a margin: robust to a
    Real-carried integer)."""
    out = ca.SX(0)
    for k, value in enumerate(by_mode):
        out = ca.if_else(ca.fabs(mode - (k + 1)) < 0.5, value, out)
    return out


def define():
    m = Model("mode_switch", description="selects the active mode's actuator commands")
    mode = m.input("mode", 1, None, "1 terrestrial, 2 aerial, 3 aquatic", type="Integer")
    for name, unit in SIGNALS:
        ins = [m.input(f"{md}_{name}", 0.0, unit, f"{name} from the {md} controller")
               for md in MODES]
        m.output(name, select(mode, ins), unit, f"{name} of the active mode")
    return m
