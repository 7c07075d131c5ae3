"""The aerial cascade PID under another tool's variable names and units (a test of --map).

Same controller as models_src/pid_aerial.py; its inputs are renamed (RENAME: ours -> theirs)
and the attitude angles come in degrees (converted to radians inside, as a controller written
in degrees would), so a mapped connection from the plant's rad outputs needs a unit conversion.
"""
import math

import models_src.pid_aerial as base
from cyclo_cosim.toolchain.model import Model

RENAME = {"x": "meas_px", "y": "meas_py", "z": "meas_pz", "vx": "meas_vx", "vy": "meas_vy",
          "vz": "meas_vz", "roll": "phi", "pitch": "theta", "yaw": "psi", "qw": "q0",
          "qx": "q1", "qy": "q2", "qz": "q3", "wx": "p_rate", "wy": "q_rate", "wz": "r_rate",
          "x_ref": "sp_x", "y_ref": "sp_y", "z_ref": "sp_z", "yaw_ref": "sp_psi",
          "active": "enable", "thrust": "F_cmd", "tau_x": "Mx_cmd", "tau_y": "My_cmd",
          "tau_z": "Mz_cmd"}


DEGREES = {"roll", "pitch", "yaw", "yaw_ref"}


class Renamed(Model):
    def input(self, name, start=0.0, unit=None, *args, **kw):
        if name in DEGREES:
            sym = super().input(RENAME[name], start, "deg", *args, **kw)
            return sym * (math.pi / 180)
        return super().input(RENAME.get(name, name), start, unit, *args, **kw)

    def output(self, name, *args, **kw):
        return super().output(RENAME.get(name, name), *args, **kw)


def define():
    saved = base.Model
    base.Model = Renamed
    try:
        m = base.define()
    finally:
        base.Model = saved
    m.name = "pid_renamed"
    return m
