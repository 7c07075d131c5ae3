"""The robust mission (issue 15): mission criteria over seeds of sensor noise and turbulence.

Why: scenarios/mission_realistic.toml flies the paper's mission on the EKF's estimate with
noisy sensors and Dryden turbulence; one run passing says little, so the sweep files
``scenarios/sweeps/mission_realistic_{pid,nmpc}.toml`` run it over 50 Monte Carlo draws of the
seeds (every sensor and the turbulence have their own) on Dask, and this module turns their
results into the report: success rate, the distribution of each criterion, estimation error
per mode, and the worst run's plots.

    .venv/bin/python -m cyclo_cosim.vehicle.robust_mission [-o results/robust_mission]
        [--samples 50] [--stop S] [--workers 2] [--modes estimated,truth] [--report-only]

runs the sweeps (resuming: finished runs are skipped, cyclo_cosim.sweep) and writes
``DIR/report.md``, ``DIR/runs.csv`` (one row per run and controller), ``criteria.png``
(each criterion / its limit, every run), ``worst_<label>/`` (the mission report and plots of
the worst run, and its estimation error against the filter's 3-sigma bounds) and, per sweep,
vehicle/robustness.py's ``robustness.md`` (success rate with its Wilson interval). ``--modes
estimated,truth`` adds the same sweeps with ``nav.use_estimate=0`` (controllers on the exact
state).

``metrics(df)`` is the sweep metric (``call:cyclo_cosim.vehicle.robust_mission:metrics``): the
pass flag, each criterion's value (vehicle/criteria.py, evaluated on the true state ``bus.*``)
and the estimation figures of vehicle/estimation.py. A figure that does not exist in a run
(no touchdown, end not reached) is left out, never replaced by a stand-in number; the run then
counts as failed.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..results import markdown
from .. import paths
from . import criteria, estimation, run_criteria
from .run_criteria import short_name

SWEEPS = {"pid": "mission_realistic_pid.toml", "nmpc": "mission_realistic_nmpc.toml"}
# this report's metric names (with their unit) for run_criteria's short names
COLUMNS = {"landing": "touchdown_dist_m", "no_touchdown": "touchdown_dist_m",
           "touchdown_speed": "touchdown_speed_mps", "tilt": "tilt_max_rad",
           "z_min": "z_min_m", "end": "end_dist_m"}
# metric -> (limit, kind): "max" = value must be <= limit, "min" = >= limit (the 7 waypoints
# of the paper's mission)
_L = run_criteria.LIMITS
LIMITS = {**{f"wp{k}_m": (_L["waypoints"], "max") for k in range(7)},
          "touchdown_dist_m": (_L["landing"], "max"),
          "touchdown_speed_mps": (_L["touchdown_speed"], "max"),
          "tilt_max_rad": (_L["tilt"], "max"), "z_min_m": (_L["z_min"], "min"),
          "end_dist_m": (_L["end"], "max")}


def _key(criterion: str) -> str:
    """criteria.check's row name -> this report's metric name."""
    name = short_name(criterion)
    return f"{name}_m" if name.startswith("wp") else COLUMNS[name]


def metrics(df: pd.DataFrame) -> dict:
    """Sweep metric: ``passed`` (1/0), ``failed_criteria``, each criterion, ``est_*``."""
    table = criteria.check(df)
    out = {"passed": float(criteria.passed(table)),
           "failed_criteria": float((~table["passed"]).sum())}
    for row in table.to_dict("records"):
        if math.isfinite(row["value"]):
            out[_key(row["criterion"])] = float(row["value"])
    out.update(estimation.metrics(df))
    return out


def run_sweeps(out: Path, samples=None, stop=None, workers=2, modes=("estimated",),
               progress=True, controllers=tuple(SWEEPS)):
    """Run (or resume) the PID and NMPC sweeps in each navigation mode ("estimated": the
    sweep files as they are, "truth": with nav.use_estimate=0); -> {label: dir}."""
    from ..sweep.file import merge_sweep_file
    from ..sweep.driver import Sweep, parse_metrics, parse_params, run_sweep

    dirs = {}
    for ctrl in controllers:
        name = SWEEPS[ctrl]
        for mode in modes:
            if mode not in ("estimated", "truth"):
                raise ValueError(f"robust mission: unknown mode '{mode}' (estimated, truth)")
            args = argparse.Namespace(scenario=str(paths.ROOT / "scenarios" / "sweeps" / name),
                                      param=[], sets=[], swaps=[], metric=[],
                                      metric_signals=None, samples=samples, seed=None,
                                      start=None, stop=stop, step=None, timeout=None,
                                      workers=None, output=None)
            merge_sweep_file(args)
            sets = list(args.sets) + (["nav.use_estimate=0"] if mode == "truth" else [])
            sweep = Sweep(Path(args.scenario), parse_params(args.param), samples=args.samples,
                          seed=args.seed or 0, sets=sets, swaps=list(args.swaps),
                          stop=args.stop, timeout=args.timeout or 900,
                          metrics=parse_metrics(args.metric),
                          metric_signals=args.metric_signals)
            label = f"{ctrl}_{mode}"
            dirs[label] = out / f"sweep_{label}"
            run_sweep(sweep, dirs[label], workers=workers, progress=progress)
    return dirs


def collect(dirs: dict) -> pd.DataFrame:
    """One row per run: label, run, status, passed, criteria, estimation figures."""
    frames = []
    for label, d in dirs.items():
        s = pd.read_csv(Path(d) / "summary.csv")
        s.insert(0, "label", label)
        s["csv"] = [str(Path(d) / "runs" / Path(c).name) if isinstance(c, str) else "" for c in
                    s["csv"]]
        if "passed" not in s.columns:
            s["passed"] = 0.0
        s["passed"] = run_criteria.succeeded(s, "passed").astype(float)
        frames.append(s)
    return pd.concat(frames, ignore_index=True)


def margin(row) -> float:
    """Largest criterion value relative to its limit (> 1: a criterion failed); inf when a
    criterion is missing (no touchdown, end not reached) or the run did not finish."""
    if row.get("status") != "ok":
        return math.inf
    worst = 0.0
    for key, (limit, kind) in LIMITS.items():
        v = row.get(key)
        if v is None or not np.isfinite(v):
            return math.inf
        worst = max(worst, v / limit if kind == "max" else (1.0 if v >= limit else math.inf))
    return worst


def _md(df):
    return markdown.frame(df, lambda v: f"{v:.3g}" if isinstance(v, float)
                          else markdown.escape(v))


def report(dirs: dict, out: Path) -> Path:
    """report.md, runs.csv, criteria.png and worst_<label>/ from the sweeps in ``dirs``."""
    from ..atomic import save_figure, write_atomic

    out.mkdir(parents=True, exist_ok=True)
    runs = collect(dirs)
    runs["margin"] = [margin(r) for r in runs.to_dict("records")]
    write_atomic(out / "runs.csv", runs.to_csv(index=False, float_format="%.6g"))
    md = ["# Robust mission: success over seeds of sensor noise and turbulence", "",
          "Scenario `scenarios/mission_realistic.toml`; sweeps " + ", ".join(
              f"`{Path(d).name}`" for d in dirs.values()) + ". A run succeeds when every "
          "mission criterion (vehicle/criteria.py, on the true state) passes.", "",
          "## Success rate", ""]
    rate = runs.groupby("label").agg(runs=("passed", "size"), passed=("passed", "sum"),
                                     ok=("status", lambda s: int((s == "ok").sum())))
    rate["success_%"] = 100 * rate["passed"] / rate["runs"]
    md += [_md(rate.reset_index()), "", "## Criteria (min / median / 95th percentile / max)", ""]
    rows = []
    for key, (limit, kind) in LIMITS.items():
        for label, g in runs.groupby("label"):
            dist = run_criteria.distribution(g[key] if key in g else [])
            rows.append({"criterion": key, "limit": f"{'<=' if kind == 'max' else '>='} "
                         f"{limit:.3g}", "label": label, "n": dist["n"],
                         **{q: dist.get(q, math.nan) for q in ("min", "median", "p95", "max")}})
    md += [_md(pd.DataFrame(rows)), "", "## Estimation error (mean over runs)", ""]
    est_cols = [c for c in runs.columns if c.startswith("est_")]
    if est_cols:
        e = runs.groupby("label")[est_cols].mean().T
        e.index.name = "figure"
        md += [_md(e.reset_index()), ""]
    md += ["## Worst runs", ""]
    for label, g in runs.groupby("label"):
        w = g.loc[g["margin"].idxmax()] if np.isfinite(g["margin"]).all() else \
            g[~np.isfinite(g["margin"])].iloc[0]
        params = {k: int(w[k]) for k in g.columns if k.endswith("seed")}
        md.append(f"- `{label}`: run {int(w['run'])} ({w['status']}, largest criterion / "
                  f"limit {w['margin']:.3g}), seeds {params}, plots `worst_{label}/`")
        if isinstance(w["csv"], str) and Path(w["csv"]).is_file():
            _worst_plots(Path(w["csv"]), out / f"worst_{label}")
    md.append("")
    from . import robustness  # the generic robustness report (Wilson interval, failing runs)
    for label, d in dirs.items():
        robustness.report(d, "mission", title=f"robust mission, {label}")
        md.append(f"- `{label}`: `{Path(d).name}/robustness.md` (success rate with its 95 % "
                  "Wilson interval, pass rate per criterion, failing runs)")
    md.append("")
    _criteria_figure(runs, out / "criteria.png", save_figure)
    write_atomic(out / "report.md", "\n".join(md))
    return out / "report.md"


def _worst_plots(csv: Path, target: Path):
    """The mission report and plots of one run, plus its estimation error with 3-sigma."""
    from ..atomic import save_figure
    from ..errors import CliError
    from .report import load_result, make_report

    try:
        df, cols = load_result(csv)
        make_report(df, cols, target, csv, with_criteria=True)  # a failed criterion is a row
    except CliError as err:
        print(f"warning: no report of {csv}: {err}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    df = pd.read_csv(csv)
    err = estimation.errors(df)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, (block, names) in zip(axes, (("pos", "xyz"), ("vel", ("vx", "vy", "vz")),
                                          ("att", ("thx", "thy", "thz")))):
        for i, n in enumerate(names):
            line, = ax.plot(df["time"], err[block][:, i], lw=0.8, label=n)
            ax.plot(df["time"], 3 * np.sqrt(df[f"est.P_{n}"]), lw=0.5, ls="--",
                    color=line.get_color())
        ax.set_ylabel({"pos": "m", "vel": "m/s", "att": "rad"}[block])
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[0].set_title("estimation error (truth - estimate) and 3 sigma")
    axes[-1].set_xlabel("time (s)")
    save_figure(fig, target / "estimation_error.png", dpi=100)


def _criteria_figure(runs, target, save_figure):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = [k for k, (_, kind) in LIMITS.items() if kind == "max" and k in runs]
    fig, ax = plt.subplots(figsize=(10, 4))
    labels = sorted(runs["label"].unique())
    for j, label in enumerate(labels):
        g = runs[runs["label"] == label]
        for i, k in enumerate(keys):
            v = g[k].dropna() / LIMITS[k][0]
            x = i + (j - (len(labels) - 1) / 2) * 0.8 / max(len(labels), 1)
            ax.plot(np.full(len(v), x), v, ".", ms=3, alpha=0.6,
                    color=f"C{j}", label=label if i == 0 else None)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(range(len(keys)), keys, rotation=30, fontsize=8)
    ax.set_ylabel("value / limit (<= 1 passes)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, target, dpi=100)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m cyclo_cosim.vehicle.robust_mission",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("-o", "--output", default="results/robust_mission")
    p.add_argument("--samples", type=int, help="runs per sweep (default: the sweep files' 50)")
    p.add_argument("--stop", type=float, help="shorten every run (s)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--modes", default="estimated", help="comma-separated navigation modes: "
                   "estimated (default), truth (controllers on the exact state)")
    p.add_argument("--report-only", action="store_true", help="report on existing sweeps")
    p.add_argument("-q", "--quiet", action="store_true")
    a = p.parse_args(argv)
    out = Path(a.output)
    if a.report_only:
        dirs = {d.name[len("sweep_"):]: d for d in sorted(out.glob("sweep_*"))
                if (d / "summary.csv").is_file()}
        if not dirs:
            raise SystemExit(f"{out}: no sweep_*/summary.csv to report on")
    else:
        dirs = run_sweeps(out, a.samples, a.stop, a.workers, tuple(a.modes.split(",")),
                          not a.quiet)
    path = report(dirs, out)
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
