"""PNG plots of a result (matplotlib, Agg backend: no display needed, same files every run).

Axis labels carry the units the FMUs declare (``results.units.for_frame``: from
``df.attrs["units"]``, or the sidecar ``files.read_csv`` puts in ``df.attrs["sidecar"]``); a
column whose unit is not known is labelled by its name alone, never with an assumed unit.

``plot_all`` writes path3d.png (3-D path coloured by mode, waypoints marked), tracking.png
(x, y, z against time with the references, modes shaded), attitude.png (roll, pitch, yaw with
the +-pi/6 tilt bound) and actuators.png (rotor speed and servo commands, and the aerial
controller's thrust and torques when recorded).
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..atomic import save_figure
from .columns import MODE_NAMES, Columns  # noqa: E402
from ..results.metrics import segments  # noqa: E402
from ..results.units import axis_unit, for_frame  # noqa: E402

MODE_COLORS = {1: "tab:brown", 2: "tab:blue", 3: "tab:cyan"}


def _shade_modes(ax, df, cols):
    for s in segments(df, cols.mode, cols.time).itertuples():
        ax.axvspan(s.start, s.stop, color=MODE_COLORS.get(int(s.value), "grey"), alpha=0.08,
                   lw=0)


def _save(fig, path):
    fig.tight_layout()
    save_figure(fig, path, dpi=110, metadata={"Software": None})
    return path


def plot_path3d(df, cols: Columns, path, waypoints=()):
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    p = df[list(cols.position)].to_numpy(dtype=float)
    for s in segments(df, cols.mode, cols.time).itertuples():
        sl = slice(s.first, min(s.last + 2, len(df)))  # join the segments
        ax.plot(*p[sl].T, color=MODE_COLORS.get(int(s.value), "grey"), lw=1.5)
    for m, c in MODE_COLORS.items():
        ax.plot([], [], color=c, label=MODE_NAMES[m])
    ref = df[list(cols.reference)].to_numpy(dtype=float)
    ax.plot(*ref.T, "k--", lw=0.6, label="reference")
    if len(waypoints):
        ax.scatter(*np.asarray(waypoints, dtype=float).T, color="red", marker="o", s=20,
                   label="waypoints")
    units = for_frame(df)
    for setter, name, col in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), "xyz",
                                 cols.position):
        setter(name + axis_unit(units, [col]))
    ax.legend(loc="upper left")
    ax.set_title("vehicle path by mode")
    return _save(fig, path)


def plot_tracking(df, cols: Columns, path):
    t = df[cols.time]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    units = for_frame(df)
    for ax, m, r, name in zip(axes, cols.position, cols.reference, "xyz"):
        _shade_modes(ax, df, cols)
        ax.plot(t, df[m], lw=1.2, label=name)
        ax.plot(t, df[r], "k--", lw=0.8, label=f"{name} ref")
        ax.set_ylabel(name + axis_unit(units, [m, r]))
        ax.legend(loc="upper left")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")  # the master's time is in seconds
    axes[0].set_title("position and reference (shading: brown terrestrial, blue aerial, "
                      "cyan aquatic)")
    return _save(fig, path)


def plot_attitude(df, cols: Columns, path):
    t = df[cols.time]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    units = for_frame(df)
    for ax, c, name in zip(axes, cols.attitude, ("roll", "pitch", "yaw")):
        _shade_modes(ax, df, cols)
        ax.plot(t, df[c], lw=1.0, label=name)
        if name != "yaw":
            for b in (-math.pi / 6, math.pi / 6):
                ax.axhline(b, color="r", ls=":", lw=0.8)
        elif cols.yaw_ref in df.columns:
            ax.plot(t, df[cols.yaw_ref], "k--", lw=0.8, label="yaw ref")
        ax.set_ylabel(name + axis_unit(units, [c]))
        ax.legend(loc="upper left")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title("attitude (dotted: +-pi/6 tilt bound)")
    return _save(fig, path)


def plot_actuators(df, cols: Columns, path):
    t = df[cols.time]
    act = [c for c in cols.actuators if c in df.columns]
    aer = [c for c in cols.aerial_commands if c in df.columns]
    units = for_frame(df)
    panels = [("rotor speed commands", [c for c in act if "omega" in c]),
              ("servo command", [c for c in act if "servo" in c]),
              ("aerial thrust", aer[:1]), ("aerial torques", aer[1:])]
    panels = [(label + axis_unit(units, names), names) for label, names in panels if names]
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.3 * len(panels) + 0.5),
                             sharex=True, squeeze=False)
    for ax, (label, names) in zip(axes[:, 0], panels):
        _shade_modes(ax, df, cols)
        for c in names:
            ax.plot(t, df[c], lw=0.8, label=c.split(".")[-1])
        ax.set_ylabel(label, fontsize=8)
        ax.legend(loc="upper left", fontsize=7, ncol=4)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def plot_all(df, cols: Columns, out_dir, waypoints=()) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return {"path3d": plot_path3d(df, cols, out / "path3d.png", waypoints),
            "tracking": plot_tracking(df, cols, out / "tracking.png"),
            "attitude": plot_attitude(df, cols, out / "attitude.png"),
            "actuators": plot_actuators(df, cols, out / "actuators.png")}
