"""Vehicle-state bus: the state outputs of the plant that holds the vehicle -> one bus.

Why: the FSM and the controllers read one vehicle state, and each plant's hand-over inputs
(x0 y0 z0 vx0 vy0 vz0 yaw0) must come from the plant that was active *before* the switch. The
FSM's ``bus_mode`` output is its mode one step earlier, so at the step where a new plant becomes
active the bus still shows the previous plant (whose held state is the vehicle's state at the
switch); the new plant latches it, and from the next step on the bus shows the new plant.
Inputs ``{mode}_{signal}`` for the three plants, ``mode`` (connect fsm.bus_mode); outputs the
plain signal names (same as the plant outputs). Pure direct feedthrough, no state.
"""
from cyclo_cosim.toolchain.model import Model
from models_src.mode_switch import MODES, select

SIGNALS = [("x", "m"), ("y", "m"), ("z", "m"), ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"),
           ("roll", "rad"), ("pitch", "rad"), ("yaw", "rad"), ("qw", "1"), ("qx", "1"),
           ("qy", "1"), ("qz", "1"), ("wx", "rad/s"), ("wy", "rad/s"), ("wz", "rad/s")]


def define():
    m = Model("vehicle_bus", description="vehicle state of the plant that holds the vehicle")
    mode = m.input("mode", 1, None, "plant holding the state: 1 terrestrial, 2 aerial, "
                   "3 aquatic (connect fsm.bus_mode)", type="Integer")
    for name, unit in SIGNALS:
        ins = [m.input(f"{md}_{name}", 1.0 if name == "qw" else 0.0, unit,
                       f"{name} of the {md} plant") for md in MODES]
        m.output(name, select(mode, ins), unit, f"vehicle {name}")
    return m
