"""The Monte Carlo at scale, small: the first 200 runs of scenarios/sweeps/hover_mc.toml (aerial
PID hover, 60 s, mass / k_T / gust uncertainty) through the command line, as CI can afford;
benchmarks/monte_carlo.py runs the 10 000.

Checks: every run ok and in the summary once, in run order, with the Monte Carlo points of
numpy's generator; no per-run CSVs (a sweep above 100 runs keeps none unless asked); a progress
bar; metrics that behave physically (the stronger the gust, the farther the hover is pushed)
and that equal, bit for bit, the statistic of a plain ``cyclo-cosim run`` of the same point.
"""
import csv
import tomllib

import numpy as np
import pandas as pd

from cyclo_cosim import paths
from cyclo_cosim.cli import main

SWEEP = paths.ROOT / "scenarios" / "sweeps" / "hover_mc.toml"
SCENARIO = paths.ROOT / "scenarios" / "aerial_gust.toml"
N = 200


def test_200_run_monte_carlo(tmp_path, capsys):
    out = tmp_path / "mc"
    assert main(["sweep", str(SWEEP), "--samples", str(N), "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert f"{N}/{N}" in captured.err  # the progress bar reached the end
    assert f"{N} runs (0 skipped as complete, {N} executed" in captured.out
    assert "no per-run CSVs" in captured.out
    df = pd.read_parquet(out / "summary.parquet")
    assert list(df["run"]) == list(range(N)) and (df["status"] == "ok").all()
    assert not list((out / "runs").glob("*.csv"))
    spec = tomllib.loads(SWEEP.read_text())["sweep"]
    u = np.random.default_rng(spec["seed"]).random((N, 4))
    assert np.array_equal(df["aerial.mass"], 0.056 + (0.084 - 0.056) * u[:, 0])
    assert np.array_equal(df["gust.amplitude"], 4.0 * u[:, 2])
    # physics: the horizontal push grows with the gust's peak (rank correlation)
    push = np.maximum.reduce([df["aerial.x.max"], -df["aerial.x.min"], df["aerial.y.max"],
                              -df["aerial.y.min"]])
    rank = pd.Series(push).rank().corr(pd.Series(df["gust.amplitude"]).rank())
    assert rank > 0.9, rank
    # one point again as a plain run: the sweep's metrics are the CSV's own numbers
    i = int(np.argmax(push))
    plain = tmp_path / "plain.csv"
    sets = [f"--set={k}={float(df[k][i])!r}" for k in ("aerial.mass", "aerial.k_T", "gust.amplitude",
                                                "gust.azimuth")]
    assert main(["run", str(SCENARIO), *sets, "--stop", "60", "-o", str(plain), "-q"]) == 0
    with open(plain, newline="") as f:
        rows = list(csv.reader(f))
    j = rows[0].index("aerial.x")
    x = np.array([float(r[j]) for r in rows[1:]])
    assert df["aerial.x.max"][i] == x.max() and df["aerial.x.min"][i] == x.min()
