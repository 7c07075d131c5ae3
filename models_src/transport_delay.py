"""Transport delay FMU: the aerial controller's commands (thrust, tau_x, tau_y, tau_z) delayed by
``delay_steps`` communication steps (paper III-B: "when a command is given to an aircraft, the
command is often not immediately responded to, but after a delay" -- the reason it gives for
the NMPC).

A shift register of ``MAX_STEPS + 1`` samples per signal, updated once per communication step:
the update stores the input of this step in slot 0 and shifts the others, the output is slot
``delay_steps`` (0: this step's input, as if the element were not there; k: the input of k steps
ago). Outputs are states (no direct feedthrough). ``delay_steps`` must be an integer in
0..MAX_STEPS (with the mission's 20 ms step, 0..8 = 0..160 ms); any other value fails the first
doStep with an error naming it (vehicle.check_parameters), never a rounded or clipped delay.
Until k steps have passed the output is the start value (0: no command; the FSM engages the controller only after the
static phases, so the buffer holds the real commands by then).
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.vehicle import check_parameters

MAX_STEPS = 8
SIGNALS = (("thrust", "N"), ("tau_x", "N.m"), ("tau_y", "N.m"), ("tau_z", "N.m"))


def define():
    m = Model("transport_delay", description=f"aerial commands delayed by 0..{MAX_STEPS} "
              "communication steps (shift register)")
    d = m.parameter("delay_steps", 0.0, "1", f"delay in communication steps, an integer "
                    f"0..{MAX_STEPS}")
    k = ca.fmin(ca.fmax(ca.floor(d + 0.5), 0), MAX_STEPS)
    for name, unit in SIGNALS:
        x = m.input(f"{name}_in", 0.0, unit, f"{name} command from the controller")
        buf = [m.state(f"{name}_b{j}", 0.0, unit, f"{name} of {j} steps ago", discrete=True)
               for j in range(MAX_STEPS + 1)]
        m.update(f"{name}_b0", x)
        for j in range(1, MAX_STEPS + 1):
            m.update(f"{name}_b{j}", buf[j - 1])
        out = buf[MAX_STEPS]
        for j in range(MAX_STEPS - 1, -1, -1):
            out = ca.if_else(k == j, buf[j], out)
        m.output(name, out, unit, f"{name} delayed by delay_steps steps")
    check_parameters(m, [("delay_steps", "integer", MAX_STEPS + 1)])
    return m
