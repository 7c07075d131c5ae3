"""Sweeps: parameter specs, grid / Monte Carlo points, a real sweep on Dask, skip-on-rerun."""
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from _master_fixtures import sweep_client
from cyclo_cosim import paths
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.sweep.driver import Sweep, parse_metrics, parse_param, parse_params, points, run_sweep

SCENARIO = paths.ROOT / "scenarios" / "sweeps" / "faults.toml"   # mode 0: a healthy lag chain


@pytest.fixture(scope="module")
def client():
    with sweep_client(2) as c:
        yield c


def test_grid_is_cartesian_product_first_param_slowest():
    ps = parse_params(["a.x=0:1:3", "b.y=10,20"])
    pts = points(ps)
    assert len(pts) == 6
    assert pts[0] == {"a.x": 0.0, "b.y": 10.0} and pts[1] == {"a.x": 0.0, "b.y": 20.0}
    assert [p["a.x"] for p in pts] == [0.0, 0.0, 0.5, 0.5, 1.0, 1.0]
    assert points(parse_params(["a.x=2:5:1"])) == [{"a.x": 2.0}]


def test_monte_carlo_deterministic_uniform_in_range():
    ps = parse_params(["a.x=0.8:1.2", "b.y=-1:1:7", "c.z=1,2,3"])
    a = points(ps, samples=200, seed=7)
    assert a == points(ps, samples=200, seed=7)
    assert a != points(ps, samples=200, seed=8)
    x = np.array([p["a.x"] for p in a])
    y = np.array([p["b.y"] for p in a])
    assert len(a) == 200 and x.min() >= 0.8 and x.max() <= 1.2 and y.min() >= -1 and y.max() <= 1
    assert 0.95 < x.mean() < 1.05 and x.std() > 0.08          # spread over the whole range
    assert {p["c.z"] for p in a} == {1.0, 2.0, 3.0}
    # the first k samples do not depend on N (same stream)
    assert points(ps, samples=5, seed=7) == a[:5]


@pytest.mark.parametrize("text, message", [
    ("a.x", "expected INST.VAR=START:STOP:N"),
    ("ax=0:1:2", "is not INST.VAR"),
    ("a.x=0:one:2", "'one' is not a number"),
    ("a.x=0:1:2.5", "N '2.5' is not an integer"),
    ("a.x=0:1:0", "N must be >= 1"),
    ("a.x=0:nan:3", "is not finite"),
    ("a.x=0", "expected START:STOP:N"),
])
def test_bad_param_specs(text, message):
    with pytest.raises(CliError, match=message):
        parse_param(text)


def test_bad_input_exit_2_nothing_written(tmp_path, capsys):
    out = tmp_path / "sw"
    cases = [
        (["--param", "fault.nope=0:1:2"], "nope"),
        (["--param", "ghost.gain=0:1:2"], "ghost"),
        (["--param", "fault.gain=0:1"], "needs start:stop:n"),
        (["--param", "fault.gain=0:1:2", "--param", "fault.gain=1,2"], "given twice"),
        (["--param", "fault.gain=0:1:2", "--metric", "median"], "--metric median: unknown"),
        (["--param", "fault.gain=0:1:2", "--timeout", "0"], "--timeout must be > 0"),
        (["--param", "fault.gain=0:1:2", "--samples", "0"], "--samples must be >= 1"),
    ]
    for extra, message in cases:
        assert main(["sweep", str(SCENARIO), "-o", str(out), "-q"] + extra) == 2, extra
        err = capsys.readouterr().err
        assert message in err, (extra, err)
    assert main(["sweep", str(tmp_path / "none.toml"), "--param", "a.b=1,2", "-o", str(out)]) == 2
    assert "none.toml: scenario file not found" in capsys.readouterr().err
    # an unknown variable names the scenario file
    main(["sweep", str(SCENARIO), "-o", str(out), "-q", "--param", "fault.nope=0:1:2"])
    assert "faults.toml" in capsys.readouterr().err
    assert not out.exists()


def test_grid_sweep_results_and_skip_on_rerun(tmp_path, client):
    out = tmp_path / "sw"
    sweep = Sweep(SCENARIO, parse_params(["fault.gain=0.5:1.5:3", "lag.tau=0.05,0.2"]),
                  stop=0.6, metrics=parse_metrics(["final,max", "rmse:lag.y:fault.y"]),
                  metric_signals=["*.y"], timeout=60)
    df = run_sweep(sweep, out, client=client, progress=False)
    assert len(df) == 6 and (df["status"] == "ok").all() and df.attrs["executed"] == 6
    assert list(df["fault.gain"]) == [0.5, 0.5, 1.0, 1.0, 1.5, 1.5]
    assert list(df["lag.tau"]) == [0.05, 0.2] * 3
    # the lag tracks gain * (1 - exp(-t/0.1)): the final value scales with the swept gain
    ratio = df["fault.y.final"] / df["fault.gain"]
    assert np.allclose(ratio, 1 - np.exp(-0.6 / 0.1), rtol=1e-3)
    # the slower downstream lag (tau = 0.2) lags more behind fault.y
    r = df["rmse(lag.y,fault.y)"].to_numpy()
    assert (r[1::2] > r[0::2]).all()
    assert "fault.t.final" not in df.columns              # metric signals restricted to *.y
    # per-run files: CSV + ok sidecar + record with parameters
    for i in range(6):
        csv = out / "runs" / f"run_{i:04d}.csv"
        res = pd.read_csv(csv)
        assert res["time"].iloc[-1] == pytest.approx(0.6)
        assert res["fault.y"].iloc[-1] == pytest.approx(df["fault.y.final"][i])
        assert json.loads(csv.with_suffix(".json").read_text())["status"] == "ok"
        rec = json.loads(csv.with_suffix(".task.json").read_text())
        assert rec["params"] == {"fault.gain": df["fault.gain"][i], "lag.tau": df["lag.tau"][i]}
    pq = pd.read_parquet(out / "summary.parquet")
    from_csv = pd.read_csv(out / "summary.csv", dtype={"reason": str}, keep_default_na=False,
                           na_values={c: [""] for c in pq.columns if c != "reason"})
    from_csv = from_csv.astype(pq.dtypes)
    pd.testing.assert_frame_equal(pq, from_csv)
    mtimes = {f: f.stat().st_mtime_ns for f in (out / "runs").glob("*.csv")}

    # rerun: everything skipped, nothing rewritten
    df2 = run_sweep(sweep, out, client=client, progress=False)
    assert df2.attrs["executed"] == 0 and df2["skipped"].all()
    assert {f: f.stat().st_mtime_ns for f in (out / "runs").glob("*.csv")} == mtimes
    pd.testing.assert_frame_equal(df2.drop(columns="skipped"), df.drop(columns="skipped"))

    # one run lost its CSV -> only that one runs again
    (out / "runs" / "run_0003.csv").unlink()
    df3 = run_sweep(sweep, out, client=client, progress=False)
    assert df3.attrs["executed"] == 1 and list(df3.index[~df3["skipped"]]) == [3]
    assert (out / "runs" / "run_0003.csv").exists()

    # a different fixed override changes every run's hash -> all run again
    sweep.sets = ["fault.tau=0.2"]
    df4 = run_sweep(sweep, out, client=client, progress=False)
    assert df4.attrs["executed"] == 6
    assert (df4["fault.y.final"] < df["fault.y.final"]).all()   # slower lag, lower at t=0.6


def test_monte_carlo_sweep_cli_deterministic(tmp_path, capsys):
    args = ["sweep", str(SCENARIO), "--param", "fault.gain=0.8:1.2", "--samples", "3",
            "--seed", "42", "--stop", "0.2", "--workers", "2", "-q"]
    assert main(args + ["-o", str(tmp_path / "a")]) == 0
    assert "3 runs (0 skipped as complete, 3 executed" in capsys.readouterr().out
    a = pd.read_csv(tmp_path / "a" / "summary.csv")
    expected = 0.8 + 0.4 * np.random.default_rng(42).random((3, 1))[:, 0]
    assert np.array_equal(a["fault.gain"].to_numpy(), expected)
    for i in range(3):
        csv = tmp_path / "a" / "runs" / f"run_{i:04d}.csv"
        assert pd.read_csv(csv)["fault.y"].iloc[-1] == a["fault.y.final"][i]
    spec = json.loads((tmp_path / "a" / "sweep.json").read_text())
    assert spec["mode"] == "monte-carlo" and spec["seed"] == 42
    assert [p["fault.gain"] for p in spec["points"]] == expected.tolist()


def test_sweep_file_on_existing_scheduler(tmp_path, client, capsys):
    """A [sweep] TOML file run on an existing cluster (--scheduler ADDRESS); command-line
    --param values extend the file's list; a bad key in the file is named (exit 2)."""
    f = tmp_path / "s.toml"
    f.write_text(f'''[sweep]
scenario = "{SCENARIO.as_posix()}"
param = ["fault.gain=1,2"]
stop = 0.3
metric = ["final"]
metric_signals = ["fault.y"]
output = "out"
''')
    args = ["sweep", str(f), "--param", "lag.tau=0.1,0.2", "--scheduler",
            client.scheduler.address, "-q"]
    assert main(args) == 0
    df = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert len(df) == 4 and list(df["fault.gain"]) == [1, 1, 2, 2]
    assert list(df.filter(like=".final").columns) == ["fault.y.final"]
    assert pd.read_csv(tmp_path / "out" / "runs" / "run_0000.csv")["time"].iloc[-1] == 0.3
    capsys.readouterr()
    f.write_text(f.read_text().replace("stop = 0.3", "stopp = 0.3"))
    assert main(args) == 2
    assert "s.toml: sweep.stopp: unknown key" in capsys.readouterr().err


FAKE_RUN = r"""
import json, sys
out = sys.argv[sys.argv.index("-o") + 1]
open(out, "w").write("time,a.y\n0.0,1.0\n")
status = sys.argv[sys.argv.index("--status") + 1]
json.dump({"format": "cyclo-cosim-results/1", "status": status, "rows": 1,
           "failure": None}, open(out[:-4] + ".json", "w"))
print("run finished")
sys.exit(0)
"""


@pytest.mark.parametrize("side_status, expect", [("ok", "ok"), ("failed", "failed"),
                                                 ("terminated", "failed")])
def test_exit_0_counts_as_ok_only_with_an_ok_sidecar(tmp_path, side_status, expect):
    """A run that exits 0 but whose sidecar does not say ok is not counted as ok."""
    from cyclo_cosim.sweep.driver import run_task
    rec = run_task({"run": 0, "csv": str(tmp_path / "run_0.csv"), "scenario": "s.toml",
                    "sets": [], "extra": ["--status", side_status], "timeout": 30,
                    "metrics": ["final"], "hash": "h", "params": {},
                    "command": [sys.executable, "-c", FAKE_RUN]})
    assert rec["returncode"] == 0 and rec["status"] == expect, rec
    if expect != "ok":
        assert "exit code 0" in rec["reason"]


def test_the_dashboard_is_off_unless_asked_and_announced_when_on(tmp_path, capsys):
    """A local sweep starts no Dask dashboard by default (a web server on a random port that
    nobody is told about); --dashboard ADDRESS starts it and prints where it is."""
    import urllib.request

    from cyclo_cosim.sweep.cluster import make_client

    import urllib.error

    def status_page(client):
        """HTTP status of the dashboard's /status page (the scheduler's HTTP server stays up
        for its health routes either way)."""
        try:
            with urllib.request.urlopen(client.dashboard_link, timeout=10) as r:
                return r.status
        except urllib.error.HTTPError as err:
            return err.code

    client, cluster = make_client(None, 1)
    try:
        assert status_page(client) == 404
    finally:
        client.close(), cluster.close()
    args = ["sweep", str(SCENARIO), "--param", "fault.gain=0.9,1.1", "--stop", "0.1",
            "--workers", "1", "-q"]
    assert main(args + ["-o", str(tmp_path / "a")]) == 0
    assert "dashboard" not in capsys.readouterr().err.lower()
    client, cluster = make_client(None, 1, dashboard="127.0.0.1:0")
    try:
        assert client.dashboard_link.startswith("http://127.0.0.1:")
        assert status_page(client) == 200   # the dashboard's page is served
    finally:
        client.close(), cluster.close()
    assert main(args + ["-o", str(tmp_path / "b"), "--dashboard", "127.0.0.1:0"]) == 0
    assert "Dask dashboard: http://127.0.0.1:" in capsys.readouterr().err


def test_the_terminal_table_shows_the_metrics_asked_for(tmp_path, capsys):
    """The sweep's table on the terminal has the metric columns, not only run/status/params."""
    args = ["sweep", str(SCENARIO), "--param", "fault.gain=0.9,1.1", "--stop", "0.1",
            "--workers", "1", "--metric", "final", "--metric-signals", "lag.y", "--no-view",
            "-o", str(tmp_path / "a")]
    assert main(args) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.strip().startswith("run"))
    assert header.split()[:4] == ["run", "status", "fault.gain", "lag.y.final"]
    summary = pd.read_csv(tmp_path / "a" / "summary.csv")
    for value in summary["lag.y.final"]:
        assert f"{value:.6f}"[:6] in out
