"""Mode-change hardware FMU: the landing-gear servos and the ESCs' rotor-direction setting.

Why its own FMU: the gear and the ESC direction are one physical device each, shared by all
three plants; holding them in one place means no plant has to hand their state over to the
next. The FSM commands them (paper III-A: gear opened for take-off and on water, retracted on
land; the ESCs reverse the motors between aerial and terrestrial mode), the plants use the
*actual* positions, and the FSM waits for them before it leaves a static phase.

- ``gear_cmd`` (0 retracted, 1 open) -> ``gear_pos`` in [0, 1], moving at the constant rate
  ``1 / t_gear`` (the gear servos' travel time, a rate-limited ramp).
- ``rotor_dir_cmd`` (+1: aerial direction, the rotors make lift; -1: reversed, terrestrial
  driving) -> ``rotor_dir`` in [-1, 1], moving at ``2 / t_reverse``: the ESC brakes the motors,
  reverses and spins up again. In between (|rotor_dir| < 1) the motors are only partly driven
  and at ``rotor_dir`` = 0 not at all; the plants scale the motor command by it
  (docs/plants.md, "Mode-change hardware").

Discrete: updated once per communication step, outputs are states (no direct feedthrough).
The FSM compares ``gear_pos`` and ``rotor_dir`` with what its phase commands (guard
``HardwareReady``) before it leaves a static phase.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.parameters import declare

NAMES = ("t_gear", "t_reverse", "gear_init", "rotor_dir_init")


def ramp(pos, cmd, rate, h):
    """One step of a rate-limited move of ``pos`` toward ``cmd``; lands exactly on ``cmd``
    (a rounding residue of the sum of steps would otherwise cost one extra step)."""
    new = pos + ca.fmin(ca.fmax(cmd - pos, -rate * h), rate * h)
    return ca.if_else(ca.fabs(cmd - new) < 1e-9, cmd, new)


def define():
    m = Model("mode_hardware", description="landing gear and ESC rotor direction: commanded "
              "by the FSM, used by the plants (deploy/retract and reversal times)")
    P = declare(m, "hardware", NAMES)
    gear_cmd = m.input("gear_cmd", 0, None, "landing gear command: 0 retracted, 1 open "
                       "(connect fsm.gear)", type="Integer")
    dir_cmd = m.input("rotor_dir_cmd", 1, None, "rotor direction command: +1 aerial (lift), "
                      "-1 reversed for driving (connect fsm.rotor_dir)", type="Integer")
    gear = m.state("gear_pos", P["gear_init"], "1", "gear position: 0 retracted, 1 open",
                   discrete=True)
    rdir = m.state("rotor_dir", P["rotor_dir_init"], "1",
                   "ESC direction: +1 aerial, -1 reversed, between: reversing", discrete=True)
    h = m.h
    g_target = ca.fmin(ca.fmax(gear_cmd, 0), 1)
    d_target = ca.if_else(dir_cmd < 0, -1, 1)
    m.update("gear_pos", ramp(gear, g_target, 1 / P["t_gear"], h))
    m.update("rotor_dir", ramp(rdir, d_target, 2 / P["t_reverse"], h))
    m.output("gear_pos", gear, "1", "actual gear position: 0 retracted (wheels on the ground), "
             "1 open (standing on the gear, rotors free)")
    m.output("rotor_dir", rdir, "1", "actual ESC direction: +1 aerial, -1 reversed; "
             "|rotor_dir| < 1 while reversing")
    return m
