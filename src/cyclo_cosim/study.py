"""PID-vs-NMPC study: run one scenario with each aerial controller and compare them.

``run_study(scenario, out_dir)`` runs the scenario as written (the PID in instance
``ctrl_aerial``) and again with ``--swap ctrl_aerial=<nmpc fmu>``, writes both result CSVs, a
comparison table (``comparison.md`` and ``comparison.csv``) and overlay plots of x, y, z against
time (``tracking_xyz.png``). Metrics are computed on the samples where the aerial controller
is engaged (``fsm.engage_aerial`` = 1):

- RMSE and maximum error per axis of bus.{x,y,z} against fsm.{x,y,z}_ref, and of the 3-D distance;
- overshoot (%) and 2 % settling time for each hover set-point (a reference that stays constant
  for at least ``min_hold`` s): overshoot = largest excursion past the target along the approach
  direction / approach length; settling = time from the set-point change until the distance to
  the target stays within max(2 % of the approach length, ``band_min``); worst over set-points;
- control effort: integral of thrust^2 and |tau|^2 dt (``analysis.metrics.control_effort``);
- constraint violations: |roll|, |pitch| > pi/6 and thrust/mass outside [-5, 15] m/s2
  (``analysis.metrics.constraint_violations``);
- solve time mean / p99 / max of the controller's ``solve_time`` output on the steps where it
  solved (NMPC: ``solved`` = 1); the PID reports none.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import paths
from .analysis import metrics as M

CTRL = "ctrl_aerial"
NMPC_EXTRA = ("solve_time", "iterations", "status", "fallback_count", "solved")
TILT_MAX = math.pi / 6
ACC = (-5.0, 15.0)


def _run(scenario, swaps, extra, out_csv):
    from . import results, scenario as S
    from .master import simulate
    sc = S.load(scenario, swaps=swaps)
    if sc.system.record is not None:
        sc.system.record = list(sc.system.record) + [s for s in extra
                                                     if s not in sc.system.record]
    res = simulate(sc.system)
    if res.status != "ok":
        raise RuntimeError(f"{scenario} with {swaps or 'no swap'}: run {res.status}: "
                           f"{res.failure}")
    results.write(out_csv, res, sc)
    return pd.DataFrame(res.data, columns=res.columns).assign(time=res.times)


def _setpoints(df, min_hold):
    """(start row, end row) of references constant for >= min_hold s."""
    ref = df[["fsm.x_ref", "fsm.y_ref", "fsm.z_ref"]].to_numpy()
    t = df["time"].to_numpy()
    change = np.r_[True, np.any(np.abs(np.diff(ref, axis=0)) > 1e-9, axis=1)]
    starts = np.nonzero(change)[0]
    ends = np.r_[starts[1:] - 1, len(t) - 1]
    return [(a, b) for a, b in zip(starts, ends) if t[b] - t[a] >= min_hold]


def metrics(df, mass, min_hold=5.0, band_min=0.1) -> dict:
    on = df["fsm.engage_aerial"].to_numpy() > 0.5
    d = df[on].reset_index(drop=True)
    t = d["time"].to_numpy()
    out = {"engaged time [s]": float(t[-1] - t[0]) if len(t) else 0.0}
    err = {a: d[f"bus.{a}"].to_numpy() - d[f"fsm.{a}_ref"].to_numpy() for a in "xyz"}
    for a in "xyz":
        out[f"RMSE {a} [m]"] = M.rmse(err[a])
    out["RMSE 3-D [m]"] = M.rmse(np.sqrt(sum(e ** 2 for e in err.values())))
    for a in "xyz":
        out[f"max error {a} [m]"] = M.max_error(err[a])
    # hover set-points: overshoot and settling
    p = d[["bus.x", "bus.y", "bus.z"]].to_numpy()
    ref = d[["fsm.x_ref", "fsm.y_ref", "fsm.z_ref"]].to_numpy()
    osh, settle = [], []
    for a, b in _setpoints(d, min_hold):
        target, p0 = ref[a], p[a]
        jump = float(np.linalg.norm(target - p0))
        dist = np.linalg.norm(p[a:b + 1] - target, axis=1)
        if jump > 1e-6:
            dirn = (target - p0) / jump
            past = (p[a:b + 1] - target) @ dirn
            osh.append(100.0 * max(0.0, float(past.max())) / jump)
        band = max(0.02 * jump, band_min)
        outside = np.nonzero(dist > band)[0]
        settle.append(0.0 if outside.size == 0 else
                      (math.nan if outside[-1] == len(dist) - 1 else
                       float(t[a + outside[-1] + 1] - t[a])))
    out["set-points"] = len(settle)
    out["overshoot max [%]"] = max(osh) if osh else math.nan
    out["settling time max [s]"] = max(settle) if settle else math.nan
    thrust = d[f"{CTRL}.thrust"].to_numpy()
    tau = np.sqrt(sum(d[f"{CTRL}.tau_{k}"].to_numpy() ** 2 for k in "xyz"))
    out["effort thrust [N2 s]"] = M.control_effort(t, thrust)
    out["effort torque [(N m)2 s]"] = M.control_effort(t, tau)
    viol = {"|roll|": M.constraint_violations(t, d["bus.roll"], -TILT_MAX, TILT_MAX, 1e-9),
            "|pitch|": M.constraint_violations(t, d["bus.pitch"], -TILT_MAX, TILT_MAX, 1e-9),
            "thrust/m": M.constraint_violations(t, thrust / mass, *ACC, 1e-9)}
    for k, v in viol.items():
        out[f"violations {k} [samples]"] = v["samples"]
        out[f"worst excess {k}"] = v["max_excess"]
    out["max |roll|, |pitch| [deg]"] = float(np.degrees(max(
        np.abs(d["bus.roll"]).max(), np.abs(d["bus.pitch"]).max()))) if len(d) else 0.0
    if f"{CTRL}.solve_time" in d:
        solved = d[f"{CTRL}.solved"].to_numpy() > 0.5 if f"{CTRL}.solved" in d else \
            np.ones(len(d), bool)
        st = d[f"{CTRL}.solve_time"].to_numpy()[solved] * 1e3
        out["solves"] = int(st.size)
        out["solve time mean [ms]"] = float(st.mean()) if st.size else math.nan
        out["solve time median [ms]"] = float(np.median(st)) if st.size else math.nan
        out["solve time p99 [ms]"] = float(np.percentile(st, 99)) if st.size else math.nan
        out["solve time max [ms]"] = float(st.max()) if st.size else math.nan
        out["fallbacks"] = int(d[f"{CTRL}.fallback_count"].max()) if len(d) else 0
    return out


def plot(frames: dict, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    any_df = next(iter(frames.values()))
    for ax, a in zip(axes, "xyz"):
        ax.plot(any_df["time"], any_df[f"fsm.{a}_ref"], "k--", lw=1, label="reference (PID run)")
        for name, df in frames.items():
            ax.plot(df["time"], df[f"bus.{a}"], lw=1.2, label=name)
        ax.set_ylabel(f"{a} [m]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("aerial mission: PID vs NMPC")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_study(scenario, out_dir, nmpc_fmu=None) -> pd.DataFrame:
    import tomllib
    with open(paths.MODELS_DIR / "parameters.toml", "rb") as f:
        mass = float(tomllib.load(f)["vehicle"]["mass"]["value"])
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    nmpc_fmu = Path(nmpc_fmu or paths.fmu_path("nmpc_aerial", 2))
    frames = {
        "PID": _run(scenario, (), (), out_dir / "pid.csv"),
        "NMPC": _run(scenario, (f"{CTRL}={nmpc_fmu}",), [f"{CTRL}.{v}" for v in NMPC_EXTRA],
                     out_dir / "nmpc.csv"),
    }
    table = pd.DataFrame({k: metrics(df, mass) for k, df in frames.items()})
    table.index.name = "metric"
    table.to_csv(out_dir / "comparison.csv")
    (out_dir / "comparison.md").write_text(
        f"# PID vs NMPC: {Path(scenario).name}\n\n" + _markdown(table) + "\n")
    plot(frames, out_dir / "tracking_xyz.png")
    return table


def _markdown(table: pd.DataFrame) -> str:
    def fmt(v):
        if isinstance(v, (int, np.integer)):
            return str(v)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return "—"
        return f"{v:.4g}"
    lines = ["| metric | " + " | ".join(table.columns) + " |",
             "|---|" + "---|" * len(table.columns)]
    for k, row in table.iterrows():
        lines.append(f"| {k} | " + " | ".join(fmt(v) for v in row) + " |")
    return "\n".join(lines)
