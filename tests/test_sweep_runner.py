"""The sweep's long-lived runner processes (sweep_runner / sweep_worker).

* a run in a runner that has already run other points gives the same CSV bytes as a plain
  ``cyclo-cosim run --set ...`` of that point (FMUs kept loaded, instances fresh per run);
* a segfault, a hang and a NaN, one after another on one worker, each fail only their own run
  with the documented status, every healthy run after them is intact, and no run after a fault
  ran in the faulty run's runner process;
* without per-run CSVs the journal and the summary carry the runs, and resume skips them.
"""
import csv
import json

import numpy as np
import pandas as pd
import pytest

from _master_fixtures import sweep_client
from cyclo_cosim import paths
from cyclo_cosim.cli import main
from cyclo_cosim.sweep.driver import Sweep, parse_metrics, parse_params, run_sweep

MISSION = paths.ROOT / "scenarios" / "mission.toml"
FAULTS = paths.ROOT / "scenarios" / "sweeps" / "faults.toml"


@pytest.fixture(scope="module")
def client():
    with sweep_client(1) as c:
        yield c


def _column(path, name):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    j = rows[0].index(name)
    return np.array([float(r[j]) for r in rows[1:]])  # float(): exact for repr text


def test_runner_results_are_bit_identical_to_plain_runs(tmp_path, client):
    """Three mission points on one worker (one runner, FMUs loaded once), compared byte for
    byte with fresh ``cyclo-cosim run`` processes' CSVs of two of them."""
    masses = [0.056, 0.084, 0.07]
    sweep = Sweep(MISSION, parse_params(["aerial.mass=" + ",".join(map(repr, masses))]),
                  stop=40.0, keep_csv=True, metrics=parse_metrics(["max"]),
                  metric_signals=["bus.z"])
    df = run_sweep(sweep, tmp_path / "sw", client=client, progress=False)
    assert (df["status"] == "ok").all(), df["reason"]
    recs = [json.loads((tmp_path / "sw" / "runs" / f"run_{i:04d}.task.json").read_text())
            for i in range(3)]
    assert len({r["runner_pid"] for r in recs}) == 1  # all three in one runner
    for i in (2,):  # a run after the runner has run two other points
        plain = tmp_path / f"plain_{i}.csv"
        assert main(["run", str(MISSION), "--set", f"aerial.mass={masses[i]!r}", "--stop", "40",
                     "-o", str(plain), "-q"]) == 0
        got = (tmp_path / "sw" / "runs" / f"run_{i:04d}.csv").read_bytes()
        assert got == plain.read_bytes(), f"run {i} differs from a plain run"
        assert df["bus.z.max"][i] == _column(plain, "bus.z").max()
        side = json.loads((tmp_path / "sw" / "runs" / f"run_{i:04d}.json").read_text())
        plain_side = json.loads(plain.with_suffix(".json").read_text())
        assert side["scenario_hash"] == plain_side["scenario_hash"]
        assert {k: v["path"] for k, v in side["fmus"].items()} == \
            {k: v["path"] for k, v in plain_side["fmus"].items()}
    assert df["bus.z.max"][0] != df["bus.z.max"][1]  # the mass matters (not a stale result)


def test_run_stop_as_a_swept_parameter(tmp_path, client):
    sweep = Sweep(FAULTS, parse_params(["run.stop=0.3,0.5"]), keep_csv=True)
    df = run_sweep(sweep, tmp_path / "sw", client=client, progress=False)
    assert (df["status"] == "ok").all(), df["reason"]
    for i, stop in enumerate((0.3, 0.5)):
        plain = tmp_path / f"p{i}.csv"
        assert main(["run", str(FAULTS), "--set", f"run.stop={stop!r}", "-o", str(plain),
                     "-q"]) == 0
        assert (tmp_path / "sw" / "runs" / f"run_{i:04d}.csv").read_bytes() == plain.read_bytes()
        assert _column(plain, "time")[-1] == stop
        assert df["fault.t.final"][i] == _column(plain, "fault.t")[-1]


def test_faults_in_sequence_on_one_worker(tmp_path, client):
    """healthy, segfault, healthy, hang, healthy, NaN, healthy: in this order on one worker."""
    modes = [0, 2, 0, 4, 0, 5, 0]
    expect = {0: "ok", 2: "crashed", 4: "timeout", 5: "failed"}
    sweep = Sweep(FAULTS, parse_params(["fault.mode=0,1"]),
                  points=[{"fault.mode": float(m)} for m in modes], timeout=2.5, keep_csv=True)
    df = run_sweep(sweep, tmp_path / "sw", client=client, progress=False)
    assert list(df["status"]) == [expect[m] for m in modes], df[["status", "reason"]]
    assert "SIGSEGV" in df["reason"][1] and "timeout" in df["reason"][3]
    assert "output y is not finite" in df["reason"][5]
    runs = tmp_path / "sw" / "runs"
    ref = (runs / "run_0000.csv").read_bytes()
    for i in (2, 4, 6):
        assert (runs / f"run_{i:04d}.csv").read_bytes() == ref, i
    recs = [json.loads((runs / f"run_{i:04d}.task.json").read_text()) for i in range(7)]
    for i, m in enumerate(modes):
        if m:  # nothing ran in a faulty run's runner after it
            later = [r for r in recs if r["runner_pid"] == recs[i]["runner_pid"]
                     and r["runner_seq"] > recs[i]["runner_seq"]]
            assert later == [], (i, later)
    assert df["wall_time_s"][3] == pytest.approx(2.5, abs=0.5)  # killed on time


def test_without_csvs_journal_summary_and_resume(tmp_path, client):
    out = tmp_path / "sw"
    sweep = Sweep(FAULTS, parse_params(["fault.gain=0.5:1.5:4"]), stop=0.2, keep_csv=False)
    df = run_sweep(sweep, out, client=client, progress=False)
    assert (df["status"] == "ok").all() and df.attrs["executed"] == 4
    assert not list((out / "runs").glob("*.csv"))  # no per-run files
    assert df["fault.y.final"].to_numpy() == pytest.approx(
        df["fault.gain"].to_numpy() * (1 - np.exp(-0.2 / 0.1)), rel=1e-3)
    lines = (out / "records.jsonl").read_text().splitlines()
    assert sorted(json.loads(ln)["run"] for ln in lines) == [0, 1, 2, 3]
    # an interrupted sweep: the journal lost two runs and the summary is gone
    (out / "records.jsonl").write_text("\n".join(lines[:2]) + "\n" + lines[2][:15])
    (out / "summary.parquet").unlink()
    df2 = run_sweep(sweep, out, client=client, progress=False)
    assert df2.attrs["executed"] == 2 and int(df2["skipped"].sum()) == 2
    cols = ["run", "status", "fault.gain", "fault.y.final", "lag.y.max"]
    pd.testing.assert_frame_equal(df2[cols], df[cols])
