"""Column names of a mission result CSV (scenarios/mission.toml; docs/mission.md).

The report, the plots and the pass criteria read the CSV through one ``Columns`` object, so a
scenario that names its instances differently (another study, a swapped controller instance)
passes its own mapping instead of renaming columns.
"""
from __future__ import annotations

from dataclasses import dataclass, field

MODE_NAMES = {1: "terrestrial", 2: "aerial", 3: "aquatic"}


@dataclass(frozen=True)
class Columns:
    time: str = "time"
    mode: str = "fsm.mode"
    phase: str = "fsm.phase"
    done: str = "fsm.done"
    position: tuple = ("bus.x", "bus.y", "bus.z")
    velocity: tuple = ("bus.vx", "bus.vy", "bus.vz")
    attitude: tuple = ("bus.roll", "bus.pitch", "bus.yaw")
    reference: tuple = ("fsm.x_ref", "fsm.y_ref", "fsm.z_ref")
    yaw_ref: str = "fsm.yaw_ref"
    actuators: tuple = ("switch.omega1", "switch.omega2", "switch.omega3", "switch.omega4",
                        "switch.servo")
    aerial_commands: tuple = ("ctrl_aerial.thrust", "ctrl_aerial.tau_x", "ctrl_aerial.tau_y",
                              "ctrl_aerial.tau_z")
    phase_names: dict = field(default_factory=dict)  # phase code -> name (empty: codes)
    # power outputs (W) summed into the per-mode energy; absent columns: no energy column
    power: tuple = ("terrestrial.power", "aerial.power", "aquatic.power")

    def required(self):
        return [self.time, self.mode, *self.position, *self.reference]

    def missing(self, df):
        return [c for c in self.required() if c not in df.columns]

    def phase_name(self, code):
        return self.phase_names.get(int(code), f"phase {int(code)}")


def mission_columns() -> Columns:
    """Columns of scenarios/mission.toml with the FSM's phase names."""
    return Columns(phase_names=fsm_module_attr("PHASE_NAMES", {}))


def fsm_module_attr(name, default):
    """An attribute of the active project's ``models_src/fsm.py`` (phase names, waypoints);
    ``default`` when that project has no FSM model. Loaded from the project's folder
    (``cyclo_cosim.paths``), never from a ``models_src`` that happens to be on ``sys.path`` or in
    the current directory."""
    from ..toolchain.build import import_module
    try:
        return getattr(import_module("fsm"), name)
    except (ImportError, AttributeError):
        return default
