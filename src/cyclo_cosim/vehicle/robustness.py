"""Robustness of the mission over a sweep: pass criteria per run, success rate, distributions.

Two halves:

* **Per run** (sweep metric hook, computed in the worker from the run's result table):
  ``call:cyclo_cosim.vehicle.robustness:mission_criteria`` (the whole paper mission,
  vehicle/criteria.py), ``...:aerial_part_criteria`` (scenarios that stop after the landing,
  e.g. aerial_pid_vs_nmpc.toml: waypoints up to the landing, landing, touchdown, tilt, z; no
  "reached the end") and ``...:hover_criteria`` (aerial hover scenarios without the FSM, e.g.
  aerial_gust.toml: the vehicle stays within the waypoint tolerance of its set-point, tilt,
  z). Each returns ``crit.NAME`` (the criterion's value, in its unit) and ``pass.NAME`` (1.0 /
  0.0) per criterion plus ``pass.all``. A value that does not exist (no touchdown, so no
  touchdown speed) is left out rather than invented; its ``pass.`` flag is 0.
* **Per sweep** (``report``): from any sweep directory whose summary has these columns (or,
  for an older sweep, recomputed from its per-run CSVs): the success rate with its 95 % Wilson
  interval, per-criterion pass rates and value distributions, the other metrics'
  distributions, the failing runs with their parameters; Markdown + PNGs, written atomically.
  A run that did not finish ``ok`` (failed, crashed, timed out) counts as a failed mission.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..results import markdown
from ..atomic import save_figure, write_atomic
from ..errors import CliError
from . import criteria
from .run_criteria import LIMITS, distribution, short_name, succeeded

# criterion short name -> (description, unit); the limits are criteria.check's defaults
CRITERIA = {
    "waypoints": ("worst closest approach to a waypoint", "m"),
    "landing": ("touchdown distance to the landing waypoint", "m"),
    "touchdown_speed": ("vertical touchdown speed", "m/s"),
    "tilt": ("max abs(roll), abs(pitch) in aerial mode", "rad"),
    "z_min": ("lowest altitude (limit: not below 0)", "m"),
    "end": ("distance to the last waypoint at the end (with done = 1)", "m"),
    "hold": ("largest distance from the hover set-point", "m"),
}


FLOOR = 1e-3  # value / limit below this is drawn at it (log axes)
KINDS = {"mission": "mission_criteria", "aerial_part": "aerial_part_criteria",
         "hover": "hover_criteria"}


def _from_check(table: pd.DataFrame, keep_end=True) -> dict:
    """criteria.check's rows -> crit.* / pass.* metrics."""
    out, passes = {}, {}

    def put(name, value, ok):
        if math.isfinite(value):
            out[f"crit.{name}"] = float(value)
        passes[name] = passes.get(name, True) and bool(ok)

    for row in table.itertuples():
        name = short_name(row.criterion)
        if name.startswith("wp"):
            put(name, row.value, row.passed)
            prev = out.get("crit.waypoints", -math.inf)
            if math.isfinite(row.value):
                out["crit.waypoints"] = max(prev, float(row.value))
            passes["waypoints"] = passes.get("waypoints", True) and bool(row.passed)
        elif name == "no_touchdown":  # neither value exists
            passes["landing"] = passes["touchdown_speed"] = False
        elif name != "end" or keep_end:
            put(name, row.value, row.passed)
    out.update({f"pass.{k}": float(v) for k, v in passes.items() if not k.startswith("wp")})
    out["pass.all"] = float(all(v for k, v in passes.items()))
    return out


def _end_distance(df, waypoints, cols):
    p = df[list(cols.position)].to_numpy(dtype=float)[-1]
    return float(np.linalg.norm(p - np.asarray(waypoints[-1])))


def mission_criteria(df: pd.DataFrame) -> dict:
    """Every criterion of the paper's mission (vehicle/criteria.py) for one run. The end
    distance is reported even when ``done`` never came (its flag is 0 then)."""
    from .columns import Columns
    cols = Columns()
    waypoints, landing = criteria.mission_waypoints()
    out = _from_check(criteria.check(df, cols, waypoints, landing))
    out["crit.end"] = _end_distance(df, waypoints, cols)
    return out


def aerial_part_criteria(df: pd.DataFrame) -> dict:
    """The mission's criteria up to and including the landing (scenarios that stop after the
    aerial part): waypoints 0..landing, landing distance and speed, tilt, altitude."""
    from .columns import Columns
    waypoints, landing = criteria.mission_waypoints()
    return _from_check(criteria.check(df, Columns(), waypoints[:landing + 1], landing),
                       keep_end=False)


def hover_criteria(df: pd.DataFrame, prefix="aerial", ref="ctrl") -> dict:
    """Aerial hover without the FSM (plant ``aerial.*``, set-point ``ctrl.*_ref``): the whole
    run is aerial, there are no waypoints and no landing. Hold = the largest 3-D distance from
    the set-point, against the waypoint tolerance; tilt and altitude as in the mission."""
    need = [f"{prefix}.{a}" for a in ("x", "y", "z", "roll", "pitch")] + \
        [f"{ref}.{a}_ref" for a in "xyz"]
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise KeyError(f"hover criteria: the result has no column(s) {', '.join(missing)}")
    p = df[[f"{prefix}.{a}" for a in "xyz"]].to_numpy(dtype=float)
    r = df[[f"{ref}.{a}_ref" for a in "xyz"]].to_numpy(dtype=float)
    hold = float(np.linalg.norm(p - r, axis=1).max())
    tilt = float(np.abs(df[[f"{prefix}.roll", f"{prefix}.pitch"]].to_numpy(float)).max())
    z_min = float(p[:, 2].min())
    passes = {"hold": hold <= LIMITS["hold"], "tilt": tilt <= LIMITS["tilt"],
              "z_min": z_min >= -1e-9}
    out = {"crit.hold": hold, "crit.tilt": tilt, "crit.z_min": z_min}
    out.update({f"pass.{k}": float(v) for k, v in passes.items()})
    out["pass.all"] = float(all(passes.values()))
    return out


# -- the report ------------------------------------------------------------------------------

def wilson(k: int, n: int, z=1.959963984540054):
    """95 % Wilson score interval of a proportion k/n (sensible at 0 and n, small n)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def recompute(directory, kind: str, summary: pd.DataFrame) -> pd.DataFrame:
    """Criteria from the per-run CSVs of a sweep made without the hook (runs without a CSV
    keep no values; they count as failed missions anyway)."""
    if kind not in KINDS:
        raise CliError(f"--criteria {kind}: unknown (known: {', '.join(KINDS)})")
    fn = globals()[KINDS[kind]]
    rows = []
    for r in summary.itertuples():
        csv = r.csv if isinstance(r.csv, str) and r.csv else None
        path = Path(directory) / "runs" / csv if csv else None
        if path is None or not path.is_file():
            if r.status == "ok":  # an ok run without criteria would count as a failure
                raise CliError(f"{directory}: run {r.run} is ok but has no per-run CSV to "
                               "compute its criteria from (a sweep without --keep-csv); "
                               "rerun it with --metric "
                               f"call:cyclo_cosim.vehicle.robustness:{fn.__name__}")
            rows.append({})
            continue
        rows.append(fn(pd.read_csv(path)))
    crit = pd.DataFrame(rows, index=summary.index)
    return summary.drop(columns=[c for c in crit.columns if c in summary.columns]).join(crit)


def _param_names(directory) -> list:
    try:
        spec = json.loads((Path(directory) / "sweep.json").read_text())
    except FileNotFoundError:
        raise CliError(f"{directory}: no sweep.json (not a sweep directory)") from None
    return [p["target"] for p in spec.get("params", [])]


def _g(v):
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.4g}"


def report(directory, kind: str | None = None, title: str | None = None):
    """Write robustness.md, robustness.json and robustness_*.png into ``directory``; return
    the Markdown text."""
    from ..sweep.sensitivity import load_summary

    d = Path(directory)
    summary = load_summary(d)
    params = [p for p in _param_names(d) if p in summary.columns]
    ok = summary["status"] == "ok"
    if "pass.all" not in summary.columns or (ok & summary["pass.all"].isna()).any():
        # a sweep made without the hook, or runs kept from such a sweep on a rerun
        if kind is None:
            raise CliError(f"{d}: the sweep has no criteria metrics (pass.*); run it with "
                           "--metric call:cyclo_cosim.vehicle.robustness:mission_criteria "
                           "(or aerial_part_criteria / hover_criteria), or give --criteria "
                           f"{'|'.join(KINDS)} to compute them from the per-run CSVs")
        summary = recompute(d, kind, summary)
    n = len(summary)
    success = succeeded(summary, "pass.all")
    k = int(success.sum())
    lo, hi = wilson(k, n)
    names = [c[5:] for c in summary.columns if c.startswith("pass.") and c != "pass.all"]
    names = [c for c in CRITERIA if c in names] + [c for c in names if c not in CRITERIA]

    crit_rows = []
    for c in names:
        passed = succeeded(summary, f"pass.{c}")
        col = f"crit.{c}"
        vals = summary[col].to_numpy(float) if col in summary.columns else np.array([])
        desc, unit = CRITERIA.get(c, (c, ""))
        crit_rows.append({"criterion": c, "description": desc, "unit": unit,
                          "limit": LIMITS.get(c, math.nan), "passed": int(passed.sum()),
                          "runs": n, **distribution(vals)})
    from ..sweep.output import BASE_COLUMNS
    skip = {*BASE_COLUMNS, *params}
    others = [c for c in summary.columns if c not in skip and not c.startswith(("crit.",
                                                                               "pass."))
              and pd.api.types.is_numeric_dtype(summary[c])]
    metric_rows = [{"metric": c, **distribution(summary[c].to_numpy(float))} for c in others]

    status_counts = summary["status"].value_counts().to_dict()
    fails = summary[~success]
    lines = [f"# Robustness: {title or d.name}", "",
             f"**Success rate: {k}/{n} = {k / n:.1%}** (95 % Wilson interval "
             f"{lo:.1%} .. {hi:.1%}). A run succeeds when it finished `ok` and passed every "
             "criterion below.", "",
             "Runs: " + ", ".join(f"{v} {s}" for s, v in sorted(status_counts.items())) + ".",
             ""]
    if params:
        lines += ["Parameters: " + ", ".join(
            f"{p} {summary[p].min():.6g} .. {summary[p].max():.6g}" for p in params) + ".", ""]
    applies = ("Criteria that apply here: " + ", ".join(names) + ".")
    if "end" not in names and "hold" not in names:
        applies += " (Scenario stops after the landing: no 'reached the end'.)"
    if "hold" in names:
        applies += (" (Aerial hover without waypoints or landing: the waypoint tolerance is "
                    "applied to the distance from the set-point.)")
    quantiles = ("min", "p5", "median", "p95", "max")
    lines += [applies, "", "## Criteria", "", markdown.table(
        ["criterion", "limit", "passed", *quantiles],
        ([f"{r['criterion']}: {r['description']} ({r['unit']})",
          ("<= " if r["criterion"] != "z_min" else ">= ") + _g(r["limit"]),
          f"{r['passed']}/{r['runs']}", *(_g(r.get(q)) for q in quantiles)]
         for r in crit_rows))]
    if others:
        lines += ["", "## Other metrics", "", markdown.table(
            ["metric", "n", *quantiles, "mean"],
            ([r["metric"], f"{r['n']}", *(_g(r.get(q)) for q in (*quantiles, "mean"))]
             for r in metric_rows))]
    lines += ["", "## Runs that did not succeed", ""]
    if fails.empty:
        lines.append("None.")
    else:
        rows = []
        for _, row in fails.head(50).iterrows():
            failed = [c for c in names if not row.get(f"pass.{c}", 0) == 1]
            why = ", ".join(failed) if row["status"] == "ok" else str(row["reason"])[:80]
            rows.append([str(row["run"]), markdown.escape(row["status"]),
                         *(f"{row[p]:.6g}" for p in params), markdown.escape(why)])
        if len(fails) > 50:
            rows.append([f"... {len(fails) - 50} more", *[""] * (len(params) + 2)])
        lines.append(markdown.table(["run", "status", *params, "failed criteria"], rows))
    pngs = _plots(d, summary, names, others, params, success)
    lines += ["", *[f"![{p.stem}]({p.name})" for p in pngs], ""]
    text = "\n".join(lines)
    write_atomic(d / "robustness.json", json.dumps(
        {"runs": n, "succeeded": k, "success_rate": k / n if n else math.nan,
         "wilson95": [lo, hi], "status": status_counts, "criteria": crit_rows,
         "metrics": metric_rows, "failed_runs": fails["run"].tolist()}, indent=1) + "\n")
    write_atomic(d / "robustness.md", text)
    return text


def _plots(d: Path, summary, names, others, params, success):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = []
    # criteria as a fraction of their limit (1 = on the limit), one box per criterion
    crit = [c for c in names if f"crit.{c}" in summary.columns and LIMITS.get(c, 0) > 0]
    if crit:
        fig, ax = plt.subplots(figsize=(1.3 * len(crit) + 2.5, 3.8))
        data = [np.maximum(summary[f"crit.{c}"].dropna().to_numpy(float) / LIMITS[c], FLOOR)
                for c in crit]
        ax.boxplot(data, showfliers=True)
        ax.set_yscale("log")  # a failed run is often 100x over its limit
        ax.set_xticks(range(1, len(crit) + 1), crit, rotation=20)
        ax.axhline(1.0, color="tab:red", ls="--", lw=1, label="limit")
        ax.set_ylabel(f"value / limit (log, floor {FLOOR:g})")
        ax.set_title(f"criteria over {len(summary)} runs ({int(success.sum())} succeeded)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        out.append(save_figure(fig, d / "robustness_criteria.png", dpi=100,
                               metadata={"Software": None}))
    # histograms of every criterion value and metric
    cols = [f"crit.{c}" for c in names if f"crit.{c}" in summary.columns] + list(others)
    if cols:
        ncol = min(4, len(cols))
        nrow = math.ceil(len(cols) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.3 * ncol, 2.6 * nrow), squeeze=False)
        for i, c in enumerate(cols):
            ax = axes[i // ncol][i % ncol]
            x = summary[c].to_numpy(float)
            x = x[np.isfinite(x)]
            ax.hist(x, bins=min(20, max(5, int(np.sqrt(x.size)) + 1)), color="tab:blue",
                    alpha=0.8)
            name = c[5:] if c.startswith("crit.") else None
            if name in LIMITS:
                ax.axvline(LIMITS[name], color="tab:red", ls="--", lw=1)
            ax.set_title(c, fontsize=8)
            ax.tick_params(labelsize=7)
        for j in range(len(cols), nrow * ncol):
            axes[j // ncol][j % ncol].set_visible(False)
        fig.tight_layout()
        out.append(save_figure(fig, d / "robustness_distributions.png", dpi=100,
                               metadata={"Software": None}))
    # worst criterion margin vs each parameter, success / failure coloured
    if crit and params:
        ratios = np.column_stack([summary[f"crit.{c}"].to_numpy(float) / LIMITS[c]
                                  for c in crit])
        with np.errstate(all="ignore"):  # a run without values (crashed) has no margin
            worst = np.array([max(np.max(r[np.isfinite(r)]), FLOOR) if np.isfinite(r).any()
                              else np.nan for r in ratios])
        fig, axes = plt.subplots(1, len(params), figsize=(4 * len(params), 3.4), squeeze=False)
        for j, p in enumerate(params):
            ax = axes[0][j]
            x = summary[p].to_numpy(float)
            s = success.to_numpy()
            ax.scatter(x[s], worst[s], s=14, color="tab:green", label="succeeded")
            ax.scatter(x[~s], worst[~s], s=14, color="tab:red", marker="x", label="failed")
            ax.axhline(1.0, color="grey", ls="--", lw=1)
            ax.set_yscale("log")
            ax.set_xlabel(p)
            ax.set_ylabel("worst criterion / limit")
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=8)
        fig.tight_layout()
        out.append(save_figure(fig, d / "robustness_params.png", dpi=100,
                               metadata={"Software": None}))
    return out
