"""Per-phase and per-mode tables of a result, written as Markdown and CSV.

A phase is a contiguous run of the FSM's phase code (or of the mode, if the CSV has no phase
column). Per phase: duration, position RMSE per axis and in 3-D, maximum 3-D error, overshoot
and 2 % settling time of the phase's reference step, rise time, control effort. The step of a
phase is its reference displacement on the dominant axis; its response window runs to the next
phase in which the reference moves again (so a hover after a transit counts toward the transit's
overshoot and settling). Phases whose reference does not move have no step (NaN).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..results import markdown
from ..atomic import write_atomic
from ..results import metrics
from .columns import MODE_NAMES, Columns

BAND_MIN = 0.05  # m: settling band floor, below the controllers' steady ripple


def _moves(df, cols, first, last):
    ref = df[list(cols.reference)].to_numpy(dtype=float)
    return float(np.abs(ref[last] - ref[first]).max()) > 1e-6


def phase_table(df: pd.DataFrame, cols: Columns) -> pd.DataFrame:
    key = cols.phase if cols.phase in df.columns else cols.mode
    seg = metrics.segments(df, key, cols.time)
    err = metrics.tracking_errors(df, {a: (m, r) for a, m, r in
                                       zip("xyz", cols.position, cols.reference)})
    t = df[cols.time].to_numpy(dtype=float)
    act = [c for c in cols.actuators if c.startswith("switch.omega") and c in df.columns]
    thrust = cols.aerial_commands[0] if cols.aerial_commands[0] in df.columns else None
    rows = []
    seg_list = list(seg.itertuples())
    for k, s in enumerate(seg_list):
        sl = slice(s.first, s.last + 1)
        e = err.iloc[sl]
        mode = int(df[cols.mode].iloc[s.first])
        row = {"phase": cols.phase_name(s.value) if key == cols.phase else MODE_NAMES.get(mode),
               "mode": MODE_NAMES.get(mode, str(mode)), "start": s.start, "duration":
               s.stop - s.start, "rmse_x": metrics.rmse(e["x"]), "rmse_y": metrics.rmse(e["y"]),
               "rmse_z": metrics.rmse(e["z"]), "rmse_3d": metrics.rmse(e["norm"]),
               "max_error": metrics.max_error(e["norm"])}
        row.update(_step_metrics(df, cols, seg_list, k))
        tt = t[sl]
        row["effort_omega"] = sum(metrics.control_effort(tt, df[c].to_numpy()[sl]) for c in act)
        row["effort_thrust"] = (metrics.control_effort(tt, df[thrust].to_numpy()[sl])
                                if thrust and mode == 2 else math.nan)
        rows.append(row)
    return pd.DataFrame(rows)


def _step_metrics(df, cols, seg_list, k):
    s = seg_list[k]
    nan = {"axis": "", "step": math.nan, "overshoot_pct": math.nan, "rise_time": math.nan,
           "settling_time": math.nan}
    if not _moves(df, cols, s.first, s.last):
        return nan
    last = s.last
    for nxt in seg_list[k + 1:]:
        if _moves(df, cols, nxt.first, nxt.last):
            break
        last = nxt.last
    ref = df[list(cols.reference)].to_numpy(dtype=float)
    delta = ref[s.last] - ref[s.first]
    ax = int(np.argmax(np.abs(delta)))
    sl = slice(s.first, last + 1)
    t = df[cols.time].to_numpy(dtype=float)[sl]
    y = df[cols.position[ax]].to_numpy(dtype=float)[sl]
    y0, y1 = ref[s.first, ax], ref[s.last, ax]
    out = metrics.step_response(t, y, y0, y1, band_min=BAND_MIN)
    return {"axis": "xyz"[ax], "step": y1 - y0, **out}


def mode_energy(df: pd.DataFrame, cols: Columns) -> dict:
    """Energy (J) per mode value: the sum of the ``cols.power`` columns held over each sample
    interval (as the recorded values are), {} when the result has no power columns."""
    if not cols.power or any(c not in df.columns for c in cols.power):
        return {}
    t = df[cols.time].to_numpy(dtype=float)
    p = sum(df[c].to_numpy(dtype=float) for c in cols.power)
    dt = np.r_[np.diff(t), 0.0]
    mode = df[cols.mode].to_numpy()
    return {m: float(np.sum(p[mode == m] * dt[mode == m])) for m in np.unique(mode)}


def mode_table(df: pd.DataFrame, cols: Columns) -> pd.DataFrame:
    times = metrics.time_per_value(df, cols.mode, cols.time)
    total = sum(times.values()) or 1.0
    energy = mode_energy(df, cols)
    rows = [{"mode": MODE_NAMES.get(int(m), str(m)), "time": v, "share_pct": 100 * v / total}
            for m, v in sorted(times.items())]
    if energy:
        for row, (m, _) in zip(rows, sorted(times.items())):
            row["energy_J"] = energy.get(m, 0.0)
    return pd.DataFrame(rows)


def _md_table(table: pd.DataFrame, floatfmt="{:.3g}") -> str:
    """Pass flags as yes / **NO**, NaN as an en dash."""
    def fmt(v):
        if isinstance(v, (bool, np.bool_)):
            return "yes" if v else "**NO**"
        return markdown.number(v, floatfmt)
    return markdown.frame(table, fmt)


def write_report(df: pd.DataFrame, out_dir, cols: Columns, title="Result report",
                 checks: pd.DataFrame | None = None, source="") -> dict:
    """Write ``report.md``, ``phases.csv``, ``modes.csv`` (and ``criteria.csv``) into
    ``out_dir``; returns {name: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    phases, modes = phase_table(df, cols), mode_table(df, cols)
    paths = {"phases": out / "phases.csv", "modes": out / "modes.csv", "report": out / "report.md"}
    write_atomic(paths["phases"], phases.to_csv(index=False, float_format="%.6g"))
    write_atomic(paths["modes"], modes.to_csv(index=False, float_format="%.6g"))
    md = [f"# {title}", ""]
    if source:
        md += [f"Source: `{source}`", ""]
    if checks is not None:
        paths["criteria"] = out / "criteria.csv"
        write_atomic(paths["criteria"], checks.to_csv(index=False, float_format="%.6g"))
        verdict = "PASS" if bool(checks["passed"].all()) else "FAIL"
        md += [f"## Pass criteria: {verdict}", "", _md_table(checks, "{:.4g}"), ""]
    md += ["## Phases", "",
           "Errors are vehicle position minus reference (m); overshoot/settling refer to the "
           "phase's reference step on `axis` (2 % band, at least "
           f"{BAND_MIN} m); effort_omega = sum of the integral of omega_i^2 dt (rad^2/s), "
           "effort_thrust = integral of thrust^2 dt (N^2 s).", "", _md_table(phases), "",
           "## Time per mode", "", ("energy_J: rotor energy of the mode (sum of the plants' "
                                   "`power` outputs over time)\n\n" if "energy_J" in modes
                                   else "") + _md_table(modes), ""]
    write_atomic(paths["report"], "\n".join(md))
    return paths


def load_result(path):
    """A mission result CSV as (DataFrame, Columns); CliError naming the file when unreadable,
    incomplete or lacking the mission columns."""
    from ..errors import CliError
    from ..results.files import read_csv
    from .columns import mission_columns

    df = read_csv(path)
    cols = mission_columns()
    missing = cols.missing(df)
    if missing:
        raise CliError(f"{path}: missing column(s) {', '.join(missing)} (a mission result "
                       "needs them; see docs/mission.md). For any other result use "
                       "--step SIGNAL:REF (e.g. --step plant.y:ctrl.ref)")
    return df, cols


def make_report(df, cols, out_dir, source, with_criteria, plots=True):
    """Tables, plots and (optionally) criteria; returns (paths dict, criteria table or None)."""
    from . import criteria, plots as plotting

    checks = criteria.check(df, cols) if with_criteria else None
    paths = write_report(df, out_dir, cols, title=f"Report: {source}", checks=checks,
                                source=str(source))
    if plots:
        paths.update(plotting.plot_all(df, cols, out_dir, criteria.mission_waypoints()[0]))
    return paths, checks
