"""Step-response metrics of any result: ``SIGNAL`` against a reference ``REF``.

Generic (it knows no vehicle): ``cyclo-cosim report RESULT.csv --step SIGNAL:REF`` and
``cyclo-cosim compare-runs A.csv B.csv --step SIGNAL:REF`` are built on it, and the mission report
uses the same definitions (``results.metrics``: overshoot, 10-90 % rise, 2 % settling, effort).

A *step* is where the reference changes value: the response window runs from that sample to the
next change (or the end of the run), and the step goes from the previous reference value to the
new one. The first window starts at the first sample; its step goes from the signal's first
value to the reference's, when they differ (a run that starts away from its set-point). ``REF``
is a column name or a number (a constant reference).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import markdown
from ..atomic import write_atomic
from ..errors import CliError
from . import metrics

PCT = 2.0  # settling band, % of the step


@dataclass
class StepSpec:
    signal: str
    ref: str  # a column name, or a number as text

    @classmethod
    def parse(cls, text: str) -> "StepSpec":
        sig, sep, ref = text.rpartition(":")
        if not sep or not sig or not ref:
            raise CliError(f"--step {text!r}: expected SIGNAL:REF (REF a column or a number), "
                           "e.g. plant.w:ctrl.ref or plant.y:1.0")
        return cls(sig, ref)

    def reference(self, df: pd.DataFrame, source="") -> np.ndarray:
        if self.ref in df.columns:
            return df[self.ref].to_numpy(dtype=float)
        try:
            value = float(self.ref)
        except ValueError:
            raise CliError(f"{source}: no column '{self.ref}' (reference of --step "
                           f"{self.signal}:{self.ref}); columns: {_some(df)}") from None
        return np.full(len(df), value)


def _some(df, n=12):
    cols = [c for c in df.columns if c != "time"]
    return ", ".join(cols[:n]) + (f" (+{len(cols) - n} more)" if len(cols) > n else "")


def check_columns(df: pd.DataFrame, names, source, what="column") -> None:
    missing = [n for n in names if n not in df.columns]
    if missing:
        raise CliError(f"{source}: no {what}(s) {', '.join(missing)}; columns: {_some(df)}")


def step_table(df: pd.DataFrame, spec: StepSpec, efforts=(), source="") -> pd.DataFrame:
    """One row per reference step (module docstring): time, from, to, overshoot %, rise and
    settling time (s), error at the end of the window and the effort of each ``efforts``
    signal (integral of u^2 dt over the window)."""
    check_columns(df, [spec.signal, *efforts], source)
    t = df["time"].to_numpy(dtype=float)
    y = df[spec.signal].to_numpy(dtype=float)
    r = spec.reference(df, source)
    change = np.nonzero(np.abs(np.diff(r)) > 0)[0] + 1
    starts = np.r_[0, change]
    ends = np.r_[change - 1, len(t) - 1]
    rows = []
    for k, (a, b) in enumerate(zip(starts, ends)):
        y0 = y[0] if k == 0 else r[a - 1]
        y1 = r[a]
        sl = slice(a, b + 1)
        row = {"signal": spec.signal, "reference": spec.ref, "time": t[a], "from": y0,
               "to": y1, "window": t[b] - t[a]}
        if abs(y1 - y0) > 1e-12 and b > a:
            row.update(metrics.step_response(t[sl], y[sl], y0, y1, PCT))
        else:
            row.update({"overshoot_pct": math.nan, "rise_time": math.nan,
                        "settling_time": math.nan})
        row["final_error"] = y[b] - y1
        row["rmse"] = metrics.rmse(y[sl] - r[sl])
        for u in efforts:
            row[f"effort {u}"] = metrics.control_effort(t[sl], df[u].to_numpy(dtype=float)[sl])
        rows.append(row)
    table = pd.DataFrame(rows)
    steps = table[np.abs(table["to"] - table["from"]) > 1e-12]
    return steps.reset_index(drop=True) if len(steps) else table


def summary(df: pd.DataFrame, specs, efforts=(), source="") -> dict:
    """Flat {metric: value} of a run for a side-by-side table: per step of each spec its
    overshoot, rise and settling, then RMSE and effort over the whole run."""
    out = {}
    t = df["time"].to_numpy(dtype=float)
    for spec in specs:
        table = step_table(df, spec, (), source)
        for k, row in enumerate(table.itertuples(index=False)):
            tag = f"{spec.signal} step {k + 1} ({row[3]:.4g} -> {row[4]:.4g} at {row[2]:.4g} s)"
            out[f"{tag} overshoot [%]"] = row.overshoot_pct
            out[f"{tag} rise time [s]"] = row.rise_time
            out[f"{tag} settling {PCT:g} % [s]"] = row.settling_time
        err = df[spec.signal].to_numpy(dtype=float) - spec.reference(df, source)
        out[f"{spec.signal} RMSE"] = metrics.rmse(err)
        out[f"{spec.signal} max |error|"] = metrics.max_error(err)
    check_columns(df, efforts, source)
    for u in efforts:
        out[f"effort {u} [integral u^2 dt]"] = metrics.control_effort(
            t, df[u].to_numpy(dtype=float))
        out[f"max |{u}|"] = float(np.abs(df[u].to_numpy(dtype=float)).max())
    return out


def md_table(table: pd.DataFrame, index=False) -> str:
    """4 significant digits, NaN as an en dash; ``index``: the index as the first column."""
    return markdown.frame(table.reset_index() if index else table, markdown.number)


def _save(fig, path):
    from ..atomic import save_figure
    save_figure(fig, path, dpi=100)


def _safe(name):
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


def plot_overlay(frames: dict, spec: StepSpec | None, signal: str, path: Path, source=""):
    """``signal`` of every run (label -> DataFrame) against time, with the reference."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for label, df in frames.items():
        ax.plot(df["time"], df[signal], label=label, lw=1.2)
    if spec is not None:
        first = next(iter(frames.values()))
        ax.plot(first["time"], spec.reference(first, source), "k--", lw=1, label=spec.ref)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(signal)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def write_step_report(df: pd.DataFrame, specs, out_dir, efforts=(), source="",
                      plots=True) -> dict:
    """``report.md`` and ``steps.csv`` (and one plot per step signal and effort) in ``out_dir``.
    Everything is computed (and every column checked) before anything is written."""
    tables = [step_table(df, s, efforts, source) for s in specs]
    table = pd.concat(tables, ignore_index=True)
    out = Path(out_dir)
    paths = {"steps": out / "steps.csv", "report": out / "report.md"}
    md = [f"# Step report: {source}", "",
          "Per reference step (where the reference changes value; the window runs to the next "
          f"change): overshoot past the new value in % of the step, 10-90 % rise time, {PCT:g} % "
          "settling time from the step, error at the end of the window, RMSE of signal - "
          "reference over the window, effort = integral of u^2 dt over the window.", "",
          md_table(table), ""]
    if plots:
        for s in specs:
            paths[f"plot {s.signal}"] = out / f"step_{_safe(s.signal)}.png"
        for u in efforts:
            paths[f"plot {u}"] = out / f"effort_{_safe(u)}.png"
    write_atomic(paths["steps"], table.to_csv(index=False, float_format="%.6g"))
    if plots:
        for s in specs:
            plot_overlay({Path(source).stem or "run": df}, s, s.signal,
                         paths[f"plot {s.signal}"], source)
            md.append(f"![{s.signal}]({paths[f'plot {s.signal}'].name})")
        for u in efforts:
            plot_overlay({Path(source).stem or "run": df}, None, u, paths[f"plot {u}"], source)
            md.append(f"![{u}]({paths[f'plot {u}'].name})")
    write_atomic(paths["report"], "\n".join(md) + "\n")
    return paths


def compare_runs(frames: dict, specs, out_dir, efforts=(), signals=(), plots=True) -> tuple:
    """Side-by-side metrics (one column per run) + overlay plots; returns (table, paths)."""
    for label, df in frames.items():
        check_columns(df, [s.signal for s in specs] + list(efforts) + list(signals), label)
    table = pd.DataFrame({label: summary(df, specs, efforts, label)
                          for label, df in frames.items()})
    table.index.name = "metric"
    out = Path(out_dir)
    paths = {"table": out / "comparison.csv", "report": out / "comparison.md"}
    md = ["# Run comparison", "", "Runs: " + ", ".join(f"`{k}`" for k in frames), "",
          md_table(table, index=True), ""]
    write_atomic(paths["table"], table.to_csv(float_format="%.6g"))
    if plots:
        items = [(s.signal, s) for s in specs] + [(u, None) for u in efforts] + \
            [(g, None) for g in signals]
        for sig, spec in items:
            p = out / f"overlay_{_safe(sig)}.png"
            plot_overlay(frames, spec, sig, p)
            paths[f"plot {sig}"] = p
            md.append(f"![{sig}]({p.name})")
    write_atomic(paths["report"], "\n".join(md) + "\n")
    return table, paths
