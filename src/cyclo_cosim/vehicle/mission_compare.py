"""PID vs NMPC over the whole mission: one table for all three modes, the paper's x/y/z figure.

Why: the paper swaps the aerial controller and compares the flights (section IV-B, "the
coordinates of NMPC and PID on x, y and z"); the terrestrial and aquatic legs use the same
controllers in both runs, so their rows show what the aerial swap does downstream (hand-over
state at touchdown, time) and that the mission still passes. ``mission_table`` gives, per run:
the mission pass criteria (analysis.criteria), and per mode the time spent, the rotor energy
(the plants' ``power``, as in the mission report) and the 3-D tracking RMSE over the mode's
samples. ``plot_aerial_xyz`` draws the aerial segment only (controller engaged), x, y, z
against time with the reference, and under each axis its error at its own scale.
"""
from __future__ import annotations

import re

import numpy as np
import pandas as pd

from ..atomic import save_figure
from . import criteria, report
from ..results import metrics
from .columns import MODE_NAMES, Columns


def has_mission_columns(df: pd.DataFrame) -> bool:
    """The columns the mission table reads (analysis.columns.Columns, plus the done flag)."""
    cols = Columns()
    return not cols.missing(df) and cols.done in df.columns


def mission_table(frames: dict) -> pd.DataFrame:
    """Rows: criteria (value, then PASS/FAIL overall), per-mode time, energy, RMSE 3-D."""
    cols = Columns()
    out = {}
    for name, df in frames.items():
        col = {}
        checks = criteria.check(df, cols)
        for row in checks.itertuples():
            m = re.match(r"touchdown at t=([0-9.]+) s: (.*)", row.criterion)
            if m:  # the time goes in its own row, so both runs share the criterion's row
                col["touchdown time [s]"] = m.group(1)
            name_ = f"touchdown: {m.group(2)}" if m else row.criterion
            col[f"criterion: {name_}"] = (f"{row.value:.4g}" if row.passed
                                          else f"{row.value:.4g} FAIL")
        col["all criteria"] = "PASS" if criteria.passed(checks) else "FAIL"
        done = df[cols.done].to_numpy() > 0.5
        col["mission done at [s]"] = (f"{df[cols.time].to_numpy()[done][0]:.2f}" if done.any()
                                      else "not done")
        times = metrics.time_per_value(df, cols.mode, cols.time)
        energy = report.mode_energy(df, cols)
        err = metrics.tracking_errors(df, {a: (m, r) for a, m, r in
                                           zip("xyz", cols.position, cols.reference)})
        mode = df[cols.mode].to_numpy()
        for m, label in MODE_NAMES.items():
            col[f"{label}: time [s]"] = f"{times.get(m, 0.0):.2f}"
            if energy:
                col[f"{label}: rotor energy [J]"] = f"{energy.get(m, 0.0):.1f}"
            col[f"{label}: RMSE 3-D [m]"] = f"{metrics.rmse(err['norm'][mode == m]):.4f}"
        if energy:
            col["total rotor energy [J]"] = f"{sum(energy.values()):.1f}"
        out[name] = col
    table = pd.DataFrame(out)
    table.index.name = "metric"
    return table


def plot_aerial_xyz(frames: dict, path, engage="fsm.engage_aerial"):
    """The aerial segment in the paper's form: x, y, z against time (reference dashed, one line
    per controller), each with an error panel (vehicle - reference) below at its own scale."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(6, 1, figsize=(10, 13), sharex=True,
                             gridspec_kw={"height_ratios": [2, 1, 2, 1, 2, 1]})
    first = next(iter(frames.values()))
    t_all = [df["time"][df[engage] > 0.5] for df in frames.values()]
    if not any(len(t) for t in t_all):  # a run that ends before the flight (study --stop)
        t_all = [df["time"] for df in frames.values()]
    t0 = min(t.min() for t in t_all if len(t))
    t1 = max(t.max() for t in t_all if len(t))
    for k, a in enumerate("xyz"):
        ax, ex = axes[2 * k], axes[2 * k + 1]
        on0 = (first["time"] >= t0) & (first["time"] <= t1)
        ax.plot(first["time"][on0], first[f"fsm.{a}_ref"][on0], "k--", lw=1, label="reference")
        for name, df in frames.items():
            on = df[engage].to_numpy() > 0.5
            ax.plot(df["time"][on], df[f"bus.{a}"][on], lw=1.2, label=name)
            e = (df[f"bus.{a}"] - df[f"fsm.{a}_ref"]).to_numpy()
            ex.plot(df["time"][on], e[on], lw=1.0, label=name)
        ax.set_ylabel(f"{a} [m]")
        ex.set_ylabel(f"{a} - {a}_ref [m]")
        ex.axhline(0.0, color="k", lw=0.6)
        for axx in (ax, ex):
            axx.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    axes[1].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(t0, t1)
    fig.suptitle("aerial segment (controller engaged): " + " vs ".join(frames))
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
