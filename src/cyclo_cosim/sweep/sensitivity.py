"""Global sensitivity of a sweep metric to the swept parameters (SALib), and its plots.

A sensitivity study is a sweep whose runs are not a grid but a sampling design: Saltelli's
extension of a scrambled Sobol' sequence for Sobol' indices, or Morris trajectories for
elementary effects. ``Design`` makes the points (they become ``Sweep(points=...)``), remembers
how they were made (``DIR/sensitivity.json``), and ``analyse`` turns one metric column of the
sweep's summary into, per parameter:

* ``sobol``: first-order index ``S1`` (the share of the metric's variance explained by the
  parameter alone, i.e. its main effect) and total index ``ST`` (alone and in every
  interaction), each with the half-width of its 95 % bootstrap confidence interval
  (``S1_conf``, ``ST_conf``). Needs ``N (D + 2)`` runs for D parameters.
* ``morris``: ``mu_star`` (mean absolute elementary effect, metric units per parameter range),
  its confidence half-width, ``mu`` and ``sigma`` (non-linearity / interactions). Needs
  ``N (D + 1)`` runs; a cheap screening.

For every design, and for any plain grid or Monte Carlo sweep, ``main_effects`` gives the
binned mean of the metric over each parameter's range and its spread (max - min of the binned
means, metric units), and ``plot_metric_vs_params`` draws the scatter with that binned mean.

Every index needs every run: a failed run or a NaN metric is an error naming the runs, never
dropped (the estimators would be silently biased). The engine knows nothing of the vehicle.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..results import markdown
from ..atomic import save_figure, write_atomic
from ..errors import CliError

METHODS = ("sobol", "morris")
DESIGN_FILE = "sensitivity.json"
CONF_LEVEL = 0.95
RESAMPLES = 200  # bootstrap resamples for the confidence intervals


@dataclass
class Design:
    """How the runs of a sensitivity sweep were drawn (enough to redraw them bit for bit)."""
    method: str
    names: list
    bounds: list  # [[low, high], ...] per parameter, uniform
    samples: int  # base sample count N
    seed: int = 0
    second_order: bool = False  # sobol: also the pairwise indices S2 (N (2D + 2) runs)
    levels: int = 4  # morris: grid levels

    def __post_init__(self):
        if self.method not in METHODS:
            raise CliError(f"--method {self.method}: unknown (known: {', '.join(METHODS)})")
        if len(self.names) < 1 or len(self.names) != len(self.bounds):
            raise CliError("sensitivity: needs at least one parameter with its bounds")
        if len(set(self.names)) != len(self.names):
            raise CliError("sensitivity: a parameter is given twice")
        for name, (lo, hi) in zip(self.names, self.bounds):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise CliError(f"--param {name}={lo:g}:{hi:g}: needs START < STOP")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise CliError(f"--seed {self.seed}: needs an integer >= 0")
        n = self.samples
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise CliError(f"--samples {n}: needs an integer >= 2")
        if self.method == "sobol" and n & (n - 1):
            lo = 1 << (n.bit_length() - 1)
            raise CliError(f"--samples {n}: Sobol' sampling needs a power of 2 (the sequence's "
                           f"balance properties hold only then); use {lo} or {2 * lo}")
        if self.method == "morris" and self.levels < 2:
            raise CliError(f"morris levels {self.levels}: needs >= 2")

    def problem(self) -> dict:
        return {"num_vars": len(self.names), "names": list(self.names),
                "bounds": [list(map(float, b)) for b in self.bounds]}

    def runs(self) -> int:
        d = len(self.names)
        if self.method == "sobol":
            return self.samples * ((2 * d + 2) if self.second_order else (d + 2))
        return self.samples * (d + 1)

    def sample(self) -> np.ndarray:
        """The runs' parameter values, one row per run (same design, same rows). For Sobol'
        a larger power-of-2 ``samples`` keeps the first runs (same sequence), so the sweep
        skips them on the rerun."""
        if self.method == "sobol":
            from SALib.sample import sobol
            return sobol.sample(self.problem(), self.samples,
                                calc_second_order=self.second_order, scramble=True,
                                seed=self.seed)
        from SALib.sample import morris
        return morris.sample(self.problem(), self.samples, num_levels=self.levels,
                             seed=self.seed)

    def points(self) -> list[dict]:
        return [{k: float(v) for k, v in zip(self.names, row)} for row in self.sample()]

    def spec(self) -> dict:
        return asdict(self)

    @classmethod
    def from_params(cls, params, method="sobol", samples=64, seed=0, **kw) -> "Design":
        """From sweep ``Param`` ranges (``inst.var=START:STOP``). A grid count or a value list
        cannot be honoured by a sampling design: error, not ignored."""
        names, bounds = [], []
        for p in params:
            if p.values is not None or p.n is not None:
                raise CliError(f"--param {p.target}: a sensitivity study samples the range "
                               "itself; give START:STOP (no grid count, no value list)")
            names.append(p.target)
            bounds.append([float(p.start), float(p.stop)])
        return cls(method, names, bounds, samples, seed, **kw)

    @classmethod
    def load(cls, directory) -> "Design":
        path = Path(directory) / DESIGN_FILE
        try:
            data = json.loads(path.read_text())["design"]
            return cls(**data)
        except FileNotFoundError:
            raise CliError(f"{path}: not found (not a sensitivity sweep directory; "
                           "main effects only need summary.csv)") from None
        except (ValueError, KeyError, TypeError) as err:
            raise CliError(f"{path}: not a sensitivity design ({err})") from None


def write_design(directory, design: Design, metrics=()):
    write_atomic(Path(directory) / DESIGN_FILE,
                 json.dumps({"design": design.spec(), "metrics": list(metrics)}, indent=1) + "\n")


# -- reading a sweep's summary ---------------------------------------------------------------

def load_summary(directory):
    """The sweep's summary table (summary.parquet, else summary.csv)."""
    import pandas as pd

    d = Path(directory)
    if (d / "summary.parquet").is_file():
        return pd.read_parquet(d / "summary.parquet")
    if (d / "summary.csv").is_file():
        return pd.read_csv(d / "summary.csv", keep_default_na=False,
                           na_values={"": [""]}, dtype={"reason": str})
    raise CliError(f"{d}: no summary.parquet or summary.csv (not a sweep directory, or the "
                   "sweep has not finished)")


def metric_values(summary, metric: str, where="") -> np.ndarray:
    """The metric column, every run ok and finite, else an error naming the runs."""
    if metric not in summary.columns:
        from .output import BASE_COLUMNS
        known = [c for c in summary.columns if c not in BASE_COLUMNS]
        raise CliError(f"{where}--metric {metric}: no such column in the sweep summary "
                       f"(columns: {', '.join(known)})")
    bad = summary.index[summary["status"] != "ok"].tolist()
    if bad:
        runs = summary.loc[bad, "run"].tolist()
        raise CliError(f"{where}runs {_few(runs)} are not ok ({summary.loc[bad[0], 'status']}: "
                       f"{summary.loc[bad[0], 'reason']}); every index needs every run -- "
                       "fix or rerun them (a rerun redoes only those)")
    y = summary[metric].to_numpy(dtype=float)
    nan = np.nonzero(~np.isfinite(y))[0]
    if nan.size:
        raise CliError(f"{where}--metric {metric}: not finite in runs "
                       f"{_few(summary['run'].to_numpy()[nan].tolist())}")
    return y


def _few(items, n=8):
    s = ", ".join(str(i) for i in items[:n])
    return s + (f", ... ({len(items)} in all)" if len(items) > n else "")


def check_points(summary, design: Design, where=""):
    """The summary's parameter columns must be the design's rows (same order, bit for bit):
    a directory holding another sweep is an error, not a plausible wrong index."""
    x = design.sample()
    if len(summary) != len(x):
        raise CliError(f"{where}the sweep has {len(summary)} runs, the {design.method} design "
                       f"{len(x)}; rerun the sensitivity study into this directory")
    for j, name in enumerate(design.names):
        if name not in summary.columns:
            raise CliError(f"{where}parameter {name} of the design is not a summary column")
        col = summary[name].to_numpy(dtype=float)
        diff = np.nonzero(col != x[:, j])[0]
        if diff.size:
            raise CliError(f"{where}run {int(diff[0])}: {name} = {col[diff[0]]!r}, the design "
                           f"says {x[diff[0], j]!r}; the directory holds another sweep")
    return x


# -- analysis --------------------------------------------------------------------------------

def analyse(design: Design, x: np.ndarray, y: np.ndarray):
    """Per-parameter indices (DataFrame indexed by parameter; columns per the module doc)."""
    import pandas as pd

    if len(y) != design.runs() or x.shape != (design.runs(), len(design.names)):
        raise CliError(f"sensitivity: {len(y)} metric values for a design of {design.runs()} "
                       "runs")
    if not np.all(np.isfinite(y)):
        raise CliError("sensitivity: the metric has non-finite values")
    if np.var(y) == 0:
        raise CliError("sensitivity: the metric is the same in every run (zero variance); "
                       "no index is defined")
    prob = design.problem()
    if design.method == "sobol":
        from SALib.analyze import sobol
        # seed + 1: SALib's Sobol analysis tests ``if seed:``, so a seed of 0 would leave the
        # bootstrap unseeded and the intervals different on every call
        r = sobol.analyze(prob, y, calc_second_order=design.second_order,
                          num_resamples=RESAMPLES, conf_level=CONF_LEVEL, seed=design.seed + 1)
        cols = ["S1", "S1_conf", "ST", "ST_conf"]
    else:
        from SALib.analyze import morris
        r = morris.analyze(prob, x, y, num_resamples=RESAMPLES, conf_level=CONF_LEVEL,
                           num_levels=design.levels, seed=design.seed)
        cols = ["mu", "mu_star", "mu_star_conf", "sigma"]
    table = pd.DataFrame({c: np.asarray(r[c], dtype=float) for c in cols},
                         index=pd.Index(design.names, name="parameter"))
    if design.method == "sobol" and design.second_order:
        s2 = np.asarray(r["S2"], dtype=float)
        for i, a in enumerate(design.names):
            for j, b in enumerate(design.names):
                if j > i:
                    table.attrs[f"S2({a},{b})"] = float(s2[i, j])
    return table


def bin_edges(x: np.ndarray, bins: int):
    """Bins of a parameter: one per distinct value for grids (<= ``bins`` values), else
    ``bins`` equal-width bins over the sampled range."""
    vals = np.unique(x)
    if len(vals) <= bins:
        return vals, None
    return None, np.linspace(vals[0], vals[-1], bins + 1)


def binned_mean(x: np.ndarray, y: np.ndarray, bins: int = 8):
    """(centres, means, counts) of y over x; empty bins are left out."""
    vals, edges = bin_edges(x, bins)
    if vals is not None:
        means = np.array([y[x == v].mean() for v in vals])
        return vals, means, np.array([(x == v).sum() for v in vals])
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    counts = np.bincount(idx, minlength=bins)
    sums = np.bincount(idx, weights=y, minlength=bins)
    keep = counts > 0
    centres = 0.5 * (edges[:-1] + edges[1:])
    return centres[keep], sums[keep] / counts[keep], counts[keep]


def main_effects(x: np.ndarray, y: np.ndarray, names, bins: int = 8):
    """Per parameter: the spread of the binned mean of the metric (max - min, metric units)
    and its correlation with the parameter (sign and linearity of the effect)."""
    import pandas as pd

    rows = []
    for j, name in enumerate(names):
        _, means, _ = binned_mean(x[:, j], y, bins)
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = float(np.corrcoef(x[:, j], y)[0, 1]) if np.std(x[:, j]) > 0 and \
                np.std(y) > 0 else math.nan
        rows.append({"parameter": name, "main_effect": float(means.max() - means.min()),
                     "corr": corr})
    return pd.DataFrame(rows).set_index("parameter")


def plot_metric_vs_params(x, y, names, metric, target, bins: int = 8):
    """One panel per parameter: every run (scatter) and the binned mean (line)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(names)
    ncol = min(n, 3)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False,
                             sharey=True)
    for j, name in enumerate(names):
        ax = axes[j // ncol][j % ncol]
        ax.scatter(x[:, j], y, s=8, alpha=0.45, color="tab:blue", lw=0, label="runs")
        c, m, _ = binned_mean(x[:, j], y, bins)
        ax.plot(c, m, "o-", color="tab:red", lw=1.8, ms=4, label="binned mean")
        ax.set_xlabel(name)
        ax.grid(alpha=0.3)
        if j % ncol == 0:
            ax.set_ylabel(metric)
    for k in range(n, nrow * ncol):
        axes[k // ncol][k % ncol].set_visible(False)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{metric} vs parameters ({len(y)} runs)")
    fig.tight_layout()
    return save_figure(fig, target, dpi=100, metadata={"Software": None})


# -- report ----------------------------------------------------------------------------------

def safe_name(metric: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", metric).strip("_")


def _fmt(v):
    return "nan" if not math.isfinite(v) else f"{v:.4g}"


def report(directory, metrics, bins: int = 8, design: Design | None = None):
    """Analyse ``metrics`` of the sweep in ``directory``; writes sensitivity.md, .csv (long:
    metric, parameter, index columns) and one sensitivity_<metric>.png each. With a design
    (sensitivity sweep) Sobol'/Morris indices, else (plain sweep) main effects only.
    Returns (markdown text, long DataFrame)."""
    import pandas as pd

    d = Path(directory)
    where = f"{d}: "
    summary = load_summary(d)
    if design is not None:
        x = check_points(summary, design, where)
        names = list(design.names)
    else:
        spec = _sweep_spec(d)
        names = [p["target"] for p in spec["params"]]
        x = summary[names].to_numpy(dtype=float)
    lines = [f"# Sensitivity: {d.name}", ""]
    if design is not None:
        lines += [f"Design: {design.method}, N = {design.samples}, seed {design.seed}, "
                  f"{design.runs()} runs; parameters uniform on " + ", ".join(
                      f"{n} [{lo:g}, {hi:g}]" for n, (lo, hi) in zip(design.names,
                                                                    design.bounds)) + ".", ""]
    else:
        lines += [f"A plain sweep ({len(summary)} runs): main effects only (Sobol' indices "
                  "need a sensitivity design: `cyclo-cosim sensitivity`).", ""]
    tables = []
    for metric in metrics:
        y = metric_values(summary, metric, where)
        t = main_effects(x, y, names, bins)
        if design is not None:
            t = analyse(design, x, y).join(t)
        png = d / f"sensitivity_{safe_name(metric)}.png"
        plot_metric_vs_params(x, y, names, metric, png, bins)
        lines += [f"## {metric}", "",
                  f"mean {_fmt(float(np.mean(y)))}, std {_fmt(float(np.std(y)))}, "
                  f"min {_fmt(float(np.min(y)))}, max {_fmt(float(np.max(y)))}", "",
                  _markdown(t), ""]
        if design is not None and design.method == "sobol":
            lines += ["S1 = first-order (main-effect) index, ST = total index, *_conf = half "
                      f"width of the {CONF_LEVEL:.0%} bootstrap interval; main_effect = spread "
                      "of the binned mean (metric units), corr = Pearson correlation.", ""]
        for k, v in t.attrs.items():
            lines.append(f"{k} = {_fmt(v)}")
        lines += [f"![{metric}]({png.name})", ""]
        tables.append(t.reset_index().assign(metric=metric))
    long = pd.concat(tables, ignore_index=True)
    long = long[["metric"] + [c for c in long.columns if c != "metric"]]
    text = "\n".join(lines).rstrip() + "\n"
    write_atomic(d / "sensitivity.csv", long.to_csv(index=False, float_format="%.10g"))
    write_atomic(d / "sensitivity.md", text)
    return text, long


def _markdown(t) -> str:
    cols = list(t.columns)
    return markdown.table(["parameter", *cols],
                          ([f"{name}", *(_fmt(float(row[c])) for c in cols)]
                           for name, row in t.iterrows()))


def _sweep_spec(d: Path) -> dict:
    try:
        return json.loads((d / "sweep.json").read_text())
    except FileNotFoundError:
        raise CliError(f"{d}: no sweep.json (not a sweep directory)") from None
    except ValueError as err:
        raise CliError(f"{d}/sweep.json: not JSON ({err})") from None
